"""Fixtures shared by the protocol tests."""
from __future__ import annotations

import pytest

from finger_sim.geometry.parametric import make_geometry


@pytest.fixture(scope="module")
def coarse(tmp_path_factory):
    """The finger's bones at 12 segments per circle (~2k triangles per bone), made per test module."""
    d = tmp_path_factory.mktemp("coarse")
    make_geometry("params/geometry.yaml", d, 12)
    return d
