"""Post-processing of run folders: animate (GIF), VTK export (ParaView time series) and the
HTML/Markdown report, on real short runs made through the CLI.

Runs: the bundled ball-in-socket scene (examples/socket.yaml, --t-end 0.003: 4 samples) and
a two-box scene with two spring elements (one named 'fdp', one routed world -> anchor ->
block through a via point) whose block starts rotated by a large angle, so that the posed
coordinates check R(q) @ v + origin with a non-trivial rotation.
"""
from __future__ import annotations

import argparse
import base64
import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml
from scipy.spatial.transform import Rotation

from finger_sim.cli import main as cli_main
from finger_sim.io import read_csv
from finger_sim.viz import commands

ROOT = Path(__file__).resolve().parents[1]
SOCKET = ROOT / "examples" / "socket.yaml"

SPRINGS = {
    "name": "springs",
    "integrator": {"dt": 1.0e-3, "t_end": 0.003, "output_dt": 0.001},
    "bodies": {
        "anchor": {"mesh": {"primitive": "box", "extents": [4, 4, 4]}, "fixed": True},
        "block": {"mesh": {"primitive": "box", "extents": [3, 2, 2]}, "mass": 1.0,
                  "position": [10, 2, 1], "orientation": [10, 20, 30]},
    },
    "elements": {
        "fdp": {"type": "spring", "points": [{"body": "anchor", "point": [0, 2, 0]},
                                             {"body": "block", "point": [0, 1, 0.5]}],
                "stiffness": 2.0, "rest_length": 5},
        "side": {"type": "spring", "points": [{"body": "world", "point": [0, -5, 0]},
                                              {"body": "anchor", "point": [1, -2, 0]},
                                              {"body": "block", "point": [1, -1, 0.5]}],
                 "stiffness": 1.0, "rest_length": "initial"},
    },
}


def viz(argv) -> int:
    """The animate / report commands through an argparse parser, as the CLI wires them."""
    ap = argparse.ArgumentParser(prog="finger-sim")
    sub = ap.add_subparsers(dest="command", required=True)
    commands.add_subcommands(sub)
    args = ap.parse_args([str(a) for a in argv])
    return args.func(args)


@pytest.fixture(scope="module")
def socket_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("socket_run")
    assert cli_main(["run", str(SOCKET), "--out", str(d), "--t-end", "0.003", "-q"]) == 0
    return d


@pytest.fixture(scope="module")
def spring_run(tmp_path_factory):
    base = tmp_path_factory.mktemp("springs")
    scene = base / "springs.yaml"
    scene.write_text(yaml.safe_dump(SPRINGS, sort_keys=False))
    d = base / "run"
    assert cli_main(["run", str(scene), "--out", str(d), "-q"]) == 0
    return d


# -- independent helpers (no finger_sim.viz code) -------------------------------------------

def pose(cols, body, k):
    """(R, origin) of a body's user frame at CSV row k, R from scipy (xyzw order)."""
    o = np.array([cols[f"{body}_{a}_mm"][k] for a in "xyz"])
    w, x, y, z = (cols[f"{body}_q{a}"][k] for a in "wxyz")
    return Rotation.from_quat([x, y, z, w]).as_matrix(), o


def parse_vtp(path):
    root = ET.parse(path).getroot()
    assert root.tag == "VTKFile" and root.get("type") == "PolyData"
    piece = root.find("PolyData/Piece")

    def arr(el, dtype=float):
        if el.get("format") == "binary":
            raw = base64.b64decode(el.text.strip())
            n = int(np.frombuffer(raw[:4], "<u4")[0])
            dt = {"Float64": "<f8", "Int32": "<i4", "Int64": "<i8"}[el.get("type")]
            return np.frombuffer(raw[4:4 + n], dt).astype(dtype)
        return np.array(el.text.split(), dtype=dtype)
    pts = arr(piece.find("Points/DataArray")).reshape(-1, 3)
    out = {"npoints": int(piece.get("NumberOfPoints")), "npolys": int(piece.get("NumberOfPolys")),
           "nlines": int(piece.get("NumberOfLines")), "points": pts, "cells": {}, "cell_data": {}}
    for kind in ("Polys", "Lines"):
        el = piece.find(kind)
        if el is not None:
            conn = arr(el.find("DataArray[@Name='connectivity']"), int)
            offs = arr(el.find("DataArray[@Name='offsets']"), int)
            out["cells"][kind] = np.split(conn, offs[:-1])
    cd = piece.find("CellData")
    if cd is not None:
        for el in cd.findall("DataArray"):
            out["cell_data"][el.get("Name")] = arr(el)
    tv = root.find("PolyData/FieldData/DataArray[@Name='TimeValue']")
    out["time"] = None if tv is None else float(arr(tv)[0])
    return out


# -- animate ---------------------------------------------------------------------------------

