"""Step 4 of the overlap kernel, exact: each piece's volume, first moment and area vectors
by the divergence theorem over its boundary (signed cones from a nearby origin), and B's
surface moments for the pose derivative."""
from __future__ import annotations

import numpy as np
from numba import njit

from .keys import _edge_key, _key_first, index_bits

# products, not divisions: a division's latency held up each triangle's sums
SIXTH = 1.0 / 6.0
THIRD = 1.0 / 3.0
TWELFTH = 1.0 / 12.0


@njit(cache=True)
def _add_cone(acc, pc, ox, oy, oz, ax, ay, az, px, py, pz, qx, qy, qz):
    """Signed cone from O over triangle (a, p, q): acc[pc] += [V, V*centroid (3),
    area vector (3)]. The cones over an oriented closed surface sum to its volume
    and first moment (divergence theorem). Not numba-inlined (inline="always"): inlined, its
    array argument cost an atomic reference-count increment and decrement per call, in
    loops over thousands of triangles; as a plain function it costs none (counted by
    benchmarks/kernel_profile.py --counts)."""
    ux, uy, uz = ax - ox, ay - oy, az - oz
    vx, vy, vz = px - ox, py - oy, pz - oz
    wx, wy, wz = qx - ox, qy - oy, qz - oz
    vol = (ux * (vy * wz - vz * wy) + uy * (vz * wx - vx * wz) + uz * (vx * wy - vy * wx)) * SIXTH
    acc[pc, 0] += vol
    acc[pc, 1] += vol * (ox + 0.25 * (ux + vx + wx))
    acc[pc, 2] += vol * (oy + 0.25 * (uy + vy + wy))
    acc[pc, 3] += vol * (oz + 0.25 * (uz + vz + wz))
    ex, ey, ez = px - ax, py - ay, pz - az
    fx, fy, fz = qx - ax, qy - ay, qz - az
    acc[pc, 4] += 0.5 * (ey * fz - ez * fy)
    acc[pc, 5] += 0.5 * (ez * fx - ex * fz)
    acc[pc, 6] += 0.5 * (ex * fy - ey * fx)


@njit(cache=True)
def _add_surface_moments(mom, pc, ax, ay, az, px, py, pz, qx, qy, qz):
    """Surface moments of triangle (a, p, q) with area vector s (its share of B's surface
    inside A, for the pose derivative of the overlap): mom[pc, 3 j + l] += int y_j n_l dA,
    mom[pc, 9 + 6 k + m(i, j)] += int y_i y_j n_k dA (m: xx, yy, zz, xy, xz, yz), exact for a
    flat triangle: int y y^T dA = (A / 12)(sum of v v^T over the corners + S S^T), S their sum."""
    ex, ey, ez = px - ax, py - ay, pz - az
    fx, fy, fz = qx - ax, qy - ay, qz - az
    s0 = 0.5 * (ey * fz - ez * fy)
    s1 = 0.5 * (ez * fx - ex * fz)
    s2 = 0.5 * (ex * fy - ey * fx)
    gx = (ax + px + qx) * THIRD
    gy = (ay + py + qy) * THIRD
    gz = (az + pz + qz) * THIRD
    mom[pc, 0] += gx * s0
    mom[pc, 1] += gx * s1
    mom[pc, 2] += gx * s2
    mom[pc, 3] += gy * s0
    mom[pc, 4] += gy * s1
    mom[pc, 5] += gy * s2
    mom[pc, 6] += gz * s0
    mom[pc, 7] += gz * s1
    mom[pc, 8] += gz * s2
    Sx, Sy, Sz = 3.0 * gx, 3.0 * gy, 3.0 * gz
    mxx = (ax * ax + px * px + qx * qx + Sx * Sx) * TWELFTH
    myy = (ay * ay + py * py + qy * qy + Sy * Sy) * TWELFTH
    mzz = (az * az + pz * pz + qz * qz + Sz * Sz) * TWELFTH
    mxy = (ax * ay + px * py + qx * qy + Sx * Sy) * TWELFTH
    mxz = (ax * az + px * pz + qx * qz + Sx * Sz) * TWELFTH
    myz = (ay * az + py * pz + qy * qz + Sy * Sz) * TWELFTH
    for k in range(3):
        sk = s0 if k == 0 else (s1 if k == 1 else s2)
        o = 9 + 6 * k
        mom[pc, o] += mxx * sk
        mom[pc, o + 1] += myy * sk
        mom[pc, o + 2] += mzz * sk
        mom[pc, o + 3] += mxy * sk
        mom[pc, o + 4] += mxz * sk
        mom[pc, o + 5] += myz * sk


