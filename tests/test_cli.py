"""Command-line manners: help with examples, --version, exit codes without tracebacks
for user errors, -v logging, and the progress bar only on a terminal."""
import json
import os
import pty
import select
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml

from finger_sim import __version__
from finger_sim import cli, runner  # noqa: F401
from finger_sim.cli import main

ROOT = Path(__file__).resolve().parents[1]
SOCKET = ROOT / "examples" / "socket.yaml"

QUICK = {"name": "quick", "integrator": {"dt": 1e-3, "dt_max": 1e-3, "t_end": 0.05, "output_dt": 0.01},
         "bodies": {"ball": {"mesh": {"primitive": "sphere", "radius": 1, "subdivisions": 1}, "mass": 1,
                             "velocity": [1, 0, 0]}}}

BAD = """name: bad
integrator: {dt: -1}
bodies:
  ball:
    mesh: {primitive: sphere, radius: 1}
    density: -2
  bone:
    mesh: {file: missing_bone.stl}
    fixed: true
joints:
  j: {type: weld, parent: ball, child: ball}
contacts:
  - {bodies: [ball, palm]}
"""


def write(tmp_path, scene, name="scene.yaml"):
    p = tmp_path / name
    p.write_text(scene if isinstance(scene, str) else yaml.safe_dump(scene, sort_keys=False))
    return p


def run_cli(*args, stderr=subprocess.PIPE, **kw):
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run([sys.executable, "-m", "finger_sim.cli", *map(str, args)], cwd=str(ROOT), env=env,
                          stdout=subprocess.PIPE, stderr=stderr, timeout=120, **kw)


@pytest.mark.parametrize("command", ["run", "validate", "make-geometry", "show-geometry"])
def test_help_of_every_subcommand_shows_an_example(command, capsys):
    with pytest.raises(SystemExit) as ei:
        main([command, "--help"])
    assert ei.value.code == 0
    out = capsys.readouterr().out
    assert "example:" in out and f"finger-sim {command} " in out
    assert "-v, --verbose" in out


def test_top_level_help_lists_commands_and_examples(capsys):
    with pytest.raises(SystemExit) as ei:
        main(["--help"])
    assert ei.value.code == 0
    out = capsys.readouterr().out
    for c in ("run", "validate", "make-geometry", "show-geometry", "examples:", "exit codes"):
        assert c in out


def test_version(capsys):
    with pytest.raises(SystemExit) as ei:
        main(["--version"])
    assert ei.value.code == 0
    assert capsys.readouterr().out.strip() == f"finger-sim {__version__}"


def test_validate_good_file(capsys):
    assert main(["validate", str(SOCKET)]) == 0
    assert "valid" in capsys.readouterr().out


def test_validate_checks_a_finger_file_as_the_scene_it_builds(tmp_path, capsys):
    root = Path(__file__).resolve().parents[1]
    assert main(["validate", str(root / "params" / "finger.yaml")]) == 0
    assert "valid (6 bodies" in capsys.readouterr().out
    bad = root / "params" / "finger.yaml"
    f = tmp_path / "cut.yaml"    # a finger file with a typo: its own key is named
    f.write_text(bad.read_text().replace("plate_force:", "plate_forse:").replace("../meshes", str(root / "meshes")))
    assert main(["validate", str(f)]) == 2
    line = next(i for i, s in enumerate(f.read_text().splitlines(), 1) if s.startswith("plate_forse:"))
    assert f"{f}:{line}: plate_forse: unknown key; expected one of [" in capsys.readouterr().err


