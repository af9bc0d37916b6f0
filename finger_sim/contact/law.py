"""ADAMS-style contact force of each overlap piece (MODEL.md section 2).

For a piece with closest surface points P1 (body 1) and P2 (body 2), x = |P1 P2| and
n = unit(P1 -> P2) (pushes body 1 out of body 2):
    x_dot = (v2(P2) - v1(P1)) . n      (> 0 while penetrating)
    F     = max(0, K x^e + C step(x, d_max) x_dot)    N; K N/mm^e, C N s/mm; no adhesion
with step the cubic ramp 0 -> 1 over 0 <= x <= d_max (default 0.01 mm), as ADAMS's IMPACT
function does, so the force does not jump at first touch.
applied +F n at P1 on body 1 and -F n at P2 on body 2. Optional regularised Coulomb
friction (default off: cartilage is nearly frictionless):
    F_t = -mu F tanh(|v_t| / v_s) v_t/|v_t| on body 1 (opposite on body 2).
Potential used for energy checks: K x^(e+1) / (e+1) (N mm).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..quat import skew
from .geometry import unpack_mesh
from .volume import DERIV_COLS, MAX_PIECES, PIECE_COLS, overlap_with_derivatives


@njit(cache=True)
def _cross(a, b):
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


@njit(cache=True)
def damping_ramp(x, dmax):
    """ADAMS STEP(x, 0, 0, dmax, 1): cubic 0 -> 1; the damping grows in with depth so the
    force does not jump to C x_dot at first touch."""
    if dmax <= 0.0 or x >= dmax:
        return 1.0
    if x <= 0.0:
        return 0.0
    s = x / dmax
    return s * s * (3.0 - 2.0 * s)


@njit(cache=True, inline="always")
def _add_piece_load(f, tau, i1, i2, r1, r2, Fv):
    """+Fv at r1 from body 1's COM, -Fv at r2 from body 2's (one piece's load)."""
    f[i1] += Fv
    tau[i1] += _cross(r1, Fv)
    f[i2] -= Fv
    tau[i2] -= _cross(r2, Fv)


@njit(cache=True)
def pair_contact(Ap, Bp, i1, i2, K, e, C, mu, vs, grid_n, normal_mode, dmax, x, rot, v, w, f, tau, pieces_out,
                 leaves, meta, jac):
    """Add the contact loads of one pair into f, tau. Ap, Bp: the meshes' packed forms
    (ContactMesh.packed). pieces_out (MAX_PIECES, PIECE_COLS + 2) receives each piece in
    world coordinates plus its force and x_dot. leaves, meta: the pair's descent cache
    (descent_cache.new_leaf_cache). jac (12, 6), or no rows: receives dW/d(a, theta), the static
    loads W = (f1, tau1, f2, tau2) (N, N mm; world) against a twist of body 2 about its COM
    (a mm, theta rad; world), exactly for the faceted geometry (pair_stiffness); its [0, 0]
    is NaN where a piece has no such derivative (use finite differences).
    Returns (npieces, status, total normal force N, max depth mm, total volume mm^3, energy N mm).
    """
    A = unpack_mesh(Ap[0], Ap[1], Ap[2], Ap[3], Ap[4], Ap[5])
    B = unpack_mesh(Bp[0], Bp[1], Bp[2], Bp[3], Bp[4], Bp[5])
    R1 = rot[i1]
    R2 = rot[i2]
    Rr = R1.T @ R2
    tr = R1.T @ (x[i2] - x[i1])
    raw = np.zeros((MAX_PIECES, PIECE_COLS))
    want = jac.shape[0] > 0
    draw = np.zeros((MAX_PIECES if want else 0, DERIV_COLS))
    npc, status = overlap_with_derivatives(A, B, Rr, tr, grid_n, raw, np.zeros(8, np.int64), normal_mode,
                                           leaves, meta, draw)
    if want:
        pair_stiffness(jac, raw, draw, npc, R1, x[i1], x[i2], K, e)
    ftot = 0.0
    depth = 0.0
    vol = 0.0
    energy = 0.0
    for k in range(npc):
        c = x[i1] + R1 @ raw[k, 1:4]
        p1 = x[i1] + R1 @ raw[k, 4:7]
        p2 = x[i1] + R1 @ raw[k, 7:10]
        n = R1 @ raw[k, 10:13]
        xd = raw[k, 13]
        r1 = p1 - x[i1]
        r2 = p2 - x[i2]
        v1 = v[i1] + _cross(w[i1], r1)
        v2 = v[i2] + _cross(w[i2], r2)
        dv = v2 - v1
        xdot = dv @ n
        F = K * xd ** e + C * damping_ramp(xd, dmax) * xdot
        if F < 0.0:
            F = 0.0
        Fv = F * n
        if mu > 0.0 and F > 0.0:
            vt = -(dv - xdot * n)      # velocity of body 1 relative to body 2, tangential
            s = math.sqrt(vt @ vt)
            if s > 1e-12:
                Fv -= mu * F * math.tanh(s / vs) * vt / s
        _add_piece_load(f, tau, i1, i2, r1, r2, Fv)
        pieces_out[k, 0] = raw[k, 0]
        pieces_out[k, 1:4] = c
        pieces_out[k, 4:7] = p1
        pieces_out[k, 7:10] = p2
        pieces_out[k, 10:13] = n
        pieces_out[k, 13] = xd
        pieces_out[k, 14] = raw[k, 14]
        pieces_out[k, 15] = F
        pieces_out[k, 16] = xdot
        ftot += F
        depth = max(depth, xd)
        vol += raw[k, 0]
        energy += K * xd ** (e + 1.0) / (e + 1.0)
    return npc, status, ftot, depth, vol, energy


@njit(cache=True)
def _to_world(rows, R1, RT):
    """A (3 x 6) derivative stored row-major in rows, against a twist in body 1's frame, as
    the derivative of the world vector against a world twist: R1 D R1^T per 3 x 3 block."""
    D = rows.reshape(3, 6)
    W = np.zeros((3, 6))
    for c0 in (0, 3):
        W[:, c0:c0 + 3] = R1 @ np.ascontiguousarray(D[:, c0:c0 + 3]) @ RT
    return W


@njit(cache=True)
def pair_stiffness(jac, raw, draw, npc, R1, x1, x2, K, e):
    """jac (12, 6) <- dW/d(a, theta) of the static loads W = (f1, tau1, f2, tau2) of a pair's
    pieces (raw, body 1's frame) against a twist of body 2 about its COM x2 (world), from
    each piece's derivatives (draw: derivative._piece_derivative). Per piece F = K x^e along n,
    +F n at P1 on body 1, -F n at P2 on body 2:
        dFv = n dF + F dn,                     dF = K e x^(e - 1) dx
        dtau1 = dP1 x Fv + r1 x dFv,           r1 = P1 - x1
        dtau2 = -(dP2 - da) x Fv - r2 x dFv,   r2 = P2 - x2
    jac[0, 0] = NaN when a piece has no derivative."""
    jac[:, :] = 0.0
    RT = np.ascontiguousarray(R1.T)
    for k in range(npc):
        d = draw[k]
        xd = raw[k, 13]
        if xd <= 0.0:
            continue                        # no force, whatever its derivative
        if d[0] != 1.0:
            jac[0, 0] = np.nan
            return
        # world: vectors R1 v, derivatives against a world twist R1 D R1^T per 3 x 3 block
        n = R1 @ raw[k, 10:13]
        p1 = x1 + R1 @ raw[k, 4:7]
        p2 = x1 + R1 @ raw[k, 7:10]
        dx = np.zeros(6)
        dx[0:3] = R1 @ d[1:4]
        dx[3:6] = R1 @ d[4:7]
        dP1 = _to_world(d[7:25], R1, RT)
        dP2 = _to_world(d[25:43], R1, RT)
        dn = _to_world(d[43:61], R1, RT)
        F = K * xd ** e
        dF = (K * e * xd ** (e - 1.0)) * dx
        Fv = F * n
        dFv = np.outer(n, dF) + F * dn
        SF = skew(Fv)
        jac[0:3] += dFv
        jac[3:6] += -SF @ dP1 + skew(p1 - x1) @ dFv
        jac[6:9] -= dFv
        dq = dP2.copy()
        for i in range(3):
            dq[i, i] -= 1.0
        jac[9:12] += SF @ dq - skew(p2 - x2) @ dFv


@njit(cache=True)
def static_pair_loads(pieces, npc, i1, i2, K, e, x, f, tau):
    """The loads pair_contact adds at rest (v = w = 0: no damping, no friction), from the
    pieces it reported at this pose (world pieces_out rows): the same arithmetic, so the same
    numbers, without a second overlap computation. (x >= 0, so K x^e needs no clamp.)"""
    for k in range(npc):
        Fv = (K * pieces[k, 13] ** e) * pieces[k, 10:13]
        _add_piece_load(f, tau, i1, i2, pieces[k, 4:7] - x[i1], pieces[k, 7:10] - x[i2], Fv)
