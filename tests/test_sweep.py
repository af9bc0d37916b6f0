"""`finger-sim sweep`: variants on a real Dask cluster (local and a loopback scheduler with two
worker processes), one folder each, re-runs skipping finished variants, sweep file checks.

The runs are the socket scene (examples/socket.yaml) for a few ms of simulated time: the
finger protocols take minutes.
"""
import json
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

pytest.importorskip("distributed")

from finger_sim import sweep as sw  # noqa: E402
from finger_sim.spec import SpecError  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SOCKET = ROOT / "examples" / "socket.yaml"
NAMES = ["short", "medium", "long"]


def write_sweep(tmp_path, doc, name="sweep.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(doc, sort_keys=False) if isinstance(doc, dict) else doc)
    return p


def scene_sweep(tmp_path):
    return write_sweep(tmp_path, {"base": os.path.relpath(SOCKET, tmp_path), "t_end": 0.002,
                                  "variants": {"short": {}, "medium": {"t_end": 0.003},
                                               "long": {"t_end": 0.004}}})


def read_sweep_json(out):
    return json.loads((out / "sweep.json").read_text())


def assert_finished(out, names=NAMES):
    doc = read_sweep_json(out)
    for n in names:
        run = json.loads((out / n / "run.json").read_text())
        assert run["status"] == "finished", (n, run)
        assert (out / n / "timeseries.csv").stat().st_size > 0
        assert not (out / n / sw.MARKER).exists()
        assert "finger-sim run" in (out / n / "log.txt").read_text()
    return doc


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory):
    """One sweep of 3 variants on a 2-worker local cluster (shared by the tests below)."""
    tmp = tmp_path_factory.mktemp("sweep")
    f = scene_sweep(tmp)
    out = tmp / "out"
    code = sw.main(["sweep", str(f), "--out", str(out), "--workers", "2", "-q"])
    return f, out, code


def test_local_cluster_runs_every_variant_into_its_folder(local_sweep):
    f, out, code = local_sweep
    assert code == 0
    doc = assert_finished(out)
    assert doc["status"] == "finished" and doc["scheduler"].startswith("local cluster (2 workers")
    t_ends = {n: json.loads((out / n / "run.json").read_text())["t_end_s"] for n in NAMES}
    assert t_ends == {"short": 0.002, "medium": 0.003, "long": 0.004}
    for n in NAMES:
        rec = doc["variants"][n]
        assert rec["status"] == "finished" and rec["exit_code"] == 0 and rec["wall_time_s"] > 0
        assert rec["folder"] == str(out / n) and rec["edits"]["t_end"] == t_ends[n]
    rows = (out / "sweep_summary.csv").read_text().splitlines()
    assert rows[0].startswith("variant,status,exit_code,wall_time_s") and len(rows) == 4


def test_rerun_skips_finished_variants(local_sweep, tmp_path):
    f, out0, _ = local_sweep
    out = tmp_path / "out"
    shutil.copytree(out0, out)
    # the copy's variant.json still names the same run arguments except --out: same edits
    mtimes = {n: (out / n / "timeseries.csv").stat().st_mtime_ns for n in NAMES}
    t0 = time.perf_counter()
    assert sw.main(["sweep", str(f), "--out", str(out), "--workers", "2", "-q"]) == 0
    assert time.perf_counter() - t0 < 10          # no cluster is started when nothing is left
    doc = read_sweep_json(out)
    assert {n: doc["variants"][n]["status"] for n in NAMES} == {n: "skipped" for n in NAMES}
    assert {n: (out / n / "timeseries.csv").stat().st_mtime_ns for n in NAMES} == mtimes


