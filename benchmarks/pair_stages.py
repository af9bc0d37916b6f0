"""Where a pair call's time goes: the overlap kernel's stages, on the recorded pair calls of a
default flexion (pair_replay.py's file, recorded first when missing).

    python benchmarks/pair_stages.py [--calls FILE] [--margin MM] [--reps N]

A copy of finger_sim/contact whose volume.py reads a cycle counter (LLVM readcyclecounter,
the TSC) at each stage boundary of `overlap_with_derivatives`: the tree descent with the exact edge
tests, the crossing sort and inside flood, the pieces (union-find), the local triangles, the
volume moments, and the closest points with the derivatives. Printed per pair, for calls that
re-descended (`build`) and calls that reused the recorded triangle pairs (`use`): wall
microseconds per call and each stage's share in microseconds, with the counts the kernel
reports (node pairs visited, crossing pairs, crossings, inside vertices, local triangles,
triangle pairs tested). The copy is compiled afresh (~1.5 min); the counters add a few
cycles per stage. The insertion points are matched by text: after an edit of volume.py
moves them this stops with the line it could not find.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))
import pair_replay  # noqa: E402

STAGES = ["descent", "flood", "pieces", "local tris", "moments", "closest+deriv"]
CLOCK = '''
from numba.extending import intrinsic as _intrinsic
from numba.core import types as _types, cgutils as _cgutils
from llvmlite import ir as _ir


@_intrinsic
def _cycles(typingctx):
    def codegen(context, builder, signature, args):
        fn = _cgutils.get_or_insert_function(builder.module, _ir.FunctionType(_ir.IntType(64), []),
                                             "llvm.readcyclecounter")
        return builder.call(fn, [])
    return _types.int64(), codegen
'''
# (text after which a counter is read, diag slot that receives the stage ending there)
MARKS = [
    ("    t = np.array([t[0] + SHIFT_X, t[1] + SHIFT_Y, t[2] + SHIFT_Z])\n    # working memory", None),
    ("    diag[7] = ntest\n", 8),
    ("        return 0, STATUS_DEEP\n", 9),
    ("    status = STATUS_OVERFLOW if full else status\n", 10),
    ("    diag[6] = nloc\n", 11),
    ("        grid_n = FALLBACK_GRID\n", 12),
    ("    # compact: drop empty pieces\n", 13),
]


def instrumented(src):
    """volume.py's text with the stage counters added (diag needs 14 slots)."""
    src = src.replace("from numba import njit\n", "from numba import njit\n" + CLOCK, 1)
    for k, (mark, slot) in enumerate(MARKS):
        if src.count(mark) != 1:
            raise SystemExit(f"pair_stages: volume.py no longer has exactly one {mark.strip()!r}")
        code = f"    _c{k} = _cycles()\n" + ("" if slot is None else f"    diag[{slot}] += _c{k} - _c{k - 1}\n")
        head, _, rest = mark.partition("\n")      # the counter goes after the mark's first line
        src = src.replace(mark, head + "\n" + code + rest, 1)
    return src


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--calls", default=str(Path(tempfile.gettempdir()) / "finger_pair_calls.pkl"))
    ap.add_argument("--margin", type=float, default=None, help="cache margin (mm) instead of the run's")
    ap.add_argument("--reps", type=int, default=3)
    args = ap.parse_args()
    data = pair_replay.load_calls(args.calls, args.margin)
    mod = pair_replay.load_kernel(ROOT / "finger_sim/contact",
                                  {"volume.py": instrumented((ROOT / "finger_sim/contact/volume.py").read_text())})
    m, pairs, normal = pair_replay.finger_pairs()
    npair = len(pairs)

    def replay():
        cyc = np.zeros((npair, 2, len(STAGES)))
        counts = np.zeros((npair, 2, 8))

        def each(p, use, diag):
            cyc[p, use] += diag[8:14]
            counts[p, use] += diag[:8]

        wall, calls, _, _ = pair_replay.replay(mod, pairs, normal, data, ndiag=16, each=each)
        return cyc, counts, calls, wall

    t0 = time.time()
    replay()                                   # compiles the copy
    print(f"instrumented kernel compiled and replayed once in {time.time() - t0:.0f} s")
    from numba import njit
    cycles = mod._cycles
    clock = njit(lambda: cycles())
    clock()
    c0, w0 = clock(), time.perf_counter()
    time.sleep(0.5)
    hz = (clock() - c0) / (time.perf_counter() - w0)
    best = None
    for _ in range(args.reps):
        res = replay()
        if best is None or res[3].sum() < best[3].sum():
            best = res
    cyc, counts, calls, wall = best
    print(f"{len(data['calls'])} pair calls, best of {args.reps} replays: {wall.sum():.3f} s; "
          f"cycle counter {hz / 1e9:.2f} GHz; microseconds per call")
    print(f"{'pair':8s} {'calls':>11s} {'wall':>7s} " + " ".join(f"{s:>13s}" for s in STAGES))
    for p, name in enumerate(m.pair_names):
        for use, label in ((0, "build"), (1, "use")):
            n = max(calls[p, use], 1)
            us = cyc[p, use] / hz / n * 1e6
            print(f"{name:8s} {int(calls[p, use]):5d} {label:5s} {wall[p, use] / n * 1e6:7.1f} "
                  + " ".join(f"{x:13.1f}" for x in us))
            c = counts[p, use] / n
            print(f"{'':8s} {'':11s} visited {c[0]:.0f}, crossing pairs {c[2]:.0f}, crossings {c[3]:.0f}, "
                  f"inside vertices {c[4]:.0f} + {c[5]:.0f}, local triangles {c[6]:.0f}, tested {c[7]:.0f}")


if __name__ == "__main__":
    main()
