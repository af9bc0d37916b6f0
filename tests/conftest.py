"""Fixtures shared by the protocol tests, and the numba cache warmed before the workers start."""
from __future__ import annotations

import tempfile
from pathlib import Path

import pytest

from finger_sim.geometry.parametric import make_geometry

ROOT = Path(__file__).resolve().parents[1]


def pytest_configure(config):
    """Compile (or load from numba's cache) the kernels once, in the controlling process,
    before the xdist workers start: two processes compiling the same cold cache at once can
    crash one of them (numba issue #4807; here: segfaults in fresh-clone CI only, each time
    in a different test). The workers then read the cache."""
    if hasattr(config, "workerinput"):
        return
    from finger_sim.compile import compile_scene, load_model
    from finger_sim.finger.builder import load_finger
    from finger_sim.simulate import Simulation
    from finger_sim.spec import validate_scene
    with tempfile.TemporaryDirectory() as d:
        make_geometry(ROOT / "params" / "geometry.yaml", d, 12)
        m = compile_scene(validate_scene(load_finger(ROOT / "params" / "finger.yaml", sets=[f"meshes={d}"]),
                                         "finger"))
        Simulation(m).advance_to(1e-4)    # contact, ligaments, paths, joints, the hybrid Jacobian
    Simulation(load_model(ROOT / "examples" / "socket.yaml")).advance_to(2e-3)


@pytest.fixture(scope="module")
def coarse(tmp_path_factory):
    """The finger's bones at 12 segments per circle (~2k triangles per bone), made per test module."""
    d = tmp_path_factory.mktemp("coarse")
    make_geometry("params/geometry.yaml", d, 12)
    return d
