"""Model edits without code (--set, overlay files), YAML number forms, JCS angles."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from finger_sim.finger.builder import load_finger, load_params
from finger_sim.finger.measures import joint_angles
from finger_sim.finger.overlay import apply_set, deep_merge, parse_set
from finger_sim.spec import SpecError, _parse

PARAMS = "params/finger.yaml"


def test_yaml_exponent_without_sign_is_a_number():
    d = _parse("a: 3.0e4\nb: 1e-3\nc: 10\nd: abc\ne: 2E5\n", "x.yaml")
    assert d == {"a": 30000.0, "b": 0.001, "c": 10, "d": "abc", "e": 200000.0}


def test_parse_set_reads_yaml_values():
    assert parse_set("a.b.c=false") == (["a", "b", "c"], False)
    assert parse_set("x=1e3") == (["x"], 1000.0)
    assert parse_set("welds.pip={angle: 90}") == (["welds", "pip"], {"angle": 90})
    with pytest.raises(SpecError, match="KEY.PATH=VALUE"):
        parse_set("novalue")
    with pytest.raises(SpecError, match="empty key"):
        parse_set("a..b=1")


def test_apply_set_and_merge_do_not_touch_the_input():
    base = {"a": {"b": 1, "c": {"d": 2}}}
    out = apply_set(base, "a.c.d=5")
    assert out["a"]["c"]["d"] == 5 and base["a"]["c"]["d"] == 2
    with pytest.raises(SpecError, match="a.b is a int"):
        apply_set(base, "a.b.x=1")
    m = deep_merge(base, {"a": {"c": {"e": 3}}, "z": [1]})
    assert m == {"a": {"b": 1, "c": {"d": 2, "e": 3}}, "z": [1]}


def test_cut_ligament_by_set_and_by_overlay(tmp_path):
    scene = load_finger(PARAMS, sets=["ligaments.pip.pcl_dorsal.ulnar.enabled=false"])
    assert scene["elements"]["pip_pcl_dorsal_ulnar"]["enabled"] is False
    assert scene["elements"]["pip_pcl_dorsal_radial"]["enabled"] is True
    ov = tmp_path / "cut.yaml"
    ov.write_text("ligaments:\n  pip:\n    pcl_dorsal:\n      ulnar: {enabled: false}\n      radial: {scale: 0.5}\n")
    scene = load_finger(PARAMS, overlays=[ov])
    assert scene["elements"]["pip_pcl_dorsal_ulnar"]["enabled"] is False
    assert scene["elements"]["pip_pcl_dorsal_radial"]["scale"] == 0.5
    # the K values survive the merge
    assert scene["elements"]["pip_pcl_dorsal_radial"]["stiffness"] == 290


def test_weld_and_contact_edits():
    scene = load_finger(PARAMS, sets=["welds.dip.angle=30", "contact.stiffness=2000"])
    assert scene["joints"]["dip_weld"]["type"] == "weld"
    # the bones start posed at the weld angle: DP turned 30 deg about -z relative to MP
    from finger_sim.finger.measures import joint_angles
    from finger_sim.quat import quat_to_mat
    b = scene["bodies"]
    f, a, r = joint_angles(quat_to_mat(np.array(b["mp"]["quaternion"])), quat_to_mat(np.array(b["dp"]["quaternion"])))
    assert (f, a, r) == pytest.approx((30.0, 0.0, 0.0), abs=1e-9)
    assert all(c["stiffness"] == 2000 for c in scene["contacts"])
    # the welded bones are one body: their contact pair is dropped, the others stay
    assert sorted(c["name"] for c in scene["contacts"]) == ["pip", "vp_dip", "vp_pip"]


def test_typos_are_errors_naming_the_key():
    with pytest.raises(SpecError, match="enabeld: unknown key"):
        load_finger(PARAMS, sets=["ligaments.pip.pcl_dorsal.ulnar.enabeld=false"])
    with pytest.raises(SpecError, match="unknown element"):
        load_finger(PARAMS, sets=["ligaments.pip.pcl_dorsl.ulnar.enabled=false"])
    with pytest.raises(SpecError, match="ligamnts: unknown key"):
        load_finger(PARAMS, sets=["ligamnts.x=1"])
    assert load_params(PARAMS)["fdp"]["k"] == 5000


@pytest.mark.parametrize("flex,abd,rot", [(30.0, 0.0, 0.0), (75.0, 4.0, -3.0), (-10.0, -2.0, 5.0)])
def test_joint_angles_recover_a_cardan_rotation(flex, abd, rot):
    Rp = Rotation.from_euler("xyz", [10, -20, 5], degrees=True).as_matrix()
    # distal = proximal * Rz(-flexion) Ry(abduction) Rx(rotation)
    Rrel = Rotation.from_euler("ZYX", [-flex, abd, rot], degrees=True).as_matrix()
    f, a, r = joint_angles(Rp, Rp @ Rrel)
    assert (f, a, r) == pytest.approx((flex, abd, rot), abs=1e-9)


def test_range_rest_lengths_give_mechanostat_strains_at_rest_and_longest():
    """rest_lengths.mode=range: each ligament's strain is eps*/4 at the rest pose and 5 eps*/4
    at its longest over the sampled range (MODEL.md section 3), the lengths measured here on
    separately posed models."""
    from finger_sim.compile import compile_scene
    from finger_sim.dynamics import Evaluation, evaluate
    from finger_sim.spec import validate_scene
    sets = ["estimates=null", "rest_lengths.mode=range", "rest_lengths.steps=2", "rest_lengths.range.pip=100",
            "rest_lengths.range.dip=80"]
    m = compile_scene(validate_scene(load_finger(PARAMS, sets=sets), "range"))

    def lengths(pip, dip):   # path lengths only: the rigidly posed bones may overlap at 100 deg
        mp = compile_scene(validate_scene(load_finger(PARAMS, sets=[f"pose.pip={pip}", f"pose.dip={dip}"]), "posed"))
        ev = evaluate(mp, 0.0, mp.body_x0, mp.body_q0, mp.body_v0, mp.body_w0, Evaluation(mp))
        return ev.elem_len.copy()
    rest = lengths(30, 15)
    longest = np.max([lengths(0, 0), lengths(50, 40), lengths(100, 80), rest], axis=0)
    table = compile_scene(validate_scene(load_finger(PARAMS, sets=["estimates=null", "rest_lengths.mode=extended"]),
                                         "table"))
    checked = 0
    for e, name in enumerate(m.elem_names):
        if name == "fdp":
            continue
        l0, es = m.elem_l0[e], m.elem_eps_star[e]
        assert (rest[e] - l0) / l0 == pytest.approx(es / 4.0, rel=1e-6), name
        if longest[e] > rest[e] * (1 + 1e-6):
            assert (longest[e] - l0) / l0 == pytest.approx(1.25 * es, rel=1e-6), name
            checked += 1
        else:
            assert es == table.elem_eps_star[table.elem_names.index(name)], name
    assert checked >= 16


def test_rest_pose_rest_lengths_give_quarter_eps_star_at_the_rest_pose():
    """rest_lengths.mode=rest_pose: every ligament (not the FDP) has strain eps*/4 when the
    finger is posed at its resting angles (PIP 30, DIP 15 deg), the mechanostat's rest; the
    FDP starts just taut there (not slack by the pose's excursion)."""
    from finger_sim.compile import compile_scene
    from finger_sim.simulate import Simulation
    from finger_sim.spec import validate_scene
    sets = ["estimates=null", "rest_lengths.mode=rest_pose", "pose.pip=30", "pose.dip=15"]
    m = compile_scene(validate_scene(load_finger(PARAMS, sets=sets), "rest"))
    s = Simulation(m)
    ext_sets = ["estimates=null", "rest_lengths.mode=extended", "pose.pip=0", "pose.dip=0"]
    ext = compile_scene(validate_scene(load_finger(PARAMS, sets=ext_sets), "ext"))
    for e, name in enumerate(m.elem_names):
        strain = (s.ev.elem_len[e] - m.elem_l0[e]) / m.elem_l0[e]
        if name == "fdp":   # just taut at the posed start, shorter than in extension
            assert s.ev.elem_len[e] == pytest.approx(m.elem_l0[e], rel=1e-9)
            assert m.elem_l0[e] < ext.elem_l0[ext.elem_names.index("fdp")] - 1.0
        else:
            assert strain == pytest.approx(m.elem_eps_star[e] / 4.0, rel=1e-6), name


@pytest.mark.parametrize("weld", ["pip", "dip"])
def test_weld_at_90_keeps_the_plate_on_its_hinge_and_off_the_head(weld):
    """Posed at 90 deg, the plate rides with its distal bone: its hinge point (plate frame)
    lands on the hinge anchor (distal bone frame), and it is turned back about that hinge
    to where it overlaps the proximal head least (exact CSG volumes). The plate of a
    joint posed past its range once stayed behind at the extended pose, 5 mm off its hinge."""
    import manifold3d as mf
    import trimesh
    from finger_sim.quat import quat_to_mat
    scene = load_finger(PARAMS, sets=[f"welds.{weld}.angle=90"])
    b, j = scene["bodies"], scene["joints"][f"vp_{weld}_hinge"]
    plate, head = f"vp_{weld}", ("pp" if weld == "pip" else "mp")

    def world(body, p):
        return quat_to_mat(np.array(b[body]["quaternion"])) @ np.asarray(p, float) + np.asarray(b[body]["position"], float)

    # the hinge anchor is stored in world coordinates at the posed start
    hinge_on_plate = world(plate, np.zeros(3))
    assert np.linalg.norm(hinge_on_plate - np.asarray(j["anchor"], float)) < 1e-6

    def solid(body, turn=0.0):     # posed, then turned by `turn` deg about the plate's hinge
        m = trimesh.load(b[body]["mesh"]["file"])
        v = m.vertices @ quat_to_mat(np.array(b[body]["quaternion"])).T + np.asarray(b[body]["position"], float)
        if turn:
            T = trimesh.transformations.rotation_matrix(np.radians(turn), j["axis"], j["anchor"])
            v = v @ T[:3, :3].T + T[:3, 3]
        return mf.Manifold(mf.Mesh(vert_properties=np.asarray(v, np.float32), tri_verts=np.asarray(m.faces, np.uint32)))

    def overlap(turn=0.0):
        return (solid(plate, turn) ^ solid(head)).volume()
    v_posed = overlap()
    if weld == "pip":
        # seated on the head: pressed a few um (< 1e-3 mm^3), clear 1 deg back, in it 1 deg on
        near = sorted([overlap(-1.0), overlap(1.0)])
        assert v_posed < 1e-3 and near[0] == 0.0 and near[1] > 10 * v_posed, (v_posed, near)
    else:
        # the DIP at 90 is past its 85 deg range: no angle clears; the least overlap of the
        # seat's 2 deg search (within 1 % of its neighbours')
        assert v_posed < 1.0
        assert v_posed <= 1.01 * min(overlap(d) for d in (-4.0, -2.0, 2.0, 4.0)), v_posed


def test_contact_pairs_take_their_own_values_or_drop_out():
    scene = load_finger(PARAMS, sets=["contact.pairs.vp_dip.stiffness=500", "contact.pairs.vp_pip.enabled=false"])
    pairs = {c["name"]: c for c in scene["contacts"]}
    assert set(pairs) == {"pip", "dip", "vp_dip"}
    assert pairs["vp_dip"]["stiffness"] == 500 and pairs["pip"]["stiffness"] == 1000
    assert pairs["vp_dip"]["damping"] == pairs["pip"]["damping"] == 1
    with pytest.raises(SpecError, match="contact.pairs"):
        load_finger(PARAMS, sets=["contact.pairs.knee.stiffness=1"])
