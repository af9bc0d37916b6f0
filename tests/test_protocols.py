"""Finger protocols end to end on a coarse mesh (the `coarse` fixture of conftest.py):
flexion (columns, figures, seating, when a full flexion stops), the ORL's coupling (with the
ORL cut the DIP flexes first) and rest.
The mechanostat estimate is in test_estimate.py, force-hold in test_force_hold.py."""
from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from finger_sim.cli import main
from finger_sim.io import read_csv

PARAMS = "params/finger.yaml"
REQUIRED = ["t_s", "excursion_mm", "excursion_pip_mm", "excursion_dip_mm", "fdp_force_N", "pip_flexion_deg",
            "pip_abduction_deg", "pip_rotation_deg", "dip_flexion_deg", "dip_abduction_deg", "dip_rotation_deg",
            "vp_pip_angle_deg", "vp_pip_gap_mm"]
# a short pull: the drive starts at 0.05 s, 2 mm of excursion by 0.25 s at 10 mm/s
SHORT = ["--set", "drive.ramp.start_time=0.05", "--set", "drive.ramp.rate=10", "--t-end", "0.25", "-q"]


@pytest.fixture(scope="module")
def flexion_runs(coarse, tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    code = main(["run", PARAMS, "--protocol", "flexion", "--out", str(out / "orl"),
                 "--set", f"meshes={coarse}", *SHORT])
    assert code == 0
    code = main(["run", PARAMS, "--protocol", "flexion", "--out", str(out / "no_orl"),
                 "--set", f"meshes={coarse}", "--set", "orl.ulnar.enabled=false", "--set", "orl.radial.enabled=false",
                 *SHORT])
    assert code == 0
    return {"orl": out / "orl", "no_orl": out / "no_orl"}


def test_flexion_writes_every_column_figure_and_summary(flexion_runs):
    d = flexion_runs["orl"]
    data = read_csv(d / "timeseries.csv")
    for c in REQUIRED:
        assert c in data, c
    for e in ("pip_pcl_dorsal_ulnar", "dip_check_rein_radial", "orl_ulnar", "fdp"):
        for q in ("length_mm", "strain", "force_N"):
            assert f"{e}_{q}" in data
    for p in ("pip", "dip", "vp_pip", "vp_dip"):
        assert f"{p}_force_N" in data and f"{p}_depth_mm" in data
    # the slider follows its ramp: 2 mm at 0.25 s (drive from 0.05 s at 10 mm/s)
    assert data["excursion_mm"][-1] == pytest.approx(2.0, abs=1e-3)
    for f in ("angles_vs_excursion.png", "dip_vs_pip.png", "fdp_force_vs_angles.png", "finger_poses.png"):
        assert (d / f).stat().st_size > 1000
    # posed rigidly about the axes at the start: each joint's axis centre, carried by both of
    # its bones, is one point; under the pull the joints roll and slide but stay on their heads
    for j in ("pip", "dip"):
        off = data[f"{j}_axis_offset_mm"]
        assert off[0] < 1e-9 and np.max(off) < 0.5, j
    s = json.loads((d / "summary.json").read_text())
    assert s["max_penetration_mm"] < 0.1                       # seated, no dislocation
    assert s["pip_axis_offset_max_mm"] == pytest.approx(np.max(data["pip_axis_offset_mm"]))
    assert s["pip_abduction_range_deg"] < 3.0 and s["pip_rotation_range_deg"] < 3.0
    assert s["dip_flexion_max_deg"] > 3.0                      # the pull flexes the finger
    info = json.loads((d / "run.json").read_text())
    assert info["status"] == "finished" and "drive.ramp.start_time=0.05" in info["sets"]


def _orl_length(sets):
    from finger_sim.compile import compile_scene
    from finger_sim.finger.builder import load_finger
    from finger_sim.simulate import Simulation
    from finger_sim.spec import validate_scene
    m = compile_scene(validate_scene(load_finger(PARAMS, sets=sets), "orl"))
    s = Simulation(m)
    return {side: s.ev.elem_len[m.elem_names.index(f"orl_{side}")] for side in ("ulnar", "radial")}


def test_orl_lengthens_with_dip_and_shortens_with_pip_flexion():
    """MODEL.md section 4: the ORL shortens with PIP flexion and lengthens with DIP flexion,
    which is how it couples the joints (its pull flexes the PIP as the DIP flexes)."""
    ext = _orl_length([])
    dip = _orl_length(["pose.dip=40"])
    pip = _orl_length(["pose.pip=40"])
    for side in ("ulnar", "radial"):
        assert dip[side] > ext[side] + 0.3
        assert pip[side] < ext[side] - 0.3


def test_without_the_orl_the_dip_flexes_first(flexion_runs):
    """MODEL.md section 4: without the ORL, pulling the FDP flexes the DIP before the PIP
    moves; the ORL couples the joints (a taut ORL resists the DIP and pulls the PIP). After
    the same 2 mm of pull from rest, with the ORL cut the DIP has gained over 5x the PIP's
    angle (coarse mesh: 15.0 against 0.2 deg), and with it the PIP has gained more and the DIP
    less (3.3 and 10.5 deg). Before the DIP collaterals' origins moved near the DIP axis
    (params/geometry.yaml) this failed: with the ORL cut the DIP gained 9.5 deg to the PIP's
    3.9, and on the default mesh the ORL was slack, on and off within about 1 deg."""
    gain = {}
    for k, d in flexion_runs.items():
        data = read_csv(d / "timeseries.csv")
        assert data["excursion_mm"][-1] == pytest.approx(2.0, abs=1e-3)
        gain[k] = {j: data[f"{j}_flexion_deg"][-1] - data[f"{j}_flexion_deg"][0] for j in ("pip", "dip")}
    off, on = gain["no_orl"], gain["orl"]
    assert off["dip"] > 5.0 * max(off["pip"], 0.0) and off["dip"] > 8.0, off
    assert on["pip"] > off["pip"] + 1.5, (on, off)
    assert on["dip"] < off["dip"] - 3.0, (on, off)


def test_rest_protocol(coarse, tmp_path):
    code = main(["run", PARAMS, "--protocol", "rest", "--out", str(tmp_path), "--set", f"meshes={coarse}",
                 "--t-end", "0.06", "-q"])
    assert code == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    # the summary is the last sample's angles
    last = list(csv.DictReader(open(tmp_path / "timeseries.csv")))[-1]
    assert s["pip_rest_deg"] == pytest.approx(float(last["pip_flexion_deg"]), abs=1e-6)
    assert s["dip_rest_deg"] == pytest.approx(float(last["dip_flexion_deg"]), abs=1e-6)
    # runs start at the unloaded finger's rest (finger.yaml's pose: PIP 30.1, DIP 13.8 on the
    # committed meshes): unloaded, the coarse set's finger stays near it
    assert s["pip_rest_deg"] == pytest.approx(30.1, abs=1.0)
    assert s["dip_rest_deg"] == pytest.approx(13.8, abs=2.0)
    assert (tmp_path / "rest_settling.png").exists()


def test_unknown_protocol_is_an_input_error(tmp_path, capsys):
    assert main(["run", PARAMS, "--protocol", "flexon", "--out", str(tmp_path)]) == 2
    assert "unknown protocol" in capsys.readouterr().err


def _fake_sim(tension, excursion, pip, dip, slide_mm=0.0):
    """The pieces of a Simulation that full_flexion_stop reads: MP and DP turned about -z
    through the joint axes at x = 0 (PIP) and x = 20 mm (DIP); MP then moved slide_mm along y."""
    from types import SimpleNamespace

    from finger_sim.quat import quat_from_mat, quat_to_mat

    def rz(deg):
        a = np.radians(-deg)
        return quat_from_mat(np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1.0]]))
    com = np.array([[-20.0, 0, 0], [10.0, 0, 0], [30.0, 0, 0]])     # mesh frames coincide at the assembly
    axes = {"pip": ("pp", [0.0, 0, 0], "mp", [0.0, 0, 0]), "dip": ("mp", [20.0, 0, 0], "dp", [20.0, 0, 0])}
    m = SimpleNamespace(elem_names=["fdp"], pair_names=["pip"], body_names=["pp", "mp", "dp"],
                        joint_names=["fdp_slide"], body_com=com, meta={"joint_axes": axes})
    ev = SimpleNamespace(elem_tension=np.array([tension]), pair_depth=np.array([0.01]),
                         joint_pos=np.array([excursion]))
    q = np.array([rz(0.0), rz(pip), rz(pip + dip)])
    x = np.zeros((3, 3))
    x[0] = com[0]
    x[1] = quat_to_mat(q[1]) @ com[1] + [0.0, slide_mm, 0.0]
    dip_axis = quat_to_mat(q[1]) @ np.array([20.0, 0, 0]) + [0.0, slide_mm, 0.0]
    x[2] = dip_axis + quat_to_mat(q[2]) @ (com[2] - [20.0, 0, 0])
    return SimpleNamespace(m=m, ev=ev, q=q, x=x)


