"""A ball pressed with 10 N into a concave spherical socket (radius gap 0.3 mm) settles
where K x = 10 N, centred (examples/socket.yaml; the concave socket mesh is used as is)."""
from pathlib import Path

import numpy as np
import pytest

from finger_sim.compile import load_model
from finger_sim.simulate import Simulation

SCENE = Path(__file__).resolve().parents[1] / "examples" / "socket.yaml"


# hybrid to 0.3 s: on some step paths the ball still swings by ~2 um until about 0.2 s (analytic
# contact stiffness, initial dt 1e-3 s: up to 2.7 um in the window ending at 0.2 s); over
# 0.28-0.3 s, five initial dt 0.9-1.1e-3 s give samples within 0.03-0.49 um of K x = 10 N and
# window means of -0.02 to +0.14 um (+0.004 um at the scene's 1e-3 s, which this test runs)
@pytest.mark.parametrize("jacobian, t_end, window", [("analytic", 0.01, 0.002), ("hybrid", 0.3, 0.02)])
def test_ball_settles_in_concave_socket(jacobian, t_end, window):
    m = load_model(SCENE)
    m.integrator["jacobian"] = jacobian
    sim = Simulation(m)
    b = m.body_index("ball")
    sim.advance_to(t_end - window)
    x_before = sim.x[b].copy()
    depth, force = [], []
    for t in np.linspace(t_end - 0.9 * window, t_end, 10):
        sim.advance_to(t)
        depth.append(sim.ev.pair_depth[0])
        force.append(sim.ev.pair_force[0])
    K = m.pair_k[0]
    x_expected = 10.0 / K                                   # 0.01 mm
    # the faceted force keeps the ball jittering about its rest in depth, in a pattern that
    # depends on the step sequence (hybrid, over five initial dt: 0.09-0.47 um before the
    # watertight crossing test, 0.2-1.06 um after); on average over the last ms it sits
    # where K x = 10 N. Every sample within 2 um, the mean within 0.1 um.
    assert np.all(np.abs(np.array(depth) - x_expected) < 2e-3)
    assert np.mean(depth) == pytest.approx(x_expected, abs=1e-4)
    assert np.mean(force) == pytest.approx(10.0, rel=0.005)
    # centred: started 0.058 mm off-centre, ends on the socket axis
    assert np.hypot(sim.x[b, 0], sim.x[b, 1]) < 0.005
    # and at the analytic height: cavity bottom -5.3 mm, ball radius 5 mm, sunk by x
    # (icosphere facets lie inside the true spheres by < 4 um, hence the tolerance)
    assert sim.x[b, 2] == pytest.approx(-0.3 - x_expected, abs=0.005)
    # at rest: the faceted force keeps it jittering at up to ~1.5 mm/s, in place, so rest
    # is judged by where it goes over the last ms, not by one velocity
    assert np.linalg.norm(sim.x[b] - x_before) < 5e-3


def test_contact_stiffness_has_the_geometric_stiffness_of_a_ball_in_its_socket():
    """Pressed with F along -z at depth x, a ball in a socket of radius gap g is pushed back
    sideways by F n(theta): a lateral offset d turns the normal by d / (g + x), so
    dF_lat/dd = F / (g + x) (about 32 N/mm); along z the normal stiffness is K."""
    from finger_sim.jacobian import JacobianAssembler, contact_stiffness
    m = load_model(SCENE)
    sim = Simulation(m)
    b = m.body_index("ball")
    sim.x[b] = [0.0, 0.0, -0.3 - 0.01]             # centred, 0.01 mm deep
    sim.integ.evaluate(0.0, sim.x, sim.q, sim.v, sim.w)
    F = sim.ev.pair_force[0]
    assert F == pytest.approx(10.0, rel=0.02)
    a = JacobianAssembler(m, m.free_bodies)
    # a 3 um secant spans the facet-scale kinks: at 1 um the entries read 34-37 N/mm and
    # depend on which of two equidistant facets the closest-point search picks at this
    # symmetric pose (a 1e-15 change of the centroid flips it); at 0.05 um 77 N/mm
    K = contact_stiffness(m, sim.integ.mesh_packs, a.col, a.ndof, sim.x, sim.q, sim.ev.pair_depth, step=3e-3)
    c = a.col[b]
    lateral = F / (0.3 + sim.ev.pair_depth[0])
    assert K[c, c] == pytest.approx(lateral, rel=0.1)
    assert K[c + 1, c + 1] == pytest.approx(lateral, rel=0.1)
    assert K[c + 2, c + 2] == pytest.approx(m.pair_k[0], rel=0.05)


