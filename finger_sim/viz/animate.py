"""Animation of a run folder: bone meshes and element paths over time (matplotlib, Agg).

    render_animation(run_dir, out=None, views=("lateral", "dorsal", "oblique"), fps=10,
                     every=1, mp4=None) -> [written paths]

One mplot3d subplot per view; bodies are shaded Poly3DCollections (meshes with more than
`max_faces` triangles are decimated once, in the body frame), elements are polylines
through their via points coloured by force (colour bar in N); the tendon ('fdp') is drawn
thicker. Writes an animated GIF (PillowWriter) and, when ffmpeg is on PATH, an MP4 next
to it (mp4=None: if ffmpeg is available; True: required; False: never).

Views use the finger frame (x distal, y dorsal, z radial): lateral = from +z (x right,
y up), dorsal = from +y (x right), oblique = from above-radial. A view can also be given
as "ELEV:AZIM" (degrees, matplotlib's z-up convention).
"""
from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib import animation, cm, colors  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection  # noqa: E402

from . import element_points, load_run_data, load_run_model, posed_vertices, sample_indices  # noqa: E402

# view name -> matplotlib view_init keywords
VIEWS = {
    "lateral": dict(elev=90, azim=-90, roll=0),                       # from +z: x right, y up
    "dorsal": dict(elev=0, azim=90, roll=180),                        # from +y: x right, z down
    "palmar": dict(elev=0, azim=-90, roll=0),                         # from -y: x right, z up
    "oblique": dict(elev=25, azim=-35, roll=0, vertical_axis="y"),    # y up, from +z, above
}
BODY_COLORS = {"pp": (0.93, 0.87, 0.74), "mp": (0.85, 0.90, 0.78), "dp": (0.80, 0.86, 0.93),
               "vp_pip": (0.95, 0.65, 0.55), "vp_dip": (0.95, 0.65, 0.55)}
DEFAULT_COLORS = [(0.85, 0.82, 0.75), (0.75, 0.84, 0.92), (0.82, 0.9, 0.76), (0.93, 0.78, 0.7),
                  (0.85, 0.78, 0.9)]
TENDON = "fdp"
LIGHT = np.array([0.35, 0.6, 0.72])


def parse_views(text) -> list:
    """'lateral,dorsal,30:-60' -> [(label, view_init kwargs)]. ValueError on an unknown name."""
    items = [v.strip() for v in (text.split(",") if isinstance(text, str) else text) if v.strip()]
    out = []
    for v in items:
        if v in VIEWS:
            out.append((v, VIEWS[v]))
        elif ":" in v:
            try:
                e, a = (float(x) for x in v.split(":"))
            except ValueError:
                raise ValueError(f"view {v!r}: expected ELEV:AZIM in degrees")
            out.append((v, dict(elev=e, azim=a, roll=0)))
        else:
            raise ValueError(f"view {v!r}: expected one of {', '.join(VIEWS)} or ELEV:AZIM")
    if not out:
        raise ValueError("no views given")
    return out


def _cluster(V, F, h):
    """Vertex clustering on a grid of cell size h: (vertices, faces) without degenerate faces."""
    key = np.floor((V - V.min(0)) / h).astype(np.int64)
    _, inv, cnt = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    inv = inv.ravel()
    Vn = np.zeros((len(cnt), 3))
    np.add.at(Vn, inv, V)
    Vn /= cnt[:, None]
    Fn = inv[F]
    ok = (Fn[:, 0] != Fn[:, 1]) & (Fn[:, 1] != Fn[:, 2]) & (Fn[:, 0] != Fn[:, 2])
    Fn = Fn[ok]
    _, first = np.unique(np.sort(Fn, axis=1), axis=0, return_index=True)
    return Vn, Fn[np.sort(first)]


