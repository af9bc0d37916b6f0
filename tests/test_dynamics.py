"""Integrator, joints and path elements against analytic or independent solutions."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from finger_sim.compile import compile_scene
from finger_sim.forces.path import path_forces
from finger_sim.quat import quat_to_mat
from finger_sim.simulate import Simulation
from finger_sim.spec import validate_scene


def model_of(scene):
    return compile_scene(validate_scene(scene, "test"))


def test_drag_decays_momentum_and_angular_momentum_exponentially():
    """Drag alpha: dp/dt = -alpha p and dL/dt = -alpha L (L about the COM, precession included)."""
    alpha = 2.0
    scene = {
        "integrator": {"dt": 1e-3, "dt_max": 1e-3, "theta": 0.5, "newton_tol": 1e-13, "position_tol": 1e-14,
                       "t_end": 1.0, "drag": alpha},
        "bodies": {"brick": {"mesh": {"primitive": "box", "extents": [10, 6, 3]}, "density": 1.0,
                             "velocity": [5.0, -2.0, 1.0], "angular_velocity": [60.0, 300.0, 30.0]}},
    }
    m = model_of(scene)
    sim = Simulation(m)
    b = m.free_bodies[0]
    p0, L0 = m.body_mass[b] * sim.v[b].copy(), sim.angular_momentum(about=sim.x[b].copy())
    sim.advance_to(1.0)
    decay = math.exp(-alpha * 1.0)
    p1, L1 = m.body_mass[b] * sim.v[b], sim.angular_momentum(about=sim.x[b])
    assert np.linalg.norm(p1 - decay * p0) / np.linalg.norm(decay * p0) < 1e-5
    assert np.linalg.norm(L1 - decay * L0) / np.linalg.norm(decay * L0) < 1e-5


def test_torque_free_asymmetric_body_keeps_angular_momentum_and_matches_euler():
    scene = {
        "integrator": {"dt": 1e-3, "dt_max": 1e-3, "theta": 0.5, "newton_tol": 1e-13, "position_tol": 1e-14, "t_end": 1.0},
        "bodies": {"brick": {"mesh": {"primitive": "box", "extents": [10, 6, 3]}, "density": 1.0,
                             "angular_velocity": [60.0, 300.0, 30.0]}},   # deg/s, near the unstable axis
    }
    m = model_of(scene)
    sim = Simulation(m)
    L0 = sim.angular_momentum()
    E0 = sim.kinetic_energy()
    sim.advance_to(1.0)
    L1 = sim.angular_momentum()
    assert np.linalg.norm(L1 - L0) / np.linalg.norm(L0) < 1e-8
    assert abs(sim.kinetic_energy() - E0) / E0 < 1e-3
    # independent reference: Euler's equations + quaternion kinematics, tight RK45
    b = 1
    I = m.body_inertia[b]
    Iinv = np.linalg.inv(I)

    def rhs(_t, y):
        q, wb = y[:4], y[4:]
        dw = Iinv @ (-np.cross(wb, I @ wb))
        w_, x_, y_, z_ = q
        ox, oy, oz = wb   # body-frame angular velocity: q_dot = 0.5 q (x) (0, w_body)
        dq = 0.5 * np.array([-x_ * ox - y_ * oy - z_ * oz, w_ * ox + y_ * oz - z_ * oy,
                             w_ * oy - x_ * oz + z_ * ox, w_ * oz + x_ * oy - y_ * ox])
        return np.concatenate([dq, dw])
    w_body0 = quat_to_mat(m.body_q0[b]).T @ m.body_w0[b]
    ref = solve_ivp(rhs, (0, 1.0), np.concatenate([m.body_q0[b], w_body0]), rtol=1e-11, atol=1e-12)
    R_ref = quat_to_mat(ref.y[:4, -1] / np.linalg.norm(ref.y[:4, -1]))
    R_sim = quat_to_mat(sim.q[b])
    ang = math.acos(min(1.0, (np.trace(R_ref.T @ R_sim) - 1) / 2))
    assert ang < 2e-3


def test_undamped_spring_mass_conserves_energy():
    k, mass = 1.0, 1.0            # N/mm, g  -> omega = 1000 rad/s
    scene = {
        "integrator": {"dt": 1e-4, "dt_max": 1e-4, "theta": 0.5, "newton_tol": 1e-12, "position_tol": 1e-12},
        "bodies": {"bob": {"mesh": {"primitive": "sphere", "radius": 1.0, "subdivisions": 2}, "mass": mass,
                           "position": [11.0, 0, 0]}},
        "elements": {"s": {"type": "spring", "stiffness": k, "rest_length": 10.0, "damping": 0.0,
                           "points": [{"body": "world", "point": [0, 0, 0]}, {"body": "bob", "point": [0, 0, 0]}]}},
    }
    m = model_of(scene)
    sim = Simulation(m)
    E0 = sim.kinetic_energy() + sim.ev.elem_energy.sum()
    assert E0 == pytest.approx(0.5 * k * 1.0 ** 2)
    xs = []
    for i in range(1, 201):
        sim.advance_to(i * 1e-4 * 5)
        xs.append(sim.x[1, 0])
        E = sim.kinetic_energy() + sim.ev.elem_energy.sum()
        assert abs(E - E0) / E0 < 1e-3
    # and it oscillates at sqrt(k/m): after one period x is back near 11
    period = 2 * math.pi / math.sqrt(k / (mass * 1e-6))
    sim2 = Simulation(m)
    sim2.advance_to(period)
    assert sim2.x[1, 0] == pytest.approx(11.0, abs=2e-3)


def test_revolute_pendulum_small_angle_period():
    L, r, g = 100.0, 2.0, 9806.65
    th0 = math.radians(2.0)
    scene = {
        "gravity": [0, -g, 0],
        "integrator": {"dt": 1e-3, "dt_max": 1e-3, "theta": 0.5},
        "bodies": {"bob": {"mesh": {"primitive": "sphere", "radius": r, "subdivisions": 3}, "density": 7.8,
                           "position": [L * math.sin(th0), -L * math.cos(th0), 0]}},
        "joints": {"pivot": {"type": "revolute", "parent": "world", "child": "bob", "anchor": [0, 0, 0],
                             "axis": [0, 0, 1]}},
    }
    m = model_of(scene)
    sim = Simulation(m)
    # compound pendulum with the bob's own inertia (mesh inertia, about its COM)
    I_com = m.body_inertia[1][2, 2]
    mass = m.body_mass[1]
    T_ref = 2 * math.pi * math.sqrt((I_com + mass * L * L) / (mass * g * L))
    ts, xs, errs = [], [], []
    dt_s = 1e-3
    for i in range(1, int(3.2 * T_ref / dt_s)):
        sim.advance_to(i * dt_s)
        ts.append(sim.t)
        xs.append(sim.x[1, 0])
        errs.append(sim.ev.joint_err_lin[0])
    ts, xs = np.array(ts), np.array(xs)
    # downward zero crossings (x from + to -), linearly interpolated
    idx = np.nonzero((xs[:-1] > 0) & (xs[1:] <= 0))[0]
    tc = ts[idx] - xs[idx] * (ts[idx + 1] - ts[idx]) / (xs[idx + 1] - xs[idx])
    T_sim = np.mean(np.diff(tc))
    assert len(tc) >= 3
    assert T_sim == pytest.approx(T_ref, rel=5e-3)
    assert max(errs) < 1e-3          # the joint holds to better than 1e-3 mm


def test_prismatic_drive_follows_ramp_under_load_and_joint_holds():
    """A block on a slider pulled by a displacement ramp against a 20 N/mm spring."""
    scene = {
        "integrator": {"dt": 1e-3, "dt_max": 1e-2, "theta": 1.0, "t_end": 1.0},
        "bodies": {"slider": {"mesh": {"primitive": "box", "extents": [4, 2, 2]}, "density": 1.0}},
        "joints": {"rail": {"type": "prismatic", "parent": "world", "child": "slider", "anchor": [0, 0, 0],
                            "axis": [1, 0, 0]}},
        "elements": {"s": {"type": "spring", "stiffness": 20.0, "rest_length": 10.0, "damping": 0.0,
                           "points": [{"body": "world", "point": [-10, 3, 0]},
                                      {"body": "slider", "point": [0, 0, 0]}]}},
        "loads": [{"type": "joint_displacement", "joint": "rail", "ramp": {"rate": 2.0, "end": 1.0}}],
    }
    m = model_of(scene)
    sim = Simulation(m)
    for t in (0.25, 0.5, 0.75, 1.0):
        sim.advance_to(t)
        s = sim.ev.joint_pos[0]
        assert s == pytest.approx(min(2.0 * t, 1.0), abs=1e-4)
        assert sim.ev.joint_err_lin[0] < 1e-3
        assert math.degrees(sim.ev.joint_err_rot[0]) < 1e-3
    # the drive carries the spring's axial pull (quasi-static)
    L = sim.ev.elem_len[0]
    d = np.array([1.0, 0, 0]) - np.array([-10.0, 3, 0])
    axial = 20.0 * (L - 10.0) * d[0] / np.linalg.norm(d)
    assert sim.ev.joint_force[0] == pytest.approx(axial, rel=1e-3)


def test_path_virtual_work_equals_tension_times_length_change():
    rng = np.random.default_rng(3)
    nb = 3
    x = rng.normal(size=(nb, 3)) * 10
    rot = np.array([quat_to_mat(q / np.linalg.norm(q)) for q in rng.normal(size=(nb, 4))])
    v = np.zeros((nb, 3))
    w = np.zeros((nb, 3))
    path_body = np.array([0, 1, 1, 2, 0], np.int64)
    path_pos = rng.normal(size=(5, 3)) * 3
    args = (np.array([0], np.int64), np.array([7.0]), np.array([1.0]), np.array([0.0]), np.array([0.0]),
            np.array([0], np.int64), np.array([1.0]), np.array([0], np.int64), np.array([5], np.int64),
            path_body, path_pos)

    def run(x, rot):
        f = np.zeros((nb, 3))
        tau = np.zeros((nb, 3))
        out = [np.zeros(1) for _ in range(4)]
        path_forces(*args, x, rot, v, w, f, tau, *out)
        return f, tau, out[0][0], out[2][0]
    f, tau, L0, T = run(x, rot)
    assert T > 0
    # small rigid motions of every body: F . dx + tau . dtheta = -T dL
    h = 1e-6
    dxs = rng.normal(size=(nb, 3))
    dth = rng.normal(size=(nb, 3))
    x1 = x + h * dxs
    from finger_sim.quat import quat_from_rotvec
    rot1 = np.array([quat_to_mat(quat_from_rotvec(h * dth[i])) @ rot[i] for i in range(nb)])
    _, _, L1, _ = run(x1, rot1)
    work = sum(f[i] @ dxs[i] + tau[i] @ dth[i] for i in range(nb)) * h
    assert work == pytest.approx(-T * (L1 - L0), rel=1e-5)


@pytest.mark.parametrize("kind", ["analytic", "fd"])
def test_both_newton_jacobians_give_the_same_spring_motion(kind):
    """The assembled Jacobian only changes how Newton converges, never the answer."""
    scene = {
        "integrator": {"dt": 1e-4, "dt_max": 1e-4, "theta": 1.0, "newton_tol": 1e-12, "jacobian": kind,
                       "max_newton": 40},
        "bodies": {"bob": {"mesh": {"primitive": "sphere", "radius": 1.0, "subdivisions": 2}, "mass": 1.0,
                           "position": [11.0, 0.5, 0]}},
        "elements": {"s": {"type": "spring", "stiffness": 1.0, "rest_length": 10.0, "damping": 0.001,
                           "points": [{"body": "world", "point": [0, 0, 0]}, {"body": "bob", "point": [0, 0, 0]}]}},
    }
    sim = Simulation(model_of(scene))
    sim.advance_to(2e-3)
    # reference: the same implicit Euler steps solved by scipy's root finder on the 2-D problem
    from scipy.optimize import fsolve
    m, k, c, l0, dt = 1e-6, 1.0, 0.001, 10.0, 1e-4
    x, v = np.array([11.0, 0.5]), np.zeros(2)
    for _ in range(20):
        def res(v1):
            x1 = x + dt * v1
            L = np.linalg.norm(x1)
            u = x1 / L
            F = -(k * (L - l0) + c * (u @ v1)) * u
            return m * (v1 - v) / dt - F
        v = fsolve(res, v, xtol=1e-10)
        x = x + dt * v
    assert np.allclose(sim.x[1, :2], x, atol=1e-7)


@pytest.mark.parametrize("kind", ["analytic", "fd"])
def test_hold_joint_is_a_torsion_spring_about_its_axis_and_leaves_the_rest_free(kind):
    """A hold keeps only the twist about its axis: a cube started 2 deg off its held angle
    swings about z with period 2 pi sqrt(I / kr), drifts at its initial velocity (no
    translation constraint), and keeps its spin about x (isotropic inertia, and no torque
    off the axis)."""
    kr, a0, dt = 1e-4, 2.0, 2e-5        # N mm/rad: a period of ~0.26 s for the 0.064 g cube
    scene = {
        "integrator": {"dt": dt, "dt_max": dt, "theta": 0.5, "newton_tol": 1e-12, "max_newton": 20,
                       "jacobian": kind},
        "bodies": {"cube": {"mesh": {"primitive": "box", "extents": [4, 4, 4]}, "density": 1.0,
                            "position": [1.0, 2.0, 3.0], "velocity": [3.0, -1.0, 2.0]}},
        "joints": {"h": {"type": "hold", "parent": "world", "child": "cube", "axis": [0, 0, 1],
                         "angle": a0, "rotational_stiffness": kr, "rotational_damping": 0.0}},
    }
    m = model_of(scene)
    I = m.body_inertia[1]
    assert np.allclose(I, I[0, 0] * np.eye(3), rtol=1e-9)
    T_ref = 2 * math.pi * math.sqrt(I[2, 2] / m.joint_kr[0])
    sim = Simulation(m)
    ts, tw = [], []
    for i in range(1, int(2.3 * T_ref / dt)):
        sim.advance_to(i * dt)
        ts.append(sim.t)
        tw.append(sim.ev.joint_pos[0])
    ts, tw = np.array(ts), np.array(tw)
    assert np.max(np.abs(tw)) == pytest.approx(math.radians(a0), rel=2e-3)     # no damping
    idx = np.nonzero((tw[:-1] < 0) & (tw[1:] >= 0))[0]
    tc = ts[idx] - tw[idx] * (ts[idx + 1] - ts[idx]) / (tw[idx + 1] - tw[idx])
    assert len(tc) >= 2
    assert np.mean(np.diff(tc)) == pytest.approx(T_ref, rel=2e-3)
    assert np.allclose(sim.x[1], np.array([1.0, 2.0, 3.0]) + sim.t * np.array([3.0, -1.0, 2.0]), atol=1e-9)
    assert np.allclose(sim.ev.f[1], 0.0, atol=1e-12)

    scene["bodies"]["cube"]["angular_velocity"] = [30.0, 0.0, 0.0]      # deg/s
    scene["joints"]["h"]["angle"] = 0.0
    sim = Simulation(model_of(scene))
    sim.advance_to(0.3 * T_ref)
    assert sim.w[1][0] == pytest.approx(math.radians(30.0), rel=1e-9)      # the swing is free
    assert abs(sim.ev.tau[1][0]) < 1e-12


def test_hold_jacobian_matches_finite_differences_between_two_turned_bodies():
    """The hold's analytic block (kr and cr about n, on both bodies) is dr/du: checked against
    finite differences of the step residual for two free, arbitrarily turned bodies at the
    held angle, with kr dt^2 far above the inertia so the hold dominates the Jacobian."""
    from finger_sim.integrator import Integrator
    scene = {
        "integrator": {"dt": 1e-3, "theta": 1.0, "jacobian": "analytic"},
        "bodies": {
            "a": {"mesh": {"primitive": "box", "extents": [4, 3, 2]}, "density": 1.0, "position": [0, 0, 0],
                  "orientation": [20.0, -35.0, 50.0]},
            "b": {"mesh": {"primitive": "box", "extents": [3, 2, 5]}, "density": 1.0, "position": [6, 1, -2],
                  "orientation": [-40.0, 15.0, 70.0]}},
        "joints": {"h": {"type": "hold", "parent": "a", "child": "b", "axis": [0.3, -0.5, 0.8],
                         "rotational_stiffness": 1e6, "rotational_damping": 50.0}},
    }
    m = model_of(scene)
    integ = Integrator(m)
    sim = Simulation(m)
    state, dt = sim.state, 1e-3
    u = integ.pack(sim.v, sim.w)
    F_old = (sim.ev.f.copy(), sim.ev.tau.copy())
    r0, new = integ.residual(0.0, state, dt, u, F_old, integ.ev)
    J_fd = integ.jacobian(0.0, state, dt, u, F_old, r0)
    J_an = integ.assembler.assemble(new, integ.ev, dt, integ.theta)
    rot = np.r_[3:6, 9:12]                    # the rotational dofs of the two bodies
    assert np.abs(J_fd[np.ix_(rot, rot)]).max() > 1e3 * np.abs(np.diag(J_fd)[:3]).max()   # the hold dominates
    assert np.allclose(J_an, J_fd, rtol=1e-4, atol=1e-6 * np.abs(J_fd).max())
