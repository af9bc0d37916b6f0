"""force-hold on the coarse mesh: the commanded tension, a welded joint, and a variant that
stops before its first sample."""
from __future__ import annotations

import json

import numpy as np
import pytest

from finger_sim.cli import main
from finger_sim.io import read_csv

PARAMS = "params/finger.yaml"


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
    assert (tmp_path / "force_hold_pip.png").stat().st_size > 0 and (tmp_path / "force_hold_dip.png").is_file()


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