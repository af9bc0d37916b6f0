"""Point forces: magnitude(t) along a direction fixed in a body or in the world.

F = m(t) d at point p of the body (mm, COM frame); d is a unit vector in body axes
(frame = 1, it turns with the body: the 0.1 N palmar-plate force) or world axes
(frame = 0). Units: N, mm. Gravity is added here too: F = m g at the COM.

Drag (integrator key `drag`, alpha in 1/s, default 0): F = -alpha m v, tau = -alpha I_world w
on every free body. Mass-proportional (Rayleigh) damping: a numerical device for
quasi-static runs, like mass scaling. Forces at rest are untouched, so equilibria do not
move; a free body's momentum and angular momentum decay exactly as exp(-alpha t).
"""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def point_forces(pf_body, pf_point, pf_dir, pf_frame, magnitude, x, rot, f, tau):
    for i in range(pf_body.shape[0]):
        bi = pf_body[i]
        R = rot[bi]
        r = R @ pf_point[i]
        d = R @ pf_dir[i] if pf_frame[i] == 1 else pf_dir[i]
        F = magnitude[i] * d
        f[bi] += F
        tau[bi, 0] += r[1] * F[2] - r[2] * F[1]
        tau[bi, 1] += r[2] * F[0] - r[0] * F[2]
        tau[bi, 2] += r[0] * F[1] - r[1] * F[0]


@njit(cache=True)
def gravity_forces(mass, free, g, f):
    for bi in range(mass.shape[0]):
        if free[bi]:
            f[bi] += mass[bi] * g


@njit(cache=True)
def drag_forces(mass, inertia, free, alpha, rot, v, w, f, tau):
    for bi in range(mass.shape[0]):
        if free[bi]:
            f[bi] -= alpha * mass[bi] * v[bi]
            R = rot[bi]
            tau[bi] -= alpha * (R @ (inertia[bi] @ (R.T @ w[bi])))
