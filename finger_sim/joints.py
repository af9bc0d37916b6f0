"""Joints as stiff penalty constraints between two bodies (revolute, prismatic, weld, hold).

Every body stays a 6-DOF body; a joint adds restoring loads (N, N mm) that hold it:
  anchor error  d = p2 - p1 (mm)              -> F2 = -k d - c d_dot, F1 = -F2 (at p2)
     (prismatic: only the part of d normal to the axis; the axial part is free,
      driven to a target s(t) with the same k, or loaded by a force f(t))
  revolute axis error  e = a2 x a1             -> tau2 = kr e - cr (w2 - w1)_perp
  weld / prismatic rotation error  phi = log(R2 (R1 Rrel)^T) -> tau2 = -kr phi - cr (w2 - w1)
  hold: only the twist of R2 (R1 Rrel)^T about the axis n (swing-twist split of its
     quaternion, 2 atan2(q_vec . n, q_w)) -> tau2 = -kr twist n - cr (n . (w2 - w1)) n;
     the anchor and the other two rotations are free (a joint held at an angle that
     still seats itself: the finger's bones on their ligaments and cartilage); its reported
     angle (out_pos) is that twist error, not the held angle
With the implicit integrator the stiffness only limits the error, not the step:
k = 1e6 N/mm holds 1e-3 mm up to 1000 N. Damping defaults to critical for the
lighter body (compile.py). The drive reaction along a prismatic axis is reported as
the joint force (the FDP force when the slider is driven).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .quat import quat_mul, quat_conj, quat_to_rotvec

REVOLUTE = 0
PRISMATIC = 1
WELD = 2
HOLD = 3
DRIVE_NONE = 0
DRIVE_DISPLACEMENT = 1
DRIVE_FORCE = 2


@njit(cache=True)
def _cross(a, b):
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


@njit(cache=True)
def joint_forces(jtype, b1, b2, a1, a2, ax1, ax2, qrel, k, kr, c, cr, drive, drive_value,
                 x, q, rot, v, w, f, tau, out_pos, out_force, out_err_lin, out_err_rot):
    """Add joint loads into f, tau. drive_value (njoint,): target s (mm) or force (N).

    Writes the axial position (prismatic: mm; revolute: angle rad about the axis),
    the axial drive force N, and the constraint errors (mm, rad) per joint.
    """
    for j in range(jtype.shape[0]):
        i1 = b1[j]
        i2 = b2[j]
        R1 = rot[i1]
        R2 = rot[i2]
        r1 = R1 @ a1[j]
        r2 = R2 @ a2[j]
        p1 = x[i1] + r1
        p2 = x[i2] + r2
        vp1 = v[i1] + _cross(w[i1], r1)
        vp2 = v[i2] + _cross(w[i2], r2)
        d = p2 - p1
        dd = vp2 - vp1
        n = R1 @ ax1[j]
        F2 = np.zeros(3)
        T2 = np.zeros(3)
        s = d @ n
        if jtype[j] == PRISMATIC:
            sd = dd @ n
            dperp = d - s * n
            ddperp = dd - sd * n
            F2 += -k[j] * dperp - c[j] * ddperp
            fa = 0.0
            if drive[j] == DRIVE_DISPLACEMENT:
                fa = -k[j] * (s - drive_value[j]) - c[j] * sd
            elif drive[j] == DRIVE_FORCE:
                fa = drive_value[j]
            F2 += fa * n
            out_pos[j] = s
            out_force[j] = fa
            out_err_lin[j] = math.sqrt(dperp @ dperp)
        elif jtype[j] == HOLD:
            out_err_lin[j] = 0.0
            out_force[j] = 0.0
        else:
            F2 += -k[j] * d - c[j] * dd
            out_err_lin[j] = math.sqrt(d @ d)
            out_force[j] = 0.0
        dw = w[i2] - w[i1]
        if jtype[j] == REVOLUTE:
            a2w = R2 @ ax2[j]
            e = _cross(a2w, n)
            dwp = dw - (dw @ n) * n
            T2 += kr[j] * e - cr[j] * dwp
            out_err_rot[j] = math.asin(min(1.0, math.sqrt(e @ e)))
            # angle of b2 about the axis relative to b1, from the relative rotation
            qr = quat_mul(quat_conj(q[i1]), q[i2])
            qe = quat_mul(qr, quat_conj(qrel[j]))
            rv = quat_to_rotvec(qe)
            out_pos[j] = rv @ ax1[j]
        else:
            # target orientation R1 Rrel; error rotation in world axes
            qt = quat_mul(q[i1], qrel[j])
            qe = quat_mul(q[i2], quat_conj(qt))
            if jtype[j] == HOLD:
                if qe[0] < 0.0:
                    qe = -qe
                tw = 2.0 * math.atan2(qe[1] * n[0] + qe[2] * n[1] + qe[3] * n[2], qe[0])
                T2 += (-kr[j] * tw - cr[j] * (dw @ n)) * n
                out_err_rot[j] = abs(tw)
                out_pos[j] = tw
            else:
                phi = quat_to_rotvec(qe)
                T2 += -kr[j] * phi - cr[j] * dw
                out_err_rot[j] = math.sqrt(phi @ phi)
                if jtype[j] == WELD:
                    out_pos[j] = 0.0
        # equal and opposite at p2 (no spurious moment from the tiny separation)
        f[i2] += F2
        f[i1] -= F2
        tau[i2] += _cross(r2, F2) + T2
        tau[i1] -= _cross(p2 - x[i1], F2) + T2
