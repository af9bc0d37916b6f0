"""Analytic tendon excursion models for the comparison plots (MODEL.md section 6, P3).

theta in radians, lengths in mm, excursion in mm, moment arm in mm/rad::

    L1   exc = R theta                              (tendon on a pulley of radius R)
    L2   exc = 2 R sin(theta/2)                      (straight tendon, chord of the arc)
    L3   exc = theta d + y (2 - theta / tan(theta/2))  (limit 0 at theta -> 0)
    An & Chao  change of the distance between two control points
    Fischer    exc = (R + R' theta) theta
    Armstrong & Chaffin regression (X5 = joint angle in deg from full flexion,
    X4 = joint thickness mm, X1 = 1 for PIP, X2 = 1 for DIP, X3 = 1 for FDP):
      exc = 0.1034 X5 + 0.004211 X4 X5 - 0.0162 X3 X5 - 0.03043 X1 X5
            - 0.06818 X2 X5 + 0.03679 X1 X3 X5
    moment arm = d exc / d theta (numerical)

All functions accept scalars or numpy arrays (broadcasting); pure numpy.
"""
from __future__ import annotations

import numpy as np

__all__ = ["l1", "l2", "l3", "an_chao", "fischer", "armstrong_chaffin", "moment_arm"]


def _ret(x):
    x = np.asarray(x, dtype=float)
    return float(x) if x.ndim == 0 else x


def l1(theta, R):
    """L1: exc = R theta (mm)."""
    return _ret(np.asarray(R, dtype=float) * np.asarray(theta, dtype=float))


def l2(theta, R):
    """L2: exc = 2 R sin(theta/2) (mm)."""
    return _ret(2.0 * np.asarray(R, dtype=float) * np.sin(0.5 * np.asarray(theta, dtype=float)))


def l3(theta, d, y):
    """L3: exc = theta d + y (2 - theta / tan(theta/2)) (mm).

    Near theta = 0, 2 - theta/tan(theta/2) = theta^2/6 + theta^4/360 + theta^6/15120 + ...
    is used (|theta| < 1e-2), so theta = 0 gives 0 and there is no 0/0.
    """
    th = np.asarray(theta, dtype=float)
    small = np.abs(th) < 1e-2
    ts = np.where(small, 1.0, th)                      # safe argument for the closed form
    closed = 2.0 - ts / np.tan(0.5 * ts)
    t2 = th * th
    series = t2 / 6.0 + t2 * t2 / 360.0 + t2 * t2 * t2 / 15120.0
    bracket = np.where(small, series, closed)
    return _ret(th * np.asarray(d, dtype=float) + np.asarray(y, dtype=float) * bracket)


def an_chao(p_a, p_b, shortening=False):
    """An & Chao: change of the distance between two control-point trajectories.

    p_a, p_b: (n, 3) positions (mm) of the two control points over the motion, in any
    one common frame.  Returns (n,) d_i - d_0 with d_i = |p_a(i) - p_b(i)| (lengthening
    positive), or d_0 - d_i with ``shortening=True`` (the excursion of a tendon pulled
    proximally as the path over the joint shortens, e.g. a flexor in flexion).
    """
    a = np.atleast_2d(np.asarray(p_a, dtype=float))
    b = np.atleast_2d(np.asarray(p_b, dtype=float))
    if a.shape != b.shape or a.shape[-1] != 3:
        raise ValueError(f"an_chao: p_a and p_b must both be (n, 3), got {a.shape} and {b.shape}")
    dist = np.linalg.norm(a - b, axis=-1)
    change = dist - dist[0]
    return -change if shortening else change


def fischer(theta, R, R_prime):
    """Fischer: exc = (R + R' theta) theta (mm; R mm, R' mm/rad)."""
    th = np.asarray(theta, dtype=float)
    return _ret((np.asarray(R, dtype=float) + np.asarray(R_prime, dtype=float) * th) * th)


_AC_JOINTS = {"PIP": (1.0, 0.0), "DIP": (0.0, 1.0), "MCP": (0.0, 0.0)}
_AC_TENDONS = {"FDP": 1.0, "FDS": 0.0}


def armstrong_chaffin(angle_from_full_flexion_deg, thickness_mm, joint, tendon="FDP"):
    """Armstrong & Chaffin excursion regression (mm), exactly as MODEL.md section 6.

    angle_from_full_flexion_deg = X5 (deg), thickness_mm = X4 (mm); joint "PIP"
    (X1 = 1), "DIP" (X2 = 1) or "MCP" (X1 = X2 = 0); tendon "FDP" (X3 = 1) or "FDS"
    (X3 = 0).  The result is linear in X5, i.e. a constant moment arm of
    d exc / d X5 * 180/pi mm/rad; it is measured from full flexion (0 there).
    """
    j = str(joint).upper()
    t = str(tendon).upper()
    if j not in _AC_JOINTS:
        raise ValueError(f"armstrong_chaffin: joint must be one of {sorted(_AC_JOINTS)}, got {joint!r}")
    if t not in _AC_TENDONS:
        raise ValueError(f"armstrong_chaffin: tendon must be one of {sorted(_AC_TENDONS)}, got {tendon!r}")
    x1, x2 = _AC_JOINTS[j]
    x3 = _AC_TENDONS[t]
    x4 = np.asarray(thickness_mm, dtype=float)
    x5 = np.asarray(angle_from_full_flexion_deg, dtype=float)
    exc = (0.1034 * x5 + 0.004211 * x4 * x5 - 0.0162 * x3 * x5 - 0.03043 * x1 * x5
           - 0.06818 * x2 * x5 + 0.03679 * x1 * x3 * x5)
    return _ret(exc)


def moment_arm(theta, exc):
    """Instantaneous moment arm d exc / d theta (mm/rad) by second-order finite
    differences (np.gradient, non-uniform spacing allowed).  theta (rad) strictly
    monotonic, at least 2 samples."""
    th = np.asarray(theta, dtype=float).ravel()
    e = np.asarray(exc, dtype=float).ravel()
    if th.shape != e.shape or th.size < 2:
        raise ValueError(f"moment_arm: theta and exc must be equal-length with >= 2 samples, "
                         f"got {th.size} and {e.size}")
    dth = np.diff(th)
    if not (np.all(dth > 0) or np.all(dth < 0)):
        raise ValueError("moment_arm: theta must be strictly monotonic")
    return np.gradient(e, th, edge_order=2 if th.size >= 3 else 1)
