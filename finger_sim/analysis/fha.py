r"""Finite helical axes (FHA) of a relative motion, resampling and smoothing of poses.

Pose convention
---------------
A pose i is the unit quaternion q_i (w, x, y, z) -- or rotation matrix R_i -- and the
position p_i (mm) of the moving body's frame in the reference frame (MP relative to PP
for protocol P2)::

    x_ref = R_i x_body + p_i

Finite helical axis between poses i and i+1 (MODEL.md section 5)
----------------------------------------------------------------
A material point moves as x_(i+1) = H x_i + d with H = R_(i+1) R_i^T and
d = p_(i+1) - H p_i.  Written as a screw about the axis (unit direction n, point r_o)::

    x_(i+1) - r_o = H (x_i - r_o) + L n

phi is H's rotation angle about n, L = n . d the translation along n, and r_o, the
point of the axis nearest the origin (r_o . n = 0), solves (I - H) r_o = d - L n in the
plane normal to n, in closed form::

    r_o = d_perp / 2 + cot(phi/2) (n x d_perp) / 2,      d_perp = d - (n . d) n

n and phi come from the relative quaternion q_(i+1) q_i^* (atan2 form: accurate for the
1 deg steps used in P2).  The sign of (n, phi, L) is chosen consistently over the
intervals: n positive along ``reference`` if given, else along the angle-weighted mean
axis (so the net rotation is positive); r_o does not depend on that sign.  Intervals
with a rotation below ``min_angle`` have no defined axis: n and r_o are NaN, phi 0 and L NaN.

Units: positions mm, angles rad (helical_axes) or deg where the name says so.
Pure numpy/scipy, no engine dependency.
"""
from __future__ import annotations

import numpy as np

from .fits import polyfit_r2

__all__ = [
    "quat_to_matrix",
    "matrix_to_quat",
    "quat_multiply",
    "quat_conjugate",
    "make_continuous",
    "slerp",
    "helical_axes",
    "axis_angle_to_reference",
    "sample_at_flexion_steps",
    "smooth_poses",
]


