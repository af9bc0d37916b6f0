"""Finite helical axes on synthetic screw motions whose axis is known exactly."""
import math

import numpy as np
import pytest

from finger_sim.analysis.fha import (
    axis_angle_to_reference, helical_axes, matrix_to_quat, quat_multiply, quat_to_matrix,
    sample_at_flexion_steps, slerp, smooth_poses,
)


def axis_angle_quat(n, angle):
    n = np.asarray(n, float) / np.linalg.norm(n)
    return np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * n])


def rodrigues(n, angle):
    """Rotation matrix about unit n by angle, written independently of the quaternion code."""
    n = np.asarray(n, float) / np.linalg.norm(n)
    k = np.array([[0, -n[2], n[1]], [n[2], 0, -n[0]], [-n[1], n[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


# Known screw: direction N, passing through A (not the nearest point), pitch P mm/rad.
N = np.array([0.3, -0.5, 0.81])
N /= np.linalg.norm(N)
A = np.array([4.0, 12.0, -3.0])
A_NEAREST = A - (A @ N) * N               # axis point nearest the origin
PITCH = 0.37
R0 = rodrigues([1.0, 2.0, 0.5], 0.7)      # arbitrary initial pose
P0 = np.array([1.5, -2.0, 30.0])


def screw_poses(angles, n=N, a=A, pitch=PITCH):
    """Body pose after turning by `angle` about the screw (n, a) with translation pitch*angle."""
    rots, pos = [], []
    for th in angles:
        S = rodrigues(n, th)
        rots.append(S @ R0)
        pos.append(S @ (P0 - a) + a + pitch * th * n)
    return np.array(rots), np.array(pos)


ANGLES = np.radians(np.array([0.0, 1.0, 2.0, 3.5, 7.0, 7.2, 20.0, 50.0, 95.0]))


@pytest.mark.parametrize("as_quat", [False, True])
def test_screw_recovered_exactly(as_quat):
    rots, pos = screw_poses(ANGLES)
    rot_in = matrix_to_quat(rots) if as_quat else rots
    ax = helical_axes(rot_in, pos)
    dphi = np.diff(ANGLES)
    np.testing.assert_allclose(ax["n"], np.tile(N, (len(dphi), 1)), atol=1e-9)
    np.testing.assert_allclose(ax["phi"], dphi, atol=1e-9)
    np.testing.assert_allclose(ax["translation"], PITCH * dphi, atol=1e-9)
    np.testing.assert_allclose(ax["point"], np.tile(A_NEAREST, (len(dphi), 1)), atol=1e-9)
    np.testing.assert_allclose(ax["point"] @ N, 0.0, atol=1e-9)
    # the screw relation x(i+1) - r_o = H (x(i) - r_o) + L n holds for a body point
    xb = np.array([2.0, -1.0, 5.0])
    x = np.einsum("nij,j->ni", rots, xb) + pos
    for i in range(len(dphi)):
        lhs = x[i + 1] - ax["point"][i]
        rhs = ax["H"][i] @ (x[i] - ax["point"][i]) + ax["translation"][i] * ax["n"][i]
        np.testing.assert_allclose(lhs, rhs, atol=1e-9)


def test_sign_is_consistent_for_back_and_forth_motion():
    angles = np.radians([0.0, 10.0, 25.0, 40.0, 30.0, 45.0])   # one backward step
    rots, pos = screw_poses(angles)
    ax = helical_axes(rots, pos)
    np.testing.assert_allclose(ax["n"], np.tile(N, (5, 1)), atol=1e-9)   # net motion positive
    np.testing.assert_allclose(ax["phi"], np.diff(angles), atol=1e-9)
    np.testing.assert_allclose(ax["translation"], PITCH * np.diff(angles), atol=1e-9)
    np.testing.assert_allclose(ax["point"], np.tile(A_NEAREST, (5, 1)), atol=1e-9)
    # explicit reference flips the convention: n -> -n, phi -> -phi, L -> -L, point kept
    ax2 = helical_axes(rots, pos, reference=-N)
    np.testing.assert_allclose(ax2["n"], -ax["n"], atol=1e-12)
    np.testing.assert_allclose(ax2["phi"], -ax["phi"], atol=1e-12)
    np.testing.assert_allclose(ax2["translation"], -ax["translation"], atol=1e-12)
    np.testing.assert_allclose(ax2["point"], ax["point"], atol=1e-9)


def test_pure_translation_interval_is_undefined():
    rots = np.array([np.eye(3), np.eye(3), rodrigues(N, 0.1)])
    pos = np.array([[0.0, 0, 0], [1.0, 0, 0], [1.0, 0, 0]])
    ax = helical_axes(rots, pos)
    assert np.all(np.isnan(ax["n"][0])) and np.all(np.isnan(ax["point"][0]))
    assert ax["phi"][0] == 0.0
    assert np.allclose(ax["n"][1], N) and ax["phi"][1] == pytest.approx(0.1)


def test_axis_angle_to_reference():
    a = np.radians([0.0, 5.0, 30.0, 90.0, 150.0])
    axes = np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=1)
    np.testing.assert_allclose(axis_angle_to_reference(axes), [0, 5, 30, 90, 150], atol=1e-12)
    np.testing.assert_allclose(axis_angle_to_reference({"n": axes}, ref=[0, 1, 0]),
                               [90, 85, 60, 0, 60], atol=1e-12)


def test_quaternion_helpers_consistent():
    q = axis_angle_quat([1, 2, 3], 0.9)
    np.testing.assert_allclose(quat_to_matrix(q), rodrigues([1, 2, 3], 0.9), atol=1e-14)
    np.testing.assert_allclose(matrix_to_quat(rodrigues([1, 2, 3], 0.9)), q, atol=1e-14)
    # near-180 deg rotations (Shepperd branches)
    for n in ([1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]):
        R = rodrigues(n, 3.1)
        np.testing.assert_allclose(quat_to_matrix(matrix_to_quat(R)), R, atol=1e-13)
    q2 = axis_angle_quat([0, 0, 1], 0.3)
    np.testing.assert_allclose(quat_to_matrix(quat_multiply(q, q2)),
                               rodrigues([1, 2, 3], 0.9) @ rodrigues([0, 0, 1], 0.3), atol=1e-14)
    # slerp halfway along a fixed axis = half the angle
    np.testing.assert_allclose(slerp(axis_angle_quat(N, 0.2), axis_angle_quat(N, 0.6), 0.5),
                               axis_angle_quat(N, 0.4), atol=1e-14)


def test_sample_at_flexion_steps():
    # flexion (deg) recorded at irregular samples; the rotation angle is the flexion
    rng = np.random.default_rng(3)
    flex = np.sort(np.concatenate([[-0.3, 40.6], rng.uniform(-0.3, 40.6, 60)]))
    rots, pos = screw_poses(np.radians(flex))
    grid, qg, pg = sample_at_flexion_steps(flex, rots, pos, step_deg=1.0)
    np.testing.assert_allclose(grid, np.arange(0.0, 41.0))
    # slerp between two poses about one fixed axis is exact
    q_exact = matrix_to_quat(screw_poses(np.radians(grid))[0])
    q_exact *= np.sign(np.sum(q_exact * qg, axis=1))[:, None]
    np.testing.assert_allclose(qg, q_exact, atol=1e-12)
    # FHA of the resampled poses: exactly 1 deg per step about the true axis
    ax = helical_axes(qg, screw_poses(np.radians(grid))[1])
    np.testing.assert_allclose(ax["phi"], math.radians(1.0), atol=1e-9)
    np.testing.assert_allclose(ax["n"], np.tile(N, (40, 1)), atol=1e-9)
    # positions are linearly interpolated: exact for a motion linear in flexion
    pos_lin = np.outer(flex, [0.1, -0.2, 0.05]) + [1.0, 2.0, 3.0]
    _, _, pl = sample_at_flexion_steps(flex[::-1], rots[::-1], pos_lin[::-1])   # decreasing ok
    np.testing.assert_allclose(pl, np.outer(grid, [0.1, -0.2, 0.05]) + [1.0, 2.0, 3.0], atol=1e-12)
    with pytest.raises(ValueError):
        sample_at_flexion_steps(np.r_[flex[:5], flex[3]], rots[:6], pos[:6])


def test_smooth_poses_recovers_smooth_motion():
    rng = np.random.default_rng(4)
    flex = np.linspace(0.0, 90.0, 181)
    rots, pos = screw_poses(np.radians(flex))
    q_true = matrix_to_quat(rots)
    q_noisy = q_true + rng.normal(0.0, 2e-4, q_true.shape)
    q_noisy[::2] *= -1.0                           # sign flips must not matter
    p_noisy = pos + rng.normal(0.0, 0.01, pos.shape)
    sm = smooth_poses(flex, q_noisy, p_noisy, order=3)
    assert np.all(sm["r2_quat"] > 0.999), sm["r2_quat"]
    assert np.all(sm["r2_pos"] > 0.999), sm["r2_pos"]
    qs = sm["quats"] * np.sign(np.sum(sm["quats"] * q_true, axis=1))[:, None]
    np.testing.assert_allclose(np.linalg.norm(sm["quats"], axis=1), 1.0, atol=1e-14)
    assert np.max(np.abs(qs - q_true)) < 5e-4
    assert np.max(np.abs(sm["positions"] - pos)) < 0.05
    assert sm["coefs_quat"].shape == (4, 4) and sm["coefs_pos"].shape == (3, 4)
    # FHA over 10 deg steps of the smoothed poses is close to the true axis
    ax = helical_axes(sm["quats"][::20], sm["positions"][::20])
    assert np.max(axis_angle_to_reference(ax, ref=N)) < 1.0
    # evaluation at given flexion values
    sm2 = smooth_poses(flex, q_noisy, p_noisy, order=3, at=[10.0, 20.0])
    np.testing.assert_allclose(sm2["positions"], sm["positions"][[20, 40]], atol=1e-12)
