"""Analysis protocols (P2 fha, P3 moment-arms, P4 coordination, P5 force-angle, P9 palmar-plate,
P11 critical-angle-2d) on a synthetic flexion run whose answers are known exactly."""
import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from finger_sim.analysis.fha import matrix_to_quat, quat_to_matrix
from finger_sim.protocols import analyses as an
from finger_sim.protocols.common import Context
from finger_sim.spec import SpecError

ROOT = Path(__file__).resolve().parents[1]
PARAMS = ROOT / "params" / "finger.yaml"

# --- the known motion -------------------------------------------------------------
# PIP: MP turns about a fixed screw (direction N_PIP through A_PIP, pitch mm/rad) in the PP
# frame; PP itself sits at an arbitrary fixed pose in the world (tests the relative pose).
N_PIP = np.array([0.06, -0.04, -1.0]) / np.linalg.norm([0.06, -0.04, -1.0])
A_PIP = np.array([38.0, 0.6, 1.5])
PITCH = 0.05                                  # mm/rad along the axis
# DIP: DP turns about a fixed axis through B (MP frame), no translation
N_DIP = np.array([0.0, 0.05, -1.0]) / np.linalg.norm([0.0, 0.05, -1.0])
B_DIP = np.array([26.0, -0.5, 0.0])
R_PIP, R_DIP = 8.0, 5.0                       # mm: exc_pip = R theta (L1), exc_dip = 2 R sin(theta/2) (L2)
SIG = (2.0, 60.0, 45.0, 10.0)                 # DIP = a + b / (1 + exp(-(PIP - c)/d))
PP_R = None                                   # set below
PP_X = np.array([1.0, -2.0, 0.5])


