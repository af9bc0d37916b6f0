"""Where a flexion's time goes: protocol flexion on the default model with timers around
the stages of the integrator, printed as a table.

    python benchmarks/flexion_profile.py [--set KEY=VALUE ...]

Rows: each contact pair's overlap kernel (`dynamics.pair_loads`), split into calls that
re-descended the trees (`build`: the pair moved more than cache_margin since its last
recording) and calls that reused the recorded candidate triangle pairs (`use`), and into
those made by a step's residual and those made by the contact-stiffness refresh
(`jacobian.contact_stiffness`); the rest of a force evaluation (ligaments, paths, joints,
Python); the Jacobian assembly; the Newton solves; everything else in the steps. The timers
add a few microseconds a call (counted in the pair rows: ~5 us a call there), so the total is
a little above `benchmarks/flexion.py`'s.
py-spy (`py-spy record -- python -m finger_sim.cli run params/finger.yaml --protocol
flexion`) gives the same split from the Python side, but it cannot see into the kernels.
"""
from __future__ import annotations

import argparse
import collections
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))
from _timing import run_flexion, warm_finger  # noqa: E402
from finger_sim.contact.layout import CACHE_RING  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--set", action="append", default=[])
    args = ap.parse_args()
    import finger_sim.dynamics as D
    import finger_sim.integrator as I
    warm_finger(ROOT, args.set)       # every kernel called once before the timers go in

    seconds = collections.Counter()
    calls = collections.Counter()
    where = ["step"]          # innermost stage running now

    def timed(key, fn, *a, **k):
        t0 = time.perf_counter()
        try:
            return fn(*a, **k)
        finally:
            seconds[key] += time.perf_counter() - t0
            calls[key] += 1

    pair_loads = D.pair_loads

    def pair_loads_timed(model, p, mesh_packs, x, rot, v, w, f, tau, pieces, cache=None, jac=None):
        t0 = time.perf_counter()      # the bookkeeping counts with the pair, not the caller
        recorded = None if cache is None else cache[1][:CACHE_RING].copy()   # count, margin, pose, box
        out = pair_loads(model, p, mesh_packs, x, rot, v, w, f, tau, pieces, cache, jac)
        rebuilt = cache is not None and not np.array_equal(recorded, cache[1][:CACHE_RING])
        kind = "no cache" if cache is None else ("build" if rebuilt else "use")
        key = ("pair", model.pair_names[p], kind, "refresh" if where[-1] == "refresh" else "residual")
        seconds[key] += time.perf_counter() - t0
        calls[key] += 1
        return out

    D.pair_loads = pair_loads_timed
    evaluate = D.evaluate
    I.evaluate = lambda *a, **k: timed("evaluate", evaluate, *a, **k)
    stiffness = I.contact_stiffness

    def stiffness_timed(*a, **k):
        where.append("refresh")
        try:
            return timed("refresh", stiffness, *a, **k)
        finally:
            where.pop()

    I.contact_stiffness = stiffness_timed
    assemble = I.JacobianAssembler.assemble
    I.JacobianAssembler.assemble = lambda self, *a, **k: timed("assemble", assemble, self, *a, **k)
    update = I.Integrator._update
    I.Integrator._update = lambda self, *a, **k: timed("solve", update, self, *a, **k)
    step = I.Integrator.step
    I.Integrator.step = lambda self, *a, **k: timed("step", step, self, *a, **k)

    out = Path(tempfile.mkdtemp(prefix="flexion_profile_"))
    t0 = time.perf_counter()
    run_flexion(ROOT, out, args.set)
    total = time.perf_counter() - t0
    pair_keys = sorted(k for k in seconds if isinstance(k, tuple))
    pairs = sum(seconds[k] for k in pair_keys)
    pairs_res = sum(seconds[k] for k in pair_keys if k[3] == "residual")
    pairs_ref = pairs - pairs_res
    step_s = seconds["step"]

    def row(name, s, n=None):
        per = f"{n:7d} calls {1e6 * s / n:8.0f} us each" if n else ""
        print(f"  {name:<44s} {s:7.2f} s  {100 * s / step_s:5.1f} %  {per}")

    print(f"flexion: {total:.2f} s wall (setup, run, figures), of which the integrator's steps {step_s:.2f} s:")
    for k in pair_keys:
        row(f"{k[1]} overlap, {k[2]}, in {k[3]}", seconds[k], calls[k])
    row("all overlap kernels", pairs)
    row("rest of the force evaluations", seconds["evaluate"] - pairs_res, calls["evaluate"])
    row("rest of the stiffness refreshes", seconds["refresh"] - pairs_ref, calls["refresh"])
    row("Jacobian assembly", seconds["assemble"], calls["assemble"])
    row("Newton solves", seconds["solve"], calls["solve"])
    row("rest of the steps", step_s - seconds["evaluate"] - seconds["refresh"] - seconds["assemble"]
        - seconds["solve"], calls["step"])


if __name__ == "__main__":
    main()
