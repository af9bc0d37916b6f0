"""joint-moments: each structure's moment about the PIP and DIP. A path element's moment is
-T dL/d(theta), checked against lengths recomputed with the distal bones turned about the
joint's axis; the structures add up to every load of the model. End to end: test_protocols."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from finger_sim.dynamics import Evaluation, evaluate
from finger_sim.finger.builder import load_params
from finger_sim.protocols.common import compile_params
from finger_sim.protocols.joint_moments import JointMoments
from finger_sim.quat import quat_from_rotvec, quat_mul, quat_to_mat

PARAMS = "params/finger.yaml"


@pytest.fixture(scope="module")
def flexed(coarse):
    params = load_params(PARAMS, sets=[f"meshes={coarse}", "pose.pip=50", "pose.dip=35"])
    return compile_params(params, PARAMS, Path(PARAMS).parent)[0]


def _turned(m, jm, j, x, q, angle):
    """Poses with the bodies distal to joint j turned by `angle` (rad) of flexion about its axis."""
    i, pi, _, _ = jm.axes[j]
    R = quat_to_mat(q[i])
    c = x[i] + R @ pi
    dq = quat_from_rotvec(-R[:, 2] * angle)
    Rd = quat_to_mat(dq)
    x2, q2 = x.copy(), q.copy()
    for b in jm.distal[j]:
        x2[b] = c + Rd @ (x[b] - c)
        q2[b] = quat_mul(dq, q[b])
    return x2, q2


def test_path_moments_are_tension_times_length_change_per_angle(flexed):
    m = flexed
    jm = JointMoments(m)
    x, q = m.body_x0.copy(), m.body_q0.copy()
    res = jm.at(0.2, x, q)
    ev = Evaluation(m)
    zero = np.zeros_like(x)
    evaluate(m, 0.2, x, q, zero, zero, ev)
    T = ev.elem_tension.copy()
    # the flexed pose strains the ligaments (9 with the shipped estimates): enough that the
    # checks below compare nonzero moments of several kinds of structure
    assert np.count_nonzero(T) > 5
    h = 1e-5
    for j in ("pip", "dip"):
        lengths = []
        for s in (h, -h):
            evaluate(m, 0.2, *_turned(m, jm, j, x, q, s), zero, zero, ev)
            lengths.append(ev.elem_len.copy())
        dL = (lengths[0] - lengths[1]) / (2 * h)
        for e, name in enumerate(m.elem_names):
            assert res[name][j] == pytest.approx(-T[e] * dL[e], rel=1e-5, abs=1e-7), (name, j)
        # the FDP flexes both joints; a PIP ligament has no moment about the DIP
        assert res["fdp"][j] > 0.0
    assert res["pip_pcl_dorsal_ulnar"]["dip"] == 0.0
    assert res["pip_pcl_dorsal_ulnar"]["pip"] < 0.0       # taut in flexion: resists it
    # every structure's loads, added, are all the loads of the model (the plate hinges are
    # internal to both distal sets; no gravity in the finger)
    for j in ("pip", "dip"):
        total = sum(res[s][j] for s in jm.structures)
        assert total == pytest.approx(res["net"][j], abs=1e-6 * max(abs(res[s][j]) for s in jm.structures))



def test_recorded_state_inverts_the_recorder(flexed, tmp_path):
    """The CSV's body columns are frame origins; recorded_state gives back the COM positions
    and quaternions the simulation had, for bodies whose COM is off their frame origin."""
    from finger_sim.io import Recorder, read_csv, recorded_state
    from finger_sim.simulate import Simulation
    m = flexed
    sim = Simulation(m)
    rng = np.random.default_rng(3)
    for b in m.free_bodies:
        sim.x[b] += rng.normal(0.0, 0.5, 3)
        qb = sim.q[b] + rng.normal(0.0, 0.1, 4)
        sim.q[b] = qb / np.linalg.norm(qb)
    assert max(np.linalg.norm(m.body_com[b]) for b in m.free_bodies) > 1.0
    with Recorder(m, tmp_path / "ts.csv") as rec:
        rec.sample(sim)
    x, q = recorded_state(m, read_csv(tmp_path / "ts.csv"), 0)
    assert np.allclose(x, sim.x, atol=1e-9) and np.allclose(q, sim.q, atol=1e-12)


def test_a_run_without_body_poses_is_an_input_error_naming_the_column(coarse, tmp_path, capsys):
    from finger_sim.cli import main
    run = tmp_path / "run"
    run.mkdir()
    (run / "timeseries.csv").write_text("t_s,pip_flexion_deg,dip_flexion_deg\n0.0,30.0,15.0\n0.02,31.0,16.0\n")
    code = main(["run", PARAMS, "--protocol", "joint-moments", "--from", str(run), "--out", str(tmp_path / "o"),
                 "--set", f"meshes={coarse}", "-q"])
    err = capsys.readouterr().err
    assert code == 2 and f"--from {run}" in err and "'mp_x_mm'" in err and "joint-moments" in err
