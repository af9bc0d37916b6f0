"""Step 4 of the overlap kernel on a column grid: each piece's volume and first moment
integrated along columns parallel to its normal (the mean normal of its local triangles;
contact.grid, and the fallback where an exact piece's boundary does not close)."""
from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def _local_corners(tri, mesh, vA, fA, vb, fB):
    """(vertices, i0, i1, i2) of local triangle `tri` of mesh 0 (A) or 1 (B, in A's frame)."""
    if mesh == 0:
        return vA, fA[tri, 0], fA[tri, 1], fA[tri, 2]
    return vb, fB[tri, 0], fB[tri, 1], fB[tri, 2]


@njit(cache=True)
def _piece_normal(pc, piece, loc_tri, loc_mesh, nloc, vA, fA, vb, fB):
    """Twice the area-weighted normal of piece pc's local triangles, B's minus A's: the
    direction the columns of `_column_moments` run along."""
    nrm = np.zeros(3)
    for it in range(nloc):
        if piece[it] != pc:
            continue
        V, i0, i1, i2 = _local_corners(loc_tri[it], loc_mesh[it], vA, fA, vb, fB)
        w = -1.0 if loc_mesh[it] == 0 else 1.0
        ux, uy, uz = V[i1, 0] - V[i0, 0], V[i1, 1] - V[i0, 1], V[i1, 2] - V[i0, 2]
        wx, wy, wz = V[i2, 0] - V[i0, 0], V[i2, 1] - V[i0, 1], V[i2, 2] - V[i0, 2]
        nrm[0] += w * (uy * wz - uz * wy)
        nrm[1] += w * (uz * wx - ux * wz)
        nrm[2] += w * (ux * wy - uy * wx)
    return nrm


@njit(cache=True, inline="always")
def _raster(u0, v0, z0, u1, v1, z1, u2, v2, z2, sense, mesh_id,
            gu, gv, du, dv, n, hit_cnt, hit_z, hit_s, hit_m):
    """Add this triangle's crossings to the columns whose centres it covers (top-left rule).
    Each row visits only the cells of its span (the edge functions are linear along the row,
    widened by one cell for rounding), not the whole bounding box: a large triangle over
    a small patch grid costs its covered cells. Only the two cells at each end of a span take
    the exact edge tests; z comes from the triangle's plane. Returns 1 if a column it
    reached already held MAX_HITS crossings (that crossing is dropped), else 0."""
    area = (u1 - u0) * (v2 - v0) - (u2 - u0) * (v1 - v0)
    if area == 0.0:
        return 0
    if area < 0.0:  # make it counter-clockwise in the (u, v) plane
        u1, v1, z1, u2, v2, z2 = u2, v2, z2, u1, v1, z1
        area = -area
    umin = min(u0, u1, u2)
    umax = max(u0, u1, u2)
    vmin = min(v0, v1, v2)
    vmax = max(v0, v1, v2)
    i0 = max(0, int(math.ceil((umin - gu) / du - 0.5)))
    i1 = min(n - 1, int(math.floor((umax - gu) / du - 0.5)))
    j0 = max(0, int(math.ceil((vmin - gv) / dv - 0.5)))
    j1 = min(n - 1, int(math.floor((vmax - gv) / dv - 0.5)))
    overflow = 0
    # edge k goes from vertex k to k+1; "top-left" edges own the points lying on them
    tl0 = (v1 - v0 > 0.0) or (v1 == v0 and u1 < u0)
    tl1 = (v2 - v1 > 0.0) or (v2 == v1 and u2 < u1)
    tl2 = (v0 - v2 > 0.0) or (v0 == v2 and u0 < u2)
    # the triangle's plane z = z0 + zu (u - u0) + zv (v - v0): one multiply-add per cell
    zu = -((v2 - v1) * z0 + (v0 - v2) * z1 + (v1 - v0) * z2) / area
    zv = ((u2 - u1) * z0 + (u0 - u2) * z1 + (u1 - u0) * z2) / area
    # along a row pu, edge k bounds pv at the edge's own v(pu): below it (lo) if the
    # edge runs towards +u, above it (hi) if towards -u; an edge along v bounds no row
    # inside the triangle's u range
    b0 = u2 - u1
    b1 = u0 - u2
    b2 = u1 - u0
    s0 = (v2 - v1) / b0 if b0 != 0.0 else 0.0
    s1 = (v0 - v2) / b1 if b1 != 0.0 else 0.0
    s2 = (v1 - v0) / b2 if b2 != 0.0 else 0.0
    for i in range(i0, i1 + 1):
        pu = gu + (i + 0.5) * du
        lo = -1e300
        hi = 1e300
        if b0 > 0.0:
            lo = max(lo, v1 + s0 * (pu - u1))
        elif b0 < 0.0:
            hi = min(hi, v1 + s0 * (pu - u1))
        if b1 > 0.0:
            lo = max(lo, v2 + s1 * (pu - u2))
        elif b1 < 0.0:
            hi = min(hi, v2 + s1 * (pu - u2))
        if b2 > 0.0:
            lo = max(lo, v0 + s2 * (pu - u0))
        elif b2 < 0.0:
            hi = min(hi, v0 + s2 * (pu - u0))
        if lo > hi + 2.0 * dv:
            continue
        fl = max(float(j0), min(float(j1 + 1), math.floor((lo - gv) / dv - 0.5)))
        fh = min(float(j1), max(float(j0 - 1), math.ceil((hi - gv) / dv - 0.5)))
        jl = int(fl)
        jh = int(fh)
        # a row exactly on an edge along v: its cells are owned by one of the two
        # triangles sharing that edge (top-left rule), so every cell takes the tests
        edge_row = (b0 == 0.0 and pu == u1) or (b1 == 0.0 and pu == u2) or (b2 == 0.0 and pu == u0)
        zr = z0 + zu * (pu - u0)
        for j in range(jl, jh + 1):
            pv = gv + (j + 0.5) * dv
            # cells two or more inside the row's span are inside the triangle: only the
            # two cells at each end (the span's rounding) take the exact edge tests
            if edge_row or j <= jl + 1 or j >= jh - 1:
                w0 = (u2 - u1) * (pv - v1) - (v2 - v1) * (pu - u1)   # opposite vertex 0
                w1 = (u0 - u2) * (pv - v2) - (v0 - v2) * (pu - u2)   # opposite vertex 1
                w2 = (u1 - u0) * (pv - v0) - (v1 - v0) * (pu - u0)   # opposite vertex 2
                if w0 < 0.0 or w1 < 0.0 or w2 < 0.0:
                    continue
                if (w0 == 0.0 and not tl1) or (w1 == 0.0 and not tl2) or (w2 == 0.0 and not tl0):
                    continue
            z = zr + zv * (pv - v0)
            cell = i * n + j
            c = hit_cnt[cell]
            if c >= hit_z.shape[1]:
                overflow = 1
                continue
            hit_z[cell, c] = z
            hit_s[cell, c] = sense
            hit_m[cell, c] = mesh_id
            hit_cnt[cell] = c + 1
    return overflow


