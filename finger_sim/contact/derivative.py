"""The pose derivative of one overlap piece: how its depth x, P1, P2 and normal move with
B's pose, from the piece's surface moments and the closest points' features."""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .layout import NORMAL_SMOOTH


@njit(cache=True, inline="always")
def _skew_into(M, c0, r, sign):
    """M[:, c0:c0 + 3] += sign [r]x (the matrix of r x .)."""
    M[0, c0 + 1] -= sign * r[2]
    M[0, c0 + 2] += sign * r[1]
    M[1, c0 + 0] += sign * r[2]
    M[1, c0 + 2] -= sign * r[0]
    M[2, c0 + 0] -= sign * r[1]
    M[2, c0 + 1] += sign * r[0]


@njit(cache=True)
def _feature_maps(w, V, F, tri):
    """Closest point P = sum w_a v_a on triangle tri, found for a query point q: how P and
    the weights w move with q (first order, the triangle fixed): dP = Pm dq, dw = Wm dq.
    On the face (all w > 0) P is q projected on the plane, on an edge (one w = 0) on the edge
    line, at a corner (two w = 0) P stays. Returns (Pm, Wm, ok); ok False on a degenerate
    (zero-area, or zero-length edge) feature, which has no such derivative."""
    Pm = np.zeros((3, 3))
    Wm = np.zeros((3, 3))
    i0, i1, i2 = F[tri, 0], F[tri, 1], F[tri, 2]
    nz = 0
    for a in range(3):
        if w[a] != 0.0:
            nz += 1
    if nz == 3:
        e1 = np.array([V[i1, 0] - V[i0, 0], V[i1, 1] - V[i0, 1], V[i1, 2] - V[i0, 2]])
        e2 = np.array([V[i2, 0] - V[i0, 0], V[i2, 1] - V[i0, 1], V[i2, 2] - V[i0, 2]])
        g11, g12, g22 = e1 @ e1, e1 @ e2, e2 @ e2
        nu = np.cross(e1, e2)
        det = nu @ nu             # = g11 g22 - g12^2, without its cancellation
        if not det > 1e-20 * g11 * g22:
            return Pm, Wm, False
        nu /= math.sqrt(det)
        for i in range(3):
            for j in range(3):
                Pm[i, j] = (1.0 if i == j else 0.0) - nu[i] * nu[j]
            Wm[1, i] = (g22 * e1[i] - g12 * e2[i]) / det
            Wm[2, i] = (g11 * e2[i] - g12 * e1[i]) / det
            Wm[0, i] = -Wm[1, i] - Wm[2, i]
    elif nz == 2:
        ia = 0 if w[0] != 0.0 else 1
        ib = 2 if w[2] != 0.0 else 1
        ja, jb = F[tri, ia], F[tri, ib]
        e = np.array([V[jb, 0] - V[ja, 0], V[jb, 1] - V[ja, 1], V[jb, 2] - V[ja, 2]])
        L2 = e @ e
        if not L2 > 0.0:
            return Pm, Wm, False
        for i in range(3):
            for j in range(3):
                Pm[i, j] = e[i] * e[j] / L2
            Wm[ib, i] = e[i] / L2
            Wm[ia, i] = -e[i] / L2
    return Pm, Wm, True