def test_animate_gif_has_every_sample(socket_run, tmp_path):
    from PIL import Image
    out = tmp_path / "socket.gif"
    assert viz(["animate", socket_run, "--out", out, "--views", "lateral,oblique", "--max-faces", "1500",
                "--no-mp4", "--dpi", "50"]) == 0
    n = len(read_csv(socket_run / "timeseries.csv")["t_s"])
    with Image.open(out) as im:
        assert im.n_frames == n > 1
        im.seek(im.n_frames - 1)
        px = np.asarray(im.convert("RGB"))
    assert px.std() > 5            # something was drawn, not a blank frame


def test_animate_elements_default_out_and_every(spring_run):
    from PIL import Image
    assert viz(["animate", spring_run, "--every", "2", "--no-mp4", "--dpi", "40"]) == 0
    gif = spring_run / "animation.gif"
    with Image.open(gif) as im:
        assert im.n_frames == 3    # samples 0, 2 and the last one (3)


def test_animate_rejects_bad_input(spring_run, tmp_path):
    from finger_sim.spec import SpecError
    with pytest.raises(SpecError, match="view"):
        viz(["animate", spring_run, "--views", "sideways", "--no-mp4"])
    with pytest.raises(SpecError, match="run.json"):
        viz(["animate", tmp_path, "--no-mp4"])
    assert commands.main(["animate", str(tmp_path)]) == 2


def test_decimation_keeps_a_closed_looking_mesh():
    from finger_sim.viz.animate import decimate
    m = trimesh.creation.icosphere(subdivisions=5, radius=5)     # 20480 faces
    V, F = decimate(m, 4000)
    assert 1000 < len(F) <= 4000
    assert F.max() < len(V)
    r = np.linalg.norm(V, axis=1)
    assert np.all(np.abs(r - 5) < 0.3)                           # still on the sphere
    # faces cover the sphere: the summed area is close to 4 pi r^2
    area = 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1).sum()
    assert area == pytest.approx(4 * np.pi * 25, rel=0.1)


# -- VTK -------------------------------------------------------------------------------------

def test_vtk_socket_posed_mesh_round_trip(socket_run):
    assert viz(["animate", socket_run, "--vtk", "--no-gif"]) == 0
    cols = read_csv(socket_run / "timeseries.csv")
    n = len(cols["t_s"])
    vtk = socket_run / "vtk"
    # the ball mesh in its body frame, made independently (icosphere, subdivisions 4, r = 5)
    ball = trimesh.creation.icosphere(subdivisions=4, radius=5)
    for k in range(n):
        d = parse_vtp(vtk / f"ball_{k}.vtp")
        assert d["npoints"] == len(d["points"]) == len(ball.vertices)
        assert d["npolys"] == len(ball.faces)
        assert np.array_equal(np.array(d["cells"]["Polys"]), ball.faces)
        R, o = pose(cols, "ball", k)
        np.testing.assert_allclose(d["points"], ball.vertices @ R.T + o, atol=1e-9)
        assert d["time"] == pytest.approx(cols["t_s"][k])
        # posed mesh is a rigid motion of the body mesh: the centroid moved with the origin
        np.testing.assert_allclose(d["points"].mean(0), R @ ball.vertices.mean(0) + o, atol=1e-9)
        s = parse_vtp(vtk / f"socket_{k}.vtp")       # fixed body: identity pose from the CSV
        assert s["npoints"] > 0 and s["npolys"] > 0
    assert not np.allclose(parse_vtp(vtk / "ball_0.vtp")["points"],
                           parse_vtp(vtk / f"ball_{n - 1}.vtp")["points"])   # the ball moved
    # the collection: one data set per body and sample, timestep = t_s, files present
    pvd = ET.parse(vtk / "run.pvd").getroot()
    assert pvd.get("type") == "Collection"
    sets = pvd.findall("Collection/DataSet")
    assert len(sets) == 2 * n
    assert sorted({float(s.get("timestep")) for s in sets}) == pytest.approx(list(cols["t_s"]))
    for s in sets:
        k = int(s.get("file").rsplit("_", 1)[1].split(".")[0])
        assert float(s.get("timestep")) == pytest.approx(cols["t_s"][k])
        assert (vtk / s.get("file")).is_file()