def rodrigues(n, angle):
    n = np.asarray(n, float) / np.linalg.norm(n)
    k = np.array([[0, -n[2], n[1]], [n[2], 0, -n[0]], [-n[1], n[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


PP_R = rodrigues([1.0, 0.3, -0.2], 0.4)


def pip_angle(n):
    """PIP angle samples: a small extension at the start (0 -> -4 deg), then 95 deg of flexion."""
    k = 12
    start = -4.0 * np.sin(0.5 * np.pi * np.arange(k) / (k - 1))
    ramp = np.linspace(-4.0, 95.0, n - k + 1)[1:]
    return np.concatenate([start, ramp])


def sigmoid(x, a, b, c, d):
    return a + b / (1.0 + np.exp(-(x - c) / d))


def force_of(pip):
    return 0.5 + 0.0015 * pip ** 2            # N: 2 N at 31.62 deg, 5 N at 54.77, 10 N at 79.58


def make_run(folder: Path, n=300, nan_row=None, drop=(), plate_late=False):
    folder.mkdir(parents=True, exist_ok=True)
    pip = pip_angle(n)
    dip = sigmoid(pip, *SIG)
    cols = {"t_s": np.linspace(0.0, 1.0, n)}
    rows = {k: [] for k in ("pp", "mp", "dp", "vp_pip")}
    for tp, td in zip(np.radians(pip), np.radians(dip)):
        S = rodrigues(N_PIP, tp)                                     # MP rel. PP
        R_mp_rel = S
        x_mp_rel = S @ (np.array([39.1, -0.3, 0.0]) - A_PIP) + A_PIP + PITCH * tp * N_PIP
        D = rodrigues(N_DIP, td)                                     # DP rel. MP
        R_dp_rel = D
        x_dp_rel = D @ (np.array([26.6, -0.2, 0.0]) - B_DIP) + B_DIP
        poses = {"pp": (PP_R, PP_X),
                 "mp": (PP_R @ R_mp_rel, PP_R @ x_mp_rel + PP_X)}
        poses["dp"] = (poses["mp"][0] @ R_dp_rel, poses["mp"][0] @ x_dp_rel + poses["mp"][1])
        poses["vp_pip"] = (poses["mp"][0], poses["mp"][0] @ np.array([1.5786, -4.7179, 0.0]) + poses["mp"][1])
        for b, (R, x) in poses.items():
            rows[b].append((x, matrix_to_quat(R)))
    for b, r in rows.items():
        x = np.array([a for a, _ in r])
        q = np.array([q for _, q in r])
        for i, c in enumerate("xyz"):
            cols[f"{b}_{c}_mm"] = x[:, i]
        for i, c in enumerate("wxyz"):
            cols[f"{b}_q{c}"] = q[:, i]
    cols.update({
        "pip_flexion_deg": pip, "dip_flexion_deg": dip,
        "excursion_pip_mm": R_PIP * np.radians(pip),
        "excursion_dip_mm": 2.0 * R_DIP * np.sin(0.5 * np.radians(dip)),
        "excursion_mm": R_PIP * np.radians(pip) + 2.0 * R_DIP * np.sin(0.5 * np.radians(dip)),
        "fdp_force_N": force_of(pip),
        "vp_pip_angle_deg": 0.9 * pip,
        # plate on the head (force > 0, gap = -depth) until PIP 20 deg, then lifting off
        "vp_pip_force_N": np.where(pip <= 20.0, 0.3, 0.0),
        "vp_pip_gap_mm": np.where(pip <= 20.0, -0.01, 0.02 * (pip - 20.0)),
        "pip_check_rein_ulnar_force_N": 0.01 * np.maximum(-pip, 0.0),
        "pip_check_rein_radial_force_N": 0.02 * np.maximum(-pip, 0.0),
    })
    if plate_late:      # off the head (gap 0.1 mm) until PIP 80 deg, then pinched
        cols["vp_pip_force_N"] = np.where(pip >= 80.0, 0.5, 0.0)
        cols["vp_pip_gap_mm"] = np.where(pip >= 80.0, -0.01, 0.1)
    if nan_row is not None:
        for c in ("pip_flexion_deg", "excursion_pip_mm", "mp_qx"):
            cols[c][nan_row] = np.nan
    for c in drop:
        cols.pop(c)
    names = list(cols)
    with open(folder / "timeseries.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for i in range(n):
            w.writerow([repr(float(cols[c][i])) for c in names])
    return folder


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    return make_run(tmp_path_factory.mktemp("synthetic_run"))


def ctx_for(run, out, sets=()):
    return Context(PARAMS, out, sets=sets, from_dir=run)


def summary(out):
    return json.loads((Path(out) / "summary.json").read_text())


# ------------------------------------------------------------------ helpers
def test_monotone_part_starts_at_last_minimum_and_is_strictly_increasing():
    x = np.array([0.0, -1.0, -3.0, -3.0, -2.0, 1.0, 0.5, 2.0, 2.0, 4.0])
    idx = an.monotone_part(x)
    assert idx[0] == 3
    assert list(idx) == [3, 4, 5, 7, 9]
    assert np.all(np.diff(x[idx]) > 0)


# ------------------------------------------------------------------ P2 fha
def test_fha_recovers_axis_direction_point_and_pitch(run_dir, tmp_path, capsys):
    out = tmp_path / "fha"
    assert an.fha_protocol(ctx_for(run_dir, out)) == 0
    s = summary(out)
    near = A_PIP - (A_PIP @ N_PIP) * N_PIP
    for kind in ("raw", "smoothed"):
        p = s["pip"][kind]
        np.testing.assert_allclose(p["mean_axis_direction"], N_PIP, atol=1e-5)
        assert p["max_angle_to_initial_axis_deg"] < 0.01
    raw = s["pip"]["raw"]
    np.testing.assert_allclose(raw["mean_axis_point_mm"], near, atol=2e-3)
    # the axis crosses z = 0 at A + s N with s = -A_z / N_z
    z0 = A_PIP - A_PIP[2] / N_PIP[2] * N_PIP
    np.testing.assert_allclose(raw["mean_sagittal_axis_point_mm"][:2], z0[:2], atol=2e-3)
    assert raw["mean_rotation_per_step_deg"] == pytest.approx(1.0, abs=1e-6)
    # grid -4 .. 95 deg: 99 one-degree steps, translation = pitch * total angle
    assert raw["steps"] == 99
    assert raw["total_translation_along_axis_mm"] == pytest.approx(PITCH * math.radians(99.0), rel=1e-3)
    # DIP: DP relative to MP, in the MP frame
    d = s["dip"]["raw"]
    np.testing.assert_allclose(d["mean_axis_direction"], N_DIP, atol=1e-5)
    np.testing.assert_allclose(d["mean_axis_point_mm"], B_DIP - (B_DIP @ N_DIP) * N_DIP, atol=2e-3)
    assert len(s["pip"]["smoothing"]["r2_quat_wxyz"]) == 4
    for f in ("fha_pip_raw.csv", "fha_pip_smoothed.csv", "fha_pip_axis_3d.png", "fha_dip_angle_to_initial.png"):
        assert (out / f).stat().st_size > 0
    assert "max angle to initial axis" in capsys.readouterr().out


def test_fha_angle_to_initial_axis_follows_a_turning_axis(tmp_path):
    """The axis direction tilts by a known amount over the motion: the reported angle does too."""
    f = np.linspace(0.0, 60.0, 121)
    tilt = np.radians(0.2 * f)                    # axis tilts 0.2 deg per deg of flexion about x
    R = np.eye(3)
    quats, pos = [], []
    prev = 0.0
    for a, t in zip(np.radians(f), tilt):
        n = np.array([0.0, math.sin(t), -math.cos(t)])
        R = rodrigues(n, a - prev) @ R
        prev = a
        quats.append(matrix_to_quat(R))
        pos.append(np.zeros(3))
    from finger_sim.analysis import fha
    grid, qg, pg = fha.sample_at_flexion_steps(f, np.array(quats), np.array(pos), 1.0)
    t = an._axes_table(grid, qg, pg)
    # axis at mid-step k ~ tilt 0.2 * (k + 0.5) deg; angle to the first one grows linearly
    np.testing.assert_allclose(t["angle_to_initial_axis_deg"][-1], 0.2 * (59.5 - 0.5), atol=0.05)


# ------------------------------------------------------------------ P3 moment-arms
def test_moment_arms_recover_known_radius(run_dir, tmp_path):
    out = tmp_path / "ma"
    assert an.moment_arms_protocol(ctx_for(run_dir, out)) == 0
    s = summary(out)
    p = s["pip"]
    r0 = p["linear_ranges"][0]
    assert r0["used_deg"] == [0.0, 90.0]
    # the excursion is exactly R theta: the fits recover R to rounding
    assert r0["moment_arm_mm_per_rad"] == pytest.approx(R_PIP, rel=1e-9)
    assert r0["r2"] == pytest.approx(1.0, abs=1e-9)
    assert p["polyfits"]["order_1"]["r2"] == pytest.approx(1.0, abs=1e-9)
    assert p["moment_arm_at_deg_mm_per_rad"]["45"] == pytest.approx(R_PIP, rel=1e-9)
    assert p["analytic_models"]["l1_l2_radius_mm"] == pytest.approx(R_PIP, rel=1e-9)
    # Armstrong & Chaffin PIP FDP, thickness 15.8: (0.1034 + 0.004211*15.8 - 0.0162 - 0.03043 + 0.03679) mm/deg
    ac = (0.1034 + 0.004211 * 15.8 - 0.0162 - 0.03043 + 0.03679) * 180 / math.pi
    assert p["analytic_models"]["armstrong_chaffin"]["moment_arm_mm_per_rad"] == pytest.approx(ac, rel=1e-9)
    # DIP: exc = 2 R sin(theta/2): instantaneous moment arm R cos(theta/2)
    d = s["dip"]
    for a in ("15", "30", "45", "60"):
        assert d["moment_arm_at_deg_mm_per_rad"][a] == pytest.approx(R_DIP * math.cos(math.radians(float(a)) / 2),
                                                                     rel=0.01)
    # the requested [0, 60] deg is clipped to the data (DIP starts above 0 deg here)
    lo = float(sigmoid(-4.0, *SIG))
    assert d["linear_ranges"][0]["used_deg"][0] == pytest.approx(lo, abs=1e-9)
    assert d["linear_ranges"][0]["used_deg"][1] == 60.0
    rows = list(csv.DictReader(open(out / "moment_arm_pip.csv")))
    assert float(rows[len(rows) // 2]["moment_arm_numeric_mm_per_rad"]) == pytest.approx(R_PIP, rel=1e-3)
    assert (out / "moment_arm_pip_excursion.png").stat().st_size > 0


def test_moment_arm_ranges_option_and_nan_rows(tmp_path):
    run = make_run(tmp_path / "run", nan_row=150)
    out = tmp_path / "ma"
    assert an.moment_arms_protocol(ctx_for(run, out, ["protocols.moment-arms.pip_ranges=[[10, 40], [200, 300]]"])) == 0
    p = summary(out)["pip"]
    assert p["linear_ranges"][0]["used_deg"] == [10.0, 40.0]
    assert p["linear_ranges"][0]["moment_arm_mm_per_rad"] == pytest.approx(R_PIP, rel=1e-9)
    assert p["linear_ranges"][1]["used_deg"] is None and p["linear_ranges"][1]["moment_arm_mm_per_rad"] is None


# ------------------------------------------------------------------ P4 coordination
def test_coordination_recovers_sigmoid_and_its_peak(run_dir, tmp_path):
    out = tmp_path / "co"
    assert an.coordination_protocol(ctx_for(run_dir, out)) == 0
    s = summary(out)["sigmoid"]
    a, b, c, d = SIG
    assert s["r2"] > 0.99999
    assert s["c_deg"] == pytest.approx(c, abs=1e-3)
    assert s["d_deg"] == pytest.approx(d, abs=1e-3)
    assert s["peak_slope_deg_per_deg"] == pytest.approx(b / (4 * d), rel=1e-4)
    assert s["pip_at_peak_slope_deg"] == pytest.approx(c, abs=1e-3)
    assert s["peak_inside_data"] is True


def test_coordination_linear_fit_over_a_range(tmp_path):
    run = make_run(tmp_path / "run")
    out = tmp_path / "co"
    assert an.coordination_protocol(ctx_for(run, out, ["protocols.coordination.range=[40, 50]"])) == 0
    lin = summary(out)["linear"]
    assert lin["range_deg"] == [40.0, 50.0]
    x = pip_angle(300)
    x = x[(x >= 40) & (x <= 50)]
    slope = np.polyfit(x, sigmoid(x, *SIG), 1)[0]
    assert lin["slope_deg_per_deg"] == pytest.approx(slope, rel=1e-9)
    assert 1.40 < lin["slope_deg_per_deg"] < 1.5        # near the sigmoid's peak slope 1.5


# ------------------------------------------------------------------ P5 force-angle
def test_force_angle_inverse(run_dir, tmp_path):
    out = tmp_path / "fa"
    assert an.force_angle_protocol(ctx_for(run_dir, out)) == 0
    s = summary(out)
    rows = {r["fdp_force_N"]: r for r in s["angles_at_force"]}
    for F in (2.0, 5.0, 10.0, 13.2):             # 13.2 N at 92.0 deg (the run ends at 95 deg, 14.04 N)
        pip = math.sqrt((F - 0.5) / 0.0015)
        assert rows[F]["reached"] is True
        assert rows[F]["pip_flexion_deg"] == pytest.approx(pip, abs=0.05)
        assert rows[F]["dip_flexion_deg"] == pytest.approx(sigmoid(pip, *SIG), abs=0.1)
    h = s["force_to_hold"]["pip"]
    assert h["at_30_deg_N"] == pytest.approx(force_of(30.0), abs=0.01)
    assert h["at_90_deg_N"] == pytest.approx(force_of(90.0), abs=0.01)


def test_force_angle_custom_forces(run_dir, tmp_path):
    out = tmp_path / "fa"
    assert an.force_angle_protocol(ctx_for(run_dir, out, ["protocols.force-angle.forces=[1.0, 20]"])) == 0
    rows = summary(out)["angles_at_force"]
    assert rows[0]["pip_flexion_deg"] == pytest.approx(math.sqrt(0.5 / 0.0015), abs=0.05)
    assert rows[1]["reached"] is False and rows[1]["pip_flexion_deg"] is None


# ------------------------------------------------------------------ P9 palmar-plate
def test_palmar_plate_contact_loss_and_forces(run_dir, tmp_path):
    out = tmp_path / "pl"
    assert an.palmar_plate_protocol(ctx_for(run_dir, out)) == 0
    s = summary(out)
    pip = pip_angle(300)
    first_off = pip[np.argmax(pip > 20.0)]
    assert s["contact_lost_pip_deg"] == pytest.approx(first_off, abs=1e-9)
    assert s["last_contact_pip_deg"] <= 20.0 < s["contact_lost_pip_deg"]
    assert s["contact_regained_later"] is False
    assert s["in_contact_at_start"] is True and s["first_contact_pip_deg"] == pytest.approx(pip[0], abs=1e-12)
    assert s["acl_replacement_force_total_N"] == pytest.approx(0.2)
    assert s["vp_pip_angle_slope_deg_per_deg"] == pytest.approx(0.9, rel=1e-9)
    assert s["vp_pip_angle_at_pip_60_deg"] == pytest.approx(54.0, abs=1e-6)
    assert s["check_rein_total_force_max_N"] == pytest.approx(0.03 * 4.0, rel=1e-6)   # at PIP -4 deg
    t = list(csv.DictReader(open(out / "palmar_plate.csv")))
    assert float(t[-1]["fdp_tension_N"]) == pytest.approx(force_of(95.0), rel=1e-9)


def test_palmar_plate_that_never_rode_on_the_head_says_so(tmp_path):
    """No loss is reported for a plate off the head from the start; the summary says it
    was not in contact then and gives the first contact (PIP 80 deg, the pinch)."""
    run = make_run(tmp_path / "late", plate_late=True)
    out = tmp_path / "pl"
    assert an.palmar_plate_protocol(ctx_for(run, out)) == 0
    s = summary(out)
    pip = pip_angle(300)
    assert s["in_contact_at_start"] is False and s["contact_lost_pip_deg"] is None
    assert s["first_contact_pip_deg"] == pytest.approx(pip[np.argmax(pip >= 80.0)], abs=1e-12)


def test_contact_lost_is_none_without_loss():
    pip = np.linspace(0, 50, 20)
    lost, last, k = an.contact_lost(pip, np.ones(20), -0.01 * np.ones(20))
    assert math.isnan(lost) and k == -1
    # a zero-force sample with zero gap (touching) is not a loss
    f = np.array([0.2, 0.0, 0.2, 0.0])
    g = np.array([-0.01, 0.0, -0.01, 0.05])
    assert an.contact_lost(np.arange(4.0), f, g)[2] == 3


# ------------------------------------------------------------------ errors
def test_missing_folder_and_column_are_spec_errors(tmp_path):
    with pytest.raises(SpecError, match="no timeseries.csv"):
        an.coordination_protocol(ctx_for(tmp_path / "nothing", tmp_path / "o1"))
    run = make_run(tmp_path / "run", n=40, drop=("dip_flexion_deg",))
    with pytest.raises(SpecError) as e:
        an.coordination_protocol(ctx_for(run, tmp_path / "o2"))
    assert "dip_flexion_deg" in str(e.value) and str(run) in str(e.value)
    run2 = make_run(tmp_path / "run2", n=40, drop=("mp_qx",))
    with pytest.raises(SpecError, match="mp_qx"):
        an.fha_protocol(ctx_for(run2, tmp_path / "o3"))


# ------------------------------------------------------------------ P11 critical-angle-2d
def test_critical_angle_hand_cases():
    C = np.array([0.0, 0.0])
    # O dorsal, I distal: angle OCI = 90; flexion (clockwise) brings I to (0, -1), opposite O
    O, I0 = np.array([0.0, 1.0]), np.array([1.0, 0.0])
    assert an.critical_angle(C, O, I0) == pytest.approx(90.0)
    assert an.fibre_length(90.0, C, O, I0) == pytest.approx(2.0)
    assert an.fibre_length(0.0, C, O, I0) == pytest.approx(math.sqrt(2.0))
    assert an.critical_angles(C, O, I0)["theta_min_length_deg"] == pytest.approx(-90.0)
    # O proximal at 2 mm, I 30 deg palmar of the long axis: angle OCI = 150, flexion closes it:
    # the maximum length is in extension at -(180 - 150) = -30 deg, the minimum at 150 deg
    O, I0 = np.array([-2.0, 0.0]), np.array([math.cos(math.radians(-30)), math.sin(math.radians(-30))])
    info = an.critical_angles(C, O, I0)
    assert info["angle_OCI_deg"] == pytest.approx(150.0)
    assert info["lengthens_in_flexion"] is False
    assert an.critical_angle(C, O, I0) == pytest.approx(-30.0)
    assert info["theta_min_length_deg"] == pytest.approx(150.0)
    assert an.fibre_length(-30.0, C, O, I0) == pytest.approx(3.0)
    assert an.fibre_length(150.0, C, O, I0) == pytest.approx(1.0)


@pytest.mark.parametrize("seed", range(5))
def test_critical_angle_is_the_length_maximum(seed):
    rng = np.random.default_rng(seed)
    C, O, I0 = rng.normal(size=2), rng.normal(size=2) * 3, rng.normal(size=2) * 3
    th = an.critical_angle(C, O, I0)
    info = an.critical_angles(C, O, I0)
    # 180 - angle(OCI) in magnitude, positive iff the fibre lengthens with flexion
    assert abs(th) == pytest.approx(180.0 - info["angle_OCI_deg"], abs=1e-9)
    assert (th > 0) == info["lengthens_in_flexion"]
    grid = np.arange(-180.0, 180.0, 0.01)
    L = an.fibre_length(grid, C, O, I0)
    assert grid[np.argmax(L)] == pytest.approx(th, abs=0.011)
    assert an.fibre_length(th, C, O, I0) == pytest.approx(np.linalg.norm(O - C) + np.linalg.norm(I0 - C))
    # moment arm = dL/dtheta (mm/rad): zero at theta_crit, sign change across it
    h = 1e-4
    for t in (th - 20.0, 10.0, th + 33.0):
        num = (an.fibre_length(t + h, C, O, I0) - an.fibre_length(t - h, C, O, I0)) / math.radians(2 * h)
        assert an.fibre_moment_arm(t, C, O, I0) == pytest.approx(num, rel=1e-5, abs=1e-7)
    assert abs(an.fibre_moment_arm(th, C, O, I0)) < 1e-9
    assert an.fibre_moment_arm(th - 1.0, C, O, I0) > 0 > an.fibre_moment_arm(th + 1.0, C, O, I0)


def test_critical_angle_protocol_uses_the_landmarks(tmp_path):
    out = tmp_path / "ca"
    assert an.critical_angle_2d_protocol(Context(PARAMS, out)) == 0
    s = summary(out)
    asm = yaml.safe_load((ROOT / "meshes" / "assembly.yaml").read_text())["bodies"]
    lm = {b: yaml.safe_load((ROOT / "meshes" / e["landmarks"]).read_text())["landmarks"] for b, e in asm.items()}

    def w(b, n):
        return np.array(asm[b]["position"][:2]) + np.array(lm[b][n][:2])
    for j, (prox, dist) in (("pip", ("pp", "mp")), ("dip", ("mp", "dp"))):
        C = w(prox, f"{j}_condyle_center_ulnar")
        for seg in ("dorsal", "central", "palmar"):
            a, b = w(prox, f"pcl_origin_{seg}_ulnar") - C, w(dist, f"pcl_insertion_{seg}_ulnar") - C
            oci = math.degrees(math.acos(a @ b / np.linalg.norm(a) / np.linalg.norm(b)))
            got = s["joints"][j]["ulnar"][seg]
            assert got["angle_OCI_deg"] == pytest.approx(oci, abs=1e-6)
            assert abs(got["theta_crit_deg"]) == pytest.approx(180.0 - oci, abs=1e-6)
            assert got["numeric_check_error_deg"] < 0.01
    assert s["joints"]["pip"]["ulnar"]["dorsal"]["lengthens_in_flexion"] is True
    assert (out / "critical_angle_pip_ulnar.png").stat().st_size > 0


def test_turning_point_is_the_first_maximum_the_length_then_falls_from():
    """P7's PCL central turning point: the first local maximum that the length then falls
    below by the drop (mm) before rising above it again; micrometre wobbles before it and a
    later lower bump do not count; a length that only grows has none."""
    from finger_sim.protocols.experiments import turning_point
    ang = np.linspace(30.0, 100.0, 71)
    # lengthens to a peak at 45 deg, shortens by 0.2 mm to 70, then lengthens past it again
    L = 7.0 + 0.1 * np.exp(-((ang - 45.0) / 8.0) ** 2) - 0.2 * np.exp(-((ang - 70.0) / 6.0) ** 2) \
        + 0.004 * (ang > 85.0) * (ang - 85.0)
    L += 2e-3 * np.sin(ang * 3.0) * (ang < 40.0)          # um wobbles before the peak
    k = turning_point(L, 0.05)
    assert ang[k] == pytest.approx(45.0, abs=1.0)
    # the wobbles alone (drop 2e-3 < 0.05) and a monotone length give none
    assert turning_point(7.0 + 2e-3 * np.sin(ang * 3.0), 0.05) is None
    assert turning_point(np.linspace(7.0, 7.3, 20), 0.05) is None
