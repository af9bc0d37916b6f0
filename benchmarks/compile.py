"""Cold kernel compile of a default flexion: what a new install's first run pays.

    python benchmarks/compile.py [--top 12]

Runs the default flexion in this process with numba's cache pointed at an empty folder, so
every kernel compiles (some only when first called, inside the run), then runs it again.
Prints both wall times and their difference (import, model build and compile; run this
alone: a second busy core slows it), then the kernels that took
longest: `own` is a kernel's compile minus the kernels it compiled on the way (a caller
compiles its callees first), `total` includes them. Last, every kernel compiled for more
than one signature and the arguments whose types differed: a callee typed while its
caller's types were still being inferred gets compiled for a literal (`Literal[int](0)`)
as well as for int64, which doubled the largest kernel's compile.
"""
from __future__ import annotations

import argparse
import collections
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--top", type=int, default=12)
    args = ap.parse_args()
    os.environ["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(prefix="finger_sim_cold_")   # before numba loads
    from numba.core import event

    stack, own, total = [], collections.defaultdict(float), collections.defaultdict(float)

    class Timer(event.Listener):
        def on_start(self, ev):
            f = ev.data["dispatcher"].py_func
            stack.append([f"{f.__module__}.{f.__name__}", time.perf_counter(), 0.0])

        def on_end(self, ev):
            name, t0, inner = stack.pop()
            d = time.perf_counter() - t0
            own[name] += d - inner
            total[name] += d
            if stack:
                stack[-1][2] += d

    event.register("numba:compile", Timer())
    t0 = time.perf_counter()
    sys.path.insert(0, str(ROOT))
    import finger_sim
    from finger_sim.cli import main as cli
    argv = ["run", str(ROOT / "params/finger.yaml"), "--protocol", "flexion", "-q", "--out"]
    code = cli(argv + [tempfile.mkdtemp(prefix="finger_sim_cold_run_")])
    wall = time.perf_counter() - t0
    t1 = time.perf_counter()
    cli(argv + [tempfile.mkdtemp(prefix="finger_sim_cold_run_")])    # every kernel loaded now
    again = time.perf_counter() - t1
    print(f"cold first flexion {wall:7.1f} s (exit {code}), the same flexion again {again:.1f} s: "
          f"import, build and compile {wall - again:.1f} s")
    print(f"{'own s':>8} {'total s':>8}  kernel")
    for name, sec in sorted(own.items(), key=lambda kv: -kv[1])[:args.top]:
        print(f"{sec:8.1f} {total[name]:8.1f}  {name}")
    import pkgutil
    from numba.core.registry import CPUDispatcher
    multi = 0
    for info in pkgutil.walk_packages(finger_sim.__path__, "finger_sim."):
        mod = sys.modules.get(info.name)
        for name, f in (vars(mod).items() if mod else ()):
            if isinstance(f, CPUDispatcher) and f.__module__ == info.name and len(f.overloads) > 1:
                sigs = list(f.overloads)
                diff = sorted({(i, str(a), str(b)) for s in sigs[1:] for i, (a, b) in enumerate(zip(sigs[0], s))
                               if a != b})
                print(f"compiled {len(sigs)} times: {info.name}.{name}, arguments {diff}")
                multi += 1
    if not multi:
        print("every kernel compiled once")


if __name__ == "__main__":
    main()