def _free_socket_model(normal=None):
    """The socket scene with the socket free and tilted, the ball pressed in off-centre
    (normal: the contact's normal mode instead of the scene's)."""
    import yaml
    from finger_sim.compile import compile_scene
    from finger_sim.spec import validate_scene
    scene = yaml.safe_load(SCENE.read_text())
    if normal is not None:
        scene["contacts"][0]["normal"] = normal
    scene["bodies"]["socket"] = {"mesh": scene["bodies"]["socket"]["mesh"], "density": 1.9,
                                 "orientation": [4.0, -3.0, 10.0]}
    scene["bodies"]["ball"]["position"] = [0.4, -0.2, -0.25]
    return compile_scene(validate_scene(scene, "free_socket"))


def test_contact_stiffness_of_two_free_bodies_from_one_bodys_differences():
    """The second free body's columns of the contact stiffness come from the first body's
    differences and the loads' dependence on the relative pose alone: they must match
    differencing the second body itself (a small step, below the facets' kinks), here for a
    tilted free socket pressed off-centre by a ball (forces and torques on both)."""
    from finger_sim.jacobian import JacobianAssembler, contact_stiffness
    m = _free_socket_model()
    sim = Simulation(m)
    sim.integ.evaluate(0.0, sim.x, sim.q, sim.v, sim.w)
    assert sim.ev.pair_force[0] > 1.0
    a = JacobianAssembler(m, m.free_bodies)
    args = (m, sim.integ.mesh_packs, a.col, a.ndof, sim.x, sim.q, sim.ev.pair_depth)
    K_full = contact_stiffness(*args, step=1e-5, full=True)
    K = contact_stiffness(*args, step=1e-5)
    c2 = a.col[m.pair_b2[0]]
    # the derived block is not trivially small, and it matches
    assert np.abs(K_full[:, c2 + 3:c2 + 6]).max() > 100.0
    assert np.abs(K - K_full).max() < 1e-3 * np.abs(K_full).max()


def test_contact_stiffness_from_the_reported_pieces_is_the_recomputed_one():
    """The integrator hands contact_stiffness the pieces its evaluation reported at the pose;
    the loads at rest rebuilt from them must be exactly those of a new overlap computation
    at v = w = 0, even when the evaluation had the body moving (damping in its force), so
    the stiffness is the same to the last bit: a tilted free socket pressed off-centre."""
    from finger_sim.jacobian import JacobianAssembler, contact_stiffness
    m = _free_socket_model()
    sim = Simulation(m)
    b = m.body_index("ball")
    sim.v[b] = [3.0, -1.0, -20.0]       # mm/s: pressing in, so C x_dot adds to the force
    sim.w[b] = [0.5, 0.2, -0.1]
    ev = sim.integ.evaluate(0.0, sim.x, sim.q, sim.v, sim.w)
    assert ev.pair_npieces[0] >= 1
    static = m.pair_k[0] * ev.pair_pieces[0, 0, 13] ** m.pair_e[0]
    assert ev.pair_pieces[0, 0, 15] > static + 0.01         # the evaluation's force was damped
    a = JacobianAssembler(m, m.free_bodies)
    args = (m, sim.integ.mesh_packs, a.col, a.ndof, sim.x, sim.q, ev.pair_depth)
    K_new = contact_stiffness(*args, step=1e-4)
    K_rep = contact_stiffness(*args, step=1e-4, pieces=ev.pair_pieces, npieces=ev.pair_npieces)
    assert np.abs(K_new).max() > 100.0
    assert np.array_equal(K_rep, K_new)


