"""Loading a user's bone scans (STL / OBJ / PLY) and aligning them to the finger_sim frames.

* `load_bone_mesh(path, units="mm", transform=None)` reads one mesh, scales it to mm
  (finger_sim.units.length_scale), applies an optional 4x4 transform (after scaling) and
  makes sure the result is a closed, outward-oriented solid. A mesh with holes or
  inconsistent winding is repaired where trimesh can (merge vertices, drop degenerate /
  duplicate faces, fill holes, fix winding and normals) with a `warnings.warn`; if it
  still is not watertight, or the file cannot be read, `MeshError` (a ValueError) names
  the file and the defect.
* A transform with negative determinant (a mirror, e.g. to turn a right-hand scan into
  the left-hand convention) is allowed: the faces are re-wound so normals stay outward.
* `align_by_landmarks(src, dst)` -> 4x4 rigid transform (Kabsch, no scaling, no mirror)
  that best maps src points onto dst points.
* `load_scan_set(spec_path, folder)` reads a scan description YAML such as
  ``params/scans/myo_third_digit.yaml`` and returns the meshes, landmarks and poses.
"""
from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import trimesh
import yaml

from finger_sim.units import length_scale

SUPPORTED = (".stl", ".obj", ".ply")


class MeshError(ValueError):
    """A mesh file that cannot be read or repaired into a closed solid."""


def _read(path: Path) -> trimesh.Trimesh:
    if path.suffix.lower() not in SUPPORTED:
        raise MeshError(f"{path}: unsupported mesh format {path.suffix!r} (use STL, OBJ or PLY)")
    if not path.is_file():
        raise MeshError(f"{path}: file not found")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            obj = trimesh.load(str(path), force="mesh", process=False)
    except Exception as exc:  # trimesh raises many kinds of errors on garbage
        raise MeshError(f"{path}: cannot be read as a triangle mesh ({type(exc).__name__}: {exc})") from exc
    if not isinstance(obj, trimesh.Trimesh) or len(getattr(obj, "faces", [])) == 0:
        raise MeshError(f"{path}: contains no triangles")
    v = np.asarray(obj.vertices, dtype=float)
    if not np.all(np.isfinite(v)):
        raise MeshError(f"{path}: vertex coordinates are not finite")
    return trimesh.Trimesh(v, np.asarray(obj.faces), process=False)


def _defects(m: trimesh.Trimesh) -> list:
    d = []
    if not m.is_watertight:
        d.append("not watertight (open boundary or non-manifold edges)")
    if not m.is_winding_consistent:
        d.append("inconsistent face winding")
    elif m.is_watertight and m.volume < 0:
        d.append("inward-facing normals (negative volume)")
    if m.is_watertight and m.is_winding_consistent and abs(m.volume) <= 1e-6 * max(m.area, 1e-30) ** 1.5:
        d.append("encloses no volume (flat or sheet-like surface)")
    return d


def _fill_boundary_loops(m: trimesh.Trimesh, max_loop: int = 200) -> tuple:
    """Close every boundary loop (up to max_loop edges) with a fan around its centroid,
    wound opposite to the boundary edges so the winding stays consistent."""
    f = np.asarray(m.faces)
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    key = {(int(a), int(b)) for a, b in e}
    boundary = [(int(a), int(b)) for a, b in e if (int(b), int(a)) not in key]
    if not boundary:
        return m, 0
    nxt = {}
    for a, b in boundary:
        nxt.setdefault(a, []).append(b)
    V = [np.asarray(m.vertices)]
    F = [f]
    nv = len(m.vertices)
    loops = 0
    used = set()
    for a0, b0 in boundary:
        if (a0, b0) in used:
            continue
        loop = [(a0, b0)]
        used.add((a0, b0))
        cur = b0
        ok = False
        while len(loop) <= max_loop:
            if cur == a0:
                ok = True
                break
            cand = [c for c in nxt.get(cur, []) if (cur, c) not in used]
            if not cand:
                break
            c = cand[0]
            used.add((cur, c))
            loop.append((cur, c))
            cur = c
        if not ok or len(loop) < 3:
            continue
        idx = [a for a, _ in loop]
        c = np.asarray(m.vertices)[idx].mean(axis=0)
        V.append(c[None])
        F.append(np.array([[b, a, nv] for a, b in loop]))
        nv += 1
        loops += 1
    out = trimesh.Trimesh(np.vstack(V), np.vstack(F), process=True)
    return out, loops


