"""params/finger.yaml builds a valid model with every structure of MODEL.md on both sides."""
from pathlib import Path

import numpy as np
import pytest

from finger_sim.compile import compile_scene
from finger_sim.finger.builder import build_scene, load_finger
from finger_sim.spec import SpecError, read_yaml, validate_scene

FINGER = Path(__file__).resolve().parents[1] / "params" / "finger.yaml"


@pytest.fixture(scope="module")
def model():
    return compile_scene(validate_scene(load_finger(FINGER), str(FINGER)))


def test_every_structure_on_both_sides(model):
    names = set(model.elem_names)
    for j in ("pip", "dip"):
        for el in ("pcl_dorsal", "pcl_central", "pcl_palmar", "acl_dorsal", "check_rein"):
            for s in ("ulnar", "radial"):
                assert f"{j}_{el}_{s}" in names
    assert {"orl_ulnar", "orl_radial", "fdp"} <= names
    num = dict(zip(model.elem_names, model.elem_num))
    assert num["orl_ulnar"] == 10 and num["orl_radial"] == 10 and num["fdp"] == 11
    assert set(model.pair_names) == {"pip", "dip", "vp_pip", "vp_dip"}
    types = dict(zip(model.joint_names, model.joint_type))
    assert types == {"vp_pip_hinge": 0, "vp_dip_hinge": 0, "fdp_slide": 1}
    assert model.body_free[model.body_index("pp")] == 0
    for b in ("mp", "dp", "vp_pip", "vp_dip"):
        assert model.body_free[model.body_index(b)] == 1       # free 6-DOF, no hinge between bones


def test_ulnar_and_radial_are_mirror_sides_of_the_left_hand(model):
    """z is radial for this left hand: radial attachments at z > 0, ulnar at z < 0."""
    for name, a in zip(model.elem_names, model.elem_adr):
        b = model.path_body[a]
        z = model.path_pos[a][2] + model.body_com[b][2]
        if name.endswith("_radial"):
            assert z > 0, name
        elif name.endswith("_ulnar"):
            assert z < 0, name


EXTENDED = ["estimates=null", "rest_lengths.mode=extended", "pose.pip=0", "pose.dip=0"]


@pytest.fixture(scope="module")
def extended():
    """The assembled extended pose with zero-strain rest lengths and the table's eps*."""
    return compile_scene(validate_scene(load_finger(FINGER, sets=EXTENDED), str(FINGER)))


def test_reference_stiffnesses_are_used(model, extended):
    for m in (model, extended):
        k = dict(zip(m.elem_names, m.elem_k))
        assert k["pip_pcl_dorsal_ulnar"] == 306 and k["dip_check_rein_radial"] == 40
        assert k["orl_ulnar"] == 1500 and k["fdp"] == 5000
    es = dict(zip(extended.elem_names, extended.elem_eps_star))
    assert es["pip_pcl_central_radial"] == pytest.approx(0.0324)
    # the default's eps* are its own geometry's (mechanostat), not the reference table's
    es = dict(zip(model.elem_names, model.elem_eps_star))
    assert es["pip_pcl_central_radial"] != pytest.approx(0.0324, rel=0.05)


def test_bones_start_seated_without_overlap(model, extended):
    from finger_sim.simulate import Simulation
    for m in (model, extended):       # the default starts at its rest pose, plates seated by CSG
        sim = Simulation(m)
        assert np.all(sim.ev.pair_depth < (1e-3 if m is model else 1e-12))
        assert abs(sim.ev.elem_tension[m.elem_names.index("fdp")]) < 1e-9    # just taut
    sim = Simulation(extended)
    assert np.all(np.abs(sim.ev.elem_tension) < 1e-12)   # rest lengths = the assembled lengths


