"""The mechanostat estimate (estimate-ligaments): its formula, where it reads the lengths, the
overlay it writes and the model loads, and two iterations end to end on the coarse mesh."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from finger_sim.cli import main
from finger_sim.forces.ligament import estimate_parameters
from finger_sim.protocols import estimate

PARAMS = "params/finger.yaml"


def copy_params(to):
    """The default params copied to `to`, its mesh folder named absolutely (a user's params
    elsewhere, on the shipped meshes)."""
    meshes = (Path(PARAMS).parent / "../meshes").resolve()
    text = Path(PARAMS).read_text().replace("\nmeshes: ../meshes\n", f"\nmeshes: {meshes}\n")
    assert str(meshes) in text
    Path(to).write_text(text)


def test_mechanostat_formula_gives_quarter_and_five_quarter_strain():
    l_rest, l_max = 15.0, 16.2
    eps, l0 = estimate_parameters(l_rest, l_max)
    assert (l_rest - l0) / l0 == pytest.approx(eps / 4)
    assert (l_max - l0) / l0 == pytest.approx(5 * eps / 4)


def test_a_ligament_never_longer_than_at_rest_gets_no_estimate_and_a_warning():
    """Lengths along the range all below the rest length (a check rein longest at rest): no
    estimate, a warning naming it; a ligament that lengthens gets the formula's values."""
    names = [("pip_pcl_dorsal_ulnar", ("ligaments", "pip", "pcl_dorsal", "ulnar"), "pip"),
             ("pip_check_rein_ulnar", ("ligaments", "pip", "check_rein", "ulnar"), "pip")]
    along = {"pip_pcl_dorsal_ulnar": np.array([15.0, 15.9, 16.8]),    # longest at the end
             "pip_check_rein_ulnar": np.array([7.9, 7.5, 7.1])}
    est, warn = estimate.estimate_from_lengths(along, names, {"pip_pcl_dorsal_ulnar": 15.6,
                                                              "pip_check_rein_ulnar": 8.0})
    # by hand: eps* = 4 (16.8 - 15.6) / (5 * 15.6 - 16.8) = 4.8 / 61.2, l0 = 4 * 15.6 / (4 + eps*) = 15.3
    assert est["pip_pcl_dorsal_ulnar"] == pytest.approx((15.6, 16.8, 4.8 / 61.2, 15.3), rel=1e-12)
    assert est["pip_check_rein_ulnar"][2:] == (None, None)
    assert len(warn) == 1 and "pip_check_rein_ulnar: never longer than at rest" in warn[0]


def test_lengths_held_at_rest_give_l_rest_and_the_range_gives_l_max():
    """With `rest` (the held settle's lengths) l_rest is taken from it, not from a crossing;
    l_max is the range's longest (parabola vertex at an interior peak)."""
    along = np.array([6.9, 7.05, 7.02, 6.8])            # interior peak between poses 1 and 2
    data = {"pip_pcl_central_ulnar": along}
    names = [("pip_pcl_central_ulnar", ("ligaments", "pip", "pcl_central", "ulnar"), "pip")]
    est, warn = estimate.estimate_from_lengths(data, names, {"pip_pcl_central_ulnar": 7.0})
    lr, lm, e, l0 = est["pip_pcl_central_ulnar"]
    # by hand: vertex 7.05 - (7.02 - 6.9)^2 / (8 (6.9 - 2 * 7.05 + 7.02)) = 7.06;
    # eps* = 4 * 0.06 / (35 - 7.06) = 0.0085898, l0 = 28 / (4 + eps*) = 6.985000
    assert not warn and lr == 7.0 and lm == pytest.approx(7.06, abs=1e-12)
    assert e == pytest.approx(0.24 / 27.94, rel=1e-12) and l0 == pytest.approx(28.0 / (4.0 + 0.24 / 27.94), rel=1e-12)
    assert (lr - l0) / l0 == pytest.approx(e / 4, rel=1e-12)


def test_longest_length_between_samples_is_the_parabola_vertex():
    t = np.linspace(0.0, 1.0, 11)
    q = 7.0 - 3.0 * (t - 0.437) ** 2              # peak 7.0 between samples 4 and 5
    assert estimate.longest(q) == pytest.approx(7.0, abs=1e-12)
    assert estimate.longest(t) == 1.0             # monotonic: the last sample