def test_vtk_elements_rotated_body_and_forces(spring_run, tmp_path):
    cols = read_csv(spring_run / "timeseries.csv")
    n = len(cols["t_s"])
    # a large rotation really is being tested
    angles = [np.degrees(np.linalg.norm(Rotation.from_matrix(pose(cols, "block", k)[0]).as_rotvec()))
              for k in range(n)]
    assert max(angles) > 20
    ascii_dir, bin_dir = tmp_path / "ascii", tmp_path / "bin"
    assert viz(["animate", spring_run, "--vtk-dir", ascii_dir, "--no-gif"]) == 0
    assert viz(["animate", spring_run, "--vtk-dir", bin_dir, "--vtk-binary", "--no-gif"]) == 0
    box = trimesh.creation.box(extents=[3, 2, 2])
    routes = {e: [(p["body"], np.array(p["point"], float)) for p in v["points"]]
              for e, v in SPRINGS["elements"].items()}
    for k in range(n):
        d = parse_vtp(ascii_dir / f"block_{k}.vtp")
        R, o = pose(cols, "block", k)
        assert d["npoints"] == len(box.vertices)
        np.testing.assert_allclose(d["points"], box.vertices @ R.T + o, atol=1e-9)
        # rigid: edge lengths of the posed mesh are those of the body mesh
        e = box.edges_unique
        np.testing.assert_allclose(np.linalg.norm(d["points"][e[:, 0]] - d["points"][e[:, 1]], axis=1),
                                   box.edges_unique_length, atol=1e-9)
        lines = parse_vtp(ascii_dir / f"elements_{k}.vtp")
        assert lines["nlines"] == 2 and lines["npolys"] == 0
        for i, (name, route) in enumerate(routes.items()):
            cell = lines["cells"]["Lines"][i]
            assert len(cell) == len(route)
            P = lines["points"][cell]
            for p, (body, pt) in zip(P, route):
                if body == "world":
                    want = pt
                else:
                    Rb, ob = pose(cols, body, k)
                    want = Rb @ pt + ob
                np.testing.assert_allclose(p, want, atol=1e-9)
            # the drawn path has the element length and carries the force of the CSV
            L = np.linalg.norm(np.diff(P, axis=0), axis=1).sum()
            assert L == pytest.approx(cols[f"{name}_length_mm"][k], rel=1e-9)
            assert lines["cell_data"]["force_N"][i] == pytest.approx(cols[f"{name}_force_N"][k], rel=1e-12)
        assert np.abs(lines["cell_data"]["force_N"]).max() > 0
        # binary files decode to the same arrays
        b = parse_vtp(bin_dir / f"elements_{k}.vtp")
        np.testing.assert_array_equal(b["points"], lines["points"])
        np.testing.assert_allclose(b["cell_data"]["force_N"], lines["cell_data"]["force_N"], rtol=1e-15)
        np.testing.assert_array_equal(parse_vtp(bin_dir / f"block_{k}.vtp")["points"], d["points"])
    pvd = ET.parse(ascii_dir / "run.pvd").getroot()
    assert len(pvd.findall("Collection/DataSet")) == 3 * n       # anchor, block, elements


# -- report ----------------------------------------------------------------------------------

def test_report_html_and_markdown(socket_run, spring_run, tmp_path):
    from PIL import Image
    summary = {"rest_depth_mm": 0.0101234, "contact": {"peak_force_N": 12.345, "pieces": 7},
               "centred": True}
    (socket_run / "summary.json").write_text(json.dumps(summary))
    Image.new("RGB", (8, 6), (200, 30, 30)).save(socket_run / "b_force.png")
    Image.new("RGB", (5, 5), (30, 30, 200)).save(socket_run / "a_depth.png")
    out = tmp_path / "rep" / "report.html"
    assert viz(["report", socket_run, spring_run, "--out", out]) == 0
    text = out.read_text()
    for png in ("a_depth.png", "b_force.png"):
        b64 = base64.b64encode((socket_run / png).read_bytes()).decode()
        assert f"data:image/png;base64,{b64}" in text
        assert f"<figcaption>{png}</figcaption>" in text
    assert text.index("a_depth.png") < text.index("b_force.png")              # sorted
    assert "12.345" in text and "contact.peak_force_N" in text and "0.0101234" in text
    assert "rest_depth_mm" in text and ">7<" in text
    info = json.loads((socket_run / "run.json").read_text())
    assert info["status"] in text and str(info["steps"]) in text and info["versions"]["numpy"] in text
    assert "inner_radius: 5.3" in text                     # the scene YAML text
    assert "stiffness: 2.0" in text                         # the second run's scene
    assert "http://" not in text and "https://" not in text
    assert "<link" not in text and "<script" not in text
    md = out.with_name("report.md")
    mtext = md.read_text()
    assert "| contact.peak_force_N | 12.345 |" in mtext
    for png in ("a_depth.png", "b_force.png"):
        ref = next(line for line in mtext.splitlines() if line.startswith(f"![{png}]("))
        rel = ref[ref.index("(") + 1:-1]
        assert not Path(rel).is_absolute()
        assert (md.parent / rel).resolve() == (socket_run / png).resolve()
    assert "inner_radius: 5.3" in mtext


def test_report_lists_overlays_and_sets(spring_run, tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    info = json.loads((spring_run / "run.json").read_text())
    ov = tmp_path / "stiff.yaml"
    ov.write_text("contact:\n  stiffness: 2500\n")
    info.update(overlays=[str(ov)], sets=["ligaments.pip.pcl_dorsal.ulnar.enabled=false"])
    (run / "run.json").write_text(json.dumps(info))
    html_path = tmp_path / "r.html"
    assert viz(["report", run, "--out", html_path]) == 0
    text = html_path.read_text()
    assert "ligaments.pip.pcl_dorsal.ulnar.enabled=false" in text
    assert "stiffness: 2500" in text
    assert (tmp_path / "r.md").is_file()
