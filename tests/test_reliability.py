"""Reliability: divergence is caught and named, partial results survive crashes and
signals, and runs are deterministic. Cheap scenes only (no contact or tiny meshes)."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

import finger_sim.integrator as integrator_mod
from finger_sim.cli import main
from finger_sim.compile import compile_scene
from finger_sim.io import read_csv
from finger_sim.simulate import Simulation, SimulationDiverged
from finger_sim.spec import validate_scene

ROOT = Path(__file__).resolve().parents[1]
BALL = {"primitive": "sphere", "radius": 1.0, "subdivisions": 1}


def write(tmp_path, scene, name="scene.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(scene, sort_keys=False))
    return p


def impact_scene():
    """A heavy ball launched at 1 m/s into a fixed box: the soft contact lets it sink past 0.05 mm."""
    return {
        "name": "impact",
        "integrator": {"dt": 1e-4, "dt_max": 1e-3, "t_end": 0.05, "output_dt": 1e-4},
        "limits": {"max_penetration": 0.05},
        "bodies": {
            "floor": {"mesh": {"primitive": "box", "extents": [20, 20, 2]}, "fixed": True, "position": [0, 0, -1]},
            "ball": {"mesh": {"primitive": "sphere", "radius": 2, "subdivisions": 2}, "density": 20,
                     "position": [0, 0, 2.2], "velocity": [0, 0, -1000]},
        },
        "contacts": [{"bodies": ["ball", "floor"], "stiffness": 10, "damping": 0, "grid": 24}],
    }


def escape_scene():
    """A free ball drifting at 100 mm/s out of a 10 mm box."""
    return {"name": "escape", "integrator": {"dt": 1e-3, "dt_max": 1e-3, "t_end": 1.0, "output_dt": 0.01},
            "limits": {"box": 10},
            "bodies": {"ball": {"mesh": BALL, "mass": 1, "velocity": [100, 0, 0]}}}


def oscillator_scene(t_end=0.2, output_dt=1e-3):
    """A 1 g bob on a soft spring (period 0.2 s): no contact, about 0.5 ms per step."""
    return {"name": "osc", "integrator": {"dt": 1e-3, "dt_max": 1e-3, "t_end": t_end, "output_dt": output_dt},
            "bodies": {"bob": {"mesh": BALL, "mass": 1, "position": [11, 0, 0], "velocity": [0, 5, 0]}},
            "elements": {"s": {"type": "spring", "stiffness": 1e-3, "rest_length": 10, "damping": 0,
                               "points": [{"body": "world", "point": [0, 0, 0]}, {"body": "bob", "point": [0, 0, 0]}]}}}


def model_of(scene):
    return compile_scene(validate_scene(scene, "test"))


# --- (a) divergence ------------------------------------------------------------
def test_penetration_limit_names_time_and_pair():
    sim = Simulation(model_of(impact_scene()))
    with pytest.raises(SimulationDiverged) as ei:
        sim.run()
    e = ei.value
    assert e.pair == "ball_floor"
    assert e.t is not None and 0 < e.t < 0.05
    msg = str(e)
    assert f"t = {e.t:.6g} s" in msg
    assert "'ball_floor'" in msg and "ball - floor" in msg and "exceeds 0.05 mm" in msg


def test_leaving_the_box_names_the_body():
    sim = Simulation(model_of(escape_scene()))
    with pytest.raises(SimulationDiverged) as ei:
        sim.run()
    assert ei.value.body == "ball"
    assert "body 'ball' left the bounding box" in str(ei.value)
    assert ei.value.t == pytest.approx(0.1, abs=2e-3)     # 10 mm at 100 mm/s


B = 2          # the ball in impact_scene (0 is the world, 1 the fixed floor)


@pytest.mark.parametrize("spoil, words", [
    (lambda s: s.x.__setitem__((B, 0), 1e4), "left the bounding box"),
    (lambda s: s.v.__setitem__((B, 1), 1e9), "speed"),
    (lambda s: s.q.__setitem__((B, 2), np.nan), "is not finite"),
    (lambda s: s.w.__setitem__((B, 0), np.inf), "is not finite"),
    (lambda s: s.ev.f.__setitem__((B, 0), np.nan), "load on body"),
    (lambda s: s.ev.tau.__setitem__((B, 2), -np.inf), "load on body"),
    (lambda s: s.ev.pair_depth.__setitem__(0, 1.0), "penetration"),
    (lambda s: s.ev.pair_status.__setitem__(0, 2), "floods the mesh"),
    (lambda s: s.ev.pair_status.__setitem__(0, 1), "incomplete overlap"),
    (lambda s: s.ev.elem_tension.__setitem__(0, np.nan), "tension is not finite"),
])
def test_check_stops_on_every_condition(spoil, words):
    """check() first passes a healthy state in a few whole-array tests; each condition it
    checks body by body must still stop the run, with its message."""
    scene = impact_scene()
    scene["elements"] = oscillator_scene()["elements"]
    scene["elements"]["s"]["points"][1]["body"] = "ball"
    sim = Simulation(model_of(scene))
    assert sim.m.body_names[B] == "ball"
    sim.check()                                   # healthy: passes
    spoil(sim)
    with pytest.raises(SimulationDiverged) as ei:
        sim.check()
    assert words in str(ei.value)


def test_nan_state_names_the_body(monkeypatch):
    """A NaN that reaches the state (here injected into the step result) stops the run
    at once and names the body."""
    scene = oscillator_scene()
    scene["bodies"]["other"] = {"mesh": BALL, "mass": 2, "position": [0, 20, 0]}
    sim = Simulation(model_of(scene))
    step = sim.integ.step

    def poisoned(t, state, dt, F_old):
        (x, q, v, w), it = step(t, state, dt, F_old)
        if t >= 0.05:
            v = v.copy()
            v[1, 0] = np.nan          # body 1 = bob
        return (x, q, v, w), it
    monkeypatch.setattr(sim.integ, "step", poisoned)
    with pytest.raises(SimulationDiverged) as ei:
        sim.run()
    assert ei.value.body == "bob"
    assert "body 'bob'" in str(ei.value) and "not finite" in str(ei.value)
    assert 0.05 <= ei.value.t <= 0.052


def test_nan_force_stops_the_run_naming_the_body(monkeypatch):
    orig = integrator_mod.evaluate

    def nan_force(model, t, x, q, v, w, ev, mesh_packs=None, caches=None, jac=False):
        orig(model, t, x, q, v, w, ev, mesh_packs, caches, jac)
        if t > 1e-3:
            ev.f[1, 0] = np.nan
        return ev
    monkeypatch.setattr(integrator_mod, "evaluate", nan_force)
    sim = Simulation(model_of(oscillator_scene(t_end=2e-3)))
    try:
        sim.run()
    except SimulationDiverged as e:
        assert e.body == "bob" or "'bob'" in str(e), str(e)
        return
    raise AssertionError(f"finished at t = {sim.t} with a NaN force ({sim.forced} forced steps)")


def test_cli_run_on_diverging_scene_keeps_results(tmp_path, capsys):
    scene = write(tmp_path, escape_scene())
    out = tmp_path / "out"
    assert main(["run", str(scene), "--out", str(out), "--quiet"]) == 3
    err = capsys.readouterr().err
    assert "Traceback" not in err and "left the bounding box" in err
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "diverged"
    assert "body 'ball' left the bounding box" in info["error"]
    data = read_csv(out / "timeseries.csv")
    assert len(data["t_s"]) == info["samples"] == 11            # t = 0, 0.01, ..., 0.1
    np.testing.assert_allclose(data["t_s"], np.arange(11) * 0.01, atol=1e-12)
    assert np.all(data["ball_x_mm"] <= 10.0)
    assert info["t_reached_s"] >= data["t_s"][-1]


def test_cli_run_on_penetrating_scene_exits_3(tmp_path):
    scene = write(tmp_path, impact_scene())
    out = tmp_path / "out"
    assert main(["run", str(scene), "--out", str(out), "--quiet"]) == 3
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "diverged" and "'ball_floor'" in info["error"]
    assert len(read_csv(out / "timeseries.csv")["t_s"]) == info["samples"] >= 1


# --- (b) nothing lost -------------------------------------------------------------
def _start(scene, out):
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.Popen([sys.executable, "-m", "finger_sim.cli", "run", str(scene), "--out", str(out),
                             "--quiet"], cwd=str(ROOT), env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def _wait_rows(proc, csv_path, n, timeout=60.0):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if proc.poll() is not None:
            raise AssertionError(f"run ended early ({proc.returncode}): {proc.stderr.read().decode()}")
        if csv_path.exists() and csv_path.read_bytes().count(b"\n") >= n + 1:
            return
        time.sleep(0.05)
    proc.kill()
    raise AssertionError("no rows appeared")


@pytest.fixture
def long_run(tmp_path):
    scene = write(tmp_path, oscillator_scene(t_end=1000.0, output_dt=1e-3))   # hours of work
    out = tmp_path / "out"
    proc = _start(scene, out)
    yield proc, out
    if proc.poll() is None:
        proc.kill()
    proc.wait(timeout=30)
    proc.stdout.close()
    proc.stderr.close()


def test_sigkill_keeps_every_complete_row(long_run):
    proc, out = long_run
    _wait_rows(proc, out / "timeseries.csv", 3)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    path = out / "timeseries.csv"
    data = read_csv(path)
    n = len(data["t_s"])
    raw = path.read_bytes()
    assert n >= 3
    assert n == raw.count(b"\n") - 1                  # every newline-terminated row parsed
    np.testing.assert_allclose(data["t_s"], np.arange(n) * 1e-3, atol=1e-9)
    assert np.all(np.isfinite(np.column_stack(list(data.values()))))
    # run.json was written before the first step: a killed run still says what it was
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "running" and info["scene"].endswith("scene.yaml")


@pytest.mark.parametrize("sig,status,code", [(signal.SIGTERM, "interrupted", 143),
                                             (signal.SIGINT, "interrupted", 130)])
def test_signal_marks_run_interrupted(long_run, sig, status, code):
    proc, out = long_run
    _wait_rows(proc, out / "timeseries.csv", 3)
    proc.send_signal(sig)
    proc.wait(timeout=30)
    err = proc.stderr.read().decode()
    assert proc.returncode == code, err
    assert "Traceback" not in err
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == status
    assert signal.Signals(sig).name in info["error"]
    data = read_csv(out / "timeseries.csv")
    assert len(data["t_s"]) == info["samples"] >= 3
    assert (out / "timeseries.csv").read_bytes().endswith(b"\n")
    assert info["t_reached_s"] >= data["t_s"][-1]


def test_read_csv_drops_an_unfinished_last_row(tmp_path):
    p = tmp_path / "t.csv"
    p.write_text("t_s,a_mm\n0.0,1.0\n0.1,2.0\n0.2,3.")
    d = read_csv(p)
    np.testing.assert_array_equal(d["t_s"], [0.0, 0.1])
    p.write_text("t_s,a_mm\n0.0,1.0\n0.1,2")
    assert len(read_csv(p)["t_s"]) == 1
    p.write_text("t_s,a")
    with pytest.raises(ValueError, match="header"):
        read_csv(p)


# --- (c) determinism ---------------------------------------------------------------
def test_same_scene_twice_gives_identical_csv_bytes(tmp_path):
    scene = impact_scene()
    scene["limits"]["max_penetration"] = 1.0
    scene["bodies"]["ball"]["velocity"] = [30, 0, -100]
    scene["bodies"]["ball"]["angular_velocity"] = [0, 200, 0]
    scene["integrator"].update({"t_end": 0.01, "output_dt": 5e-4})
    scene["elements"] = {"s": {"type": "spring", "stiffness": 0.5, "rest_length": 3, "damping": 0.01,
                               "points": [{"body": "world", "point": [5, 0, 3]}, {"body": "ball", "point": [0, 0, 1]}]}}
    p = write(tmp_path, scene)
    outs = []
    for k in range(2):
        out = tmp_path / f"out{k}"
        assert main(["run", str(p), "--out", str(out), "--quiet"]) == 0
        outs.append((out / "timeseries.csv").read_bytes())
    assert outs[0] == outs[1]
    # and in a fresh process with another string-hash seed
    env = dict(os.environ, PYTHONHASHSEED="12345",
               PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    r = subprocess.run([sys.executable, "-m", "finger_sim.cli", "run", str(p), "--out", str(tmp_path / "out2"),
                        "--quiet"], cwd=str(ROOT), env=env, capture_output=True, timeout=120)
    assert r.returncode == 0, r.stderr.decode()
    assert (tmp_path / "out2" / "timeseries.csv").read_bytes() == outs[0]
    d = read_csv(tmp_path / "out0" / "timeseries.csv")
    assert d["ball_floor_force_N"].max() > 0          # the contact was exercised
    assert len(d["t_s"]) == 21
