"""Parametric bone geometry: closed solids, sizes, landmarks, determinism, joint clearance."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml
import manifold3d as mf

from finger_sim.geometry import parametric as pm
from finger_sim.geometry.commands import main as geometry_main

REPO = Path(__file__).resolve().parents[1]
MESHES = REPO / "meshes"
COARSE = 24

BONES = ("pp", "mp", "dp")
SIDES = ("radial", "ulnar")


def _lr(prefix):
    return [f"{prefix}_{s}" for s in SIDES]


def _pcl(kind):
    return [f"pcl_{kind}_{p}_{s}" for p in ("dorsal", "central", "palmar") for s in SIDES]


REQUIRED = {
    "pp": ["pip_axis_center", "pip_condyle_center_radial", "pip_condyle_center_ulnar", "pip_axis_dir",
           *_pcl("origin"), *_lr("acl_origin"), *_lr("lateral_concavity"), *_lr("cr_pip"),
           "a2_pulley", *_lr("orl"), "fdp_slider", "head_dorsal", "head_palmar"],
    "mp": ["dip_axis_center", "dip_condyle_center_radial", "dip_condyle_center_ulnar", "dip_axis_dir",
           *_pcl("origin"), *_lr("acl_origin"), *_lr("lateral_concavity"), *_lr("cr_dip"),
           *_pcl("insertion"), *_lr("acl_insertion"), "vp_pip_hinge",
           *[f"a4_pulley_{i}" for i in range(1, 5)],
           *[f"orl_path_{k}_{s}" for k in range(2, 10) for s in SIDES], "head_dorsal", "head_palmar"],
    "dp": [*_pcl("insertion"), *_lr("acl_insertion"), "vp_dip_hinge", "fdp_insertion",
           *_lr("terminal_tendon")],
    "vp_pip": ["hinge", "a3_pulley_1", "a3_pulley_2", *_lr("cr_attach"), *_lr("acl_palmar"),
               "normal_point", "normal_dir"],
    "vp_dip": ["hinge", "a5_pulley_1", "a5_pulley_2", *_lr("cr_attach"), *_lr("acl_palmar"),
               "normal_point", "normal_dir"],
}

# documented ranges (params/geometry.yaml): length = x extent, volume mm^3
LENGTH_RANGE = {"pp": (43.0, 47.0), "mp": (26.0, 30.0), "dp": (18.5, 22.0)}
VOLUME_RANGE = {"pp": (2000, 4500), "mp": (700, 1800), "dp": (250, 800),
                "vp_pip": (40, 300), "vp_dip": (15, 150)}


@pytest.fixture(scope="module")
def coarse(tmp_path_factory):
    out = tmp_path_factory.mktemp("geom_a")
    paths = pm.make_geometry(None, out, resolution=COARSE)
    return out, paths


def _load_set(folder):
    folder = Path(folder)
    asm = yaml.safe_load(open(folder / "assembly.yaml"))
    meshes, lms = {}, {}
    for b in pm.BODIES:
        meshes[b] = trimesh.load(folder / f"{b}.stl")
        lms[b] = yaml.safe_load(open(folder / f"{b}_landmarks.yaml"))
    return asm, meshes, lms


def _placed(folder):
    asm, meshes, lms = _load_set(folder)
    out = {}
    for b, m in meshes.items():
        m = m.copy()
        m.apply_translation(asm["bodies"][b]["position"])
        out[b] = m
    return out


def _manifold(m):
    return mf.Manifold(mf.Mesh(vert_properties=np.asarray(m.vertices, np.float32),
                               tri_verts=np.asarray(m.faces, np.uint32)))


@pytest.mark.parametrize("folder", ["coarse", "committed"])
def test_closed_solids(folder, coarse):
    d = coarse[0] if folder == "coarse" else MESHES
    assert (d / "assembly.yaml").exists(), f"{d} lacks its assembly.yaml"
    _, meshes, _ = _load_set(d)
    for b, m in meshes.items():
        assert m.is_watertight, b
        assert m.is_winding_consistent, b
        assert m.volume > 0, b
        assert m.euler_number == 2, b          # one closed genus-0 surface
        assert len(m.split(only_watertight=False)) == 1, b
        man = _manifold(m)
        assert man.status() == mf.Error.NoError, b


def test_committed_triangle_counts_and_up_to_date():
    assert (MESHES / "assembly.yaml").exists(), f"{MESHES} lacks its assembly.yaml (the committed meshes)"
    _, meshes, lms = _load_set(MESHES)
    for b in BONES:
        assert 3000 <= len(meshes[b].faces) <= 15000, (b, len(meshes[b].faces))
    # the committed files match the current parameters (volume to 0.1 %)
    G = pm.build_geometry(pm.load_params())
    for b in pm.BODIES:
        assert G.meshes[b].volume == pytest.approx(meshes[b].volume, rel=1e-3), b
        for k, v in G.landmarks[b].items():
            assert np.allclose(v, lms[b]["landmarks"][k], atol=1e-3), (b, k)


def test_sizes_in_documented_ranges(coarse):
    _, meshes, lms = _load_set(coarse[0])
    for b, (lo, hi) in LENGTH_RANGE.items():
        assert lo <= meshes[b].extents[0] <= hi, (b, meshes[b].extents)
    for b, (lo, hi) in VOLUME_RANGE.items():
        assert lo <= meshes[b].volume <= hi, (b, meshes[b].volume)
    # bony head thickness (PIP ~7.8, DIP ~5.6) smaller than the external joint thickness
    t_pip = lms["pp"]["measures"]["pip_head_thickness"]
    t_dip = lms["mp"]["measures"]["dip_head_thickness"]
    assert 6.5 < t_pip < 10.0 and 4.5 < t_dip < 7.5
    assert t_pip < 15.8 and t_dip < 11.3
    assert 1.2 < t_pip / t_dip < 1.6          # DIP/PIP ratio follows 11.3 / 15.8


def test_landmark_files_complete(coarse):
    _, _, lms = _load_set(coarse[0])
    for b, names in REQUIRED.items():
        doc = lms[b]
        assert doc["body"] == b and doc["units"] == "mm" and isinstance(doc["frame"], str)
        missing = [n for n in names if n not in doc["landmarks"]]
        assert not missing, (b, missing)
        for n, v in doc["landmarks"].items():
            assert len(v) == 3 and np.all(np.isfinite(v)), (b, n)
    for d in ("pip_axis_dir",):
        assert np.allclose(lms["pp"]["landmarks"][d], [0, 0, 1])
    for b in ("vp_pip", "vp_dip"):
        assert np.linalg.norm(lms[b]["landmarks"]["normal_dir"]) == pytest.approx(1.0, abs=1e-3)


def test_landmark_placement(coarse):
    _, meshes, lms = _load_set(coarse[0])
    L = {b: {k: np.asarray(v) for k, v in lms[b]["landmarks"].items()} for b in lms}
    pp = L["pp"]
    A = pp["pip_axis_center"]
    assert np.allclose(A, 0.5 * (pp["pip_condyle_center_radial"] + pp["pip_condyle_center_ulnar"]), atol=1e-3)
    # radial side is +z for the left hand
    for b in ("pp", "mp", "dp"):
        for k, v in L[b].items():
            if k.endswith("_radial"):
                assert v[2] > 0, (b, k)
            if k.endswith("_ulnar"):
                assert v[2] < 0, (b, k)
    # attachments lie on the bone surfaces
    on_surface = {"pp": [*_pcl("origin"), *_lr("acl_origin"), *_lr("cr_pip"), *_lr("lateral_concavity")],
                  "mp": [*_pcl("insertion"), *_lr("acl_insertion"), *_pcl("origin"), *_lr("cr_dip")],
                  "dp": [*_pcl("insertion"), *_lr("acl_insertion"), "fdp_insertion"]}
    for b, names in on_surface.items():
        pts = np.array([L[b][n] for n in names])
        _, dist, _ = trimesh.proximity.closest_point(meshes[b], pts)
        assert dist.max() < 0.05, (b, dict(zip(names, dist)))
    # PCL origins around the concavity, dorsal fibres run parallel to the long axis,
    # palmar fibres more oblique; ORL point 10 palmar to the PIP axis, point 1 dorsal to DIP
    ins = {k: L["mp"][k] + A for k in _pcl("insertion")}
    for s in SIDES:
        d = ins[f"pcl_insertion_dorsal_{s}"] - pp[f"pcl_origin_dorsal_{s}"]
        p = ins[f"pcl_insertion_palmar_{s}"] - pp[f"pcl_origin_palmar_{s}"]
        assert abs(d[1]) / d[0] < abs(p[1]) / p[0]
        assert pp[f"pcl_origin_dorsal_{s}"][1] > pp[f"lateral_concavity_{s}"][1]
        assert pp[f"acl_origin_{s}"][1] < pp[f"pcl_origin_palmar_{s}"][1]
        assert pp[f"orl_{s}"][1] < A[1] and pp[f"orl_{s}"][0] < A[0]
        assert L["dp"][f"terminal_tendon_{s}"][1] > 0
    # FDP control points palmar to the joint axes; moment arms in [5, 9] mm at the PIP
    vp = L["vp_pip"]
    hinge = L["mp"]["vp_pip_hinge"]
    for k in ("a3_pulley_1", "a3_pulley_2"):
        arm = np.linalg.norm((vp[k] + hinge)[:2])   # relative to the MP origin (= PIP axis)
        assert 5.0 < arm < 9.0, (k, arm)
    assert pp["a2_pulley"][1] < pp["head_palmar"][1] + 2.0
    assert np.isclose(pp["a2_pulley"][1], pp["fdp_slider"][1])  # slider moves along x


def test_head_features(coarse):
    _, meshes, lms = _load_set(coarse[0])
    pp = meshes["pp"]
    L = lms["pp"]["landmarks"]
    A = np.asarray(L["pip_axis_center"])
    cr, cu = np.asarray(L["pip_condyle_center_radial"]), np.asarray(L["pip_condyle_center_ulnar"])

    def tip_x(z):
        loc, _, _ = pp.ray.intersects_location([[80.0, A[1], z]], [[-1.0, 0, 0]])
        return loc[:, 0].max()

    groove = min(tip_x(cr[2]), tip_x(cu[2])) - tip_x(0.0)
    assert 0.4 < groove < 1.6, groove                    # intercondylar groove
    assert abs(tip_x(cr[2]) - tip_x(cu[2])) > 0.05        # condyle asymmetry
    # lateral concavities: the concavity point is inside the plane of the lateral face
    for s, sg in (("radial", 1), ("ulnar", -1)):
        c = np.asarray(L[f"lateral_concavity_{s}"])
        face = sg * max(sg * np.asarray(L[f"pcl_origin_dorsal_{s}"])[2], sg * np.asarray(L[f"acl_origin_{s}"])[2])
        assert sg * c[2] < sg * face - 0.2


def test_assembly_consistent(coarse):
    asm, _, lms = _load_set(coarse[0])
    P = {b: np.asarray(asm["bodies"][b]["position"]) for b in pm.BODIES}
    L = {b: lms[b]["landmarks"] for b in lms}
    assert np.allclose(P["pp"], 0)
    assert np.allclose(P["mp"], L["pp"]["pip_axis_center"], atol=1e-3)
    assert np.allclose(P["dp"], P["mp"] + L["mp"]["dip_axis_center"], atol=1e-3)
    assert np.allclose(P["vp_pip"], P["mp"] + L["mp"]["vp_pip_hinge"], atol=1e-3)
    assert np.allclose(P["vp_dip"], P["dp"] + L["dp"]["vp_dip_hinge"], atol=1e-3)
    for b in pm.BODIES:
        assert np.allclose(asm["bodies"][b]["quaternion"], [1, 0, 0, 0])


@pytest.mark.parametrize("pair,cl", [(("pp", "mp"), 0.15), (("mp", "dp"), 0.12),
                                     (("pp", "vp_pip"), 0.15), (("mp", "vp_dip"), 0.12)])
def test_joint_clearance(coarse, pair, cl):
    M = _placed(coarse[0])
    a, b = (_manifold(M[k]) for k in pair)
    assert (a ^ b).volume() < 1e-9                      # no overlap at the extended pose
    gap = a.min_gap(b, 1.0)
    assert 0.03 < gap < 0.3, gap
    # the matching surface keeps a near-uniform clearance
    _, dist, _ = trimesh.proximity.closest_point(M[pair[0]], M[pair[1]].vertices)
    near = dist[dist < 0.4]
    assert len(near) > 50
    assert abs(np.median(near) - cl) < 0.03, np.median(near)


def test_other_pairs_disjoint(coarse):
    M = _placed(coarse[0])
    for a, b in (("mp", "vp_pip"), ("dp", "vp_dip"), ("pp", "dp"), ("vp_pip", "vp_dip")):
        assert (_manifold(M[a]) ^ _manifold(M[b])).volume() < 1e-9, (a, b)


def test_deterministic(coarse, tmp_path):
    out_a, paths_a = coarse
    paths_b = pm.make_geometry(None, tmp_path / "b", resolution=COARSE)
    for k, p in paths_a.items():
        assert Path(p).read_bytes() == Path(paths_b[k]).read_bytes(), k


def test_resolution_sets_triangle_count():
    P = pm.load_params()
    n24 = pm.build_geometry(P, 24).meshes
    n40 = pm.build_geometry(P, 40).meshes
    for b in BONES:
        assert len(n40[b].faces) > 1.8 * len(n24[b].faces)
        assert n40[b].volume == pytest.approx(n24[b].volume, rel=0.03)
    with pytest.raises(ValueError):
        pm.build_geometry(P, 4)


def test_cli_make_and_show(tmp_path):
    assert geometry_main(["make-geometry", "--out", str(tmp_path / "m"), "--resolution", "16"]) == 0
    assert (tmp_path / "m" / "assembly.yaml").exists()
    assert geometry_main(["show-geometry", "--meshes", str(tmp_path / "m"), "--out", str(tmp_path / "png")]) == 0
    pngs = sorted(p.name for p in (tmp_path / "png").glob("*.png"))
    assert pngs == sorted(["geometry_dorsal.png", "geometry_lateral.png", "geometry_palmar.png",
                           "geometry_pip_close.png", "geometry_dip_close.png"])


@pytest.mark.parametrize("joint,angles", [("pip", (-30.0, -60.0, -90.0, -100.0)), ("dip", (-30.0, -60.0, -80.0))])
def test_flexion_about_axis_without_bone_overlap(coarse, joint, angles):
    """Rotating the distal bone about its flexion axis (rotation about -z) through the
    documented range keeps the bones apart: the articular surfaces are bodies of
    revolution and the proximal bone has a flexion recess."""
    asm, meshes, _ = _load_set(coarse[0])
    prox, dist = ("pp", "mp") if joint == "pip" else ("mp", "dp")
    a = _manifold(meshes[prox])
    b = _manifold(meshes[dist])
    for ang in angles:
        R = trimesh.transformations.rotation_matrix(np.radians(ang), [0, 0, 1])
        bb = b.transform(np.ascontiguousarray(R[:3, :]))
        if joint == "pip":
            bb = bb.translate(tuple(asm["bodies"]["mp"]["position"]))
        else:
            off = np.asarray(asm["bodies"]["dp"]["position"]) - np.asarray(asm["bodies"]["mp"]["position"])
            bb = bb.translate(tuple(off))
        assert (a ^ bb).volume() < 1e-3, (joint, ang, (a ^ bb).volume())


@pytest.mark.parametrize("joint,angles", [("pip", (60.0, 80.0, 95.0)), ("dip", (60.0, 75.0))])
def test_palmar_plate_has_a_seat_through_the_flexion_range(coarse, joint, angles):
    """Flexed about its axis (rigidly, exact CSG volumes), the distal bone carries its plate's
    hinge around the head; some angle of the plate about that hinge must leave the plate
    clear of the proximal bone, or the plate wedges between the distal lip and the neck and
    stops the joint (it did at PIP ~80 deg before the subcondylar fossa)."""
    asm, meshes, lms = _load_set(coarse[0])
    prox, dist, plate = ("pp", "mp", "vp_pip") if joint == "pip" else ("mp", "dp", "vp_dip")
    pos = {b: np.asarray(asm["bodies"][b]["position"], float) for b in pm.BODIES}
    A = pos[prox] + np.asarray(lms[prox]["landmarks"][f"{joint}_axis_center"], float)
    H = pos[dist] + np.asarray(lms[dist]["landmarks"][f"{plate}_hinge"], float)
    a = _manifold(meshes[prox]).translate(tuple(pos[prox]))
    b = _manifold(meshes[plate])

    def rot(deg, c):
        T = trimesh.transformations.rotation_matrix(np.radians(deg), [0, 0, 1], c)
        return T

    for th in angles:
        Tj = rot(-th, A)                               # flex the distal bone (and the hinge)
        Hw = Tj[:3, :3] @ (H - A) + A
        free = []
        for phi in range(0, 151, 2):                   # turn the plate back about its hinge
            T = rot(phi, Hw) @ Tj
            T[:3, 3] += T[:3, :3] @ pos[plate]
            if (a ^ b.transform(np.ascontiguousarray(T[:3, :]))).volume() < 1e-3:
                free.append(phi)
        assert free, (joint, th)
        # the plate hangs no more than ~45 deg palmar of the proximal bone's axis
        assert min(free) - th <= 45.0, (joint, th, min(free))
