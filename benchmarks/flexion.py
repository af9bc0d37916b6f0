"""Protocol flexion on the default model: wall time, force evaluations, steps, peak memory.

    python benchmarks/flexion.py [--set KEY=VALUE ...] [--out DIR] [--spread]
    python benchmarks/flexion.py --against REV [--reps 3]

Kernel compile / cache load is timed separately: the model is compiled and evaluated
once (numba loads its cached machine code, or compiles it the first time) before the
timed run. Peak memory is the process's maximum resident set size.
--spread: also runs the flexion from five other initial steps (integrator.dt 0.7e-4 to
2e-4 s against the default 1e-4) and prints each run's evaluations, wall time, DIP angle at
PIP 60 and FDP force at PIP 90, with the means. The path across the faceted force's kinks
is chaotic: a change that moves the force in its last bits moves one run's evaluation count
by up to 20 % (5.7k-7.4k on one commit), so compare commits on the mean. A run can also go
down another path of the flexion (the DIP palmar plate catching: DIP 33 deg at PIP 60
instead of 59, README; or a milder branch with DIP on track at PIP 60 but the FDP at 18
instead of 24.5 N at PIP 90, seen with dt_max 0.02 and stall_tol 5); the last line counts
those, against the medians of the six runs. A sloppier integration makes them more
often, but so, now and then, does a change to the force's last bits alone (1 of 6 runs
once), so an off-path run says more about a setting than about a bit-level kernel change
(check those with pair_replay.py --against).
--against REV: this benchmark in a fresh process for this checkout and for a git worktree
of REV, alternately, --reps times each (a flexion's wall time on a shared VM drifts by
+-20 % over minutes, so only runs interleaved like this compare two commits), then each
one's run.json wall times and whether both took the same path (evaluation counts).
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))
from _timing import run_flexion, warm_finger  # noqa: E402

SPREAD_DT = (0.7e-4, 0.85e-4, 1.2e-4, 1.5e-4, 2.0e-4)    # s, initial steps of --spread


def against(rev, reps, sets):
    """Alternate this benchmark between this checkout and a worktree of `rev`."""
    import re
    import subprocess
    tree = Path(tempfile.mkdtemp(prefix="flexion_against_")) / "tree"
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(tree), rev], check=True,
                   capture_output=True)
    try:
        walls = {"this checkout": [], rev: []}
        evals = {"this checkout": set(), rev: set()}
        for _ in range(reps):
            for name, root in (("this checkout", ROOT), (rev, tree)):
                cmd = [sys.executable, str(root / "benchmarks" / "flexion.py"), *[a for kv in sets for a in ("--set", kv)]]
                out = subprocess.run(cmd, cwd=root, env={**os.environ, "PYTHONPATH": str(root)},
                                     capture_output=True, text=True, check=True).stdout
                walls[name].append(float(re.search(r"run\.json: ([0-9.]+) s", out).group(1)))
                evals[name].add(int(re.search(r"([0-9]+) force evaluations", out).group(1)))
        for name in walls:
            print(f"{name:>24s}: run.json wall {' / '.join(f'{w:.2f}' for w in walls[name])} s "
                  f"(mean {np.mean(walls[name]):.2f}), force evaluations {sorted(evals[name])}")
        same = evals["this checkout"] == evals[rev]
        print(f"{'':>24s}  {'same' if same else 'different'} evaluation counts"
              f"{'' if same else ': another path (compare the timeseries)'}")
    finally:
        subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tree)], capture_output=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--out", default=None)
    ap.add_argument("--spread", action="store_true", help="also run from five other initial dt")
    ap.add_argument("--against", default=None, metavar="REV", help="alternate with a worktree of REV")
    ap.add_argument("--reps", type=int, default=3)
    args = ap.parse_args()
    if args.against:
        return against(args.against, args.reps, args.set)
    t0 = time.perf_counter()
    warm_finger(ROOT, args.set)              # every kernel called once
    warm = time.perf_counter() - t0
    out = Path(args.out or tempfile.mkdtemp(prefix="flexion_bench_"))
    fig_s = _time_figures()
    t1 = time.perf_counter()
    code = run_flexion(ROOT, out, args.set)
    wall = time.perf_counter() - t1
    info = json.loads((out / "run.json").read_text())
    summ = json.loads((out / "summary.json").read_text())
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(f"exit code                 {code} ({info['status']}; {info.get('stopped', '')})")
    print(f"import + compile/cache    {warm:8.2f} s")
    print(f"flexion wall time         {wall:8.2f} s   (run.json: {info['wall_time_s']:.2f} s)")
    print(f"  of which                  simulation {info['wall_time_s']:.2f} s (run.json), figures {fig_s[0]:.2f} s "
          f"(PNGs, with matplotlib's import), the rest {wall - info['wall_time_s'] - fig_s[0]:.2f} s "
          "(model build, CSV, summary)")
    print(f"simulated                 {info['t_reached_s']:8.3f} s, {info['steps']} steps "
          f"({info['rejected_steps']} rejected), {info['force_evaluations']} force evaluations, "
          f"{info['jacobians']} Jacobians, {info.get('contact_stiffnesses', 0)} contact-stiffness refreshes")
    print(f"per evaluation            {1e3 * info['wall_time_s'] / max(info['force_evaluations'], 1):8.3f} ms"
          "   (run wall / evaluations; includes the refreshes' pair evaluations)")
    print(f"peak memory (max RSS)     {rss:8.1f} MB")
    print(f"result                    PIP {summ['pip_flexion_max_deg']:.1f} deg, DIP {summ['dip_flexion_max_deg']:.1f} deg,"
          f" FDP max {summ['fdp_force_max_N']:.1f} N, excursion {summ['excursion_max_mm']:.2f} mm,"
          f" max penetration {summ['max_penetration_mm']:.4f} mm")
    if args.spread:
        runs = [(1e-4, info, summ)]
        for dt in SPREAD_DT:
            o = Path(tempfile.mkdtemp(prefix="flexion_bench_"))
            run_flexion(ROOT, o, [*args.set, f"integrator.dt={dt}"])
            runs.append((dt, json.loads((o / "run.json").read_text()), json.loads((o / "summary.json").read_text())))
        # the path most runs take: the medians of the runs' DIP at PIP 60 and FDP at PIP 90
        d_ref = _median([sm.get("dip_at_pip_60_deg") for _, _, sm in runs])
        f_ref = _median([sm.get("fdp_force_at_pip_90_N") for _, _, sm in runs])
        other = 0
        for dt, r, sm in runs:
            d60, f90 = sm.get("dip_at_pip_60_deg"), sm.get("fdp_force_at_pip_90_N")
            off = (d_ref is None or d60 is None or abs(d60 - d_ref) > 1.0
                   or (f_ref is not None and (f90 is None or abs(f90 - f_ref) > 2.0)))
            other += off
            print(f"initial dt {dt:.2e} s     {r['force_evaluations']:6d} evaluations, {r['steps']} steps, "
                  f"{r.get('contact_stiffnesses', 0)} refreshes, {r['wall_time_s']:6.2f} s; DIP at PIP 60 "
                  f"{_num(d60)} deg, FDP at PIP 90 {_num(f90)} N{'  (another path)' if off else ''}")
        print(f"mean of the {len(runs)}            {np.mean([r['force_evaluations'] for _, r, _ in runs]):8.0f} "
              f"evaluations, {np.mean([r['wall_time_s'] for _, r, _ in runs]):6.2f} s; {other} of {len(runs)} "
              f"off the path most take (DIP at PIP 60 more than 1 deg from {_num(d_ref)}, or FDP at PIP 90 "
              f"more than 2 N from {_num(f_ref)})")


def _time_figures():
    """[seconds] that the flexion protocol's figures take, filled in when they run."""
    import finger_sim.protocols.flexion as F
    spent = [0.0]
    draw = F.figures

    def timed(*a, **k):
        t0 = time.perf_counter()
        try:
            return draw(*a, **k)
        finally:
            spent[0] += time.perf_counter() - t0
    F.figures = timed
    return spent


def _median(values):
    vals = [v for v in values if v is not None]
    return float(np.median(vals)) if vals else None


def _num(v):
    return "-" if v is None else f"{v:.2f}"


if __name__ == "__main__":
    main()
