"""Surface distance of two triangle meshes: the smallest distance between a triangle of A
and a triangle of B (0 where their surfaces cross), for meshes as they are, concave too.

A branch and bound over both OBB trees: node pairs are taken nearest first, and one is
dropped once a lower bound on its distance (each box's distance to the other's enclosing
box along its own axes) reaches the best triangle distance found. In a pair of leaves, a
triangle pair is skipped when their bounding spheres, or their projections on either one's
normal (predicates._axis_gap), are that far apart. Two triangles that do not cross are nearest at an
edge pair or at a corner and the other's face (Ericson, Real-Time Collision Detection
5.1.9 and 5.1.5). Distances in the meshes' unit (mm).

The finger's plate-gap column (finger.measures) reads it on every output sample, starting
from the last sample's nearest pair: the PIP plate's 528 triangles against the proximal
phalanx's 10,264 took python-fcl's `distance` 1.9-2.5 ms, this 1.0-1.5 ms in the same
flexion runs (medians of 114 samples; 0.66 ms replayed alone, 1.6 ms without the hint).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .closest import _closest_bary
from .predicates import _axis_gap


@njit(cache=True, inline="always")
def _segment_distance2(px, py, pz, qx, qy, qz, rx, ry, rz, sx, sy, sz):
    """Squared distance between segments pq and rs (Ericson 5.1.9)."""
    d1x, d1y, d1z = qx - px, qy - py, qz - pz
    d2x, d2y, d2z = sx - rx, sy - ry, sz - rz
    wx, wy, wz = px - rx, py - ry, pz - rz
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * wx + d2y * wy + d2z * wz
    if a <= 1e-300 and e <= 1e-300:
        s = 0.0
        u = 0.0
    elif a <= 1e-300:
        s = 0.0
        u = min(max(f / e, 0.0), 1.0)
    else:
        c = d1x * wx + d1y * wy + d1z * wz
        if e <= 1e-300:
            u = 0.0
            s = min(max(-c / a, 0.0), 1.0)
        else:
            b = d1x * d2x + d1y * d2y + d1z * d2z
            den = a * e - b * b
            s = min(max((b * f - c * e) / den, 0.0), 1.0) if den > 0.0 else 0.0
            u = (b * s + f) / e
            if u < 0.0:
                u = 0.0
                s = min(max(-c / a, 0.0), 1.0)
            elif u > 1.0:
                u = 1.0
                s = min(max((b - c) / a, 0.0), 1.0)
    dx = wx + d1x * s - d2x * u
    dy = wy + d1y * s - d2y * u
    dz = wz + d1z * s - d2z * u
    return dx * dx + dy * dy + dz * dz


@njit(cache=True, inline="always")
def _point_triangle_distance2(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz):
    wa, wb, wc = _closest_bary(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz)
    dx = wa * ax + wb * bx + wc * cx - px
    dy = wa * ay + wb * by + wc * cy - py
    dz = wa * az + wb * bz + wc * cz - pz
    return dx * dx + dy * dy + dz * dz


@njit(cache=True, inline="always")
def _edge_pierces(px, py, pz, qx, qy, qz, ax, ay, az, bx, by, bz, cx, cy, cz):
    """Whether segment pq meets triangle abc (its ends on opposite sides of the plane, or
    on it, and the meeting point inside the triangle by the signs of the three edge
    orientations)."""
    nx = (by - ay) * (cz - az) - (bz - az) * (cy - ay)
    ny = (bz - az) * (cx - ax) - (bx - ax) * (cz - az)
    nz = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    sp = nx * (px - ax) + ny * (py - ay) + nz * (pz - az)
    sq = nx * (qx - ax) + ny * (qy - ay) + nz * (qz - az)
    if (sp > 0.0 and sq > 0.0) or (sp < 0.0 and sq < 0.0) or sp == sq:
        return False
    h = sp / (sp - sq)
    xx, xy, xz = px + h * (qx - px), py + h * (qy - py), pz + h * (qz - pz)
    o = 0
    for k in range(3):
        if k == 0:
            ux, uy, uz, vx, vy, vz = ax, ay, az, bx, by, bz
        elif k == 1:
            ux, uy, uz, vx, vy, vz = bx, by, bz, cx, cy, cz
        else:
            ux, uy, uz, vx, vy, vz = cx, cy, cz, ax, ay, az
        w = (nx * ((vy - uy) * (xz - uz) - (vz - uz) * (xy - uy)) + ny * ((vz - uz) * (xx - ux) - (vx - ux) * (xz - uz))
             + nz * ((vx - ux) * (xy - uy) - (vy - uy) * (xx - ux)))
        if w < 0.0:
            o -= 1
        elif w > 0.0:
            o += 1
    return o == 3 or o == -3


@njit(cache=True, inline="always")
def _flat(T):
    """Whether triangle T (3, 3) has (to rounding) no area: its corners collinear or two of
    them coincident. Its edges then stand for it (nothing is nearer to its face than to them)."""
    e1x, e1y, e1z = T[1, 0] - T[0, 0], T[1, 1] - T[0, 1], T[1, 2] - T[0, 2]
    e2x, e2y, e2z = T[2, 0] - T[0, 0], T[2, 1] - T[0, 1], T[2, 2] - T[0, 2]
    nx = e1y * e2z - e1z * e2y
    ny = e1z * e2x - e1x * e2z
    nz = e1x * e2y - e1y * e2x
    n2 = nx * nx + ny * ny + nz * nz
    return n2 <= 1e-24 * (e1x * e1x + e1y * e1y + e1z * e1z) * (e2x * e2x + e2y * e2y + e2z * e2z)


@njit(cache=True)
def triangle_distance(P, Q):
    """Distance between triangles P (3, 3) and Q (3, 3) (rows are corners); 0 if they meet."""
    best = 1e300
    flatP = _flat(P)
    flatQ = _flat(Q)
    for i in range(3):
        j = (i + 1) % 3
        for k in range(3):
            m = (k + 1) % 3
            best = min(best, _segment_distance2(P[i, 0], P[i, 1], P[i, 2], P[j, 0], P[j, 1], P[j, 2],
                                                Q[k, 0], Q[k, 1], Q[k, 2], Q[m, 0], Q[m, 1], Q[m, 2]))
        if not flatQ:
            best = min(best, _point_triangle_distance2(P[i, 0], P[i, 1], P[i, 2], Q[0, 0], Q[0, 1], Q[0, 2],
                                                       Q[1, 0], Q[1, 1], Q[1, 2], Q[2, 0], Q[2, 1], Q[2, 2]))
        if not flatP:
            best = min(best, _point_triangle_distance2(Q[i, 0], Q[i, 1], Q[i, 2], P[0, 0], P[0, 1], P[0, 2],
                                                       P[1, 0], P[1, 1], P[1, 2], P[2, 0], P[2, 1], P[2, 2]))
        if (not flatQ and _edge_pierces(P[i, 0], P[i, 1], P[i, 2], P[j, 0], P[j, 1], P[j, 2], Q[0, 0], Q[0, 1],
                                        Q[0, 2], Q[1, 0], Q[1, 1], Q[1, 2], Q[2, 0], Q[2, 1], Q[2, 2])) or \
                (not flatP and _edge_pierces(Q[i, 0], Q[i, 1], Q[i, 2], Q[j, 0], Q[j, 1], Q[j, 2], P[0, 0], P[0, 1],
                                             P[0, 2], P[1, 0], P[1, 1], P[1, 2], P[2, 0], P[2, 1], P[2, 2])):
            return 0.0
    return math.sqrt(best)


@njit(cache=True)
def _box_gap(na, nb, ocA, oaA, ohA, ocB, oaB, ohB, R, t):
    """Lower bound on the distance between node na's box of A and node nb's of B (B's frame
    placed by R, t in A's): the distance from each box to the other's enclosing box along
    its own axes, the larger of the two."""
    d0 = R[0, 0] * ocB[nb, 0] + R[0, 1] * ocB[nb, 1] + R[0, 2] * ocB[nb, 2] + t[0] - ocA[na, 0]
    d1 = R[1, 0] * ocB[nb, 0] + R[1, 1] * ocB[nb, 1] + R[1, 2] * ocB[nb, 2] + t[1] - ocA[na, 1]
    d2 = R[2, 0] * ocB[nb, 0] + R[2, 1] * ocB[nb, 1] + R[2, 2] * ocB[nb, 2] + t[2] - ocA[na, 2]
    # B's axes in A's frame
    u00 = R[0, 0] * oaB[nb, 0, 0] + R[0, 1] * oaB[nb, 0, 1] + R[0, 2] * oaB[nb, 0, 2]
    u01 = R[1, 0] * oaB[nb, 0, 0] + R[1, 1] * oaB[nb, 0, 1] + R[1, 2] * oaB[nb, 0, 2]
    u02 = R[2, 0] * oaB[nb, 0, 0] + R[2, 1] * oaB[nb, 0, 1] + R[2, 2] * oaB[nb, 0, 2]
    u10 = R[0, 0] * oaB[nb, 1, 0] + R[0, 1] * oaB[nb, 1, 1] + R[0, 2] * oaB[nb, 1, 2]
    u11 = R[1, 0] * oaB[nb, 1, 0] + R[1, 1] * oaB[nb, 1, 1] + R[1, 2] * oaB[nb, 1, 2]
    u12 = R[2, 0] * oaB[nb, 1, 0] + R[2, 1] * oaB[nb, 1, 1] + R[2, 2] * oaB[nb, 1, 2]
    u20 = R[0, 0] * oaB[nb, 2, 0] + R[0, 1] * oaB[nb, 2, 1] + R[0, 2] * oaB[nb, 2, 2]
    u21 = R[1, 0] * oaB[nb, 2, 0] + R[1, 1] * oaB[nb, 2, 1] + R[1, 2] * oaB[nb, 2, 2]
    u22 = R[2, 0] * oaB[nb, 2, 0] + R[2, 1] * oaB[nb, 2, 1] + R[2, 2] * oaB[nb, 2, 2]
    hb0, hb1, hb2 = ohB[nb, 0], ohB[nb, 1], ohB[nb, 2]
    ha0, ha1, ha2 = ohA[na, 0], ohA[na, 1], ohA[na, 2]
    sa = 0.0     # squared distance from A's box to B's enclosure along A's axes
    sb = 0.0     # and from B's box to A's enclosure along B's axes
    for i in range(3):
        ax, ay, az = oaA[na, i, 0], oaA[na, i, 1], oaA[na, i, 2]
        c0 = ax * u00 + ay * u01 + az * u02
        c1 = ax * u10 + ay * u11 + az * u12
        c2 = ax * u20 + ay * u21 + az * u22
        s = d0 * ax + d1 * ay + d2 * az
        g = abs(s) - ohA[na, i] - (hb0 * abs(c0) + hb1 * abs(c1) + hb2 * abs(c2))
        if g > 0.0:
            sa += g * g
    for j in range(3):
        if j == 0:
            ux, uy, uz, h = u00, u01, u02, hb0
        elif j == 1:
            ux, uy, uz, h = u10, u11, u12, hb1
        else:
            ux, uy, uz, h = u20, u21, u22, hb2
        c0 = oaA[na, 0, 0] * ux + oaA[na, 0, 1] * uy + oaA[na, 0, 2] * uz
        c1 = oaA[na, 1, 0] * ux + oaA[na, 1, 1] * uy + oaA[na, 1, 2] * uz
        c2 = oaA[na, 2, 0] * ux + oaA[na, 2, 1] * uy + oaA[na, 2, 2] * uz
        s = d0 * ux + d1 * uy + d2 * uz
        g = abs(s) - h - (ha0 * abs(c0) + ha1 * abs(c1) + ha2 * abs(c2))
        if g > 0.0:
            sb += g * g
    return math.sqrt(max(sa, sb))


@njit(cache=True, inline="always")
def _sphere(T, S):
    """A sphere holding triangle T (3, 3): its centroid and farthest corner, into S (4,)."""
    for i in range(3):
        S[i] = (T[0, i] + T[1, i] + T[2, i]) / 3.0
    r = 0.0
    for k in range(3):
        r = max(r, (T[k, 0] - S[0]) ** 2 + (T[k, 1] - S[1]) ** 2 + (T[k, 2] - S[2]) ** 2)
    S[3] = math.sqrt(r)


@njit(cache=True, inline="always")
def _normal_gap(T, U):
    """Lower bound on the distance of triangles T and U: their separation along T's normal
    (any axis bounds it, so the rounding-noise normal of a flat T does too)."""
    nx = (T[1, 1] - T[0, 1]) * (T[2, 2] - T[0, 2]) - (T[1, 2] - T[0, 2]) * (T[2, 1] - T[0, 1])
    ny = (T[1, 2] - T[0, 2]) * (T[2, 0] - T[0, 0]) - (T[1, 0] - T[0, 0]) * (T[2, 2] - T[0, 2])
    nz = (T[1, 0] - T[0, 0]) * (T[2, 1] - T[0, 1]) - (T[1, 1] - T[0, 1]) * (T[2, 0] - T[0, 0])
    return _axis_gap(nx, ny, nz, T[0, 0], T[0, 1], T[0, 2], T[1, 0], T[1, 1], T[1, 2], T[2, 0], T[2, 1], T[2, 2],
                     U[0, 0], U[0, 1], U[0, 2], U[1, 0], U[1, 1], U[1, 2], U[2, 0], U[2, 1], U[2, 2])


@njit(cache=True)
def surface_distance(A, B, R, t, hint_a, hint_b):
    """(distance, triangle of A, triangle of B) between meshes A and B (tuples in
    geometry.MESH_FIELDS order), B's frame placed in A's by x_A = R x_B + t (R (3, 3), t
    (3,)). The distance is 0 when the surfaces cross; a mesh wholly inside the other is at
    the distance between the two surfaces."""
    vA, fA, ocA, oaA, ohA, lA, rA, sA, cA, oA = A[0], A[1], A[4], A[5], A[6], A[7], A[8], A[9], A[10], A[11]
    vB, fB, ocB, oaB, ohB, lB, rB, sB, cB, oB = B[0], B[1], B[4], B[5], B[6], B[7], B[8], B[9], B[10], B[11]
    cap = ocA.shape[0] + ocB.shape[0] + 2      # a depth-first stack grows by one per level
    sa = np.empty(cap, np.int64)
    sb = np.empty(cap, np.int64)
    sg = np.empty(cap)
    sa[0], sb[0], sg[0] = 0, 0, _box_gap(0, 0, ocA, oaA, ohA, ocB, oaB, ohB, R, t)
    n = 1
    best = 1e300
    ta, tb = -1, -1
    P = np.empty((3, 3))
    mxl = 1
    for k in range(cB.shape[0]):
        if lB[k] < 0:
            mxl = max(mxl, cB[k])
    QL = np.empty((mxl, 3, 3))     # a leaf of B's triangles in A's frame
    SQ = np.empty((mxl, 4))
    SP = np.empty(4)
    if hint_a >= 0:     # the pair nearest last time bounds the search from the start
        for k in range(3):
            for i in range(3):
                P[k, i] = vA[fA[hint_a, k], i]
            x, y, z = vB[fB[hint_b, k], 0], vB[fB[hint_b, k], 1], vB[fB[hint_b, k], 2]
            for i in range(3):
                QL[0, k, i] = R[i, 0] * x + R[i, 1] * y + R[i, 2] * z + t[i]
        best = triangle_distance(P, QL[0])
        ta, tb = hint_a, hint_b
    while n > 0:
        n -= 1
        na, nb, g = sa[n], sb[n], sg[n]
        if g >= best:
            continue
        leafA = lA[na] < 0
        leafB = lB[nb] < 0
        if leafA and leafB:
            # B's leaf triangles placed once; a bounding sphere per triangle skips most pairs
            nq = cB[nb]
            for jb in range(nq):
                fb = oB[sB[nb] + jb]
                for k in range(3):
                    x, y, z = vB[fB[fb, k], 0], vB[fB[fb, k], 1], vB[fB[fb, k], 2]
                    for i in range(3):
                        QL[jb, k, i] = R[i, 0] * x + R[i, 1] * y + R[i, 2] * z + t[i]
                _sphere(QL[jb], SQ[jb])
            for ia in range(sA[na], sA[na] + cA[na]):
                fa = oA[ia]
                for k in range(3):
                    for i in range(3):
                        P[k, i] = vA[fA[fa, k], i]
                _sphere(P, SP)
                for jb in range(nq):
                    dx, dy, dz = SP[0] - SQ[jb, 0], SP[1] - SQ[jb, 1], SP[2] - SQ[jb, 2]
                    if math.sqrt(dx * dx + dy * dy + dz * dz) - SP[3] - SQ[jb, 3] >= best:
                        continue
                    if _normal_gap(P, QL[jb]) >= best or _normal_gap(QL[jb], P) >= best:
                        continue
                    d = triangle_distance(P, QL[jb])
                    if d < best:
                        best, ta, tb = d, fa, oB[sB[nb] + jb]
            if best == 0.0:
                break
            continue
        # split the larger box (a leaf is not split), then visit the nearer child first
        if leafB or (not leafA and ohA[na, 0] + ohA[na, 1] + ohA[na, 2] >= ohB[nb, 0] + ohB[nb, 1] + ohB[nb, 2]):
            a1, b1, a2, b2 = lA[na], nb, rA[na], nb
        else:
            a1, b1, a2, b2 = na, lB[nb], na, rB[nb]
        g1 = _box_gap(a1, b1, ocA, oaA, ohA, ocB, oaB, ohB, R, t)
        g2 = _box_gap(a2, b2, ocA, oaA, ohA, ocB, oaB, ohB, R, t)
        if g1 > g2:
            a1, b1, g1, a2, b2, g2 = a2, b2, g2, a1, b1, g1
        if g2 < best:
            sa[n], sb[n], sg[n] = a2, b2, g2
            n += 1
        if g1 < best:
            sa[n], sb[n], sg[n] = a1, b1, g1
            n += 1
    return best, ta, tb
