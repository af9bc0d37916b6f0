"""Contact cost of the default finger: its contact pairs at a realistic pose (t = 0.02 s,
bones pressed by a small tendon pull and the plate forces). Prints the median
microseconds of each pair's contact (`dynamics.pair_loads`) with a full tree descent and
with the descent cache reused (a nearby pose: Newton iterates, the next steps), the reused
calls again made pair after pair as `evaluate` makes them (each pair's data partly evicted
by the others': the cost inside a run), of one full `dynamics.evaluate` both ways, and each
pair's result (force, depth, volume) so a change in results is visible.

    python benchmarks/finger_pairs.py [--state /tmp/finger_state.npz]
    python benchmarks/finger_pairs.py --from out/flexion [--pip 45]

--state: reuse the simulated pose from that file (written on the first run), which
skips the ~15 s simulation and keeps the pose identical between runs.
--from: the pose of a saved flexion run's sample nearest to PIP `--pip` deg (mid-flexion by
default; bodies at rest there, v = w = 0).
Each pair also gets the median of one python-fcl all-contacts collide() of its two meshes at
the same pose, the yardstick of the speed issue (ours <= 1/20 of it).
"""
import argparse
import os
import time

import fcl
import numpy as np

from finger_sim.compile import compile_scene
from finger_sim.contact.geometry import fcl_bvh
from finger_sim.dynamics import contact_caches, evaluate, pair_loads
from finger_sim.finger.builder import load_finger
from finger_sim.simulate import Simulation
from finger_sim.spec import validate_scene
from _timing import median_seconds


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--state", default=None)
    ap.add_argument("--from", dest="run", default=None)
    ap.add_argument("--pip", type=float, default=45.0)
    ap.add_argument("-n", type=int, default=200)
    args = ap.parse_args()
    m = compile_scene(validate_scene(load_finger("params/finger.yaml"), "finger"))
    s = Simulation(m)
    if args.run:
        t, x, q = pose_from_run(m, args.run, args.pip)
        v, w = np.zeros_like(x), np.zeros_like(x)
    elif args.state and os.path.exists(args.state):
        d = np.load(args.state)
        t, x, q, v, w = float(d["t"]), d["x"], d["q"], d["v"], d["w"]
    else:
        s.advance_to(0.02)
        t, x, q, v, w = s.t, s.x.copy(), s.q.copy(), s.v.copy(), s.w.copy()
        if args.state:
            np.savez(args.state, t=t, x=x, q=q, v=v, w=w)
    ev = s.ev
    arrays = s.integ.mesh_packs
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
        us_fcl = fcl_collide_us(m, p, x, ev.rot)
        assert call(caches[p]) == (npc, status, ftot, depth, vol, _)
        print(f"{name:>24s}: {us:8.1f} us, cached {us_c:7.1f} us, fcl collide {us_fcl:8.1f} us "
              f"(cached / fcl = {us_c / us_fcl:.2f})  pieces {npc} status {status}  "
              f"F = {ftot:.10g} N  depth = {depth:.10g} mm  V = {vol:.10g} mm^3")
    # the same cached calls made in turn, pair after pair, as evaluate makes them: each pair's
    # data is then partly evicted by the others' (pip after dip ~20 % slower than repeated)
    f = np.zeros_like(ev.f)
    tau = np.zeros_like(ev.tau)
    pieces = [np.zeros_like(ev.pair_pieces[p]) for p in range(len(m.pair_names))]
    turn = [[] for _ in m.pair_names]
    for _ in range(args.n):
        for p in range(len(m.pair_names)):
            t0 = time.perf_counter()
            pair_loads(m, p, arrays, x, ev.rot, v, w, f, tau, pieces[p], caches[p])
            turn[p].append(time.perf_counter() - t0)
    print("cached, the pairs called in turn (as in evaluate): " + ", ".join(
        f"{name} {1e6 * np.median(turn[p]):.1f} us" for p, name in enumerate(m.pair_names)))
    us = 1e6 * median_seconds(lambda: evaluate(m, t, x, q, v, w, ev, arrays), args.n)
    us_c = 1e6 * median_seconds(lambda: evaluate(m, t, x, q, v, w, ev, arrays, caches), args.n)
    print(f"{'sum of pairs':>24s}: {total:8.1f} us, cached {total_c:7.1f} us")
    print(f"{'evaluate':>24s}: {us:8.1f} us, cached {us_c:7.1f} us")


def pose_from_run(m, run_dir, pip_deg):
    """(t, COM positions, quaternions) of the saved run's sample nearest to PIP pip_deg."""
    from finger_sim.io import read_csv, recorded_state
    d = read_csv(os.path.join(run_dir, "timeseries.csv"))
    k = int(np.argmin(np.abs(d["pip_flexion_deg"] - pip_deg)))
    print(f"pose: {run_dir} sample {k}, t = {d['t_s'][k]:.4f} s, PIP {d['pip_flexion_deg'][k]:.1f} deg, "
          f"DIP {d['dip_flexion_deg'][k]:.1f} deg")
    x, q = recorded_state(m, d, k)
    return float(d["t_s"][k]), x, q


def fcl_collide_us(m, p, x, rot, n=20):
    """Median us of one python-fcl all-contacts collide() of pair p's meshes at this pose."""
    objs = []
    for b in (m.pair_b1[p], m.pair_b2[p]):
        mesh = m.meshes[m.body_mesh[b]]
        # contact meshes are stored about the body's COM, as the contact kernels read them
        objs.append(fcl.CollisionObject(fcl_bvh(mesh.vert, mesh.face), fcl.Transform(rot[b], x[b])))
    req = fcl.CollisionRequest(num_max_contacts=100000, enable_contact=True)

    def collide():
        res = fcl.CollisionResult()
        fcl.collide(objs[0], objs[1], req, res)
        return res
    return 1e6 * median_seconds(collide, n)


if __name__ == "__main__":
    main()