def test_validate_checks_a_sweep_file_with_its_variants(tmp_path, capsys):
    assert main(["validate", str(ROOT / "examples" / "orl_sweep.yaml")]) == 0
    assert "orl_sweep.yaml: valid sweep (6 variants of " in capsys.readouterr().out
    f = tmp_path / "bad_sweep.yaml"
    f.write_text(f"base: {ROOT / 'params' / 'finger.yaml'}\nvariants:\n  cut_a: {{set: [contact.stiffnes=2]}}\n")
    assert main(["validate", str(f)]) == 2
    err = capsys.readouterr().err
    assert "cut_a" in err and "contact.stiffnes" in err, err
    # a sweep over a plain scene: the scene is checked too
    bad = tmp_path / "bad_scene.yaml"
    bad.write_text(SOCKET.read_text().replace("density: 1.9", "density: abc"))
    assert "density: abc" in bad.read_text()
    g = tmp_path / "scene_sweep.yaml"
    g.write_text(f"base: {bad.name}\nvariants:\n  a: {{t_end: 0.01}}\n")
    assert main(["validate", str(g)]) == 2
    assert "bodies.ball.density" in capsys.readouterr().err


def test_make_geometry_needs_an_output_folder(capsys):
    # no default: the shipped meshes/ is only replaced when asked for
    with pytest.raises(SystemExit) as ei:
        main(["make-geometry"])
    assert ei.value.code == 2 and "--out" in capsys.readouterr().err


def test_validate_lists_every_problem_without_traceback(tmp_path, capsys):
    p = write(tmp_path, BAD)
    assert main(["validate", str(p)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    for line, field in [(2, "integrator.dt"), (6, "bodies.ball.density"), (8, "bodies.bone.mesh.file"),
                        (11, "joints.j.child"), (13, "contacts[0].bodies[1]")]:
        assert f"{p}:{line}: {field}: " in err, (field, err)
    assert "5 problem(s)" in err


def test_validate_several_files(tmp_path, capsys):
    p = write(tmp_path, BAD)
    assert main(["validate", str(SOCKET), str(p)]) == 2
    cap = capsys.readouterr()
    assert f"{SOCKET}: valid" in cap.out and f"{p}:6: bodies.ball.density" in cap.err


@pytest.mark.parametrize("content", [None, "bodies: [1, 2\n", "bodies:\n\t- x\n", ""])
def test_validate_unusable_files(tmp_path, capsys, content):
    p = tmp_path / "s.yaml"
    if content is not None:
        p.write_text(content)
    assert main(["validate", str(p)]) == 2
    err = capsys.readouterr().err
    assert str(p) in err and "Traceback" not in err


def test_validate_bad_mesh_file(tmp_path, capsys):
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 5], [6, 5, 5], [5, 6, 7.0]])
    trimesh.Trimesh(v, [[0, 1, 2], [3, 4, 5]], process=False).export(tmp_path / "sheet.stl")
    scene = {"bodies": {"bone": {"mesh": {"file": "sheet.stl"}, "fixed": True}}}
    p = write(tmp_path, scene)
    assert main(["validate", str(p)]) == 2
    err = capsys.readouterr().err
    assert f"{p}:4: bodies.bone.mesh.file: " in err and "sheet.stl" in err and "watertight" in err


def test_run_validates_first(tmp_path, capsys):
    p = write(tmp_path, BAD)
    out = tmp_path / "out"
    assert main(["run", str(p), "--out", str(out)]) == 2
    assert not out.exists()
    err = capsys.readouterr().err
    assert "invalid input" in err and "Traceback" not in err


def test_run_out_is_a_file(tmp_path, capsys):
    p = write(tmp_path, QUICK)
    blocker = tmp_path / "blocker"
    blocker.write_text("x")
    assert main(["run", str(p), "--out", str(blocker / "sub")]) == 2
    assert "cannot write results" in capsys.readouterr().err


def test_bad_arguments_exit_2(tmp_path, capsys):
    p = write(tmp_path, QUICK)
    for argv in (["run", str(p), "--out", str(tmp_path / "o"), "--t-end", "-1"], ["frobnicate"], ["run", str(p)]):
        with pytest.raises(SystemExit) as ei:
            main(argv)
        assert ei.value.code == 2
    assert "Traceback" not in capsys.readouterr().err