def test_written_estimates_are_what_the_model_then_loads(tmp_path):
    """write=true puts the estimate overlay where the params' `estimates:` key points, and
    the next load of those params takes its eps* and rest lengths (a --set still wins)."""
    import shutil

    import yaml

    from finger_sim.finger.builder import load_params
    from finger_sim.protocols.common import Context

    params = tmp_path / "finger.yaml"
    copy_params(params)
    with pytest.warns(UserWarning, match="estimated_ligaments.yaml not found"):     # none written yet
        ctx = Context(params, tmp_path / "out")
    assert ctx.params["estimates"] == "estimated_ligaments.yaml"
    target = estimate.estimates_target(ctx, True)
    assert target == tmp_path / "estimated_ligaments.yaml"
    assert estimate.estimates_target(ctx, None) is None
    assert estimate.estimates_target(ctx, str(tmp_path / "x.yaml")) == tmp_path / "x.yaml"
    with pytest.warns(UserWarning, match="estimated_ligaments.yaml not found"):
        before = load_params(params)["ligaments"]["pip"]["pcl_central"]["ulnar"]
    target.write_text(yaml.safe_dump({"ligaments": {"pip": {"pcl_central": {"ulnar": {
        "eps_star": 0.0123, "rest_length": 7.01}}}}}))
    after = load_params(params)["ligaments"]["pip"]["pcl_central"]["ulnar"]
    assert (after["eps_star"], after["rest_length"], after["k"]) == (0.0123, 7.01, before["k"])
    edited = load_params(params, sets=["ligaments.pip.pcl_central.ulnar.eps_star=0.02"])
    assert edited["ligaments"]["pip"]["pcl_central"]["ulnar"]["eps_star"] == 0.02
    assert load_params(params, sets=["estimates=null"])["ligaments"]["pip"]["pcl_central"]["ulnar"] == before