@njit(cache=True)
def _column_moments(pc, piece, loc_tri, loc_mesh, nloc, vA, fA, vb, fB, stateA, stateB, xpt, xpt_pair, nx,
                    item_piece, grid_n, hit_cnt, hit_z, hit_s, hit_m):
    """Volume, centroid, normal and area of overlap piece `pc` by column integration: a
    grid_n x grid_n grid of columns along the piece's normal over its footprint, each
    column's length inside both solids read from its sorted surface crossings (`_raster`).
    The approximation (contact.grid > 0) and the fallback where the exact boundary does not
    close. hit_*: column buffers (grid_n^2 rows). Returns (volume, centroid, unit normal,
    area, overflow); volume 0 when the piece has no columns inside both."""
    overflow = False
    nrm = _piece_normal(pc, piece, loc_tri, loc_mesh, nloc, vA, fA, vb, fB)
    nn = math.sqrt(nrm @ nrm)
    if nn == 0.0:
        return 0.0, np.zeros(3), np.zeros(3), 0.0, overflow
    n = nrm / nn
    # orthonormal (e1, e2, n), right-handed
    if abs(n[0]) < 0.6:
        e1 = np.array([0.0, -n[2], n[1]])
    else:
        e1 = np.array([n[2], 0.0, -n[0]])
    e1 /= math.sqrt(e1 @ e1)
    e2 = np.cross(n, e1)
    # footprint: crossing points and inside vertices of this piece (scalar dot
    # products: np.dot on 3-vectors is a BLAS call per point)
    e10, e11, e12 = e1[0], e1[1], e1[2]
    e20, e21, e22 = e2[0], e2[1], e2[2]
    umin = 1e300
    umax = -1e300
    vmin = 1e300
    vmax = -1e300
    for k in range(nx):
        if item_piece[xpt_pair[k]] == pc:
            pu = xpt[k, 0] * e10 + xpt[k, 1] * e11 + xpt[k, 2] * e12
            pv = xpt[k, 0] * e20 + xpt[k, 1] * e21 + xpt[k, 2] * e22
            umin = min(umin, pu)
            umax = max(umax, pu)
            vmin = min(vmin, pv)
            vmax = max(vmax, pv)
    for it in range(nloc):
        if piece[it] != pc:
            continue
        tri = loc_tri[it]
        for e in range(3):
            if loc_mesh[it] == 0:
                vi = fA[tri, e]
                if stateA[vi] != 1:
                    continue
                px, py, pz = vA[vi, 0], vA[vi, 1], vA[vi, 2]
            else:
                vi = fB[tri, e]
                if stateB[vi] != 1:
                    continue
                px, py, pz = vb[vi, 0], vb[vi, 1], vb[vi, 2]
            pu = px * e10 + py * e11 + pz * e12
            pv = px * e20 + py * e21 + pz * e22
            umin = min(umin, pu)
            umax = max(umax, pu)
            vmin = min(vmin, pv)
            vmax = max(vmax, pv)
    if umax <= umin or vmax <= vmin:
        return 0.0, np.zeros(3), n, 0.0, overflow
    pad_u = 0.02 * (umax - umin) + 1e-9
    pad_v = 0.02 * (vmax - vmin) + 1e-9
    gu = umin - pad_u
    gv = vmin - pad_v
    du = (umax - umin + 2 * pad_u) / grid_n
    dv = (vmax - vmin + 2 * pad_v) / grid_n
    hit_cnt[:] = 0
    n0, n1, n2 = n[0], n[1], n[2]
    for it in range(nloc):
        if piece[it] != pc:
            continue
        mid = loc_mesh[it]
        V, i0, i1, i2 = _local_corners(loc_tri[it], mid, vA, fA, vb, fB)
        x0, y0, z0 = V[i0, 0], V[i0, 1], V[i0, 2]
        x1, y1, z1 = V[i1, 0], V[i1, 1], V[i1, 2]
        x2, y2, z2 = V[i2, 0], V[i2, 1], V[i2, 2]
        ux, uy, uz = x1 - x0, y1 - y0, z1 - z0
        wx, wy, wz = x2 - x0, y2 - y0, z2 - z0
        facing = (uy * wz - uz * wy) * n0 + (uz * wx - ux * wz) * n1 + (ux * wy - uy * wx) * n2
        sense = 1 if facing > 0.0 else -1
        if _raster(x0 * e10 + y0 * e11 + z0 * e12, x0 * e20 + y0 * e21 + z0 * e22, x0 * n0 + y0 * n1 + z0 * n2,
                   x1 * e10 + y1 * e11 + z1 * e12, x1 * e20 + y1 * e21 + z1 * e22, x1 * n0 + y1 * n1 + z1 * n2,
                   x2 * e10 + y2 * e11 + z2 * e12, x2 * e20 + y2 * e21 + z2 * e22, x2 * n0 + y2 * n1 + z2 * n2,
                   sense, mid, gu, gv, du, dv, grid_n, hit_cnt, hit_z, hit_s, hit_m):
            overflow = True        # a column met more surfaces than it keeps (MAX_HITS)
    vol = 0.0
    mu = 0.0
    mv = 0.0
    mz = 0.0
    ncell = 0
    for i in range(grid_n):
        pu = gu + (i + 0.5) * du
        for j in range(grid_n):
            cell = i * grid_n + j
            m = hit_cnt[cell]
            if m < 2:
                continue
            # insertion sort by z
            for a in range(1, m):
                zk = hit_z[cell, a]
                sk = hit_s[cell, a]
                mk = hit_m[cell, a]
                b = a - 1
                while b >= 0 and hit_z[cell, b] > zk:
                    hit_z[cell, b + 1] = hit_z[cell, b]
                    hit_s[cell, b + 1] = hit_s[cell, b]
                    hit_m[cell, b + 1] = hit_m[cell, b]
                    b -= 1
                hit_z[cell, b + 1] = zk
                hit_s[cell, b + 1] = sk
                hit_m[cell, b + 1] = mk
            first_a = 0
            first_b = 0
            for a in range(m):
                if hit_m[cell, a] == 0 and first_a == 0:
                    first_a = hit_s[cell, a]
                if hit_m[cell, a] == 1 and first_b == 0:
                    first_b = hit_s[cell, a]
            if first_a == 0 or first_b == 0:
                continue
            in_a = first_a > 0   # first crossing is an exit: the column starts inside
            in_b = first_b > 0
            zp = hit_z[cell, 0]
            length = 0.0
            zmom = 0.0
            for a in range(m):
                z = hit_z[cell, a]
                if in_a and in_b:
                    length += z - zp
                    zmom += 0.5 * (z * z - zp * zp)
                if hit_m[cell, a] == 0:
                    in_a = hit_s[cell, a] < 0
                else:
                    in_b = hit_s[cell, a] < 0
                zp = z
            if length > 0.0:
                pv = gv + (j + 0.5) * dv
                vol += length
                mu += pu * length
                mv += pv * length
                mz += zmom
                ncell += 1
    if vol <= 0.0:
        return 0.0, np.zeros(3), n, 0.0, overflow
    cu = mu / vol
    cv = mv / vol
    cz = mz / vol
    vol *= du * dv
    c = cu * e1 + cv * e2 + cz * n
    area = ncell * du * dv
    return vol, c, n, area, overflow
