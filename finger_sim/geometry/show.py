"""PNG views of the bone geometry with labelled landmarks (matplotlib, Agg).

`show_geometry(mesh_dir, out_dir)` reads ``assembly.yaml``, the STL files and the
``<body>_landmarks.yaml`` files of a mesh folder (as written by make_geometry), places
every body at its extended-pose position in the PP frame and writes:

    geometry_dorsal.png, geometry_lateral.png, geometry_palmar.png,
    geometry_pip_close.png, geometry_dip_close.png

Rendering is an orthographic projection with back-face culling, depth sorting and
Lambert shading drawn as a 2D PolyCollection (fast: a few seconds for all views).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml
import trimesh

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

COLORS = {"pp": (0.93, 0.87, 0.74), "mp": (0.85, 0.90, 0.78), "dp": (0.80, 0.86, 0.93),
          "vp_pip": (0.95, 0.65, 0.55), "vp_dip": (0.95, 0.65, 0.55)}
LM_COLORS = {"pp": "tab:brown", "mp": "tab:green", "dp": "tab:blue",
             "vp_pip": "tab:red", "vp_dip": "tab:red"}

# view name -> (u, v, w): screen right, screen up, towards the viewer (PP frame axes)
VIEWS = {
    "dorsal": ((0, 0, 1), (1, 0, 0), (0, 1, 0)),
    "palmar": ((0, 0, -1), (1, 0, 0), (0, -1, 0)),
    "lateral": ((1, 0, 0), (0, 1, 0), (0, 0, 1)),          # radial side
    "lateral_ulnar": ((-1, 0, 0), (0, 1, 0), (0, 0, -1)),
}


def _load(mesh_dir: Path):
    asm = yaml.safe_load(open(mesh_dir / "assembly.yaml"))
    bodies = {}
    for b, spec in asm["bodies"].items():
        m = trimesh.load(mesh_dir / spec["mesh"], force="mesh")
        q = spec.get("quaternion", [1, 0, 0, 0])
        R = Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix()
        p = np.asarray(spec["position"], dtype=float)
        v = np.asarray(m.vertices) @ R.T + p
        lm_path = mesh_dir / spec.get("landmarks", f"{b}_landmarks.yaml")
        lms = {}
        if lm_path.exists():
            doc = yaml.safe_load(open(lm_path))
            for k, x in doc.get("landmarks", {}).items():
                if k.endswith("_dir"):
                    continue
                lms[k] = np.asarray(x, dtype=float) @ R.T + p
        bodies[b] = (v, np.asarray(m.faces), lms)
    return bodies


def _draw(ax, bodies, view, window=None, label=True, side=None, fontsize=4.5):
    u, v, w = (np.asarray(a, dtype=float) for a in VIEWS[view])
    light = w + 0.5 * v
    light /= np.linalg.norm(light)
    polys, cols, depth = [], [], []
    for b, (V, F, _) in bodies.items():
        tri = V[F]
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        ln = np.linalg.norm(n, axis=1)
        ok = ln > 0
        n[ok] /= ln[ok, None]
        front = (n @ w) > 0
        tri, n = tri[front], n[front]
        if window is not None:
            c = tri.mean(axis=1)
            cu, cv = c @ u, c @ v
            sel = (cu > window[0] - 2) & (cu < window[1] + 2) & (cv > window[2] - 2) & (cv < window[3] + 2)
            tri, n = tri[sel], n[sel]
        if len(tri) == 0:
            continue
        shade = 0.35 + 0.65 * np.clip(n @ light, 0, 1)
        base = np.asarray(COLORS.get(b, (0.8, 0.8, 0.8)))
        cols.append(np.clip(shade[:, None] * base[None, :], 0, 1))
        polys.append(np.stack([tri @ u, tri @ v], axis=2))
        depth.append(tri.mean(axis=1) @ w)
    P = np.concatenate(polys)
    C = np.concatenate(cols)
    D = np.concatenate(depth)
    order = np.argsort(D, kind="stable")
    ax.add_collection(PolyCollection(P[order], facecolors=C[order], edgecolors="none", linewidths=0))
    allp = P.reshape(-1, 2)
    if window is None:
        lo, hi = allp.min(axis=0), allp.max(axis=0)
        pad = 2.0
        ax.set_xlim(lo[0] - pad, hi[0] + pad)
        ax.set_ylim(lo[1] - pad, hi[1] + pad)
    else:
        ax.set_xlim(window[0], window[1])
        ax.set_ylim(window[2], window[3])
    ax.set_aspect("equal")
    ax.tick_params(labelsize=5)
    if not label:
        return
    xl, yl = ax.get_xlim(), ax.get_ylim()
    for b, (_, _, lms) in bodies.items():
        for k, p in lms.items():
            if side == "radial" and k.endswith("_ulnar"):
                continue
            if side == "ulnar" and k.endswith("_radial"):
                continue
            pu, pv = p @ u, p @ v
            if not (xl[0] <= pu <= xl[1] and yl[0] <= pv <= yl[1]):
                continue
            ax.plot(pu, pv, "o", ms=1.6, color=LM_COLORS.get(b, "k"), zorder=5)
            ax.annotate(f"{b}:{k}", (pu, pv), fontsize=fontsize, color=LM_COLORS.get(b, "k"),
                        xytext=(2, 2), textcoords="offset points", zorder=6)


def show_geometry(mesh_dir, out_dir) -> list:
    """Write the PNG views; returns the list of written paths."""
    mesh_dir, out_dir = Path(mesh_dir), Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    bodies = _load(mesh_dir)
    asm = yaml.safe_load(open(mesh_dir / "assembly.yaml"))
    pos = {b: np.asarray(s["position"], float) for b, s in asm["bodies"].items()}
    out = []
    for view, side in (("dorsal", None), ("lateral", "radial"), ("palmar", None)):
        fig, ax = plt.subplots(figsize=(12, 5) if view == "lateral" else (5, 12), dpi=170)
        _draw(ax, bodies, view, side=side)
        ax.set_title(f"{view} view (PP frame, mm; {'radial side' if view == 'lateral' else 'x distal'})", fontsize=8)
        p = out_dir / f"geometry_{view}.png"
        fig.tight_layout()
        fig.savefig(p)
        plt.close(fig)
        out.append(p)
    joints = {"pip": pos.get("mp", np.zeros(3)), "dip": pos.get("dp", np.zeros(3))}
    halfw = {"pip": 12.0, "dip": 9.0}
    for j, c in joints.items():
        fig, axs = plt.subplots(2, 2, figsize=(12, 11), dpi=170)
        for ax, (view, side) in zip(axs.ravel(), (("lateral", "radial"), ("lateral_ulnar", "ulnar"),
                                                  ("dorsal", None), ("palmar", None))):
            u, v, _ = (np.asarray(a, float) for a in VIEWS[view])
            cu, cv = c @ u, c @ v
            h = halfw[j]
            _draw(ax, bodies, view, window=(cu - h, cu + h, cv - h, cv + h), side=side, fontsize=5)
            ax.set_title(f"{j.upper()} close-up, {view} view", fontsize=8)
        fig.tight_layout()
        p = out_dir / f"geometry_{j}_close.png"
        fig.savefig(p)
        plt.close(fig)
        out.append(p)
    return out
