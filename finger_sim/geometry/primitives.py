"""Solid-modelling helpers for the parametric bones (manifold3d CSG + numpy lofts).

All functions are deterministic: the same inputs give the same vertex/triangle arrays.
"""
from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import manifold3d as mf
import trimesh
from scipy.interpolate import PchipInterpolator


# ----------------------------------------------------------------------------- conversion
def manifold_from_arrays(vertices: np.ndarray, faces: np.ndarray) -> mf.Manifold:
    mesh = mf.Mesh64(vert_properties=np.ascontiguousarray(vertices, dtype=np.float64),
                     tri_verts=np.ascontiguousarray(faces, dtype=np.uint64))
    m = mf.Manifold(mesh)
    if m.status() != mf.Error.NoError:
        raise RuntimeError(f"manifold construction failed: {m.status()}")
    return m


def manifold_to_trimesh(m: mf.Manifold) -> trimesh.Trimesh:
    mesh = m.to_mesh64()
    v = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3]
    f = np.asarray(mesh.tri_verts, dtype=np.int64)
    return canonical_trimesh(v, f)


def canonical_trimesh(v: np.ndarray, f: np.ndarray) -> trimesh.Trimesh:
    """Merge duplicate vertices and sort vertices / faces into a canonical order, so that
    the written file depends only on the geometry, not on the internal (possibly
    parallel) ordering of the CSG kernel."""
    # quantise to float32 first (what an STL stores), then collapse edges shorter than
    # ~1e-5 mm and drop the triangles that degenerate: the in-memory mesh equals the file
    v = np.asarray(v, dtype=np.float32).astype(np.float64)
    tm = trimesh.Trimesh(v, f, process=False, validate=False)
    tm.merge_vertices(digits_vertex=5)
    tm.update_faces(tm.nondegenerate_faces(height=1e-9))
    tm.update_faces(tm.unique_faces())
    tm.remove_unreferenced_vertices()
    v = np.asarray(tm.vertices, dtype=np.float64)
    f = np.asarray(tm.faces, dtype=np.int64)
    order = np.lexsort((v[:, 2], v[:, 1], v[:, 0]))
    inv = np.empty_like(order)
    inv[order] = np.arange(len(order))
    v = v[order]
    f = inv[f]
    # rotate each face so that its smallest index comes first (keeps the winding)
    k = np.argmin(f, axis=1)
    f = np.stack([f[np.arange(len(f)), (k + i) % 3] for i in range(3)], axis=1)
    f = f[np.lexsort((f[:, 2], f[:, 1], f[:, 0]))]
    return trimesh.Trimesh(v, f, process=False, validate=False)


def split_edges(tm: trimesh.Trimesh, select, max_len: float, max_pass: int = 40) -> trimesh.Trimesh:
    """Conforming longest-edge bisection: every edge for which select(p, q) (arrays of
    end points, (k, 3) each, returns a bool mask) holds and that is longer than max_len
    is split at its midpoint, together with both triangles that share it, until none is
    left. The surface is unchanged (midpoints lie on the edges); the mesh stays closed
    and consistently wound. Deterministic."""
    V = np.asarray(tm.vertices, dtype=np.float64)
    F = np.asarray(tm.faces, dtype=np.int64)
    for _ in range(max_pass):
        E = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])      # (3nf, 2), face-major per slot
        fid = np.tile(np.arange(len(F)), 3)
        slot = np.repeat(np.arange(3), len(F))
        p, q = V[E[:, 0]], V[E[:, 1]]
        ln = np.linalg.norm(q - p, axis=1)
        cand = (ln > max_len) & select(p, q)
        if not cand.any():
            break
        key = np.minimum(E[:, 0], E[:, 1]) * len(V) + np.maximum(E[:, 0], E[:, 1])
        # greedy: longest candidate edges first, at most one split edge per triangle per pass
        idx = np.where(cand)[0]
        idx = idx[np.lexsort((key[idx], -ln[idx]))]
        taken = np.zeros(len(F), bool)
        face_edge = np.full(len(F), -1, np.int64)
        edge_faces = {}
        for i in idx:
            edge_faces.setdefault(int(key[i]), []).append(i)
        chosen = []
        seen = set()
        for i in idx:
            k = int(key[i])
            if k in seen:
                continue
            seen.add(k)
            halves = edge_faces[k]
            if len(halves) != 2 or any(taken[fid[h]] for h in halves):
                continue
            for h in halves:
                taken[fid[h]] = True
                face_edge[fid[h]] = slot[h]
            chosen.append(i)
        if not chosen:
            break
        nv0 = len(V)
        mid_index = {int(key[i]): nv0 + j for j, i in enumerate(chosen)}
        V = np.concatenate([V, 0.5 * (V[E[chosen, 0]] + V[E[chosen, 1]])])
        out = [F[face_edge < 0]]
        for f in np.where(face_edge >= 0)[0]:
            sl = face_edge[f]
            a, b, c = F[f, sl], F[f, (sl + 1) % 3], F[f, (sl + 2) % 3]
            m = mid_index[int(min(a, b)) * nv0 + int(max(a, b))]
            out.append(np.array([[a, m, c], [m, b, c]], np.int64))
        F = np.concatenate(out)
    return canonical_trimesh(V, F)