def test_estimate_ligaments_end_to_end_writes_what_the_model_loads(coarse, tmp_path):
    """Two short iterations on the coarse mesh: the table, csv and overlay are written, the
    overlay lands where the params' estimates: key points (write=true) and the model then
    loads it; every row obeys the mechanostat (strain eps*/4 at l_rest); the reference
    column is the table's eps*, not an earlier estimate's."""
    import shutil

    from finger_sim.finger.builder import load_params
    params = tmp_path / "finger.yaml"
    copy_params(params)                         # no estimates file beside it: range mode
    out = tmp_path / "est"
    code = main(["run", str(params), "--protocol", "estimate-ligaments", "--out", str(out),
                 "--set", f"meshes={coarse}", "--set", "protocols.estimate-ligaments.max_iter=1",
                 "--set", "protocols.estimate-ligaments.write=true", "--set", "protocols.estimate-ligaments.steps=2",
                 "--set", "protocols.estimate-ligaments.hold_s=0.06", "-q"])
    assert code == 0
    # every length is read in a settle held at the resting angles or along the range's path
    for it in (0, 1):
        held = sorted(p.name for p in (out / f"iteration_{it}").iterdir())
        assert held == ["pip_0_dip_0", "pip_47.5_dip_35", "pip_95_dip_70", "rest"]
    from finger_sim.io import read_csv
    rest = read_csv(out / "iteration_1" / "rest" / "timeseries.csv")
    assert rest["pip_flexion_deg"][-1] == pytest.approx(30.0, abs=0.01)
    assert rest["dip_flexion_deg"][-1] == pytest.approx(15.0, abs=0.01)
    s = json.loads((out / "summary.json").read_text())
    assert s["iterations"] == 2 and len(s["ligaments"]) == 22
    assert (out / "estimation_eps_star.png").stat().st_size > 0 and (out / "estimation_convergence.png").is_file()
    import csv
    with open(out / "estimation.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 44 and {r["iteration"] for r in rows} == {"0", "1"}
    along = [read_csv(out / "iteration_1" / d / "timeseries.csv") for d in ("pip_0_dip_0", "pip_47.5_dip_35", "pip_95_dip_70")]
    for name, r in s["ligaments"].items():
        # l_rest is the length held at rest, l_max at least the longest the range's settles held
        assert r["l_rest_mm"] == pytest.approx(rest[f"{name}_length_mm"][-1], rel=1e-6), name
        assert r["l_max_mm"] >= max(d[f"{name}_length_mm"][-1] for d in along) * (1 - 1e-6), name
        eps = r["eps_star_pct"] / 100.0
        if r["l_max_mm"] > r["l_rest_mm"]:     # by hand from the two lengths (MODEL.md section 3)
            assert eps == pytest.approx(4 * (r["l_max_mm"] - r["l_rest_mm"]) / (5 * r["l_rest_mm"] - r["l_max_mm"]),
                                        rel=1e-5), name
        assert (r["l_rest_mm"] - r["l0_mm"]) / r["l0_mm"] == pytest.approx(eps / 4, rel=1e-6), name
    assert s["ligaments"]["pip_pcl_dorsal_ulnar"]["reference_pct"] == pytest.approx(36.0)
    written = tmp_path / "estimated_ligaments.yaml"
    assert written.read_text() == (out / "estimated_ligaments.yaml").read_text()
    loaded = load_params(params)["ligaments"]["pip"]["pcl_dorsal"]["ulnar"]
    assert loaded["eps_star"] == pytest.approx(s["ligaments"]["pip_pcl_dorsal_ulnar"]["eps_star_pct"] / 100, rel=1e-5)


def test_shipped_estimates_are_a_fixed_point_of_the_estimation_on_the_default_model(tmp_path):
    """Estimation converges on the default model: one iteration of estimate-ligaments on the
    default mesh, warm-started from params/estimated_ligaments.yaml, measures lengths in seven
    held settles that give back every ligament's eps* and l0 to < 1e-3 relative (tol), or eps*
    to a change of its length l0 eps* below the settles' resolution (0.1 um). The
    shipped file is then the mechanostat's fixed point for this geometry; it fails when the
    model (meshes, attachments, contact, the law) changed and the estimates were not rerun.
    Measured: every length moves by 5-130 nm (the length l0 eps* of the ORL by 133 nm). The
    near-isometric ones (the PCL centrals, the DIP's PCL palmar and ACL dorsal: l_max - l_rest
    10-130 um, so 1e-3 of eps* is 10-130 nm) change eps* by up to 1.4e-3 relative (the PIP PCL
    central: 13-15 nm; 8e-4 on the machine that wrote the file), every other ligament (ranges
    over 0.6 mm) by at most 1.4e-4 (the ORL). About 45 s on one core."""
    from finger_sim.finger.builder import load_params
    out = tmp_path / "fixed_point"
    code = main(["run", PARAMS, "--protocol", "estimate-ligaments", "--out", str(out),
                 "--set", "protocols.estimate-ligaments.start=estimates",
                 "--set", "protocols.estimate-ligaments.max_iter=0", "-q"])
    s = json.loads((out / "summary.json").read_text())
    assert code == 0
    assert s["iterations"] == 1 and len(s["ligaments"]) == 22
    assert s["largest_last_change"] < 1e-3 and s["converged"] is True
    assert (out / "estimation_eps_star.png").is_file() and (out / "estimation_convergence.png").is_file()
    # independently of the protocol's own bookkeeping: its output against the shipped file
    shipped, new = load_params(PARAMS), load_params(PARAMS, sets=[f"estimates={(out / 'estimated_ligaments.yaml').resolve()}"])
    for name, key, _ in estimate.ligament_names(shipped):
        a, b = estimate._entry(shipped, key), estimate._entry(new, key)
        d_eps = abs(b["eps_star"] - a["eps_star"])
        # 1e-3 relative, or a change of the length l0 eps* below what the settles resolve
        assert d_eps < 1e-3 * a["eps_star"] or d_eps * a["rest_length"] < estimate.LENGTH_RESOLUTION_MM, name
        assert b["rest_length"] == pytest.approx(a["rest_length"], rel=1e-3), name
        if a["rest_length"] * a["eps_star"] > 0.3:     # l_max - l_rest > 0.3 mm settles far tighter
            assert b["eps_star"] == pytest.approx(a["eps_star"], rel=3e-4), name
            assert b["rest_length"] == pytest.approx(a["rest_length"], rel=3e-4), name


def test_warm_start_needs_estimates_and_a_known_start(tmp_path, capsys):
    """Errors before any simulation: an empty estimates: key, an estimates file that is not
    there (the builder then falls back to the table, which has no rest lengths), an unknown
    start, a negative max_iter."""
    import shutil
    params = tmp_path / "finger.yaml"
    shutil.copy(PARAMS, params)                 # no estimates file beside it
    base = ["run", str(params), "--protocol", "estimate-ligaments", "--out", str(tmp_path / "o"),
            "--set", f"meshes={(Path(PARAMS).parent / '../meshes').resolve()}", "-q"]
    warm = ["--set", "protocols.estimate-ligaments.start=estimates"]
    assert main(base + warm + ["--set", "estimates=null"]) != 0
    err = capsys.readouterr().err
    assert "protocols.estimate-ligaments.start" in err and "`estimates:` key is empty" in err and str(params) in err
    assert main(base + warm) != 0
    err = capsys.readouterr().err
    assert "rest_length from estimated_ligaments.yaml" in err and "missing for 22" in err
    assert main(base + ["--set", "protocols.estimate-ligaments.start=warm"]) != 0
    assert "expected 'table' or 'estimates', found 'warm'" in capsys.readouterr().err
    assert main(base + ["--set", "protocols.estimate-ligaments.max_iter=-1"]) != 0
    assert "max_iter: expected >= 0, found -1" in capsys.readouterr().err


def test_eps_change_is_relative_unless_the_length_it_moves_is_below_the_settles_resolution():
    """eps_change: |d eps*| / eps* for a ligament with a range (1e-3 of eps* 0.2 is 1e-3); for
    a near-isometric one (eps* 0.16 %, l0 7 mm) a change moving l0 eps* by 14 nm (< 0.1 um)
    is below tol although it is 1.25e-3 relative, and one moving it by 140 nm is not."""
    from finger_sim.protocols.estimate import LENGTH_RESOLUTION_MM, eps_change
    assert eps_change(0.2002, 0.2, 5.0, 1e-3) == pytest.approx(1e-3, rel=1e-9)
    assert eps_change(0.0016 + 2e-6, 0.0016, 7.0, 1e-3) < 1e-3
    assert eps_change(0.0016 + 2e-5, 0.0016, 7.0, 1e-3) > 1e-3
    # the boundary: a change of exactly the resolution in length is exactly tol
    d = LENGTH_RESOLUTION_MM / 7.0
    assert eps_change(0.0016 + d, 0.0016, 7.0, 1e-3) == pytest.approx(1e-3, rel=1e-9)