def test_a_plate_grazing_its_head_in_deep_flexion_is_seated_where_contact_reads_it():
    """Welded at PIP 90 deg, the first angle where the PIP plate clears the PP head by CSG
    leaves its conforming face lying on the head: the contact kernel found 237 crossing
    triangle pairs with no volume there and its inside flood leaked (the force-hold variant
    stopped at t = 0). Such a seat is pressed a few um into the head instead."""
    from finger_sim.simulate import Simulation
    m = compile_scene(validate_scene(load_finger(FINGER, sets=["welds.pip.angle=90"]), str(FINGER)))
    sim = Simulation(m)                       # raises SimulationDiverged on a leaked flood
    p = m.pair_names.index("vp_pip")
    assert sim.ev.pair_status[p] == 0
    assert 0.0 < sim.ev.pair_depth[p] < 0.02
    assert 0.0 < sim.ev.pair_volume[p] < 2e-3


def test_unknown_landmark_is_a_clear_error(tmp_path):
    data, _ = read_yaml(FINGER)
    data["meshes"] = str(FINGER.parent.parent / "meshes")
    data["ligaments"]["pip"]["bogus"] = {"ulnar": {"k": 1, "eps_star": 0.1}}
    with pytest.raises(SpecError, match="ligaments.pip.bogus"):
        build_scene(data, "finger.yaml", tmp_path)


def _fdp_length(sets):
    from finger_sim.dynamics import evaluate
    from finger_sim.simulate import Simulation
    m = compile_scene(validate_scene(load_finger(FINGER, sets=sets), str(FINGER)))
    s = Simulation(m)
    evaluate(m, 0.0, s.x, s.q, s.v, s.w, s.ev)
    return s.ev.elem_len[m.elem_names.index("fdp")]


def test_fdp_keeps_its_dip_moment_arm_in_flexion():
    """Excursion of the FDP over the DIP on rigid poses (plates seated), PIP at 30 deg: its
    mean moment arm over DIP 0-60 deg is about 5 mm [An 1983]. With the A5 pulley's
    proximal point on the plate's proximal end it turned into line with CP4 and the arm
    fell to 3.4 mm (4.7 -> 2.2 mm/rad over the range)."""
    l0 = _fdp_length(["pose.pip=30", "pose.dip=0"])
    l60 = _fdp_length(["pose.pip=30", "pose.dip=60"])
    arm = (l0 - l60) / np.radians(60.0)
    assert 4.2 <= arm <= 6.0, arm


def test_holds_pose_the_finger_and_hold_only_the_flexion():
    """holds.<joint>.angle poses the bones there with a hold joint (flexion only, the bones
    still seat) and keeps the joint's contact, unlike a weld; bad entries name the field."""
    from finger_sim.finger.measures import joint_flexions
    params = load_finger(FINGER, sets=["holds.pip.angle=30", "holds.dip.angle=15"])
    assert params["joints"]["pip_hold"]["type"] == "hold" and params["joints"]["dip_hold"]["type"] == "hold"
    assert {"pip", "dip"} <= {c["name"] for c in params["contacts"]}
    m = compile_scene(validate_scene(params, str(FINGER)))
    assert np.allclose(joint_flexions(m, m.body_q0), (30.0, 15.0), atol=1e-6)
    with pytest.raises(SpecError, match=r"holds\.pip: expected \{angle: degrees\}"):
        load_finger(FINGER, sets=["holds.pip=open"])
    for bad in ("holds.pip.angl=30", "holds.pip.angle=true"):
        with pytest.raises(SpecError, match=r"holds\.pip: expected \{angle: degrees\}"):
            load_finger(FINGER, sets=[bad])
    with pytest.raises(SpecError, match=r"holds\.mcp: expected pip or dip"):
        load_finger(FINGER, sets=["holds.mcp.angle=10"])
    with pytest.raises(SpecError, match=r"welds\.mcp: expected pip or dip"):
        load_finger(FINGER, sets=["welds.mcp.angle=10"])
    with pytest.raises(SpecError, match=r"holds\.pip: expected pip or dip, not also welded"):
        load_finger(FINGER, sets=["welds.pip.angle=30", "holds.pip.angle=30"])
