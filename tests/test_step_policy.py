"""What the integrator does with a step whose Newton does not converge (stall_tol, dt_force)
and how far one Newton update may turn a body (trust_rotation), on the ball-in-socket scene."""
from pathlib import Path

import numpy as np
import pytest
import yaml

from finger_sim.compile import load_model
from finger_sim.dynamics import Evaluation, evaluate
from finger_sim.integrator import MAX_MOVE, Integrator
from finger_sim.jacobian import body_radius
from finger_sim.simulate import Simulation
from finger_sim.spec import SpecError, validate_scene

SCENE = Path(__file__).resolve().parents[1] / "examples" / "socket.yaml"


def _sim(**integrator):
    m = load_model(SCENE)
    m.integrator.update(integrator)
    return m, Simulation(m)


def test_a_step_taken_with_its_best_iterate_reports_that_iterate_s_own_loads():
    """Every step fails (one Newton iteration against a tight residual) and is stepped across
    with its best iterate (dt_force 1 s). The loads the simulation then holds are the kept
    ones of that iterate: equal, to the last bit, to a fresh evaluation of the state."""
    m, sim = _sim(max_newton=1, residual_tol=0.0, position_tol=0.0, newton_tol=1e-14, dt_force=1.0)
    checked = 0
    for _ in range(30):
        forced = sim.forced
        sim.advance_to(sim.t + 1e-4)
        if sim.forced == forced:
            continue
        ev = Evaluation(m)
        evaluate(m, sim.t, sim.x, sim.q, sim.v, sim.w, ev, sim.integ.mesh_packs)
        for name in ("f", "tau", "pair_force", "pair_depth", "pair_volume", "pair_pieces"):
            np.testing.assert_array_equal(getattr(sim.ev, name), getattr(ev, name), err_msg=name)
        checked += 1
    assert checked >= 10 and sim.ev.pair_force[0] > 0.0


def test_stall_tol_steps_across_a_stalled_newton_instead_of_retrying_it():
    """Two Newton iterations with the scene's tolerances: without stall_tol some steps fail
    and are retried at a smaller dt (dt_force is below every step); with a stall_tol above
    the residuals reached, each such step is taken with its best iterate, none rejected."""
    common = dict(max_newton=2, dt_force=1e-9)
    _, strict = _sim(**common, stall_tol=0.0)
    strict.advance_to(2e-3)
    assert strict.rejected > 0 and strict.forced == 0
    _, loose = _sim(**common, stall_tol=1e6)
    loose.advance_to(2e-3)
    assert loose.rejected == 0 and loose.forced > 0
    assert np.all(np.isfinite(loose.x)) and loose.ev.pair_force[0] > 0.0


def test_trust_rotation_radius_limits_a_turn_to_max_move_at_the_body_radius():
    """rad: an update may turn a body by MAX_MOVE rad; radius: by MAX_MOVE mm at the body's
    radius, twice its radius of gyration (a solid ball of r 5 mm: 2 r sqrt(3/5) = 7.75 mm,
    about its faceted mesh's inertia)."""
    m = load_model(SCENE)
    b = m.body_index("ball")
    k = list(m.free_bodies).index(b)
    assert body_radius(m, b) == pytest.approx(2 * 5.0 * np.sqrt(3 / 5), rel=5e-3)
    lim = Integrator(m)._move_lim
    np.testing.assert_array_equal(lim, MAX_MOVE)
    m.integrator["trust_rotation"] = "radius"
    lim = Integrator(m)._move_lim
    np.testing.assert_array_equal(lim[6 * k:6 * k + 3], MAX_MOVE)
    np.testing.assert_allclose(lim[6 * k + 3:6 * k + 6], MAX_MOVE / body_radius(m, b), rtol=1e-15)


def test_an_unknown_trust_rotation_or_a_negative_stall_tol_is_named():
    data = yaml.safe_load(SCENE.read_text())
    data["integrator"] = {**data.get("integrator", {}), "trust_rotation": "degrees", "stall_tol": -1}
    with pytest.raises(SpecError) as err:
        validate_scene(data, "socket.yaml")
    text = str(err.value)
    assert "integrator.trust_rotation" in text and "'rad', 'radius'" in text
    assert "integrator.stall_tol" in text