def test_in_progress_and_killed_variants_run_again(local_sweep, tmp_path, capsys):
    f, out0, _ = local_sweep
    out = tmp_path / "out"
    shutil.copytree(out0, out)
    # 'short': killed after run.json said finished but before the sweep removed its marker;
    # 'medium': killed mid-run (run.json still "running")
    (out / "short" / sw.MARKER).write_text("{}")
    run = json.loads((out / "medium" / "run.json").read_text())
    (out / "medium" / "run.json").write_text(json.dumps({**run, "status": "running"}))
    mtimes = {n: (out / n / "timeseries.csv").stat().st_mtime_ns for n in NAMES}
    assert sw.main(["sweep", str(f), "--out", str(out), "--dry-run"]) == 0
    listing = capsys.readouterr().out
    assert "in-progress" in listing and "incomplete" in listing and "finished (skip)" in listing
    assert sw.main(["sweep", str(f), "--out", str(out), "--workers", "2", "-q"]) == 0
    doc = assert_finished(out)
    assert {n: doc["variants"][n]["status"] for n in NAMES} == {"short": "finished", "medium": "finished",
                                                               "long": "skipped"}
    assert doc["variants"]["short"]["state_before"] == "in-progress"
    assert doc["variants"]["medium"]["state_before"] == "incomplete"
    new = {n: (out / n / "timeseries.csv").stat().st_mtime_ns for n in NAMES}
    assert new["long"] == mtimes["long"] and new["short"] != mtimes["short"] and new["medium"] != mtimes["medium"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _dask_cmd(tool):
    """`dask scheduler` / `dask worker`, through the interpreter (the console script may be
    missing from PATH)."""
    return [sys.executable, "-m", "distributed.cli." + {"scheduler": "dask_scheduler", "worker": "dask_worker"}[tool]]


def test_real_scheduler_with_two_worker_processes(tmp_path):
    from distributed import Client
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    logs = [open(tmp_path / f"dask_{i}.log", "w") for i in range(3)]
    procs = []
    try:
        procs.append(subprocess.Popen(_dask_cmd("scheduler") + ["--host", "127.0.0.1", "--port", str(port),
                                                                "--no-dashboard"],
                                      stdout=logs[0], stderr=subprocess.STDOUT, env=env, cwd=str(tmp_path)))
        for i in (1, 2):
            procs.append(subprocess.Popen(_dask_cmd("worker") + [addr, "--nworkers", "1", "--nthreads", "1",
                                                                 "--no-dashboard", "--local-directory",
                                                                 str(tmp_path / f"w{i}")],
                                          stdout=logs[i], stderr=subprocess.STDOUT, env=env, cwd=str(tmp_path)))
        with Client(addr, timeout="30s") as c:
            c.wait_for_workers(2, timeout=60)
        f = scene_sweep(tmp_path)
        out = tmp_path / "out"
        assert sw.main(["sweep", str(f), "--out", str(out), "--scheduler", addr, "-q"]) == 0
        doc = assert_finished(out)
        assert doc["scheduler"].startswith(addr)
        workers = {doc["variants"][n]["worker"] for n in NAMES}
        assert all(w and w.startswith("tcp://127.0.0.1:") for w in workers)
        assert sw.main(["sweep", str(f), "--out", str(out), "--scheduler", addr, "-q"]) == 0
        assert {r["status"] for r in read_sweep_json(out)["variants"].values()} == {"skipped"}
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        for fh in logs:
            fh.close()


def test_unreachable_scheduler_is_invalid_input(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(sw, "CONNECT_TIMEOUT", "1s")
    f = scene_sweep(tmp_path)
    code = sw.main(["sweep", str(f), "--out", str(tmp_path / "o"), "--scheduler",
                    f"tcp://127.0.0.1:{_free_port()}", "-q"])
    assert code == 2
    assert "--scheduler tcp://127.0.0.1:" in capsys.readouterr().err


MC = {"base": "../params/finger.yaml", "protocol": "flexion",
      "montecarlo": {"n": 4, "seed": 7, "draws": {
          "ligaments.pip.pcl_dorsal.ulnar.k": {"dist": "normal", "mean": 306, "sd": 30},
          "ligaments.pip.pcl_dorsal.ulnar.eps_star": {"dist": "uniform", "low": 0.3, "high": 0.4},
          "orl.radial.k": {"dist": "lognormal", "median": 1500, "sigma": 0.1}}}}


def mc_file(tmp_path, doc, name="mc.yaml"):
    d = tmp_path / "examples"
    d.mkdir(exist_ok=True)
    (tmp_path / "params").mkdir(exist_ok=True)
    if not (tmp_path / "params" / "finger.yaml").exists():
        os.symlink(ROOT / "params" / "finger.yaml", tmp_path / "params" / "finger.yaml")
        os.symlink(ROOT / "meshes", tmp_path / "meshes")
    return write_sweep(d, doc, name)


def test_montecarlo_draws_are_reproducible(tmp_path):
    a = sw.load_sweep(mc_file(tmp_path, MC, "a.yaml"))
    b = sw.load_sweep(mc_file(tmp_path, MC, "b.yaml"))
    assert [v.name for v in a.variants] == ["mc_000", "mc_001", "mc_002", "mc_003"]
    assert [v.values for v in a.variants] == [v.values for v in b.variants]
    assert len({v.values["ligaments.pip.pcl_dorsal.ulnar.k"] for v in a.variants}) == 4
    for v in a.variants:
        assert 0.3 <= v.values["ligaments.pip.pcl_dorsal.ulnar.eps_star"] <= 0.4
        assert v.values["orl.radial.k"] > 0
        assert v.sets == [f"{k}={x!r}" for k, x in v.values.items()]
    # more draws keep the first ones (and their finished folders); another seed changes them
    more = sw.load_sweep(mc_file(tmp_path, {**MC, "montecarlo": {**MC["montecarlo"], "n": 6}}, "c.yaml"))
    assert [v.values for v in more.variants[:4]] == [v.values for v in a.variants]
    other = sw.load_sweep(mc_file(tmp_path, {**MC, "montecarlo": {**MC["montecarlo"], "seed": 8}}, "d.yaml"))
    assert [v.values for v in other.variants] != [v.values for v in a.variants]
    assert a.argv(a.variants[0])[:5] == ["run", str(ROOT / "params" / "finger.yaml"), "--protocol", "flexion", "-q"]


def test_bad_distribution_names_file_line_and_field(tmp_path):
    text = """base: ../params/finger.yaml
montecarlo:
  n: 3
  draws:
    ligaments.pip.pcl_dorsal.ulnar.k: {dist: gauss, mean: 306, sd: 30}
    ligaments.pip.pcl_dorsal.ulnar.eps_star: {dist: uniform, low: 0.3}
"""
    f = mc_file(tmp_path, text, "bad.yaml")
    with pytest.raises(SpecError) as ei:
        sw.load_sweep(f)
    msgs = ei.value.problems
    assert any(m.startswith(f"{f}:5: montecarlo.draws[ligaments.pip.pcl_dorsal.ulnar.k].dist: found 'gauss'; "
                            "expected one of ['lognormal', 'normal', 'uniform']") for m in msgs), msgs
    assert any(f"{f}:6: montecarlo.draws[ligaments.pip.pcl_dorsal.ulnar.eps_star].high: missing" in m
               for m in msgs), msgs


@pytest.mark.parametrize("doc, expect", [
    ({"variants": {"a": {}}}, "base: missing"),
    ({"base": "nope.yaml", "variants": {"a": {}}}, "base: found 'nope.yaml': no such file"),
    ({"base": "../params/finger.yaml"}, "no variants; expected exactly one of"),
    ({"base": "../params/finger.yaml", "variants": {"a": {}}, "grid": {"orl.ulnar.k": [1]}},
     "grid: found variants and grid; expected exactly one of"),
    ({"base": "../params/finger.yaml", "protocol": "bend", "variants": {"a": {}}}, "protocol: found 'bend'"),
    ({"base": "../params/finger.yaml", "variants": {"a": {"set": ["orl.ulnar.k"]}}},
     "variants.a.set[0]: found 'orl.ulnar.k': expected KEY.PATH=VALUE"),
    ({"base": "../params/finger.yaml", "variants": {"a": {"sets": ["orl.ulnar.k=1"]}}},
     "variants.a.sets: unknown key"),
    ({"base": "../params/finger.yaml", "variants": {"a b": {}}}, "variant name 'a b'"),
    ({"base": "../params/finger.yaml", "variants": {"a": {"t_end": -1}}}, "variants.a.t_end: found -1"),
    ({"base": "../params/finger.yaml", "grid": {"orl.ulnar.scale": []}}, "grid[orl.ulnar.scale]: found []"),
    ({"base": "../params/finger.yaml", "variants": {"typo": {"set": ["orl.ulnar.scle=0"]}}},
     "variant typo (orl.ulnar.scle=0):"),
    ({"base": "../examples/socket.yaml", "variants": {"a": {"set": ["x.y=1"]}}},
     "variants.a.set: found edits of the scene"),
    ({"base": "../examples/socket.yaml", "grid": {"x.y": [1, 2]}}, "grid: the base"),
])
def test_sweep_file_problems_are_listed(tmp_path, doc, expect):
    if "socket" in str(doc.get("base")):
        (tmp_path / "examples").mkdir(exist_ok=True)
        shutil.copy(SOCKET, tmp_path / "examples" / "socket.yaml")
    f = mc_file(tmp_path, doc, "s.yaml")
    with pytest.raises(SpecError) as ei:
        sw.load_sweep(f)
    assert any(expect in m and m.startswith(str(f)) for m in ei.value.problems), ei.value.problems


def test_grid_and_example_sweeps_list_their_variants(tmp_path, capsys):
    s = sw.load_sweep(ROOT / "examples" / "orl_sweep.yaml")
    assert [v.name for v in s.variants] == ["orl_scale_0", "orl_scale_0.25", "orl_scale_0.5", "orl_scale_1",
                                            "orl_scale_2", "orl_scale_4"]
    assert s.variants[1].sets == ["orl.ulnar.scale=0.25", "orl.radial.scale=0.25"]
    assert s.protocol == "flexion" and s.base == ROOT / "params" / "finger.yaml"
    assert sw.main(["sweep", str(ROOT / "examples" / "orl_sweep.yaml"), "--out", str(tmp_path / "x"),
                    "--dry-run"]) == 0
    assert capsys.readouterr().out.count("--set orl.ulnar.scale=") == 6
    assert not (tmp_path / "x").exists()          # a dry run writes nothing
    assert [v.name for v in sw.load_sweep(ROOT / "examples" / "lesion_sweep.yaml").variants] == [
        "intact", "cut_pip_pcl_dorsal", "cut_check_reins", "cut_orl"]
    assert len(sw.load_sweep(ROOT / "examples" / "montecarlo_sweep.yaml").variants) == 8
    # two grid axes: every combination
    g = mc_file(tmp_path, {"base": "../params/finger.yaml", "set": ["protocols.flexion.end=12"], "t_end": 0.1,
                           "grid": {"orl.ulnar.scale,orl.radial.scale": [0, 1], "fdp.k": [4000, 5000]}}, "g.yaml")
    s = sw.load_sweep(g)
    assert [v.name for v in s.variants] == ["orl_scale_0__fdp_k_4000", "orl_scale_0__fdp_k_5000",
                                            "orl_scale_1__fdp_k_4000", "orl_scale_1__fdp_k_5000"]
    assert s.variants[0].sets[0] == "protocols.flexion.end=12"
    assert s.argv(s.variants[0])[:7] == ["run", str(s.base), "--protocol", "flexion", "-q", "--t-end", "0.1"]
    n = mc_file(tmp_path, {"base": "../params/finger.yaml", "grid": {"fdp.eps_star": [-0.5, 0.5, 1e-5]}}, "n.yaml")
    s = sw.load_sweep(n, check_variants=False)
    assert [v.name for v in s.variants] == ["fdp_eps_star_m0.5", "fdp_eps_star_0.5", "fdp_eps_star_1em05"]
    assert s.variants[2].sets == ["fdp.eps_star=1e-05"]


def test_add_subcommands_registers_sweep():
    import argparse
    p = argparse.ArgumentParser()
    sub = p.add_subparsers(dest="command", required=True)
    sw.add_subcommands(sub)
    a = p.parse_args(["sweep", "s.yaml", "--out", "o", "--workers", "3", "--dry-run"])
    assert (a.sweep, a.out, a.workers, a.dry_run, a.scheduler, a.func) == ("s.yaml", "o", 3, True, None, sw._sweep)
    with pytest.raises(SystemExit):
        p.parse_args(["sweep", "s.yaml", "--out", "o", "--workers", "0"])


def test_terminated_sweep_stops_its_variants_and_leaves_them_to_rerun(tmp_path):
    f = write_sweep(tmp_path, {"base": str(SOCKET), "t_end": 5.0, "variants": {"a": {}, "b": {}}})
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    p = subprocess.Popen([sys.executable, "-m", "finger_sim.sweep", "sweep", str(f), "--out", str(out),
                          "--workers", "1"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env,
                         cwd=str(tmp_path))
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:      # until the first variant is simulating
            rows = (out / "a" / "timeseries.csv").read_text().count("\n") if (out / "a" / "timeseries.csv").exists() else 0
            if rows >= 3:
                break
            assert p.poll() is None, p.stdout.read().decode()
            time.sleep(0.2)
        p.terminate()
        text = p.communicate(timeout=60)[0].decode()
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 143, text
    doc = read_sweep_json(out)
    assert doc["status"] == "interrupted"
    assert doc["variants"]["a"]["status"] == "interrupted" and doc["variants"]["b"]["status"] == "interrupted"
    assert json.loads((out / "a" / "run.json").read_text())["status"] == "interrupted"
    assert not (out / "b").exists()             # never started
    assert sw.variant_state(out / "a", doc["variants"]["a"]["argv"][:-2]) == "incomplete"
    assert not (out / sw.STOP_FILE).exists()
