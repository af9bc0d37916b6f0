"""Quasi-static equilibrium solver (finger_sim/quasistatic.py) against analytic rests.

Ball (r = 5) in a concave socket (gap 0.3 mm) pressed with 10 N: K x = 10 N gives
x = 0.01 mm, centred on the socket axis. A linear spring-mass under a force ramp: the
equilibrium extension is F(t) / k at every increment (independent of masses and rate).
"""
from __future__ import annotations

import numpy as np
import pytest

from finger_sim.compile import compile_scene
from finger_sim.quasistatic import QuasiStaticSimulation
from finger_sim.spec import validate_scene


def _socket(**integ):
    return {
        "name": "socket", "integrator": {"solver": "static", "force_tol": 0.01, "torque_tol": 0.1, **integ},
        "bodies": {
            "socket": {"mesh": {"primitive": "socket", "radius": 8, "inner_radius": 5.3, "subdivisions": 4},
                       "fixed": True},
            "ball": {"mesh": {"primitive": "sphere", "radius": 5, "subdivisions": 4}, "density": 1.9,
                     "position": [0.05, -0.03, -0.28]}},
        "contacts": [{"name": "ball_socket", "bodies": ["ball", "socket"], "stiffness": 1000,
                      "exponent": 1, "damping": 1, "normal": "smooth"}],
        "loads": [{"type": "point_force", "body": "ball", "point": [0, 0, 0], "direction": [0, 0, -1],
                   "frame": "world", "value": 10}],
    }


def test_ball_in_socket_rest_depth_and_centring():
    m = compile_scene(validate_scene(_socket(), "socket"))
    s = QuasiStaticSimulation(m, stabilization=0.0)
    s.advance_to(0.02)
    assert s.ev.pair_depth[0] == pytest.approx(0.01, abs=1e-4)     # K x = 10 N
    assert s.ev.pair_force[0] == pytest.approx(10.0, abs=0.05)
    b = m.body_index("ball")
    assert np.hypot(s.x[b][0], s.x[b][1]) < 1e-3                   # centred (started 0.058 mm off)
    # the loads balance: net force and torque on the ball within the solver's tolerances
    assert np.abs(s.ev.f[b]).max() <= s.force_tol == 0.01
    assert np.abs(s.ev.tau[b]).max() <= s.torque_tol == 0.1


def test_spring_follows_force_ramp_statically():
    scene = {
        "name": "spring", "integrator": {"solver": "static", "static_dt": 0.1, "force_tol": 1e-6,
                                         "torque_tol": 1e-5},
        "bodies": {"anchor": {"mesh": {"primitive": "box", "extents": [1, 1, 1]}, "fixed": True},
                   "block": {"mesh": {"primitive": "box", "extents": [1, 1, 1]}, "mass": 1.0,
                             "position": [10, 0, 0]}},
        "joints": {"slide": {"type": "prismatic", "parent": "anchor", "child": "block",
                             "anchor": [10, 0, 0], "axis": [1, 0, 0]}},
        "elements": {"s": {"type": "spring", "points": [{"body": "anchor", "point": [0, 0, 0]},
                                                        {"body": "block", "point": [0, 0, 0]}],
                           "stiffness": 2.0, "rest_length": "initial"}},
        "loads": [{"type": "point_force", "body": "block", "point": [0, 0, 0], "direction": [1, 0, 0],
                   "frame": "world", "ramp": {"rate": 3.0, "start": 0.0, "end": 3.0}}],
    }
    m = compile_scene(validate_scene(scene, "spring"))
    s = QuasiStaticSimulation(m, stabilization=0.0)
    b = m.body_index("block")
    for t in (0.25, 0.5, 1.0):
        s.advance_to(t)
        assert s.x[b][0] - 10.0 == pytest.approx(3.0 * t / 2.0, rel=1e-5)   # F / k
