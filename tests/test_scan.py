"""User scans: loading, units, repair, errors, landmark alignment, the real MyoHand set."""
from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
import trimesh
import manifold3d as mf

from finger_sim.geometry import parametric as pm
from finger_sim.geometry.scan import (MeshError, align_by_landmarks, load_bone_mesh, load_scan_set)

REPO = Path(__file__).resolve().parents[1]
REAL = Path(__file__).resolve().parents[2] / "shared" / "real_meshes" / "myo_third_digit"
MYO_SPEC = REPO / "params" / "scans" / "myo_third_digit.yaml"
FACES = {"3proxph.stl": 5604, "3midph.stl": 2234, "3distph.stl": 2546}


@pytest.fixture(scope="module")
def bone():
    """A closed parametric bone (no external files needed)."""
    return pm.build_geometry(pm.load_params(), 16).meshes["mp"]


def _need_real():
    if not REAL.is_dir() or not all((REAL / f).exists() for f in FACES):
        pytest.skip(f"real mesh set not found at {REAL}")


def test_real_set_loads():
    _need_real()
    for f, n in FACES.items():
        m = load_bone_mesh(REAL / f, units="m")
        assert len(m.faces) == n
        assert m.is_watertight and m.volume > 0
        assert 10.0 < m.extents.max() < 60.0            # metres -> mm


def test_real_set_scan_description():
    _need_real()
    S = load_scan_set(MYO_SPEC, REAL)
    assert set(S["meshes"]) == {"pp", "mp", "dp"}
    placed = {}
    for b, m in S["meshes"].items():
        assert m.is_watertight and m.volume > 0          # mirror re-wound the faces
        assert m.extents[0] == max(m.extents)            # long axis is x
        placed[b] = m.copy()
        placed[b].apply_translation(S["poses"][b][0])
    # converted frames: PP origin at its base, MP/DP origins at the hinge axes,
    # the bones in sequence along +x and without overlap (source gap about 0.6 mm)
    assert abs(S["meshes"]["pp"].bounds[0, 0]) < 3.0
    assert placed["pp"].bounds[1, 0] < placed["mp"].bounds[1, 0] < placed["dp"].bounds[1, 0]
    for a, b in (("pp", "mp"), ("mp", "dp")):
        ma, mb = (mf.Manifold(mf.Mesh(vert_properties=np.asarray(placed[k].vertices, np.float32),
                                      tri_verts=np.asarray(placed[k].faces, np.uint32))) for k in (a, b))
        assert (ma ^ mb).volume() < 1e-9
        assert 0.3 < ma.min_gap(mb, 2.0) < 1.0
    lm = S["landmarks"]["pp"]
    assert np.allclose(lm["pip_axis_center"], S["poses"]["mp"][0], atol=1e-3)
    # dorsal is +y: the head's dorsal point is above its palmar point
    assert lm["head_dorsal"][1] > lm["head_palmar"][1]


def test_units_and_transform(tmp_path, bone):
    p = tmp_path / "b.stl"
    m_m = bone.copy()
    m_m.apply_scale(1e-3)
    m_m.export(p)
    a = load_bone_mesh(p, units="m")
    assert a.volume == pytest.approx(bone.volume, rel=1e-4)
    T = np.eye(4)
    T[:3, 3] = [10.0, 0.0, 0.0]                            # applied after scaling: mm
    b = load_bone_mesh(p, units="m", transform=T)
    assert b.bounds[0, 0] == pytest.approx(a.bounds[0, 0] + 10.0, abs=1e-4)
    mirror = np.diag([1.0, 1.0, -1.0, 1.0])
    c = load_bone_mesh(p, units="m", transform=mirror)
    assert c.is_watertight and c.volume == pytest.approx(bone.volume, rel=1e-4)
    for ext in ("obj", "ply"):
        q = tmp_path / f"b.{ext}"
        bone.export(q)
        assert load_bone_mesh(q).volume == pytest.approx(bone.volume, rel=1e-4)
    with pytest.raises(ValueError):
        load_bone_mesh(p, units="furlong")


