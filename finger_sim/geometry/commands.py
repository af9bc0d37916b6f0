"""Command-line entry points for the geometry tools.

    make-geometry [--params P] [--out DIR] [--resolution N]
    show-geometry [--meshes DIR] [--out DIR]

`main(argv)` is meant to be wired into the finger_sim CLI as subcommands; it can also be
run directly (python -m finger_sim.geometry.commands make-geometry ...).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .parametric import DEFAULT_OUT, DEFAULT_PARAMS, make_geometry


def add_subcommands(sub) -> None:
    """Register make-geometry and show-geometry on an argparse subparsers object."""
    p = sub.add_parser("make-geometry", help="generate the parametric bone meshes, landmarks and assembly")
    p.add_argument("--params", default=str(DEFAULT_PARAMS), help="geometry YAML (default params/geometry.yaml)")
    # no default: meshes/ holds the shipped set, and other manifold3d / trimesh versions
    # triangulate the same shapes differently (README), so overwriting it is a choice
    p.add_argument("--out", required=True,
                   help="output folder (meshes/ replaces the shipped set; e.g. my_meshes, then "
                        "--set meshes=../my_meshes)")
    p.add_argument("--resolution", type=int, default=None, help="segments per circle (overrides the YAML)")
    p.set_defaults(func=_make)
    q = sub.add_parser("show-geometry", help="PNG views of a mesh folder with labelled landmarks")
    q.add_argument("--meshes", default=str(DEFAULT_OUT), help="folder with assembly.yaml (default meshes/)")
    q.add_argument("--out", default="geometry_views", help="output folder for the PNG files")
    q.set_defaults(func=_show)


def _make(args) -> int:
    t0 = time.perf_counter()
    paths = make_geometry(args.params, args.out, args.resolution)
    import trimesh
    for b in ("pp", "mp", "dp", "vp_pip", "vp_dip"):
        m = trimesh.load(paths[b])
        print(f"{b:7s} {len(m.faces):6d} triangles  volume {m.volume:8.1f} mm^3  -> {paths[b]}")
    print(f"assembly -> {paths['assembly']}  ({time.perf_counter() - t0:.1f} s)")
    return 0


def _show(args) -> int:
    from .show import show_geometry
    for p in show_geometry(args.meshes, args.out):
        print(p)
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="finger-sim", description="finger_sim geometry tools")
    sub = ap.add_subparsers(dest="command", required=True)
    add_subcommands(sub)
    args = ap.parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
