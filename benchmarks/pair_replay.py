"""The overlap kernel alone, on the exact sequence of pair calls of a default flexion.

    python benchmarks/pair_replay.py [--calls FILE] [--against REV|DIR|KERNEL.py] [--reps N]

A flexion's wall time on this VM moves by +-20 % from run to run, more than most kernel
changes. This records every contact-pair call of one default flexion (the pair, B's pose in
A's frame, the descent cache it used, and whether it asked for the loads' derivatives: residuals
and stiffness refreshes alike: 9.2k calls since the stiffness is analytic, 21k before)
once, to FILE (default /tmp/finger_pair_calls.pkl; reused when it exists), then replays
them through `contact.volume.overlap_pieces` with fresh caches, so the caches rebuild and
are reused exactly as in the run. Printed per pair: microseconds per call that rebuilt its
cache (`build`) and per call that reused it (`use`), triangle pairs tested per reused call,
and the replay's total (best of --reps). --margin: replay with another cache margin (the
results are the same; only the cost changes).
--against: another version of the kernel (a git revision such as HEAD~, a copy of
finger_sim/contact, or an old single-file volume.py; `load_kernel`), replayed alternately
with the package's; reports how many calls give results that are not bit-equal (0 means
the flexion takes the same path), the largest difference, and both totals.
"""
from __future__ import annotations

import argparse
import pickle
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))
from _timing import run_flexion, warm_finger  # noqa: E402


def record(path):
    """Run the default flexion with every pair call logged: (pair, cache id, R, t)."""
    import finger_sim.dynamics as D
    warm_finger(ROOT, [])
    calls, caches = [], {}
    orig = D.pair_loads

    def logged(model, p, mesh_packs, x, rot, v, w, f, tau, pieces, cache=None, jac=None):
        i1, i2 = model.pair_b1[p], model.pair_b2[p]
        key = None
        if cache is not None:
            key = caches.setdefault(id(cache[1]), (len(caches), float(cache[1][1])))[0]
        calls.append((int(p), key, rot[i1].T @ rot[i2], rot[i1].T @ (x[i2] - x[i1]), jac is not None))
        return orig(model, p, mesh_packs, x, rot, v, w, f, tau, pieces, cache, jac)

    D.pair_loads = logged
    try:
        run_flexion(ROOT, Path(tempfile.mkdtemp(prefix="pair_replay_")), [])
    finally:
        D.pair_loads = orig
    data = {"calls": calls, "margins": {k: mg for k, mg in caches.values()}}
    with open(path, "wb") as fh:
        pickle.dump(data, fh)
    return data


def replay(mod, pairs, normal, data, keep=False, ndiag=8, each=None):
    """(seconds per pair and mode, tested pairs per reused call per pair, results or None).
    ndiag: length of the kernel's diag array, cleared before each call; each(pair, use,
    diag), if given, is called after each call (use 1: it reused the recorded pairs)."""
    caches = {k: mod.new_leaf_cache(mg) for k, mg in data["margins"].items()}
    out = np.zeros((mod.MAX_PIECES, mod.PIECE_COLS))
    diag = np.zeros(ndiag, np.int64)
    npair = len(pairs)
    sec = np.zeros((npair, 2))          # [build, use]
    cnt = np.zeros((npair, 2))
    tested = np.zeros(npair)
    res = [] if keep else None
    deriv = hasattr(mod, "overlap_with_derivatives")
    dout = np.zeros((mod.MAX_PIECES, mod.DERIV_COLS)) if deriv else None
    for p, key, R, t, *flag in data["calls"]:
        A, B = pairs[p]
        leaves, meta = caches[key] if key is not None else mod.new_leaf_cache()
        pose = meta[11:14].copy()
        diag[:] = 0
        t0 = time.perf_counter()
        if deriv and flag and flag[0]:
            n, _ = mod.overlap_with_derivatives(A, B, R, t, 0, out, diag, normal[p], leaves, meta, dout)
        else:
            n, _ = mod.overlap_pieces(A, B, R, t, 0, out, diag, normal[p], leaves, meta)
        dt = time.perf_counter() - t0
        use = int(np.array_equal(pose, meta[11:14]) and meta[0] >= 0)
        sec[p, use] += dt
        cnt[p, use] += 1
        if use:
            tested[p] += diag[7]
        if each is not None:
            each(p, use, diag)
        if keep:
            res.append(out[:max(n, 1)].copy())
    return sec, cnt, tested / np.maximum(cnt[:, 1], 1), res