def test_non_watertight_repaired_with_warning(tmp_path, bone):
    src = bone
    if REAL.is_dir() and (REAL / "3midph.stl").exists():
        src = trimesh.load(REAL / "3midph.stl")
        src.apply_scale(1000.0)
    rng = np.random.default_rng(0)
    drop = rng.choice(len(src.faces), size=4, replace=False)
    keep = np.setdiff1d(np.arange(len(src.faces)), drop)
    holey = trimesh.Trimesh(src.vertices, src.faces[keep], process=False)
    assert not holey.is_watertight
    p = tmp_path / "holey.stl"
    holey.export(p)
    with pytest.warns(UserWarning, match="holey.stl"):
        m = load_bone_mesh(p)
    assert m.is_watertight and m.is_winding_consistent
    assert m.volume == pytest.approx(src.volume, rel=0.01)


def test_large_hole_repaired(tmp_path, bone):
    # a whole fan of faces around one vertex: a polygonal hole
    v0 = int(bone.faces[0, 0])
    keep = ~np.any(bone.faces == v0, axis=1)
    holey = trimesh.Trimesh(bone.vertices, bone.faces[keep], process=False)
    p = tmp_path / "fan.ply"
    holey.export(p)
    with pytest.warns(UserWarning):
        m = load_bone_mesh(p)
    assert m.is_watertight and m.volume == pytest.approx(bone.volume, rel=0.01)


def test_inverted_mesh_fixed(tmp_path, bone):
    inv = trimesh.Trimesh(bone.vertices, bone.faces[:, ::-1], process=False)
    p = tmp_path / "inv.stl"
    inv.export(p)
    with pytest.warns(UserWarning, match="inv.stl"):
        m = load_bone_mesh(p)
    # re-wound outward: the bone's own volume, and every face turned back to the original's
    # orientation (face normals equal)
    assert m.volume == pytest.approx(bone.volume, rel=1e-9)
    assert m.is_winding_consistent and m.is_volume
    ref = {tuple(sorted(map(tuple, np.round(bone.vertices[f], 9)))): n for f, n in zip(bone.faces, bone.face_normals)}
    got = {tuple(sorted(map(tuple, np.round(m.vertices[f], 9)))): n for f, n in zip(m.faces, m.face_normals)}
    assert ref.keys() == got.keys()
    assert max(np.abs(ref[k] - got[k]).max() for k in ref) < 1e-9


def test_garbage_raises_mesh_error(tmp_path):
    p = tmp_path / "broken_bone.stl"
    p.write_bytes(np.random.default_rng(1).bytes(2000))
    with pytest.raises(MeshError, match="broken_bone.stl"):
        load_bone_mesh(p)
    q = tmp_path / "junk.ply"
    q.write_bytes(b"\x00\x01garbage" * 100)
    with pytest.raises(MeshError, match="junk.ply"):
        load_bone_mesh(q)
    assert issubclass(MeshError, ValueError)
    with pytest.raises(MeshError, match="missing.stl"):
        load_bone_mesh(tmp_path / "missing.stl")
    with pytest.raises(MeshError, match="unsupported"):
        load_bone_mesh(tmp_path / "x.step")


def test_unrepairable_raises(tmp_path):
    # two disjoint open triangles: nothing to fill into a solid
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 5], [6, 5, 5], [5, 6, 7.0]])
    t = trimesh.Trimesh(v, [[0, 1, 2], [3, 4, 5]], process=False)
    p = tmp_path / "sheet.stl"
    t.export(p)
    with pytest.raises(MeshError, match="sheet.stl"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            load_bone_mesh(p)


def test_align_by_landmarks():
    rng = np.random.default_rng(3)
    R = trimesh.transformations.random_rotation_matrix(rng.random(3))
    R[:3, 3] = [4.0, -2.0, 7.5]
    P = rng.normal(size=(6, 3)) * 10
    Q = P @ R[:3, :3].T + R[:3, 3]
    T = align_by_landmarks(P, Q)
    assert np.allclose(T, R, atol=1e-9)
    assert np.linalg.det(T[:3, :3]) == pytest.approx(1.0)
    # noisy landmarks: still a proper rotation, small residual
    Qn = Q + rng.normal(scale=0.05, size=Q.shape)
    Tn = align_by_landmarks(P, Qn)
    assert np.linalg.det(Tn[:3, :3]) == pytest.approx(1.0)
    assert np.abs(P @ Tn[:3, :3].T + Tn[:3, 3] - Qn).max() < 0.3
    with pytest.raises(ValueError):
        align_by_landmarks(P[:2], Q[:2])
    with pytest.raises(ValueError):
        line = np.outer(np.arange(4.0), [1.0, 2.0, 3.0])
        align_by_landmarks(line, line + 1.0)
