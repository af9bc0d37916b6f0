"""Mesh-resolution convergence study of the parametric bones (the geometry issue: "one
parameter sets the triangle count; pick the default from a convergence study: the
contact volume and force at a loaded pose change by < 2 % from the default to a 4x finer
mesh").

For each resolution (segments per circle, `make_geometry(..., resolution=N)`) the bones
are generated into a temporary folder and the two joints are evaluated with the contact
code at the same loaded pose, the seat of tests/test_seat.py: the distal bone at its
assembly pose, pushed proximally along -x of the proximal bone by the joint clearance
plus an interference (default 0.05 mm). Optionally a second, off-centre loaded pose
(--offset dz dy, default 0.1 0: the sideways shift of tests/test_seat.py) shows how the lateral/dorsal force components
converge.

Per pair it prints the overlap volume (sum of the pieces), the number of pieces, the net
contact force on the distal bone (F = K x along each piece's normal, K = 1000 N/mm) with
the default P1->P2 normal and with the "smooth" normal, the change of V and |F| against
the finest resolution and the time of one contact evaluation (median of 15, after the
contact trees of the meshes are built; their build time is printed per resolution).
The < 2 % verdict uses V and the default-normal |F| of both pairs.

    python benchmarks/resolution.py                       # 24 32 48 64 96 128
    python benchmarks/resolution.py --resolutions 48 96 --push 0.03
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh
import yaml

from finger_sim.contact import penetration_pieces
from finger_sim.geometry.parametric import DEFAULT_PARAMS, load_params, make_geometry
from _timing import median_seconds

K = 1000.0                     # N/mm, contact stiffness (exponent 1)
PAIRS = (("PIP", "pp", "mp", "pip"), ("DIP", "mp", "dp", "dip"))


def pose(p):
    T = np.eye(4)
    T[:3, 3] = p
    return T


def net_force(pieces):
    """Net force on the distal bone (mesh A of the call) and the piece list summary."""
    F = np.zeros(3)
    for p in pieces:
        F += K * p.depth * p.normal
    return F


def median_ms(fn, n=15):
    return 1e3 * median_seconds(fn, n)


def evaluate(folder: Path, clearance: dict, push: float, offset=(0.0, 0.0)):
    asm = yaml.safe_load(open(folder / "assembly.yaml"))
    M = {b: trimesh.load(folder / f"{b}.stl") for b in ("pp", "mp", "dp")}
    out = {"tris": {b: len(M[b].faces) for b in M}}
    dz, dy = offset
    for name, prox, dist, j in PAIRS:
        Tp = pose(asm["bodies"][prox]["position"])
        Td = pose(np.asarray(asm["bodies"][dist]["position"]) + [-(clearance[j] + push), dy, dz])
        t0 = time.perf_counter()
        penetration_pieces(M[dist], Td, M[prox], Tp)          # builds (and caches) both trees
        t_build = time.perf_counter() - t0
        pcs = penetration_pieces(M[dist], Td, M[prox], Tp)
        pcs_s = penetration_pieces(M[dist], Td, M[prox], Tp, normal="smooth")
        ms = median_ms(lambda: penetration_pieces(M[dist], Td, M[prox], Tp))
        out[name] = {"V": sum(p.volume for p in pcs), "n": len(pcs), "F": net_force(pcs),
                     "Fs": net_force(pcs_s), "ms": ms, "build_s": t_build}
    return out


def pct(a, b):
    return 100.0 * (a - b) / b if b != 0 else float("nan")


def table(results, res_list, default, title):
    fin = results[res_list[-1]]
    print(f"\n{title}")
    hdr = (f"{'res':>4} {'tris pp/mp/dp':>20} | {'pair':4} {'pcs':>3} {'V mm^3':>8} {'dV%':>6} "
           f"{'|F| N':>7} {'dF%':>6} {'F (x, y, z) N':>24} {'|F|smooth':>9} {'dFs%':>6} "
           f"{'F smooth (x, y, z) N':>24} {'ms/eval':>7}")
    print(hdr)
    print("-" * len(hdr))
    for n in res_list:
        r = results[n]
        tr = r["tris"]
        for k, (name, *_rest) in enumerate(PAIRS):
            e, f = r[name], fin[name]
            Fm, Ffin = np.linalg.norm(e["F"]), np.linalg.norm(f["F"])
            Fs, Fsfin = np.linalg.norm(e["Fs"]), np.linalg.norm(f["Fs"])
            lead = (f"{n:>4}{'*' if n == default else ' '}{tr['pp']:>6}/{tr['mp']:>6}/{tr['dp']:>6}" if k == 0
                    else " " * 25)
            print(f"{lead[:25]:25s} | {name:4} {e['n']:>3} {e['V']:8.4f} {pct(e['V'], f['V']):+6.2f} "
                  f"{Fm:7.2f} {pct(Fm, Ffin):+6.2f} "
                  f"({e['F'][0]:7.2f},{e['F'][1]:7.2f},{e['F'][2]:7.2f}) {Fs:9.2f} {pct(Fs, Fsfin):+6.2f} "
                  f"({e['Fs'][0]:7.2f},{e['Fs'][1]:7.2f},{e['Fs'][2]:7.2f}) {e['ms']:7.2f}")


def verdict(results, default, res_list):
    """< 2 % change of V and |F| (both pairs) from `default` to the resolution whose
    triangle count is nearest 4x the default's (and to the finest)."""
    base_tris = sum(results[default]["tris"].values())
    finer = [n for n in res_list if n > default]
    if not finer:
        print("\n(no finer resolution than the default in the study)")
        return
    four = min(finer, key=lambda n: abs(sum(results[n]["tris"].values()) / base_tris - 4.0))
    print()
    for ref in sorted({four, res_list[-1]}):
        ratio = sum(results[ref]["tris"].values()) / base_tris
        worst = 0.0
        for name, *_ in PAIRS:
            a, b = results[default][name], results[ref][name]
            worst = max(worst, abs(pct(a["V"], b["V"])), abs(pct(np.linalg.norm(a["F"]), np.linalg.norm(b["F"]))))
        ok = "meets" if worst < 2.0 else "does NOT meet"
        print(f"default {default} vs {ref} ({ratio:.1f}x the triangles): worst |change| of V, |F| = "
              f"{worst:.2f} % -> {ok} the < 2 % criterion")
        # lowest resolution that meets the criterion against ref
        good = []
        for n in res_list:
            if n >= ref:
                continue
            w = max(max(abs(pct(results[n][nm]["V"], results[ref][nm]["V"])),
                        abs(pct(np.linalg.norm(results[n][nm]["F"]), np.linalg.norm(results[ref][nm]["F"]))))
                    for nm, *_ in PAIRS)
            good.append((n, w))
        print("   per resolution, worst |change| vs", ref, ":",
              ", ".join(f"{n}: {w:.2f} %" for n, w in good))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--params", default=str(DEFAULT_PARAMS))
    ap.add_argument("--resolutions", type=int, nargs="+", default=[24, 32, 48, 64, 96, 128])
    ap.add_argument("--push", type=float, default=0.05, help="interference beyond the clearance, mm")
    ap.add_argument("--offset", type=float, nargs=2, default=[0.1, 0.0], metavar=("DZ", "DY"),
                    help="lateral (z) and dorsal (y) shift of the second loaded pose, mm (0 0: skip)")
    args = ap.parse_args(argv)
    P = load_params(args.params)
    default = int(P.get("resolution", 48))
    res_list = sorted(set(args.resolutions))
    cl = P["clearance"]
    results, offs = {}, {}
    t_all = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for n in res_list:
            t0 = time.perf_counter()
            out = Path(tmp) / f"r{n}"
            make_geometry(args.params, out, resolution=n)
            t_gen = time.perf_counter() - t0
            results[n] = evaluate(out, cl, args.push)
            if any(args.offset):
                offs[n] = evaluate(out, cl, args.push, tuple(args.offset))
            r = results[n]
            print(f"resolution {n:4d}: generated in {t_gen:5.1f} s, contact trees built in "
                  f"{r['PIP']['build_s'] + r['DIP']['build_s']:5.2f} s, "
                  f"one evaluation PIP {r['PIP']['ms']:.2f} ms, DIP {r['DIP']['ms']:.2f} ms", flush=True)
    table(results, res_list, default,
          f"Loaded pose: distal bone pushed proximally by clearance + {args.push} mm "
          f"(PIP {cl['pip'] + args.push:.3f} mm, DIP {cl['dip'] + args.push:.3f} mm); "
          f"F = net force on the distal bone; changes vs the finest ({res_list[-1]}); * = default")
    verdict(results, default, res_list)
    if offs:
        table(offs, res_list, default,
              f"Off-centre loaded pose: as above plus dz = {args.offset[0]} mm, dy = {args.offset[1]} mm")
        verdict(offs, default, res_list)
    print(f"\ntotal {time.perf_counter() - t_all:.1f} s")


if __name__ == "__main__":
    main()
