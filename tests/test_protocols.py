"""Finger protocols end to end on a coarse mesh (12 segments per circle, ~2k triangles per
bone): flexion (columns, figures, seating), the ORL's coupling, rest, force-hold, and the
mechanostat estimate (formula and iteration)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from finger_sim.cli import main
from finger_sim.forces.ligament import estimate_parameters
from finger_sim.geometry.parametric import make_geometry
from finger_sim.io import read_csv
from finger_sim.protocols import estimate

PARAMS = "params/finger.yaml"
REQUIRED = ["t_s", "excursion_mm", "excursion_pip_mm", "excursion_dip_mm", "fdp_force_N", "pip_flexion_deg",
            "pip_abduction_deg", "pip_rotation_deg", "dip_flexion_deg", "dip_abduction_deg", "dip_rotation_deg",
            "vp_pip_angle_deg", "vp_pip_gap_mm"]
# a short pull: the drive starts at 0.05 s, 2 mm of excursion by 0.25 s
SHORT = ["--set", "drive.ramp.start_time=0.05", "--t-end", "0.25", "-q"]


@pytest.fixture(scope="module")
def coarse(tmp_path_factory):
    d = tmp_path_factory.mktemp("coarse")
    make_geometry("params/geometry.yaml", d, 12)
    return d


@pytest.fixture(scope="module")
def flexion_runs(coarse, tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    code = main(["run", PARAMS, "--protocol", "flexion", "--out", str(out / "orl"),
                 "--set", f"meshes={coarse}", *SHORT])
    assert code == 0
    return {"orl": out / "orl"}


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


def test_rest_protocol(coarse, tmp_path):
    code = main(["run", PARAMS, "--protocol", "rest", "--out", str(tmp_path), "--set", f"meshes={coarse}",
                 "--t-end", "0.06", "-q"])
    assert code == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert np.isfinite(s["pip_rest_deg"]) and np.isfinite(s["dip_rest_deg"])
    assert (tmp_path / "rest_settling.png").exists()


def test_unknown_protocol_is_an_input_error(tmp_path, capsys):
    assert main(["run", PARAMS, "--protocol", "flexon", "--out", str(tmp_path)]) == 2
    assert "unknown protocol" in capsys.readouterr().err


def test_mechanostat_formula_gives_quarter_and_five_quarter_strain():
    l_rest, l_max = 15.0, 16.2
    eps, l0 = estimate_parameters(l_rest, l_max)
    assert (l_rest - l0) / l0 == pytest.approx(eps / 4)
    assert (l_max - l0) / l0 == pytest.approx(5 * eps / 4)


def test_estimate_reads_lengths_at_the_resting_angles():
    pip = np.linspace(0, 90, 91)
    dip = np.linspace(0, 60, 91)
    data = {"pip_flexion_deg": pip, "dip_flexion_deg": dip,
            "pip_pcl_dorsal_ulnar_length_mm": 15.0 + 0.02 * pip,     # longest at 90 deg
            "dip_pcl_dorsal_ulnar_length_mm": 10.0 + 0.01 * dip,
            "pip_check_rein_ulnar_length_mm": 8.0 - 0.001 * (pip - 30.0) ** 2}   # longest at rest
    names = [("pip_pcl_dorsal_ulnar", ("ligaments", "pip", "pcl_dorsal", "ulnar"), "pip"),
             ("dip_pcl_dorsal_ulnar", ("ligaments", "dip", "pcl_dorsal", "ulnar"), "dip"),
             ("pip_check_rein_ulnar", ("ligaments", "pip", "check_rein", "ulnar"), "pip")]
    est, warn = estimate.estimate_from_run(data, names)
    lr, lm, e, l0 = est["pip_pcl_dorsal_ulnar"]
    assert lr == pytest.approx(15.6) and lm == pytest.approx(16.8)     # PIP 30 deg, 90 deg
    assert (e, l0) == pytest.approx(estimate_parameters(15.6, 16.8))
    lr, lm, _, _ = est["dip_pcl_dorsal_ulnar"]
    # DIP 15 deg falls between samples (every 2/3 deg): read between them, not at the nearest
    assert lr == pytest.approx(10.15, abs=1e-12) and lm == pytest.approx(10.6)
    assert est["pip_check_rein_ulnar"][2] is None and any("never longer" in w for w in warn)
    # a run that starts flexed adds the extended pose's lengths to the range
    est, _ = estimate.estimate_from_run(data, names, extended={n: 8.5 for n, _, _ in names})
    assert est["pip_check_rein_ulnar"][1] == 8.5 and est["pip_pcl_dorsal_ulnar"][1] == pytest.approx(16.8)
    assert est["pip_check_rein_ulnar"][2:] == pytest.approx(estimate_parameters(8.0, 8.5))


def test_rest_length_is_read_where_the_flexion_passes_the_resting_angle():
    """The spring-back and settling before the pull may swing past 30 deg: l_rest is read at
    the last upward crossing before the largest flexion, between the two samples around it."""
    pip = np.array([0.0, 20.0, 33.0, 27.0, 29.0, 31.0, 60.0, 90.0])
    length = 5.0 + 0.1 * pip + 0.001 * pip ** 2
    rows, warn = estimate.rest_lengths({"pip_flexion_deg": pip, "dip_flexion_deg": pip}, {"pip": 30.0})
    assert not warn and rows["pip"] == (4, pytest.approx(0.5))
    assert estimate._at(length, rows["pip"]) == pytest.approx(0.5 * (length[4] + length[5]))


def test_longest_length_between_samples_is_the_parabola_vertex():
    t = np.linspace(0.0, 1.0, 11)
    q = 7.0 - 3.0 * (t - 0.437) ** 2              # peak 7.0 between samples 4 and 5
    assert estimate.longest(q) == pytest.approx(7.0, abs=1e-12)
    assert estimate.longest(t) == 1.0             # monotonic: the last sample


def test_force_hold_holds_the_commanded_tension_and_the_welded_angle(coarse, tmp_path):
    """Short force-hold (no settling): the FDP tension follows the force drive after its
    0.1 s ramp, a welded DIP stays at its angle, and the table, summary and runs are written."""
    code = main(["run", PARAMS, "--protocol", "force-hold", "--out", str(tmp_path), "--set", f"meshes={coarse}",
                 "--set", "protocols.force-hold.forces=[1.5]",
                 "--set", "protocols.force-hold.holds=[null, {joint: dip, angle: 30}]", "--t-end", "0.15", "-q"])
    assert code == 0
    import csv
    with open(tmp_path / "force_hold.csv") as fh:
        assert [r["variant"] for r in csv.DictReader(fh)] == ["F1.5N_free", "F1.5N_dip30"]
    free = read_csv(tmp_path / "F1.5N_free" / "timeseries.csv")
    assert free["fdp_force_N"][-1] == pytest.approx(1.5, rel=0.02)
    held = read_csv(tmp_path / "F1.5N_dip30" / "timeseries.csv")
    assert np.allclose(held["dip_flexion_deg"], 30.0, atol=0.01)
    assert "dip_force_N" not in held            # the welded pair's contact is dropped
    s = json.loads((tmp_path / "summary.json").read_text())
    assert set(s) == {"F1.5N_free", "F1.5N_dip30"} and s["F1.5N_free"]["settled"] is False


def test_a_variant_that_stops_before_its_first_sample_is_reported_and_the_others_run(coarse, tmp_path):
    """A penetration limit the DIP-90 deg weld's seated plate already exceeds at t = 0 stops
    that variant before any sample: the protocol says why, keeps going, exits non-zero."""
    code = main(["run", PARAMS, "--protocol", "force-hold", "--out", str(tmp_path), "--set", f"meshes={coarse}",
                 "--set", "protocols.force-hold.forces=[1.5]", "--set", "limits.max_penetration=1e-4",
                 "--set", "protocols.force-hold.holds=[{joint: dip, angle: 90}, null]", "--t-end", "0.02", "-q"])
    assert code != 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert "penetration" in s["F1.5N_dip90"]["failed"]
    assert "F1.5N_free" in s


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


def test_written_estimates_are_what_the_model_then_loads(tmp_path):
    """write=true puts the estimate overlay where the params' `estimates:` key points, and
    the next load of those params takes its eps* and rest lengths (a --set still wins)."""
    import shutil

    import yaml

    from finger_sim.finger.builder import load_params
    from finger_sim.protocols.common import Context

    params = tmp_path / "finger.yaml"
    shutil.copy(PARAMS, params)
    ctx = Context(params, tmp_path / "out")
    assert ctx.params["estimates"] == "estimated_ligaments.yaml"
    target = estimate.estimates_target(ctx, True)
    assert target == tmp_path / "estimated_ligaments.yaml"
    assert estimate.estimates_target(ctx, None) is None
    assert estimate.estimates_target(ctx, str(tmp_path / "x.yaml")) == tmp_path / "x.yaml"
    before = load_params(params)["ligaments"]["pip"]["pcl_central"]["ulnar"]
    target.write_text(yaml.safe_dump({"ligaments": {"pip": {"pcl_central": {"ulnar": {
        "eps_star": 0.0123, "rest_length": 7.01}}}}}))
    after = load_params(params)["ligaments"]["pip"]["pcl_central"]["ulnar"]
    assert (after["eps_star"], after["rest_length"], after["k"]) == (0.0123, 7.01, before["k"])
    edited = load_params(params, sets=["ligaments.pip.pcl_central.ulnar.eps_star=0.02"])
    assert edited["ligaments"]["pip"]["pcl_central"]["ulnar"]["eps_star"] == 0.02
    assert load_params(params, sets=["estimates=null"])["ligaments"]["pip"]["pcl_central"]["ulnar"] == before


def test_reference_angle_of_a_run_that_rests_just_past_it():
    """Values "at PIP 30 deg" are interpolated where a run passes 30; a run whose lowest
    angle is just above (a rest at 30.9) reads them there and says so; far off: nan."""
    from finger_sim.protocols.common import reference_at
    x = np.array([28.0, 29.0, 31.0, 40.0])
    assert reference_at(x, 2 * x, 30.0) == (pytest.approx(60.0), 30.0)
    x = np.array([30.9, 30.83, 31.5, 40.0])
    assert reference_at(x, 2 * x, 30.0) == (pytest.approx(61.66), pytest.approx(30.83))
    assert all(np.isnan(reference_at(x + 3.0, x, 30.0)))


def test_estimate_ligaments_end_to_end_writes_what_the_model_loads(coarse, tmp_path):
    """Two short iterations on the coarse mesh: the table, csv and overlay are written, the
    overlay lands where the params' estimates: key points (write=true) and the model then
    loads it; every row obeys the mechanostat (strain eps*/4 at l_rest); the reference
    column is the table's eps*, not an earlier estimate's."""
    import shutil

    from finger_sim.finger.builder import load_params
    params = tmp_path / "finger.yaml"
    shutil.copy(PARAMS, params)                 # no estimates file beside it: range mode
    out = tmp_path / "est"
    code = main(["run", str(params), "--protocol", "estimate-ligaments", "--out", str(out),
                 "--set", f"meshes={coarse}", "--set", "protocols.estimate-ligaments.max_iter=1",
                 "--set", "protocols.estimate-ligaments.write=true", "--set", "drive.ramp.start_time=0.05",
                 "--t-end", "0.2", "-q"])
    assert code == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["iterations"] == 2 and len(s["ligaments"]) == 22
    import csv
    with open(out / "estimation.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 44 and {r["iteration"] for r in rows} == {"0", "1"}
    for name, r in s["ligaments"].items():
        eps = r["eps_star_pct"] / 100.0
        assert (r["l_rest_mm"] - r["l0_mm"]) / r["l0_mm"] == pytest.approx(eps / 4, rel=1e-6), name
    assert s["ligaments"]["pip_pcl_dorsal_ulnar"]["reference_pct"] == pytest.approx(36.0)
    written = tmp_path / "estimated_ligaments.yaml"
    assert written.read_text() == (out / "estimated_ligaments.yaml").read_text()
    loaded = load_params(params)["ligaments"]["pip"]["pcl_dorsal"]["ulnar"]
    assert loaded["eps_star"] == pytest.approx(s["ligaments"]["pip_pcl_dorsal_ulnar"]["eps_star_pct"] / 100, rel=1e-5)
