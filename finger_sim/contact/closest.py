"""Step 5 of the overlap kernel: the closest points P1 on A and P2 on B to each piece's
centroid."""
from __future__ import annotations

import math

from numba import njit

from .predicates import _closest_bary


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
