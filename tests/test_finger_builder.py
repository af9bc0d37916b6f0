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


def test_reference_stiffnesses_are_used(model):
    k = dict(zip(model.elem_names, model.elem_k))
    assert k["pip_pcl_dorsal_ulnar"] == 306 and k["dip_check_rein_radial"] == 40
    assert k["orl_ulnar"] == 1500 and k["fdp"] == 5000
    es = dict(zip(model.elem_names, model.elem_eps_star))
    assert es["pip_pcl_central_radial"] == pytest.approx(0.0324)


def test_bones_start_seated_without_overlap(model):
    from finger_sim.simulate import Simulation
    sim = Simulation(model)
    assert np.all(sim.ev.pair_depth == 0.0)
    assert np.all(np.abs(sim.ev.elem_tension) < 1e-12)   # rest lengths = the assembled lengths


def test_unknown_landmark_is_a_clear_error(tmp_path):
    data, _ = read_yaml(FINGER)
    data["meshes"] = str(FINGER.parent.parent / "meshes")
    data["ligaments"]["pip"]["bogus"] = {"ulnar": {"k": 1, "eps_star": 0.1}}
    with pytest.raises(SpecError, match="ligaments.pip.bogus"):
        build_scene(data, "finger.yaml", tmp_path)