@njit(cache=True)
def _edge_inside_parts(V, f, pair_t, npair, inp, mesh, bits, state, idx, item_piece, crossed, table, order, cr_s,
                       cr_exit, cr_pair, cr_other, ox, oy, oz, acc, buf_s, buf_e, buf_p, buf_o, momB):
    """The parts of the crossing triangles' edges inside the other solid (mesh `mesh`'s
    triangles pair_t[:npair], each once: inp 1 -> 2), as cones of the fan from each one's
    first corner (its share of the overlap's boundary along its edges), into acc. One loop
    here, not a call per triangle: numba gives each call of a function with array arguments
    an atomic reference-count increment and decrement per array (~6 ns each)."""
    nmax = buf_s.shape[0]
    for kp in range(npair):
        tri = pair_t[kp]
        if inp[tri] != 1:
            continue
        inp[tri] = 2
        i0 = f[tri, 0]
        ax, ay, az = V[i0, 0], V[i0, 1], V[i0, 2]
        for k in range(3):
            p = f[tri, k]
            q = f[tri, (k + 1) % 3]
            lo = min(p, q)
            hi = max(p, q)
            key = _edge_key(mesh, lo, hi, bits)
            px, py, pz = V[p, 0], V[p, 1], V[p, 2]
            dx, dy, dz = V[q, 0] - px, V[q, 1] - py, V[q, 2] - pz
            # this edge's crossings, once per crossed triangle, as (s, exit) along p -> q
            m = 0
            g = _key_first(table, crossed, key)
            while g >= 0 and g < crossed.shape[0] and crossed[g] == key:
                c = order[g]
                g += 1
                dup = False
                for a in range(m):
                    if buf_o[a] == cr_other[c]:
                        dup = True
                if dup or m >= nmax:
                    continue
                s = cr_s[c] if p == lo else 1.0 - cr_s[c]
                ex = cr_exit[c] if p == lo else 1 - cr_exit[c]
                b = m - 1          # insertion by s
                while b >= 0 and buf_s[b] > s:
                    buf_s[b + 1] = buf_s[b]
                    buf_e[b + 1] = buf_e[b]
                    buf_p[b + 1] = buf_p[b]
                    buf_o[b + 1] = buf_o[b]
                    b -= 1
                buf_s[b + 1] = s
                buf_e[b + 1] = ex
                buf_p[b + 1] = cr_pair[c]
                buf_o[b + 1] = cr_other[c]
                m += 1
            if m == 0:
                if state[p] == 1 and state[q] == 1:
                    pc = item_piece[idx[p]]
                    if pc >= 0:
                        _add_cone(acc, pc, ox, oy, oz, ax, ay, az, px, py, pz, px + dx, py + dy, pz + dz)
                        if momB is not None:
                            if mesh == 1:
                                _add_surface_moments(momB, pc, ax, ay, az, px, py, pz, px + dx, py + dy, pz + dz)
                continue
            # inside before an exit, after an entry
            s0 = 0.0
            for a in range(m + 1):
                if a < m:
                    inside = buf_e[a] == 1
                    s1 = buf_s[a]
                    pc = item_piece[buf_p[a]]
                else:
                    inside = buf_e[m - 1] == 0
                    s1 = 1.0
                    pc = item_piece[buf_p[m - 1]]
                if inside and pc >= 0 and s1 > s0:
                    _add_cone(acc, pc, ox, oy, oz, ax, ay, az, px + s0 * dx, py + s0 * dy, pz + s0 * dz,
                              px + s1 * dx, py + s1 * dy, pz + s1 * dz)
                    if momB is not None:
                        if mesh == 1:
                            _add_surface_moments(momB, pc, ax, ay, az, px + s0 * dx, py + s0 * dy, pz + s0 * dz,
                                                 px + s1 * dx, py + s1 * dy, pz + s1 * dz)
                s0 = s1


