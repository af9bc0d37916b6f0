"""A ball pressed with 10 N into a concave spherical socket (radius gap 0.3 mm) settles
where K x = 10 N, centred (examples/socket.yaml; the concave socket mesh is used as is)."""
from pathlib import Path

import numpy as np
import pytest

from finger_sim.compile import load_model
from finger_sim.simulate import Simulation

SCENE = Path(__file__).resolve().parents[1] / "examples" / "socket.yaml"


def test_ball_settles_in_concave_socket():
    m = load_model(SCENE)
    sim = Simulation(m)
    sim.advance_to(0.01)
    b = m.body_index("ball")
    K = m.pair_k[0]
    x_expected = 10.0 / K                                   # 0.01 mm
    assert sim.ev.pair_depth[0] == pytest.approx(x_expected, abs=0.005)
    assert sim.ev.pair_depth[0] == pytest.approx(x_expected, abs=1e-4)  # what it actually reaches
    assert sim.ev.pair_force[0] == pytest.approx(10.0, rel=0.01)
    # centred: started 0.058 mm off-centre, ends on the socket axis
    assert np.hypot(sim.x[b, 0], sim.x[b, 1]) < 0.005
    # and at the analytic height: cavity bottom -5.3 mm, ball radius 5 mm, sunk by x
    # (icosphere facets lie inside the true spheres by < 4 um, hence the tolerance)
    assert sim.x[b, 2] == pytest.approx(-0.3 - x_expected, abs=0.005)
    assert abs(np.linalg.norm(sim.v[b])) < 1.0             # at rest (mm/s)
