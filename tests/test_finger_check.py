"""finger.check: a finger parameter file's own fields are checked before the scene is built,
every problem at once, each named where the user wrote it (file:line, --set or overlay)."""
import shutil
from pathlib import Path

import pytest

from finger_sim.cli import main
from finger_sim.finger.builder import load_params
from finger_sim.spec import SpecError

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture()
def params(tmp_path):
    """A copy of the default params beside its estimates, the meshes named absolutely."""
    text = (ROOT / "params/finger.yaml").read_text()
    lines = text.splitlines()
    [k] = [i for i, s in enumerate(lines) if s.startswith("meshes:")]
    lines[k] = f"meshes: {ROOT / 'meshes'}"
    p = tmp_path / "finger.yaml"
    p.write_text("\n".join(lines) + "\n")
    shutil.copy(ROOT / "params/estimated_ligaments.yaml", tmp_path)
    return p


def problems(path, overlays=(), sets=()):
    with pytest.raises(SpecError) as exc:
        load_params(path, overlays, sets)
    return exc.value.problems


def line_of(path, start):
    return next(i for i, s in enumerate(path.read_text().splitlines(), 1) if s.startswith(start))


def test_the_default_params_pass(params):
    assert load_params(params)["pose"] == {"pip": 30.1, "dip": 13.8}


def test_every_bad_field_is_listed_at_its_line(params):
    text = params.read_text()
    for a, b in (("bone: 1.9", "bone: abc"), ("mass_scale: 100", "mass_scale: -3"),
                 ("pose: {pip: 30.1, dip: 13.8}", "pose: {pip: 300, dip: abc}"),
                 ("{ulnar: {k: 306,", "{ulnar: {k: -306,"), ("orl: {ulnar:", "orl: {ulner:")):
        assert a in text
        text = text.replace(a, b, 1)
    params.write_text(text)
    got = problems(params)
    f = str(params)
    assert got == [
        f"{f}:{line_of(params, '  bone:')}: density.bone: found 'abc'; expected a number > 0",
        f"{f}:{line_of(params, 'mass_scale:')}: mass_scale: found -3; expected a number > 0",
        f"{f}:{line_of(params, 'pose:')}: pose.pip: found 300; expected a number between -90 and 180",
        f"{f}:{line_of(params, 'pose:')}: pose.dip: found 'abc'; expected a number between -90 and 180",
        f"{f}:{line_of(params, 'orl:')}: orl.ulner: unknown key; expected one of ['radial', 'ulnar']",
        f"{f}:{line_of(params, '    pcl_dorsal:')}: ligaments.pip.pcl_dorsal.ulnar.k: found -306; expected a number > 0",
    ]


def test_edits_are_named_as_given(params, tmp_path):
    over = tmp_path / "over.yaml"
    over.write_text("contact:\n  exponent: 0\nrest_lengths: {mode: hinge}\n")
    got = problems(params, [over], ["meshes=my_scans", "ligaments.pip.pcl_central.ulnar=off"])
    assert got[0].startswith("--set meshes=my_scans: meshes: found 'my_scans', but ")
    assert f"{tmp_path / 'my_scans'} does not exist; expected a mesh folder" in got[0]
    assert got[1] == f"{over}:3: rest_lengths.mode: found 'hinge'; expected extended, rest_pose or range"
    assert got[2] == f"{over}:2: contact.exponent: found 0; expected a number > 0"
    assert got[3].startswith("--set ligaments.pip.pcl_central.ulnar=off: ligaments.pip.pcl_central.ulnar: "
                             "found False; expected a mapping of")


def test_a_bad_estimate_is_named_in_the_estimates_file(params):
    est = params.parent / "estimated_ligaments.yaml"
    est.write_text(est.read_text().replace("eps_star: 0.2222045", "eps_star: -0.2", 1))
    [p] = problems(params)
    assert p == (f"{est}:{line_of(est, '        eps_star: -0.2')}: ligaments.pip.pcl_dorsal.ulnar.eps_star: "
                 "found -0.2; expected a number > 0")