def test_full_flexion_stops_when_a_joint_slides_off_its_axis():
    """Turned about their axes the joints are seated, at any angle; MP moved 0.6 mm off the
    PP head is a subluxed PIP (the DIP moves with MP and stays seated)."""
    from finger_sim.protocols.common import full_flexion_stop
    assert full_flexion_stop(150.0)(_fake_sim(20.0, 5.0, 80.0, 60.0)) is None
    assert full_flexion_stop(150.0)(_fake_sim(20.0, 5.0, 80.0, 60.0, slide_mm=0.4)) is None
    msg = full_flexion_stop(150.0)(_fake_sim(20.0, 5.0, 80.0, 60.0, slide_mm=0.6))
    assert "PIP slid 0.60 mm off its axis" in msg


def test_full_flexion_stops_on_a_stall_not_on_a_snap():
    """The run ends once 1 mm of pull no longer flexes PIP + DIP by 1 deg, not while a joint
    snaps through (PIP falls while DIP jumps, the force spikes below the safety cap)."""
    from finger_sim.protocols.common import full_flexion_stop
    stop = full_flexion_stop(max_force=150.0, stall_mm=1.0, stall_deg=1.0)
    x = np.arange(0.0, 20.0, 0.1)
    pip = np.minimum(6.0 * x, 88.0)                      # flexes, then stalls from 14.67 mm
    dip = np.where((x > 8.0) & (x < 8.5), 40.0, 30.0)    # a snap: DIP +10 deg ...
    pip = np.where((x > 8.0) & (x < 8.5), pip - 8.0, pip)  # ... while PIP falls back
    force = np.where((x > 8.0) & (x < 8.5), 60.0, 2.0 + x)
    stopped_at = None
    for xi, p, d, f in zip(x, pip, dip, force):
        msg = stop(_fake_sim(f, xi, p, d))
        if msg:
            stopped_at = xi
            break
    assert "flexed PIP + DIP by" in msg
    assert 88.0 / 6.0 + 0.8 < stopped_at <= 88.0 / 6.0 + 1.0 + 1e-9   # 1 mm into the plateau
    # slack tendon: no stall however long the finger stays put
    stop = full_flexion_stop(max_force=150.0)
    assert not any(stop(_fake_sim(0.5, xi, 10.0, 5.0)) for xi in x)
    # the safety cap still ends the run
    assert "FDP force" in full_flexion_stop(max_force=40.0)(_fake_sim(41.0, 1.0, 10.0, 5.0))