def write_binary_stl(mesh: trimesh.Trimesh, path: Path, name: str) -> None:
    """Binary STL with a fixed header (no time stamps): byte-identical for equal meshes."""
    tris = np.asarray(mesh.vertices, dtype=np.float64)[np.asarray(mesh.faces)]
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    ln = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.divide(n, ln, out=np.zeros_like(n), where=ln > 0)
    rec = np.zeros(len(tris), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rec["n"] = n
    rec["v"] = tris
    header = f"finger_sim parametric {name} (mm)".encode("ascii")[:80].ljust(80, b" ")
    with open(path, "wb") as fh:
        fh.write(header)
        fh.write(struct.pack("<I", len(tris)))
        fh.write(rec.tobytes())


# ----------------------------------------------------------------------------- shapes
def superellipse_ring(n: int, cy: float, w: float, hd: float, hp: float, pexp: float,
                      dexp: float = 2.0) -> np.ndarray:
    """Closed cross-section (n points, (y, z) pairs) of a shaft: elliptic dorsally (y > cy),
    a flatter superellipse palmarly. Counter-clockwise in the (z, y) plane."""
    t = 2.0 * np.pi * np.arange(n) / n
    c, s = np.cos(t), np.sin(t)
    dorsal = s >= 0
    e = np.where(dorsal, dexp, pexp)
    z = 0.5 * w * np.sign(c) * np.abs(c) ** (2.0 / e)
    h = np.where(dorsal, hd, hp)
    y = cy + h * np.sign(s) * np.abs(s) ** (2.0 / e)
    return np.stack([y, z], axis=1)


def loft(stations, n_circ: int, start_round: float = 0.0, end_round: float = 0.0,
         along_factor: float = 1.3) -> mf.Manifold:
    """Solid lofted through superellipse cross-sections along +x.

    stations: rows [x, cy, w, hd, hp, pexp]; interpolated with PCHIP (monotone, no
    overshoot). start_round / end_round: length of an elliptic dome closing each end
    (0 = flat cap)."""
    st = np.asarray(stations, dtype=float)
    st = st[np.argsort(st[:, 0])]
    x0, x1 = st[0, 0], st[-1, 0]
    if len(st) >= 2:
        interp = [PchipInterpolator(st[:, 0], st[:, k]) for k in range(1, 6)]
    else:  # pragma: no cover
        raise ValueError("loft needs at least two stations")

    def sec(x):
        xc = min(max(x, x0), x1)
        return [float(f(xc)) for f in interp]

    # mean circumferential spacing -> along-axis spacing
    per = np.mean([np.pi * (0.5 * s[2] + 0.5 * (s[3] + s[4])) for s in st])
    ds = along_factor * per / n_circ
    n_round = max(3, n_circ // 6)
    xs, scale = [], []
    a = x0 + start_round if start_round > 0 else x0
    b = x1 - end_round if end_round > 0 else x1
    if start_round > 0:
        phi = np.linspace(0.0, 0.5 * np.pi, n_round + 1)[1:-1]  # (0, pi/2), increasing
        xs += list(a - start_round * np.cos(phi))
        scale += list(np.sin(phi))
    nm = max(2, int(np.ceil((b - a) / ds)) + 1)
    mid = np.linspace(a, b, nm)
    xs += list(mid)
    scale += [1.0] * len(mid)
    if end_round > 0:
        phi = np.linspace(0.0, 0.5 * np.pi, n_round + 1)[1:-1][::-1]  # decreasing
        xs += list(b + end_round * np.cos(phi))
        scale += list(np.sin(phi))
    # rings: section parameters taken at the dome base for dome rings
    rings = []
    for x, sc in zip(xs, scale):
        xq = min(max(x, a), b)
        cy, w, hd, hp, pe = sec(xq)
        r = superellipse_ring(n_circ, cy, w * sc, hd * sc, hp * sc, pe)
        # keep the section centre fixed while it shrinks
        rings.append(np.column_stack([np.full(n_circ, x), r[:, 0], r[:, 1]]))
    V = np.vstack(rings)
    nr = len(rings)
    faces = []
    j = np.arange(n_circ)
    jn = (j + 1) % n_circ
    for i in range(nr - 1):
        a0, a1 = i * n_circ + j, i * n_circ + jn
        b0, b1 = (i + 1) * n_circ + j, (i + 1) * n_circ + jn
        faces.append(np.stack([a0, b0, b1], 1))
        faces.append(np.stack([a0, b1, a1], 1))
    # caps: apex points (domes) or centre points (flat)
    if start_round > 0:
        p0 = np.array([[x0, sec(a)[0], 0.0]])
    else:
        p0 = np.array([[x0, sec(x0)[0], 0.0]])
    if end_round > 0:
        p1 = np.array([[x1, sec(b)[0], 0.0]])
    else:
        p1 = np.array([[x1, sec(x1)[0], 0.0]])
    i0 = len(V)
    i1 = len(V) + 1
    V = np.vstack([V, p0, p1])
    faces.append(np.stack([np.full(n_circ, i0), j, jn], 1))
    last = (nr - 1) * n_circ
    faces.append(np.stack([np.full(n_circ, i1), last + jn, last + j], 1))
    F = np.vstack(faces)
    F = _orient_outward(V, F)
    return manifold_from_arrays(V, F)


def _orient_outward(V, F):
    tri = V[F]
    vol = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6.0
    return F if vol > 0 else F[:, ::-1]


def barrel_points(center, Rs: float, Rc: float, h_lo: float, h_hi: float, n_circ: int,
                  n_prof: int, grow: float = 0.0) -> np.ndarray:
    """Points of a condyle: a solid of revolution about the z axis through `center`,
    sagittal radius Rs, coronal (profile) radius Rc (torus-like barrel), spanning
    h in [h_lo, h_hi] along z, with flat end faces. The profile is sampled at n_prof
    angles of the coronal circle (uniform in angle), the circumference at n_circ angles
    centred on +x (a facet, not an edge, faces distally).

    `grow` dilates the polyhedron exactly: every facet (the planar trapezoids of the
    ring grid and the two end faces) moves out along its normal by grow (mitred
    offset; the rings keep their angles), so a dilated barrel is the same polyhedron
    with all facets parallel at the distance grow, at every resolution."""
    a_lo = np.arcsin(np.clip(h_lo / Rc, -1.0, 1.0))
    a_hi = np.arcsin(np.clip(h_hi / Rc, -1.0, 1.0))
    phi = np.linspace(a_lo, a_hi, n_prof)
    r = Rs - Rc + Rc * np.cos(phi)
    h = Rc * np.sin(phi)
    if grow != 0.0:
        cb = np.cos(np.pi / n_circ)
        # facet normals in the (radial at the facet centre, z) plane: end faces, then the
        # trapezoids between consecutive rings (their chord midpoints are at r cos(pi/n))
        du, dz = np.diff(r) * cb, np.diff(h)
        ln = np.hypot(du, dz)
        nu, nz = dz / ln, -du / ln
        nu = np.concatenate([[0.0], nu, [0.0]])
        nz = np.concatenate([[-1.0], nz, [1.0]])
        # ring i touches facets i (below) and i + 1 (above): a * nu * cb + b * nz = grow
        a = np.empty(n_prof)
        b = np.empty(n_prof)
        for i in range(n_prof):
            M = np.array([[nu[i] * cb, nz[i]], [nu[i + 1] * cb, nz[i + 1]]])
            a[i], b[i] = np.linalg.solve(M, [grow, grow])
        r = r + a
        h = h + b
    t = 2.0 * np.pi * (np.arange(n_circ) + 0.5) / n_circ
    ct, st = np.cos(t), np.sin(t)
    P = np.stack([np.outer(r, ct).ravel(), np.outer(r, st).ravel(), np.repeat(h, n_circ)], 1)
    return P + np.asarray(center, dtype=float)


def hull(points: np.ndarray) -> mf.Manifold:
    return mf.Manifold.hull_points(np.ascontiguousarray(points, dtype=np.float64))


def sphere(center, r: float, n: int) -> mf.Manifold:
    return mf.Manifold.sphere(r, max(8, n)).translate(tuple(float(c) for c in center))


def wedge_prism(center_xy, a_from_deg: float, a_to_deg: float, radius: float,
                z_half: float, n: int = 48) -> mf.Manifold:
    """Prism over the circular sector between two angles (degrees, about +z, 0 = +x)
    centred at center_xy, extruded over |z| <= z_half."""
    a0, a1 = sorted((a_from_deg, a_to_deg))
    k = max(3, int(np.ceil((a1 - a0) / 360.0 * n)) + 1)
    ang = np.radians(np.linspace(a0, a1, k))
    cx, cy = center_xy
    pts = [(cx, cy)] + [(cx + radius * np.cos(a), cy + radius * np.sin(a)) for a in ang]
    cs = mf.CrossSection([np.array(pts, dtype=np.float64)])
    return mf.Manifold.extrude(cs, 2.0 * z_half).translate((0.0, 0.0, -z_half))


def slab(z_half: float, big: float = 200.0) -> mf.Manifold:
    return mf.Manifold.cube((2 * big, 2 * big, 2 * z_half), True)


# ----------------------------------------------------------------------------- queries
def closest_points(mesh: trimesh.Trimesh, pts):
    pts = np.atleast_2d(np.asarray(pts, dtype=float))
    cp, dist, tri = trimesh.proximity.closest_point(mesh, pts)
    return cp, dist, np.asarray(mesh.face_normals)[tri]


def ray_first_hit(mesh: trimesh.Trimesh, origin, direction):
    """First intersection of a ray with the mesh (point, face normal) or (None, None)."""
    loc, idx_ray, idx_tri = mesh.ray.intersects_location([origin], [direction])
    if len(loc) == 0:
        return None, None
    d = np.linalg.norm(loc - np.asarray(origin), axis=1)
    k = int(np.argmin(d))
    return loc[k], np.asarray(mesh.face_normals)[idx_tri[k]]