def load_kernel(source, replace=None):
    """Another version of the overlap kernel, as a module with its own compiled functions.
    source: a git revision (its finger_sim/contact, from `git archive`), a folder holding a
    copy of finger_sim/contact, or one volume.py of the revisions that kept the whole kernel
    in that file (bound to this checkout's contact/geometry.py). A folder's or revision's
    modules become a package of their own, geometry.py included, while the meshes fed to it
    come from this checkout's: fine while the two agree on the mesh fields and scratch slots
    (MESH_FIELDS, SCRATCH_FIELDS). Imports from the rest of finger_sim stay with this
    checkout's. replace: {file name: text} swaps files in a folder's or revision's copy.
    numba's on-disk cache is off for the copy (its kernels would land in finger_sim's own
    cache folder, named by this checkout's source)."""
    import importlib
    import io
    import shutil
    import subprocess
    import tarfile
    import types
    import uuid
    src = Path(source)
    if src.is_file():
        if replace:
            raise ValueError(f"load_kernel: replace applies to a folder or a revision, not to {src}")
        text = src.read_text().replace("from .geometry import", "from finger_sim.contact.geometry import")
        mod = types.ModuleType("kernel_under_test")
        mod.__file__ = str(src)
        exec(compile(text.replace("cache=True", "cache=False"), str(src), "exec"), mod.__dict__)
        return mod
    root = Path(tempfile.mkdtemp(prefix="kernel_under_test_"))
    name = f"kernel_under_test_{uuid.uuid4().hex[:8]}"
    pkg = root / name
    if src.is_dir():
        shutil.copytree(src, pkg, ignore=shutil.ignore_patterns("__pycache__"))
    else:                               # a revision
        got = subprocess.run(["git", "-C", str(ROOT), "archive", str(source), "finger_sim/contact"],
                             capture_output=True)
        if got.returncode != 0:
            raise SystemExit(f"load_kernel: {source!r} is neither a file, a folder nor a revision with "
                             f"finger_sim/contact ({got.stderr.decode().strip()})")
        tar = got.stdout
        tmp = root / "archive"
        with tarfile.open(fileobj=io.BytesIO(tar)) as tf:
            tf.extractall(tmp)
        shutil.move(str(tmp / "finger_sim" / "contact"), str(pkg))
    for f, text in (replace or {}).items():
        (pkg / f).write_text(text)
    for f in pkg.glob("*.py"):
        text = (f.read_text().replace("cache=True", "cache=False").replace("from .. import", "from finger_sim import")
                .replace("from ..", "from finger_sim."))
        f.write_text(text)
    sys.path.insert(0, str(root))
    return importlib.import_module(f"{name}.volume")


def load_calls(path, margin=None):
    """The recorded pair calls in `path` (recorded there first when it is missing), every
    cache margin set to `margin` (mm) when given."""
    path = Path(path)
    if path.exists():
        with open(path, "rb") as fh:
            data = pickle.load(fh)
    else:
        print(f"recording the pair calls of a default flexion to {path} ...")
        data = record(path)
    if margin is not None:
        data["margins"] = {k: margin for k in data["margins"]}
    return data


def finger_pairs():
    """(model, each pair's two packed meshes, each pair's normal mode) of the default finger."""
    from finger_sim.compile import compile_scene
    from finger_sim.finger.builder import load_finger
    from finger_sim.spec import validate_scene
    m = compile_scene(validate_scene(load_finger(ROOT / "params/finger.yaml"), "finger"))
    arrays = [mm.arrays() for mm in m.meshes]
    pairs = [(arrays[m.body_mesh[m.pair_b1[p]]], arrays[m.body_mesh[m.pair_b2[p]]]) for p in range(len(m.pair_names))]
    return m, pairs, [int(k) for k in m.pair_normal]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--calls", default=str(Path(tempfile.gettempdir()) / "finger_pair_calls.pkl"))
    ap.add_argument("--against", default=None)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--margin", type=float, default=None, help="cache margin (mm) instead of the run's")
    args = ap.parse_args()
    data = load_calls(args.calls, args.margin)
    import finger_sim.contact.volume as V
    m, pairs, normal = finger_pairs()
    kernels = [("package", V)] + ([(args.against, load_kernel(args.against))] if args.against else [])
    best, first = {}, {}
    for name, mod in kernels:
        replay(mod, pairs, normal, data)                 # compile / load, caches warm
    for rep in range(args.reps):
        for name, mod in kernels:
            sec, cnt, tested, res = replay(mod, pairs, normal, data, keep=(rep == 0))
            if rep == 0:
                first[name] = (cnt, tested, res)
            if name not in best or sec.sum() < best[name].sum():
                best[name] = sec
    print(f"{len(data['calls'])} pair calls of one default flexion, best of {args.reps} replays")
    for name, _ in kernels:
        sec, (cnt, tested, _) = best[name], first[name]
        print(f"{name}: total {sec.sum():.3f} s")
        for p, pn in enumerate(m.pair_names):
            b = 1e6 * sec[p, 0] / max(cnt[p, 0], 1)
            u = 1e6 * sec[p, 1] / max(cnt[p, 1], 1)
            print(f"  {pn:8s} {int(cnt[p, 0]):5d} build {b:7.0f} us   {int(cnt[p, 1]):5d} use {u:6.0f} us"
                  f"   tested pairs per use {tested[p]:6.0f}   {sec[p].sum():.3f} s")
    if args.against:
        ra, rb = first["package"][2], first[args.against][2]
        neq = sum(1 for a, b in zip(ra, rb) if a.shape != b.shape or not np.array_equal(a, b))
        diff = max((float(np.abs(a - b).max()) if a.shape == b.shape else np.inf) for a, b in zip(ra, rb))
        print(f"calls whose results are not bit-equal: {neq} of {len(ra)} (largest difference {diff:.3g})")


if __name__ == "__main__":
    main()