def decimate(mesh, max_faces: int = 4000):
    """(vertices, faces) with at most about max_faces triangles, for drawing only: quadric
    decimation when trimesh has a backend for it, else vertex clustering on a grid whose
    cell size is searched so that the face count fits."""
    V, F = np.asarray(mesh.vertices, float), np.asarray(mesh.faces, int)
    if max_faces <= 0 or len(F) <= max_faces:
        return V, F
    try:
        m = mesh.simplify_quadric_decimation(face_count=int(max_faces))
        if 0 < len(m.faces) <= 1.2 * max_faces:
            return np.asarray(m.vertices, float), np.asarray(m.faces, int)
    except Exception:       # no fast_simplification backend: fall back
        pass
    ext = float(np.ptp(V, axis=0).max()) or 1.0
    # cell size from the mean edge length scaled by sqrt(face ratio), then bisection
    e = np.linalg.norm(V[F[:, 1]] - V[F[:, 0]], axis=1).mean()
    lo, hi = 0.0, ext
    h = min(e * np.sqrt(len(F) / max_faces), ext)
    best = None
    for _ in range(12):
        Vn, Fn = _cluster(V, F, h)
        if len(Fn) <= max_faces:
            best, hi = (Vn, Fn), h
            if len(Fn) >= 0.8 * max_faces:
                break
        else:
            lo = h
        h = (lo + hi) / 2
    if best is None:
        best = _cluster(V, F, hi)
    return best


def _shade(tri: np.ndarray, rgb) -> np.ndarray:
    """Lambert + ambient face colours for triangles (F, 3, 3) of base colour rgb (3,) or
    (F, 3), two-sided."""
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    lam = np.abs(n @ (LIGHT / np.linalg.norm(LIGHT)))
    f = (0.45 + 0.55 * lam)[:, None]
    c = np.empty((len(tri), 4))
    c[:, :3] = np.clip(f * np.asarray(rgb).reshape(-1, 3), 0, 1)
    c[:, 3] = 1.0
    return c


