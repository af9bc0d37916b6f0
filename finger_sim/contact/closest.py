"""Step 5 of the overlap kernel: the closest points P1 on A and P2 on B to each piece's
centroid."""
from __future__ import annotations

import math

from numba import njit


@njit(cache=True, inline="always")
def _closest_bary(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz):
    """Closest point to p on triangle abc as barycentric weights (wa, wb, wc); no allocation."""
    abx, aby, abz = bx - ax, by - ay, bz - az
    acx, acy, acz = cx - ax, cy - ay, cz - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return 1.0, 0.0, 0.0
    bpx, bpy, bpz = px - bx, py - by, pz - bz
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return 0.0, 1.0, 0.0
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return 1.0 - v, v, 0.0
    cpx, cpy, cpz = px - cx, py - cy, pz - cz
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return 0.0, 0.0, 1.0
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return 1.0 - w, 0.0, w
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return 0.0, 1.0 - w, w
    den = 1.0 / (va + vb + vc)
    v = vb * den
    w = vc * den
    return 1.0 - v - w, v, w


@njit(cache=True)
def _closest_points(c, pc, seg, loc_tri, vA, fA, trA, vnA, vb, fB, trB, vnB, R, p1, p2, m1, m2, ftri, fw):
    """Points of A's and B's surfaces nearest to c among piece `pc`'s local triangles
    (seg: each piece's run of them per side) into p1, p2, with the interpolated outward
    vertex normals there (m1, m2; B's turned into A's frame by R), each one's triangle
    (ftri) and barycentric weights (fw). A side with no local triangle keeps its inputs.
    A triangle lies within tri_r of its first corner, so one whose corner is farther than the
    nearest corner's triangle's distance + tri_r cannot be nearer: skipped, the rest are
    searched in order (the same first nearest triangle as a search of all of them)."""
    cx, cy, cz = c[0], c[1], c[2]
    for side in range(2):
        V = vA if side == 0 else vb
        F = fA if side == 0 else fB
        TR = trA if side == 0 else trB
        seed = -1
        dmin = 1e300
        lo = seg[2 * pc + side]
        hi = seg[2 * pc + side + 1]
        for it in range(lo, hi):
            i0 = F[loc_tri[it], 0]
            d = (V[i0, 0] - cx) ** 2 + (V[i0, 1] - cy) ** 2 + (V[i0, 2] - cz) ** 2
            if d < dmin:
                dmin = d
                seed = it
        if seed < 0:
            continue
        tri = loc_tri[seed]
        i0, i1, i2 = F[tri, 0], F[tri, 1], F[tri, 2]
        wa, wb, wc = _closest_bary(cx, cy, cz, V[i0, 0], V[i0, 1], V[i0, 2], V[i1, 0], V[i1, 1], V[i1, 2],
                                   V[i2, 0], V[i2, 1], V[i2, 2])
        reach = math.sqrt((wa * V[i0, 0] + wb * V[i1, 0] + wc * V[i2, 0] - cx) ** 2 +
                          (wa * V[i0, 1] + wb * V[i1, 1] + wc * V[i2, 1] - cy) ** 2 +
                          (wa * V[i0, 2] + wb * V[i1, 2] + wc * V[i2, 2] - cz) ** 2) * (1.0 + 1e-12) + 1e-12
        best = 1e300
        for it in range(lo, hi):
            tri = loc_tri[it]
            i0, i1, i2 = F[tri, 0], F[tri, 1], F[tri, 2]
            lim = reach + TR[tri]
            if (V[i0, 0] - cx) ** 2 + (V[i0, 1] - cy) ** 2 + (V[i0, 2] - cz) ** 2 > lim * lim:
                continue
            wa, wb, wc = _closest_bary(cx, cy, cz, V[i0, 0], V[i0, 1], V[i0, 2], V[i1, 0], V[i1, 1],
                                       V[i1, 2], V[i2, 0], V[i2, 1], V[i2, 2])
            qx = wa * V[i0, 0] + wb * V[i1, 0] + wc * V[i2, 0]
            qy = wa * V[i0, 1] + wb * V[i1, 1] + wc * V[i2, 1]
            qz = wa * V[i0, 2] + wb * V[i1, 2] + wc * V[i2, 2]
            d = (qx - cx) ** 2 + (qy - cy) ** 2 + (qz - cz) ** 2
            if d < best:
                best = d
                ftri[side] = tri
                fw[side, 0], fw[side, 1], fw[side, 2] = wa, wb, wc
                if side == 0:
                    p1[0], p1[1], p1[2] = qx, qy, qz
                    for k in range(3):
                        m1[k] = wa * vnA[i0, k] + wb * vnA[i1, k] + wc * vnA[i2, k]
                else:
                    p2[0], p2[1], p2[2] = qx, qy, qz
                    for k in range(3):
                        m2[k] = R[k, 0] * (wa * vnB[i0, 0] + wb * vnB[i1, 0] + wc * vnB[i2, 0]) + \
                            R[k, 1] * (wa * vnB[i0, 1] + wb * vnB[i1, 1] + wc * vnB[i2, 1]) + \
                            R[k, 2] * (wa * vnB[i0, 2] + wb * vnB[i1, 2] + wc * vnB[i2, 2])
