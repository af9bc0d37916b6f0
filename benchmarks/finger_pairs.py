"""Contact cost of the default finger: its contact pairs at a realistic pose (t = 0.02 s,
bones pressed by a small tendon pull and the plate forces). Prints the median
microseconds of each pair's contact (`dynamics.pair_loads`) with a full tree descent and
with the descent cache reused (a nearby pose: Newton iterates, the next steps), of one
full `dynamics.evaluate` both ways, and each pair's result (force, depth, volume) so a
change in results is visible.

    python benchmarks/finger_pairs.py [--state /tmp/finger_state.npz]

--state: reuse the simulated pose from that file (written on the first run), which
skips the ~15 s simulation and keeps the pose identical between runs.
"""
import argparse
import os

import numpy as np

from finger_sim.compile import compile_scene
from finger_sim.dynamics import contact_caches, evaluate, pair_loads
from finger_sim.finger.builder import load_finger
from finger_sim.simulate import Simulation
from finger_sim.spec import validate_scene
from _timing import median_seconds


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--state", default=None)
    ap.add_argument("-n", type=int, default=200)
    args = ap.parse_args()
    m = compile_scene(validate_scene(load_finger("params/finger.yaml"), "finger"))
    s = Simulation(m)
    if args.state and os.path.exists(args.state):
        d = np.load(args.state)
        t, x, q, v, w = float(d["t"]), d["x"], d["q"], d["v"], d["w"]
    else:
        s.advance_to(0.02)
        t, x, q, v, w = s.t, s.x.copy(), s.q.copy(), s.v.copy(), s.w.copy()
        if args.state:
            np.savez(args.state, t=t, x=x, q=q, v=v, w=w)
    ev = s.ev
    arrays = s.integ.mesh_arrays
    evaluate(m, t, x, q, v, w, ev, arrays)   # fills ev.rot
    total = total_c = 0.0
    caches = contact_caches(m)
    for p, name in enumerate(m.pair_names):
        f = np.zeros_like(ev.f)
        tau = np.zeros_like(ev.tau)
        pieces = np.zeros_like(ev.pair_pieces[p])

        def call(cache=None):
            return pair_loads(m, p, arrays, x, ev.rot, v, w, f, tau, pieces, cache)
        us = 1e6 * median_seconds(call, args.n)
        call(caches[p])                                   # records the leaf pairs
        us_c = 1e6 * median_seconds(lambda: call(caches[p]), args.n)
        total += us
        total_c += us_c
        npc, status, ftot, depth, vol, _ = call()
        assert call(caches[p]) == (npc, status, ftot, depth, vol, _)
        print(f"{name:>24s}: {us:8.1f} us, cached {us_c:7.1f} us  pieces {npc} status {status}  "
              f"F = {ftot:.10g} N  depth = {depth:.10g} mm  V = {vol:.10g} mm^3")
    us = 1e6 * median_seconds(lambda: evaluate(m, t, x, q, v, w, ev, arrays), args.n)
    us_c = 1e6 * median_seconds(lambda: evaluate(m, t, x, q, v, w, ev, arrays, caches), args.n)
    print(f"{'sum of pairs':>24s}: {total:8.1f} us, cached {total_c:7.1f} us")
    print(f"{'evaluate':>24s}: {us:8.1f} us, cached {us_c:7.1f} us")


if __name__ == "__main__":
    main()