def test_loads_held_after_each_step_are_those_of_the_state_it_returns():
    """A converged Newton step keeps its current iterate (no extra evaluation for the
    negligible last update): the forces it reports must be the forces at that state."""
    m = load_model(SCENE)
    sim = Simulation(m)
    b = m.body_index("ball")
    for t in (0.002, 0.004, 0.006):
        sim.advance_to(t)
        f, tau, depth = sim.ev.f[b].copy(), sim.ev.tau[b].copy(), sim.ev.pair_depth[0]
        ev = sim.integ.evaluate(sim.t, sim.x, sim.q, sim.v, sim.w, sim.integ._ev_trial)
        np.testing.assert_allclose(ev.f[b], f, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(ev.tau[b], tau, rtol=1e-9, atol=1e-9)
        assert ev.pair_depth[0] == depth


@pytest.mark.parametrize("normal", ["smooth", "p1p2"])
def test_analytic_contact_stiffness_is_the_limit_of_the_differences(normal):
    """The exact derivative of the faceted contact loads (law.pair_stiffness: the centroid
    moved by Reynolds transport of B's surface inside A, the closest points on their faces,
    the normal with them: interpolated vertex normals, or P1 -> P2) against one-sided
    differences of the loads: both free bodies' columns of a tilted free socket pressed
    off-centre by a ball. The differences' error shrinks with their step (first order)
    towards the analytic matrix."""
    from finger_sim.jacobian import JacobianAssembler, contact_stiffness
    m = _free_socket_model(normal)
    sim = Simulation(m)
    sim.integ.evaluate(0.0, sim.x, sim.q, sim.v, sim.w)
    a = JacobianAssembler(m, m.free_bodies)
    args = (m, sim.integ.mesh_packs, a.col, a.ndof, sim.x, sim.q, sim.ev.pair_depth)
    K_an = contact_stiffness(*args, analytic=True)
    scale = np.abs(K_an).max()
    assert scale > 100.0
    err = [np.abs(contact_stiffness(*args, step=h, full=True) - K_an).max() / scale for h in (1e-4, 1e-5)]
    assert err[1] < 1e-4            # measured 2.9e-6 (and 2.9e-5 at 1e-4, 2.9e-7 at 1e-6)
    assert err[1] < 0.2 * err[0]


def test_analytic_contact_stiffness_of_a_ball_on_a_plane():
    """A ball (r = 5) pressed h = 0.05 mm into a flat block: F = K x along the plane's normal,
    so the ball's stiffness is K along z and nothing sideways (a plane turns no normal:
    no geometric stiffness), and the block feels the opposite."""
    from finger_sim.compile import compile_scene
    from finger_sim.jacobian import JacobianAssembler, contact_stiffness
    from finger_sim.spec import validate_scene
    h = 0.05
    scene = {"name": "ball_on_plane",
             "bodies": {"block": {"mesh": {"primitive": "box", "extents": [20, 20, 4]}, "mass": 1.0,
                                  "position": [0.0, 0.0, -2.0]},
                        "ball": {"mesh": {"primitive": "sphere", "radius": 5, "subdivisions": 5}, "mass": 1.0,
                                 "position": [0.13, -0.07, 5.0 - h]}},
             "contacts": [{"bodies": ["ball", "block"], "stiffness": 1000, "exponent": 1, "normal": "smooth"}]}
    m = compile_scene(validate_scene(scene, "ball_on_plane"))
    sim = Simulation(m)
    sim.integ.evaluate(0.0, sim.x, sim.q, sim.v, sim.w)
    a = JacobianAssembler(m, m.free_bodies)
    K = contact_stiffness(m, sim.integ.mesh_packs, a.col, a.ndof, sim.x, sim.q, sim.ev.pair_depth, analytic=True)
    ball, block = a.col[m.body_index("ball")], a.col[m.body_index("block")]
    k = m.pair_k[0]
    x = sim.ev.pair_depth[0]
    assert x == pytest.approx(h, rel=0.02)
    assert K[ball + 2, ball + 2] == pytest.approx(k, rel=0.01)
    assert K[block + 2, ball + 2] == pytest.approx(-k, rel=0.01)
    assert abs(K[ball, ball]) < 0.01 * k and abs(K[ball + 1, ball + 1]) < 0.01 * k
    assert abs(K[ball + 2, ball]) < 0.01 * k and abs(K[ball, ball + 2]) < 0.01 * k


def test_analytic_contact_stiffness_from_the_evaluation_is_the_recomputed_one():
    """The step's first evaluation brings the pairs' analytic stiffness (evaluate(jac=True),
    Evaluation.pair_jac) even with the bodies moving; handed to contact_stiffness with the
    pieces it reported, it must give the stiffness of a new overlap computation at rest to
    the last bit (the derivative is of the static loads: damping plays no part)."""
    from finger_sim.jacobian import JacobianAssembler, contact_stiffness
    m = _free_socket_model()
    sim = Simulation(m)
    b = m.body_index("ball")
    sim.v[b] = [3.0, -1.0, -20.0]
    sim.w[b] = [0.5, 0.2, -0.1]
    ev = sim.integ.evaluate(0.0, sim.x, sim.q, sim.v, sim.w, jac=True)
    assert np.abs(ev.pair_jac[0]).max() > 100.0
    a = JacobianAssembler(m, m.free_bodies)
    args = (m, sim.integ.mesh_packs, a.col, a.ndof, sim.x, sim.q, ev.pair_depth)
    K_new = contact_stiffness(*args, analytic=True)
    K_ev = contact_stiffness(*args, analytic=True, pieces=ev.pair_pieces, npieces=ev.pair_npieces,
                             jacs=ev.pair_jac)
    assert np.array_equal(K_ev, K_new)