def render_animation(run_dir, out=None, views=("lateral", "dorsal", "oblique"), fps: float = 10,
                     every: int = 1, mp4=None, max_faces: int = 4000, dpi: int = 80,
                     cmap: str = "viridis", model=None) -> list:
    """Render the run in `run_dir` to an animated GIF (default DIR/animation.gif) and
    optionally an MP4 with the same stem. Returns the written paths."""
    run_dir = Path(run_dir)
    out = Path(out) if out is not None else run_dir / "animation.gif"
    out.parent.mkdir(parents=True, exist_ok=True)
    view_list = parse_views(views)
    model = load_run_model(run_dir) if model is None else model
    data = load_run_data(run_dir, model)
    if data.n == 0:
        raise ValueError(f"{run_dir / 'timeseries.csv'}: no samples to animate")
    frames = sample_indices(data.n, every)
    ffmpeg = animation.FFMpegWriter.isAvailable() and shutil.which("ffmpeg") is not None
    if mp4 and not ffmpeg:
        raise RuntimeError("--mp4: ffmpeg is not on PATH")
    want_mp4 = ffmpeg if mp4 is None else bool(mp4)

    # bodies: decimated once, in the user body frame
    bodies = []
    for b in range(model.nbody):
        if model.body_mesh[b] < 0:
            continue
        V, F = decimate(model.mesh_user[model.body_mesh[b]], max_faces)
        name = model.body_names[b]
        rgb = BODY_COLORS.get(name, DEFAULT_COLORS[len(bodies) % len(DEFAULT_COLORS)])
        bodies.append((b, V, F, rgb))
    nelem = len(model.elem_names)
    force = np.nan_to_num(data.elem_force[frames]) if nelem else np.zeros((len(frames), 0))
    fmin, fmax = (min(0.0, float(force.min())), float(force.max())) if force.size else (0.0, 1.0)
    norm = colors.Normalize(fmin, fmax if fmax > fmin else fmin + 1.0)
    cmap_ = plt.get_cmap(cmap)
    widths = np.array([4.0 if n == TENDON else 1.6 for n in model.elem_names])

    # all bodies in one collection per view, so that mplot3d depth-sorts their faces together
    base_rgb = np.vstack([np.tile(rgb, (len(F), 1)) for _, _, F, rgb in bodies]) if bodies else np.zeros((0, 3))

    def geometry(k):
        tris = [posed_vertices(model, data, b, k, V)[F] for b, V, F, _ in bodies]
        tris = np.concatenate(tris) if tris else np.zeros((0, 3, 3))
        segs = [element_points(model, data, e, k) for e in range(nelem)]
        return tris, segs

    # fixed axis limits over all frames, equal scale
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for k in frames:
        tris, segs = geometry(k)
        for a in [tris] + segs:
            pts = a.reshape(-1, 3)
            if len(pts):
                lo, hi = np.minimum(lo, pts.min(0)), np.maximum(hi, pts.max(0))
    if not np.all(np.isfinite(lo)):
        lo, hi = -np.ones(3), np.ones(3)
    # equal scale on all axes, box shaped like the data (a long finger is not put in a cube)
    centre = (lo + hi) / 2
    half = np.maximum((hi - lo) / 2, 0.2 * max(float((hi - lo).max()) / 2, 1e-3)) * 1.08

    nv = len(view_list)
    fig = plt.figure(figsize=(3.6 * nv + (0.9 if nelem else 0), 3.9), dpi=dpi)
    axes, colls = [], []
    tris0, segs0 = geometry(frames[0])
    for i, (label, kw) in enumerate(view_list):
        ax = fig.add_subplot(1, nv, i + 1, projection="3d")
        ax.view_init(**kw)
        ax.set_proj_type("ortho")
        ax.computed_zorder = False          # element paths always on top of the bones
        for setlim, c, h in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre, half):
            setlim(c - h, c + h)
        ax.set_box_aspect(tuple(half / half.max()))
        ax.set_xlabel("x (mm)", fontsize=7, labelpad=-8)
        ax.set_ylabel("y (mm)", fontsize=7, labelpad=-8)
        ax.set_zlabel("z (mm)", fontsize=7, labelpad=-8)
        ax.tick_params(labelsize=5, pad=-3)
        ax.set_title(label, fontsize=9)
        polys = Poly3DCollection(tris0, facecolors=_shade(tris0, base_rgb), edgecolors="none", linewidths=0,
                                 zorder=1)
        ax.add_collection3d(polys)
        lines = None
        if nelem:
            lines = Line3DCollection(segs0, colors=cmap_(norm(force[0])), linewidths=widths, zorder=2)
            ax.add_collection3d(lines)
        axes.append(ax)
        colls.append((polys, lines))
    fig.subplots_adjust(left=0.01, right=0.9 if nelem else 0.99, bottom=0.03, top=0.85, wspace=0.05)
    if nelem:
        sm = cm.ScalarMappable(norm=norm, cmap=cmap_)
        sm.set_array([])
        cb = fig.colorbar(sm, cax=fig.add_axes([0.92, 0.15, 0.015, 0.6]))
        cb.set_label("element force (N)", fontsize=8)
        cb.ax.tick_params(labelsize=7)
    title = fig.suptitle("", fontsize=10)

    def update(j):
        k = frames[j]
        tris, segs = geometry(k) if j else (tris0, segs0)
        for polys, lines in colls:
            polys.set_verts(tris)
            polys.set_facecolor(_shade(tris, base_rgb))
            if lines is not None:
                lines.set_segments(segs)
                lines.set_color(cmap_(norm(force[j])))
        title.set_text(f"{model.name}   t = {data.t[k]:.4g} s   (sample {k})")

    written = []
    gif = animation.PillowWriter(fps=fps)
    writers = [(gif, out)]
    if want_mp4:
        writers.append((animation.FFMpegWriter(fps=fps, codec="libx264",
                                               extra_args=["-pix_fmt", "yuv420p"]), out.with_suffix(".mp4")))
    try:
        for w, path in writers:
            w.setup(fig, str(path), dpi=dpi)
        for j in range(len(frames)):
            update(j)
            for w, _ in writers:
                w.grab_frame()
        for w, path in writers:
            w.finish()
            written.append(path)
    finally:
        plt.close(fig)
    return written