@njit(cache=True)
def _exact_moments(vA, fA, nA, vb, fB, nBb, R, pair_a, pair_b, npair, xpt, xpt_pair, nx,
                   crossed, table, order, cr_s, cr_exit, cr_pair, cr_other, stateA, stateB, idxA, idxB,
                   item_piece, loc_tri, loc_mesh, piece, nloc, npiece, inpA, inpB, momB):
    """Volume, first moment and area vectors of each overlap piece, exactly, for the
    polyhedra as meshed: the overlap's boundary is A's surface inside B plus B's inside A
    (each with its own outward normal), made of whole inside triangles and, on crossing
    triangles, the inside parts of their edges and the triangle-triangle intersection
    segments. Returns (accA, accB) (npiece, 7): [V, V*c (3), area vector (3)] of each side.
    momB (npiece, 27), or None: B's side's surface moments (_add_surface_moments) added."""
    bitsA = index_bits(vA.shape[0])
    bitsB = index_bits(vb.shape[0])
    accA = np.zeros((npiece, 7))
    accB = np.zeros((npiece, 7))
    ox, oy, oz = xpt[0, 0], xpt[0, 1], xpt[0, 2]   # a nearby origin keeps the cones small
    for k in range(npair):       # inpA, inpB: 0 between calls
        inpA[pair_a[k]] = 1
        inpB[pair_b[k]] = 1
    # whole triangles inside the other solid
    for it in range(nloc):
        pc = piece[it]
        if pc < 0:
            continue
        tri = loc_tri[it]
        if loc_mesh[it] == 0:
            i0, i1, i2 = fA[tri, 0], fA[tri, 1], fA[tri, 2]
            if inpA[tri] == 0 and stateA[i0] == 1 and stateA[i1] == 1 and stateA[i2] == 1:
                _add_cone(accA, pc, ox, oy, oz, vA[i0, 0], vA[i0, 1], vA[i0, 2], vA[i1, 0], vA[i1, 1],
                          vA[i1, 2], vA[i2, 0], vA[i2, 1], vA[i2, 2])
        else:
            i0, i1, i2 = fB[tri, 0], fB[tri, 1], fB[tri, 2]
            if inpB[tri] == 0 and stateB[i0] == 1 and stateB[i1] == 1 and stateB[i2] == 1:
                _add_cone(accB, pc, ox, oy, oz, vb[i0, 0], vb[i0, 1], vb[i0, 2], vb[i1, 0], vb[i1, 1],
                          vb[i1, 2], vb[i2, 0], vb[i2, 1], vb[i2, 2])
                if momB is not None:
                    _add_surface_moments(momB, pc, vb[i0, 0], vb[i0, 1], vb[i0, 2], vb[i1, 0], vb[i1, 1],
                                         vb[i1, 2], vb[i2, 0], vb[i2, 1], vb[i2, 2])
    # crossing triangles: inside parts of their edges
    buf_s = np.empty(64)
    buf_e = np.empty(64, np.int64)
    buf_p = np.empty(64, np.int64)
    buf_o = np.empty(64, np.int64)
    # each side's sums in pair order, as one loop over the pairs taking both sides would
    _edge_inside_parts(vA, fA, pair_a, npair, inpA, 0, bitsA, stateA, idxA, item_piece, crossed, table, order, cr_s,
                       cr_exit, cr_pair, cr_other, ox, oy, oz, accA, buf_s, buf_e, buf_p, buf_o, momB)
    _edge_inside_parts(vb, fB, pair_b, npair, inpB, 1, bitsB, stateB, idxB, item_piece, crossed, table, order, cr_s,
                       cr_exit, cr_pair, cr_other, ox, oy, oz, accB, buf_s, buf_e, buf_p, buf_o, momB)
    # intersection segments: the crossing points of one pair, contiguous in xpt; the
    # segment runs along nA x nB on A (so A's inside part lies on its left) and back on B
    g = 0
    while g < nx:
        k = xpt_pair[g]
        h = g
        while h < nx and xpt_pair[h] == k:
            h += 1
        pc = item_piece[k]
        if h - g >= 2 and pc >= 0:
            ta = pair_a[k]
            tb = pair_b[k]
            na0, na1, na2 = nA[ta, 0], nA[ta, 1], nA[ta, 2]
            nb0 = R[0, 0] * nBb[tb, 0] + R[0, 1] * nBb[tb, 1] + R[0, 2] * nBb[tb, 2]
            nb1 = R[1, 0] * nBb[tb, 0] + R[1, 1] * nBb[tb, 1] + R[1, 2] * nBb[tb, 2]
            nb2 = R[2, 0] * nBb[tb, 0] + R[2, 1] * nBb[tb, 1] + R[2, 2] * nBb[tb, 2]
            d0 = na1 * nb2 - na2 * nb1
            d1 = na2 * nb0 - na0 * nb2
            d2 = na0 * nb1 - na1 * nb0
            lo = g
            hi = g
            slo = 1e300
            shi = -1e300
            for a in range(g, h):
                s = xpt[a, 0] * d0 + xpt[a, 1] * d1 + xpt[a, 2] * d2
                if s < slo:
                    slo = s
                    lo = a
                if s > shi:
                    shi = s
                    hi = a
            if hi != lo:
                j0 = fA[ta, 0]
                _add_cone(accA, pc, ox, oy, oz, vA[j0, 0], vA[j0, 1], vA[j0, 2], xpt[lo, 0], xpt[lo, 1],
                          xpt[lo, 2], xpt[hi, 0], xpt[hi, 1], xpt[hi, 2])
                j0 = fB[tb, 0]
                _add_cone(accB, pc, ox, oy, oz, vb[j0, 0], vb[j0, 1], vb[j0, 2], xpt[hi, 0], xpt[hi, 1],
                          xpt[hi, 2], xpt[lo, 0], xpt[lo, 1], xpt[lo, 2])
                if momB is not None:
                    _add_surface_moments(momB, pc, vb[j0, 0], vb[j0, 1], vb[j0, 2], xpt[hi, 0], xpt[hi, 1],
                                         xpt[hi, 2], xpt[lo, 0], xpt[lo, 1], xpt[lo, 2])
        g = h
    for k in range(npair):
        inpA[pair_a[k]] = 0
        inpB[pair_b[k]] = 0
    return accA, accB