def test_the_cli_reports_them_as_invalid_input(params, capsys):
    code = main(["run", str(params), "--set", "density=heavy", "--set", "meshes=../nowhere", "--out",
                 str(params.parent / "out")])
    err = capsys.readouterr().err
    assert code == 2 and "invalid input (2 problem(s))" in err
    assert "--set density=heavy: density: found 'heavy'; expected a mapping of bone, plate, slider" in err


def test_protocol_settings_are_checked_against_what_each_protocol_reads(params):
    from finger_sim.finger.check import PROTOCOL_OPTIONS
    from finger_sim.protocols import _registry
    assert set(PROTOCOL_OPTIONS) == set(_registry())      # every protocol, no other
    got = problems(params, sets=["protocols.estimate-ligaments.max_itr=0", "protocols.flexon.rate=2",
                                 "protocols.flexion.rate=2"])
    assert got[0].startswith("--set protocols.flexon.rate=2: protocols.flexon: unknown key; expected one of [")
    assert got[1].startswith("--set protocols.estimate-ligaments.max_itr=0: protocols.estimate-ligaments.max_itr: "
                             "unknown key; expected one of ['hold_s', 'max_iter', ")
    assert len(got) == 2


def test_hinge_drive_plate_force_and_welds(params):
    got = problems(params, sets=["hinge.stifness=1", "drive.ramp.rate=0", "plate_force=-1",
                                 "welds.pip.angle=abc", "holds.pip.angle=30", "drive.type=pull"])
    assert got == [
        "--set hinge.stifness=1: hinge.stifness: unknown key; expected one of "
        "['damping', 'rotational_damping', 'rotational_stiffness', 'stiffness']",
        "--set plate_force=-1: plate_force: found -1; expected a number >= 0",
        "--set welds.pip.angle=abc: welds.pip.angle: found 'abc'; expected a number between -90 and 180",
        "--set holds.pip.angle=30: holds.pip: the joint is also welded; expected a weld or a hold, not both",
        "--set drive.type=pull: drive.type: found 'pull'; expected displacement or force",
        "--set drive.ramp.rate=0: drive.ramp.rate: found 0; expected a number > 0",
    ]


def test_nulls_the_builder_has_no_default_for_and_malformed_pairs(params):
    got = problems(params, sets=["mass_scale=null", "density.bone=null", "contact.pairs=[knee]",
                                 "ligaments.pip.pcl_dorsal.ulnar.k=0"])
    assert got == [
        "--set density.bone=null: density.bone: found None; expected a number > 0",
        "--set mass_scale=null: mass_scale: found None; expected a number > 0",
        "--set contact.pairs=[knee]: contact.pairs: found ['knee']; expected a mapping of dip, pip, vp_dip, vp_pip",
        "--set ligaments.pip.pcl_dorsal.ulnar.k=0: ligaments.pip.pcl_dorsal.ulnar.k: found 0; expected a number > 0",
    ]
    assert problems(params, sets=["density=null", "contact=null", "ligaments=null"]) == [
        "--set density=null: density: found None; expected a mapping of bone, plate, slider",
        "--set contact=null: contact: found None; expected a mapping",
        "--set ligaments=null: ligaments: found None; expected a mapping of dip, pip"]
    # where the builder reads null as "none given", null passes
    assert load_params(params, sets=["pose=null", "hinge=null", "welds=null", "orl.ulnar=null"])["pose"] is None


def test_a_missing_estimates_file_is_a_warning(params):
    (params.parent / "estimated_ligaments.yaml").unlink()
    with pytest.warns(UserWarning, match=r"estimates: .*estimated_ligaments.yaml not found; the ligaments "
                                         r"take the rest_lengths mode's eps\* and rest lengths"):
        p = load_params(params)
    assert "eps_star" in p["ligaments"]["pip"]["pcl_central"]["ulnar"]       # the table's


def test_an_integer_too_large_for_a_float_is_a_problem_not_a_crash(params):
    [p] = problems(params, sets=["mass_scale=1" + "0" * 400])
    assert p.startswith("--set mass_scale=1000") and ": mass_scale: found 1000" in p
    assert p.endswith("0; expected a number > 0") and "..." in p       # the value shown shortened