# ------------------------------------------------------------------ quaternion helpers
def quat_to_matrix(q):
    """(..., 4) quaternions wxyz (normalised here) -> (..., 3, 3) rotation matrices."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    r = np.empty(q.shape[:-1] + (3, 3))
    r[..., 0, 0] = 1 - 2 * (y * y + z * z)
    r[..., 0, 1] = 2 * (x * y - w * z)
    r[..., 0, 2] = 2 * (x * z + w * y)
    r[..., 1, 0] = 2 * (x * y + w * z)
    r[..., 1, 1] = 1 - 2 * (x * x + z * z)
    r[..., 1, 2] = 2 * (y * z - w * x)
    r[..., 2, 0] = 2 * (x * z - w * y)
    r[..., 2, 1] = 2 * (y * z + w * x)
    r[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return r


def matrix_to_quat(r):
    """(..., 3, 3) rotation matrices -> (..., 4) unit quaternions wxyz with w >= 0
    (Shepperd's method: the largest of w, x, y, z is computed first)."""
    r = np.asarray(r, dtype=float)
    flat = r.reshape(-1, 3, 3)
    out = np.empty((flat.shape[0], 4))
    for k, m in enumerate(flat):
        tr = m[0, 0] + m[1, 1] + m[2, 2]
        i = int(np.argmax([tr, m[0, 0], m[1, 1], m[2, 2]]))
        if i == 0:
            s = 2.0 * np.sqrt(1.0 + tr)
            q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
        elif i == 1:
            s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
            q = [(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s]
        elif i == 2:
            s = 2.0 * np.sqrt(1.0 - m[0, 0] + m[1, 1] - m[2, 2])
            q = [(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s]
        else:
            s = 2.0 * np.sqrt(1.0 - m[0, 0] - m[1, 1] + m[2, 2])
            q = [(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s]
        q = np.asarray(q)
        q /= np.linalg.norm(q)
        out[k] = -q if q[0] < 0 else q
    return out.reshape(r.shape[:-2] + (4,))


def quat_multiply(a, b):
    """Hamilton product a b of (..., 4) wxyz quaternions (R(a b) = R(a) R(b))."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ], axis=-1)


def quat_conjugate(q):
    q = np.array(q, dtype=float)
    q[..., 1:] *= -1.0
    return q


def make_continuous(quats):
    """Flip signs along a (n, 4) sequence so consecutive quaternions have q_i . q_(i-1) >= 0
    (q and -q are the same rotation); the first keeps its sign."""
    q = np.array(quats, dtype=float)
    for i in range(1, len(q)):
        if np.dot(q[i], q[i - 1]) < 0.0:
            q[i] = -q[i]
    return q


def slerp(q0, q1, f):
    """Spherical linear interpolation between unit quaternions (..., 4), fraction f in [0, 1],
    along the shorter arc.  Accurate for nearly equal quaternions."""
    q0 = np.asarray(q0, dtype=float)
    q1 = np.array(q1, dtype=float)
    f = np.asarray(f, dtype=float)[..., None]
    flip = np.sum(q0 * q1, axis=-1, keepdims=True) < 0.0
    q1 = np.where(flip, -q1, q1)
    # angle between the unit quaternions, atan2 form (no arccos loss near 0)
    alpha = 2.0 * np.arctan2(np.linalg.norm(q1 - q0, axis=-1, keepdims=True),
                             np.linalg.norm(q1 + q0, axis=-1, keepdims=True))
    small = alpha < 1e-9
    sa = np.where(small, 1.0, np.sin(alpha))
    w0 = np.where(small, 1.0 - f, np.sin((1.0 - f) * alpha) / sa)
    w1 = np.where(small, f, np.sin(f * alpha) / sa)
    q = w0 * q0 + w1 * q1
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _as_quats(rotations, name):
    r = np.asarray(rotations, dtype=float)
    if r.ndim == 2 and r.shape[1] == 4:
        norms = np.linalg.norm(r, axis=1)
        if np.any(norms == 0.0) or not np.all(np.isfinite(r)):
            raise ValueError(f"{name}: quaternions must be finite and non-zero")
        return r / norms[:, None]
    if r.ndim == 3 and r.shape[1:] == (3, 3):
        return matrix_to_quat(r)
    raise ValueError(f"{name}: rotations must be quaternions (n, 4) wxyz or matrices (n, 3, 3), "
                     f"got shape {r.shape}")


def _as_positions(positions, n, name):
    p = np.asarray(positions, dtype=float)
    if p.shape != (n, 3):
        raise ValueError(f"{name}: positions must have shape ({n}, 3), got {p.shape}")
    return p


# ------------------------------------------------------------------ finite helical axes
def helical_axes(quats, positions, reference=None, min_angle=1e-12):
    """Finite helical axis of every interval between consecutive poses.

    quats: (n, 4) unit quaternions wxyz, or (n, 3, 3) rotation matrices; positions (n, 3) mm.
    reference: optional direction (3,) along which the axes are oriented positive.
    Returns a dict of arrays over the m = n - 1 intervals:
      'n' (m, 3) unit axis direction, 'phi' (m,) rotation angle about n (rad),
      'translation' (m,) translation along n (mm), 'point' (m, 3) point of the axis
      nearest the origin (mm), 'H' (m, 3, 3) rotation matrices, 'd' (m, 3) translations.
    """
    q = _as_quats(quats, "helical_axes")
    p = _as_positions(positions, len(q), "helical_axes")
    if len(q) < 2:
        raise ValueError("helical_axes: need at least 2 poses")
    dq = quat_multiply(q[1:], quat_conjugate(q[:-1]))       # R(dq) = R_(i+1) R_i^T
    dq[dq[:, 0] < 0.0] *= -1.0                               # phi in [0, pi]
    H = quat_to_matrix(dq)
    d = p[1:] - np.einsum("mij,mj->mi", H, p[:-1])
    w = dq[:, 0]
    v = dq[:, 1:]
    sin_half = np.linalg.norm(v, axis=1)
    phi = 2.0 * np.arctan2(sin_half, w)
    ok = phi >= min_angle
    n = np.full_like(v, np.nan)
    n[ok] = v[ok] / sin_half[ok, None]

    # consistent sign: n positive along the reference / angle-weighted mean axis
    sign = np.ones(len(phi))
    idx = np.flatnonzero(ok)
    if idx.size:
        if reference is not None:
            ref = np.asarray(reference, dtype=float)
        else:
            # net rotation vector sum(phi n): independent of each axis' sign, and the
            # net rotation about it is positive
            ref = np.sum(phi[idx, None] * n[idx], axis=0)
            if np.linalg.norm(ref) <= 1e-12 * np.sum(phi[idx]):
                ref = n[idx[0]]
        sign[idx] = np.where(n[idx] @ ref < 0.0, -1.0, 1.0)
    n = n * sign[:, None]
    phi = phi * sign

    L = np.einsum("mi,mi->m", n, d)
    d_perp = d - L[:, None] * n
    cot_half = np.full(len(phi), np.nan)
    cot_half[ok] = (w[ok] / sin_half[ok]) * sign[ok]         # cot(phi/2) with phi's sign
    point = 0.5 * d_perp + 0.5 * cot_half[:, None] * np.cross(n, d_perp)
    phi[~ok] = 0.0
    return {"n": n, "phi": phi, "translation": L, "point": point, "H": H, "d": d}


def axis_angle_to_reference(axes, ref=None):
    """Angle (deg) between each axis and ``ref`` (default: the first defined axis, i.e.
    the initial axis).  ``axes`` is the dict of ``helical_axes`` or an (m, 3) array.
    The axes' signs are used as given (helical_axes orients them consistently), so the
    result lies in [0, 180]."""
    n = np.asarray(axes["n"] if isinstance(axes, dict) else axes, dtype=float)
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    if ref is None:
        good = np.flatnonzero(np.all(np.isfinite(n), axis=1))
        if good.size == 0:
            raise ValueError("axis_angle_to_reference: no defined axis")
        r = n[good[0]]
    else:
        r = np.asarray(ref, dtype=float)
        r = r / np.linalg.norm(r)
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(n, r), axis=1), n @ r))


# ------------------------------------------------------------------ resampling and smoothing
def _monotonic(flexion_deg, q, p, name):
    f = np.asarray(flexion_deg, dtype=float).ravel()
    if f.shape[0] != len(q):
        raise ValueError(f"{name}: flexion has {f.shape[0]} samples, poses {len(q)}")
    if not np.all(np.isfinite(f)):
        raise ValueError(f"{name}: flexion must be finite")
    if f.size >= 2 and f[-1] < f[0]:
        f, q, p = f[::-1], q[::-1], p[::-1]
    if np.any(np.diff(f) <= 0.0):
        raise ValueError(f"{name}: flexion must be strictly monotonic (trim or smooth the "
                         "non-monotonic part of the record first)")
    return f, q, p


def sample_at_flexion_steps(flexion_deg, quats, positions, step_deg=1.0, start=None, stop=None):
    """Interpolate poses at flexion angles that are multiples of ``step_deg`` (deg).

    Rotations by slerp, positions linearly, between the bracketing recorded samples.
    flexion_deg (n,) must be strictly monotonic (increasing or decreasing).  The grid
    runs over the multiples of step_deg inside [start, stop] (default: the recorded
    range).  Returns (flexion_grid (k,), quats (k, 4) wxyz, positions (k, 3) mm), in
    increasing flexion.
    """
    q = make_continuous(_as_quats(quats, "sample_at_flexion_steps"))
    p = _as_positions(positions, len(q), "sample_at_flexion_steps")
    f, q, p = _monotonic(flexion_deg, q, p, "sample_at_flexion_steps")
    step = float(step_deg)
    if step <= 0.0:
        raise ValueError(f"sample_at_flexion_steps: step_deg must be > 0, got {step_deg}")
    lo = f[0] if start is None else max(float(start), f[0])
    hi = f[-1] if stop is None else min(float(stop), f[-1])
    k0 = int(np.ceil(lo / step - 1e-9))
    k1 = int(np.floor(hi / step + 1e-9))
    grid = np.arange(k0, k1 + 1) * step
    grid = np.clip(grid, f[0], f[-1])          # multiples within 1e-9 step of the ends
    i = np.clip(np.searchsorted(f, grid, side="right") - 1, 0, len(f) - 2)
    frac = (grid - f[i]) / (f[i + 1] - f[i])
    qg = slerp(q[i], q[i + 1], frac)
    pg = p[i] + frac[:, None] * (p[i + 1] - p[i])
    return grid, qg, pg


def smooth_poses(flexion_deg, quats, positions, order=3, at=None):
    """Smooth a pose record by polynomial fits in flexion (deg) of each component.

    Each quaternion component (after making the sequence sign-continuous) and each
    position component is fitted by a polynomial of degree ``order`` in flexion; the
    fitted quaternions are renormalised.  ``at`` (deg) gives the flexion values to
    evaluate at (default: the input flexion).  Returns a dict:
      'flexion' (k,), 'quats' (k, 4), 'positions' (k, 3) mm,
      'r2_quat' (4,), 'r2_pos' (3,)  R^2 of each component's fit,
      'coefs_quat' (4, order+1), 'coefs_pos' (3, order+1)  highest power first.
    """
    q = make_continuous(_as_quats(quats, "smooth_poses"))
    p = _as_positions(positions, len(q), "smooth_poses")
    f = np.asarray(flexion_deg, dtype=float).ravel()
    if f.shape[0] != len(q):
        raise ValueError(f"smooth_poses: flexion has {f.shape[0]} samples, poses {len(q)}")
    x = f if at is None else np.asarray(at, dtype=float).ravel()
    fq = [polyfit_r2(f, q[:, j], order) for j in range(4)]
    fp = [polyfit_r2(f, p[:, j], order) for j in range(3)]
    qs = np.stack([fit.predict(x) for fit in fq], axis=1)
    qs /= np.linalg.norm(qs, axis=1, keepdims=True)
    ps = np.stack([fit.predict(x) for fit in fp], axis=1)
    return {
        "flexion": x,
        "quats": qs,
        "positions": ps,
        "r2_quat": np.array([fit.r2 for fit in fq]),
        "r2_pos": np.array([fit.r2 for fit in fp]),
        "coefs_quat": np.stack([fit.coefs for fit in fq]),
        "coefs_pos": np.stack([fit.coefs for fit in fp]),
    }