def test_run_quick_scene_writes_results(tmp_path, capsys):
    p = write(tmp_path, QUICK)
    out = tmp_path / "out"
    assert main(["run", str(p), "--out", str(out), "--t-end", "0.03"]) == 0
    assert "finished" in capsys.readouterr().out
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "finished" and info["samples"] == 4 and info["t_reached_s"] == pytest.approx(0.03)
    assert info["inputs"] == [str(p)]
    assert not list(out.glob("*.tmp")) and not list(out.glob(".*.tmp"))


def test_subprocess_user_error_has_no_traceback(tmp_path):
    p = write(tmp_path, BAD)
    r = run_cli("validate", p)
    assert r.returncode == 2
    err = r.stderr.decode()
    assert "Traceback" not in err and f"{p}:6: bodies.ball.density" in err
    r = run_cli("run", tmp_path / "missing.yaml", "--out", tmp_path / "o")
    assert r.returncode == 2 and "Traceback" not in r.stderr.decode() and "not found" in r.stderr.decode()


def test_verbose_logging(tmp_path):
    p = write(tmp_path, QUICK)
    quiet = run_cli("run", p, "--out", tmp_path / "a", "--quiet")
    assert quiet.returncode == 0 and quiet.stderr.decode() == "" and quiet.stdout.decode() == ""
    loud = run_cli("-v", "run", p, "--out", tmp_path / "b", "--quiet")
    err = loud.stderr.decode()
    assert loud.returncode == 0 and "INFO finger_sim: scene" in err and "DEBUG" not in err
    debug = run_cli("run", "-vv", p, "--out", tmp_path / "c", "--quiet")
    assert "DEBUG finger_sim: t = " in debug.stderr.decode()


def test_progress_bar_only_on_a_terminal(monkeypatch):
    monkeypatch.setattr(sys.stderr, "isatty", lambda: False, raising=False)
    assert runner._progress_bar(False, 1.0)[0] is None
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    assert runner._progress_bar(True, 1.0)[0] is None          # --quiet
    update, close = runner._progress_bar(False, 1.0)
    assert callable(update)
    update(0.5, 1.0)
    close()


def _run_on_pty(*args):
    """Run the CLI with stderr on a pseudo-terminal; return (exit code, what the terminal showed)."""
    master, slave = pty.openpty()
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""),
               COLUMNS="100")
    proc = subprocess.Popen([sys.executable, "-m", "finger_sim.cli", *map(str, args)], cwd=str(ROOT), env=env,
                            stdout=subprocess.DEVNULL, stderr=slave, stdin=subprocess.DEVNULL)
    os.close(slave)
    chunks = []
    while True:
        r, _, _ = select.select([master], [], [], 60)
        if not r:
            break
        try:
            data = os.read(master, 4096)
        except OSError:          # EIO: the child closed the terminal
            break
        if not data:
            break
        chunks.append(data)
    os.close(master)
    return proc.wait(timeout=60), b"".join(chunks).decode(errors="replace")


def test_progress_bar_appears_on_a_tty_and_not_with_quiet(tmp_path):
    p = write(tmp_path, QUICK)
    code, shown = _run_on_pty("run", p, "--out", tmp_path / "a")
    assert code == 0 and "/0.050 s" in shown, shown
    code, shown = _run_on_pty("run", p, "--out", tmp_path / "b", "--quiet")
    assert code == 0 and "/0.050 s" not in shown and shown.strip() == "", shown
    # not a terminal (a pipe): no bar either
    r = run_cli("run", p, "--out", tmp_path / "c")
    assert r.returncode == 0 and "/0.050 s" not in r.stderr.decode()


def test_run_reaches_t_end_between_output_samples(tmp_path):
    p = write(tmp_path, QUICK)
    out = tmp_path / "out"
    assert main(["run", str(p), "--out", str(out), "--t-end", "0.034", "--quiet"]) == 0
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "finished" and info["t_reached_s"] == pytest.approx(0.034)
    from finger_sim.io import read_csv
    t = read_csv(out / "timeseries.csv")["t_s"]
    np.testing.assert_allclose(t, [0, 0.01, 0.02, 0.03, 0.034], atol=1e-12)