def repair_mesh(m: trimesh.Trimesh, name: str = "mesh") -> tuple:
    """Try to make m a closed, consistently outward-oriented solid.
    Returns (mesh, list of repairs done). Raises MeshError if it cannot."""
    done = []
    m = m.copy()
    nv = len(m.vertices)
    m.merge_vertices()
    if len(m.vertices) < nv:
        done.append(f"merged {nv - len(m.vertices)} duplicate vertices")
    nf = len(m.faces)
    m.update_faces(m.nondegenerate_faces())
    m.update_faces(m.unique_faces())
    m.remove_unreferenced_vertices()
    if len(m.faces) < nf:
        done.append(f"removed {nf - len(m.faces)} degenerate/duplicate faces")
    if not m.is_watertight:
        trimesh.repair.fill_holes(m)          # single-triangle / quad holes
        if not m.is_watertight:
            m, k = _fill_boundary_loops(m)    # larger holes: fan from the loop centroid
        if m.is_watertight:
            done.append("filled holes")
    if not m.is_winding_consistent:
        trimesh.repair.fix_winding(m)
        done.append("fixed face winding")
    if m.is_watertight and m.is_winding_consistent and m.volume < 0:
        m.invert()
        done.append("inverted normals to point outward")
    trimesh.repair.fix_normals(m)
    bad = _defects(m)
    if bad:
        raise MeshError(f"{name}: cannot be repaired into a closed solid: {'; '.join(bad)}")
    return m, done


def load_bone_mesh(path, units: str = "mm", transform=None) -> trimesh.Trimesh:
    """Load a bone mesh (STL/OBJ/PLY) in internal units (mm).

    units: length unit of the file ('mm', 'm', 'cm', 'um'); transform: optional 4x4
    matrix applied after scaling (e.g. to the finger_sim body frame). A mirror transform
    is allowed (faces are re-wound). Non-watertight meshes are repaired with a warning;
    MeshError if impossible."""
    path = Path(path)
    m = _read(path)
    s = length_scale(units)
    if s != 1.0:
        m.apply_scale(s)
    if transform is not None:
        T = np.asarray(transform, dtype=float)
        if T.shape != (4, 4):
            raise ValueError(f"transform must be 4x4, got {T.shape}")
        v = np.asarray(m.vertices) @ T[:3, :3].T + T[:3, 3]
        f = np.asarray(m.faces)
        if np.linalg.det(T[:3, :3]) < 0:
            f = f[:, ::-1]
        m = trimesh.Trimesh(v, f, process=False)
    # STL stores every triangle separately: merge coincident vertices before judging
    m = trimesh.Trimesh(m.vertices, m.faces, process=True)
    bad = _defects(m)
    if bad:
        m, done = repair_mesh(m, str(path))
        warnings.warn(f"{path}: {'; '.join(bad)}; repaired ({'; '.join(done) or 'no change needed'})",
                      stacklevel=2)
    if m.body_count > 1:
        warnings.warn(f"{path}: {m.body_count} disconnected pieces (kept as one body)", stacklevel=2)
    return m


def align_by_landmarks(src_points, dst_points) -> np.ndarray:
    """4x4 rigid transform T (rotation + translation, det +1) minimising
    sum |R src_i + t - dst_i|^2 (Kabsch). Needs >= 3 non-collinear points."""
    P = np.asarray(src_points, dtype=float)
    Q = np.asarray(dst_points, dtype=float)
    if P.shape != Q.shape or P.ndim != 2 or P.shape[1] != 3 or len(P) < 3:
        raise ValueError("need two (N, 3) arrays with N >= 3")
    cp, cq = P.mean(axis=0), Q.mean(axis=0)
    H = (P - cp).T @ (Q - cq)
    U, S, Vt = np.linalg.svd(H)
    if S[1] < 1e-12 * max(S[0], 1.0):
        raise ValueError("landmarks are collinear: the rotation is undetermined")
    d = np.sign(np.linalg.det(Vt.T @ U.T))
    D = np.diag([1.0, 1.0, d if d != 0 else 1.0])
    R = Vt.T @ D @ U.T
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = cq - R @ cp
    return T


def load_scan_set(spec_path, folder) -> dict:
    """Read a scan description (see params/scans/myo_third_digit.yaml) and load its bones
    from `folder`. Returns {'meshes': {body: Trimesh}, 'landmarks': {body: {name: xyz}},
    'poses': {body: (position, quaternion_wxyz)}, 'spec': dict}."""
    spec = yaml.safe_load(open(spec_path))
    folder = Path(folder)
    out = {"meshes": {}, "landmarks": {}, "poses": {}, "spec": spec}
    for body, b in spec["bones"].items():
        T = np.asarray(b.get("transform", np.eye(4)), dtype=float)
        out["meshes"][body] = load_bone_mesh(folder / b["file"], units=b.get("units", spec.get("units", "mm")),
                                             transform=T)
        out["landmarks"][body] = {k: np.asarray(v, dtype=float) for k, v in b.get("landmarks", {}).items()}
        pose = b.get("pose", {"position": [0, 0, 0], "quaternion": [1, 0, 0, 0]})
        out["poses"][body] = (np.asarray(pose["position"], float), np.asarray(pose["quaternion"], float))
    return out