@njit(cache=True)
def _piece_derivative(d, vol, c, mom, sv, t, p1, p2, m1, m2, n_piece, normal_mode, tri1, w1, vA, fA, vnA,
                      tri2, w2, vb, fB, vnB, R):
    """d (DERIV_COLS,) <- how one piece's depth x, closest points P1, P2 and normal n move
    when body B moves by a small twist (a mm, theta rad) about its COM t, all in A's frame:
    d = [ok, dx/d(a, theta) (6), dP1 (3 x 6), dP2 (3 x 6), dn (3 x 6)] (row-major blocks).
    The centroid c = M / V moves as B's surface inside A does (Reynolds transport: dV =
    int_SB u.n dA, dM = int_SB y (u.n) dA, u = a + theta x (y - t); mom and sv are the
    surface moments and area vector of that surface, _add_surface_moments); each closest
    point follows c on its feature (face, edge, corner: _feature_maps), P2 and the normal
    at it also move with B; then n and x as overlap_pieces forms them. ok = 0 where that
    form has no derivative here (the piece normal n_piece as the fallback of either mode, a
    degenerate facet): use finite differences."""
    d[:] = 0.0
    dV = np.zeros(6)
    dM = np.zeros((3, 6))
    T = np.zeros((3, 3))
    for j in range(3):
        for l in range(3):
            T[j, l] = mom[3 * j + l]
    Q = np.zeros((3, 3, 3))
    for k in range(3):
        o = 9 + 6 * k
        Q[0, 0, k] = mom[o]
        Q[1, 1, k] = mom[o + 1]
        Q[2, 2, k] = mom[o + 2]
        Q[0, 1, k] = Q[1, 0, k] = mom[o + 3]
        Q[0, 2, k] = Q[2, 0, k] = mom[o + 4]
        Q[1, 2, k] = Q[2, 1, k] = mom[o + 5]
    X = np.zeros((3, 3))            # int (y - t)_j n_k dA
    for j in range(3):
        for k in range(3):
            X[j, k] = T[j, k] - t[j] * sv[k]
    for l in range(3):
        dV[l] = sv[l]
    dV[3] = X[1, 2] - X[2, 1]
    dV[4] = X[2, 0] - X[0, 2]
    dV[5] = X[0, 1] - X[1, 0]
    for i in range(3):
        for l in range(3):
            dM[i, l] = T[i, l]
        Y = np.zeros((3, 3))        # int y_i (y - t)_j n_k dA
        for j in range(3):
            for k in range(3):
                Y[j, k] = Q[i, j, k] - t[j] * T[i, k]
        dM[i, 3] = Y[1, 2] - Y[2, 1]
        dM[i, 4] = Y[2, 0] - Y[0, 2]
        dM[i, 5] = Y[0, 1] - Y[1, 0]
    dc = np.zeros((3, 6))
    for i in range(3):
        for l in range(6):
            dc[i, l] = (dM[i, l] - c[i] * dV[l]) / vol
    # P1 on A (fixed)
    Pm, Wm, ok1 = _feature_maps(w1, vA, fA, tri1)
    dP1 = Pm @ dc
    VN = np.zeros((3, 3))
    for a in range(3):
        for i in range(3):
            VN[i, a] = vnA[fA[tri1, a], i]
    dm1 = VN @ (Wm @ dc)
    # P2 on B: follows c relative to B, then moves with B
    dcr = dc.copy()
    for i in range(3):
        dcr[i, i] -= 1.0
    _skew_into(dcr, 3, c - t, 1.0)          # - d(theta x (c - t)) = + [c - t]x theta
    Pm, Wm, ok2 = _feature_maps(w2, vb, fB, tri2)
    if not (ok1 and ok2):
        return
    dP2 = Pm @ dcr
    for i in range(3):
        dP2[i, i] += 1.0
    _skew_into(dP2, 3, p2 - t, -1.0)
    for a in range(3):
        vn = vnB[fB[tri2, a]]
        for i in range(3):
            VN[i, a] = R[i, 0] * vn[0] + R[i, 1] * vn[1] + R[i, 2] * vn[2]
    dm2 = VN @ (Wm @ dcr)
    _skew_into(dm2, 3, m2, -1.0)            # theta x m2
    dvec = p2 - p1
    ddv = dP2 - dP1
    if normal_mode == NORMAL_SMOOTH:
        sm = m2 - m1
        sn = math.sqrt(sm @ sm)
        if sn <= 1e-12:
            return
        nc = sm / sn
        dsm = (dm2 - dm1) / sn
    else:
        x = math.sqrt(dvec @ dvec)
        if x <= 1e-12 or dvec @ n_piece <= 0.0:
            return                          # overlap_pieces then uses the piece normal
        nc = dvec / x
        dsm = ddv / x
    dn = dsm - np.outer(nc, nc @ dsm)
    if dvec @ nc > 0.0:
        dx = nc @ ddv + dvec @ dn
    else:
        dx = np.zeros(6)                    # x clamped at 0
    d[0] = 1.0
    d[1:7] = dx
    for i in range(3):
        d[7 + 6 * i:13 + 6 * i] = dP1[i]
        d[25 + 6 * i:31 + 6 * i] = dP2[i]
        d[43 + 6 * i:49 + 6 * i] = dn[i]
