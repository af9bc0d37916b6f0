"""Via-point path elements: one tension along a frictionless path of N >= 2 points.

Length  L = sum_i |p_{i+1} - p_i|  (mm), rate  L_dot = sum_i u_i . (v_{i+1} - v_i).
Tension T(L, L_dot) from the element's law (ligament.py: Decraemer; spring.py: linear).
Each point i receives T along each of its segments towards its neighbours:
    F_i = T (u_i - u_{i-1}),   u_i = unit(p_{i+1} - p_i)   (u_{-1} = u_{N-1} = 0)
so the net load on a body is the sum over its points, and the virtual work is
sum F_i . dp_i = -T dL. A 2-point path is a point-to-point ligament or spring.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .ligament import ligament_tension
from .spring import spring_tension

LAW_SPRING = 0
LAW_LIGAMENT = 1


@njit(cache=True)
def path_forces(law, k, l0, eps_star, damping, tension_only, scale, adr, num,
                path_body, path_pos, x, rot, v, w,
                f, tau, out_len, out_rate, out_tension, out_energy):
    """Add every path element's loads into f (nbody,3) N and tau (nbody,3) N mm (about COM).

    rot (nbody,3,3) body rotation matrices. Writes per element length mm, rate mm/s,
    tension N and potential energy N mm into the out_* arrays.
    """
    # scratch for all elements (per-point temporaries were most of this kernel's time)
    nmax = 2
    for e in range(law.shape[0]):
        nmax = max(nmax, num[e])
    pts = np.empty((nmax, 3))
    vel = np.empty((nmax, 3))
    u = np.empty((nmax - 1, 3))
    for e in range(law.shape[0]):
        n = num[e]
        a = adr[e]
        for i in range(n):
            bi = path_body[a + i]
            R = rot[bi]
            p = path_pos[a + i]
            p0 = x[bi, 0] + R[0, 0] * p[0] + R[0, 1] * p[1] + R[0, 2] * p[2]
            p1 = x[bi, 1] + R[1, 0] * p[0] + R[1, 1] * p[1] + R[1, 2] * p[2]
            p2 = x[bi, 2] + R[2, 0] * p[0] + R[2, 1] * p[1] + R[2, 2] * p[2]
            pts[i, 0] = p0
            pts[i, 1] = p1
            pts[i, 2] = p2
            r0 = p0 - x[bi, 0]
            r1 = p1 - x[bi, 1]
            r2 = p2 - x[bi, 2]
            vel[i, 0] = v[bi, 0] + w[bi, 1] * r2 - w[bi, 2] * r1
            vel[i, 1] = v[bi, 1] + w[bi, 2] * r0 - w[bi, 0] * r2
            vel[i, 2] = v[bi, 2] + w[bi, 0] * r1 - w[bi, 1] * r0
        length = 0.0
        rate = 0.0
        for i in range(n - 1):
            d0 = pts[i + 1, 0] - pts[i, 0]
            d1 = pts[i + 1, 1] - pts[i, 1]
            d2 = pts[i + 1, 2] - pts[i, 2]
            s = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            if s > 1e-12:
                u[i, 0] = d0 / s
                u[i, 1] = d1 / s
                u[i, 2] = d2 / s
            else:
                u[i, 0] = 0.0
                u[i, 1] = 0.0
                u[i, 2] = 0.0
            length += s
            rate += u[i, 0] * (vel[i + 1, 0] - vel[i, 0]) + u[i, 1] * (vel[i + 1, 1] - vel[i, 1]) + \
                u[i, 2] * (vel[i + 1, 2] - vel[i, 2])
        kk = k[e] * scale[e]
        if law[e] == LAW_LIGAMENT:
            T, dT, U = ligament_tension(length, rate, l0[e], kk, eps_star[e], damping[e])
        else:
            T, dT, U = spring_tension(length, rate, l0[e], kk, damping[e], tension_only[e] == 1)
        out_len[e] = length
        out_rate[e] = rate
        out_tension[e] = T
        out_energy[e] = U
        if T == 0.0:
            continue
        for i in range(n):
            bi = path_body[a + i]
            F0 = 0.0
            F1 = 0.0
            F2 = 0.0
            if i < n - 1:
                F0 += T * u[i, 0]
                F1 += T * u[i, 1]
                F2 += T * u[i, 2]
            if i > 0:
                F0 -= T * u[i - 1, 0]
                F1 -= T * u[i - 1, 1]
                F2 -= T * u[i - 1, 2]
            r0 = pts[i, 0] - x[bi, 0]
            r1 = pts[i, 1] - x[bi, 1]
            r2 = pts[i, 2] - x[bi, 2]
            f[bi, 0] += F0
            f[bi, 1] += F1
            f[bi, 2] += F2
            tau[bi, 0] += r1 * F2 - r2 * F1
            tau[bi, 1] += r2 * F0 - r0 * F2
            tau[bi, 2] += r0 * F1 - r1 * F0
