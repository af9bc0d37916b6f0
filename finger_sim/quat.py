"""Quaternion algebra, one convention: unit quaternions as (w, x, y, z), active rotations.

Angular velocities are world-frame vectors (rad/s); q_dot = 0.5 * (0, w) (x) q.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def quat_mul(a, b):
    aw, ax, ay, az = a[0], a[1], a[2], a[3]
    bw, bx, by, bz = b[0], b[1], b[2], b[3]
    return np.array([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw])


@njit(cache=True)
def quat_conj(q):
    return np.array([q[0], -q[1], -q[2], -q[3]])


@njit(cache=True)
def quat_to_mat(q):
    w, x, y, z = q[0], q[1], q[2], q[3]
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


@njit(cache=True)
def quat_from_rotvec(r):
    """exp map: rotation vector (rad) -> unit quaternion."""
    ang = math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
    if ang < 1e-12:
        return np.array([1.0, 0.5 * r[0], 0.5 * r[1], 0.5 * r[2]]) / math.sqrt(1.0 + 0.25 * ang * ang)
    s = math.sin(0.5 * ang) / ang
    return np.array([math.cos(0.5 * ang), s * r[0], s * r[1], s * r[2]])


@njit(cache=True)
def quat_to_rotvec(q):
    """log map: unit quaternion -> rotation vector (rad), angle in [0, pi]."""
    w = q[0]
    v = q[1:4].copy()
    if w < 0.0:
        w = -w
        v = -v
    s = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if s < 1e-12:
        return 2.0 * v
    ang = 2.0 * math.atan2(s, w)
    return v * (ang / s)


@njit(cache=True)
def quat_normalize(q):
    return q / math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])


@njit(cache=True)
def skew(a):
    """[a]x, the matrix of a x .: skew(a) @ b == a x b."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def quat_from_mat(R: np.ndarray) -> np.ndarray:
    """Rotation matrix -> unit quaternion (w >= 0), plain numpy."""
    from scipy.spatial.transform import Rotation
    x, y, z, w = Rotation.from_matrix(R).as_quat()
    q = np.array([w, x, y, z])
    return q if w >= 0 else -q


def quat_from_euler_deg(xyz_deg) -> np.ndarray:
    """Intrinsic-free fixed-axis x, then y, then z rotation in degrees -> quaternion."""
    from scipy.spatial.transform import Rotation
    x, y, z, w = Rotation.from_euler("xyz", xyz_deg, degrees=True).as_quat()
    return np.array([w, x, y, z])