def test_reference_angle_of_a_run_that_rests_just_past_it():
    """Values "at PIP 30 deg" are interpolated where a run passes 30; a run whose lowest
    angle is just above (a rest at 30.9) reads them there and says so; far off: nan."""
    from finger_sim.protocols.common import reference_at
    x = np.array([28.0, 29.0, 31.0, 40.0])
    assert reference_at(x, 2 * x, 30.0) == (pytest.approx(60.0), 30.0)
    x = np.array([30.9, 30.83, 31.5, 40.0])
    assert reference_at(x, 2 * x, 30.0) == (pytest.approx(61.66), pytest.approx(30.83))
    assert all(np.isnan(reference_at(x + 3.0, x, 30.0)))

def test_joint_moments_of_a_recorded_pull(flexion_runs, tmp_path):
    """joint-moments --from a flexion: a column per structure and joint, a figure per joint;
    in every row the structures add up to all the loads of the model (net); the taut FDP
    flexes both joints; the summary ranks the resisting structures at the asked angles."""
    d = flexion_runs["orl"]
    assert main(["run", PARAMS, "--protocol", "joint-moments", "--from", str(d), "--out", str(tmp_path),
                 "--set", "protocols.joint-moments.angles=[31, 32]", "-q"]) == 0
    m = read_csv(tmp_path / "joint_moments.csv")
    run = read_csv(d / "timeseries.csv")
    s = json.loads((tmp_path / "summary.json").read_text())
    assert {"fdp", "orl_ulnar", "pip_pcl_dorsal_radial", "dip_check_rein_ulnar", "pip", "vp_dip",
            "plate_forces"} <= set(s["structures"])
    # the moments are elastic (no damping), so taut and slack are read off the FDP's strain:
    # its recorded force also has the damping of a noisy length rate and can read 0 mid-pull
    taut, slack = run["fdp_strain"] > 1e-4, run["fdp_strain"] < 0.0
    assert taut.sum() >= 3 and slack.sum() >= 3
    for j in ("pip", "dip"):
        assert (tmp_path / f"joint_moments_{j}.png").stat().st_size > 1000
        total = sum(m[f"{st}_{j}_moment_Nmm"] for st in s["structures"])
        assert np.allclose(total, m[f"net_{j}_moment_Nmm"], atol=1e-6)
        assert np.all(m[f"fdp_{j}_moment_Nmm"][taut] > 0.0) and np.all(m[f"fdp_{j}_moment_Nmm"][slack] == 0.0)
    at = s["pip"]["at_32_deg"]
    resisting = at["largest_resisting"]
    assert resisting and all(r["moment_Nmm"] < 0.0 for r in resisting)
    assert [r["moment_Nmm"] for r in resisting] == sorted(r["moment_Nmm"] for r in resisting)
    assert 0.0 < sum(r["share_of_resisting"] for r in resisting) <= 1.0 + 1e-12
    assert at["moments_Nmm"]["pip_pcl_dorsal_ulnar"] < 0.0 and at["moments_Nmm"]["fdp"] > 0.0
