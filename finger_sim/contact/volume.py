"""Overlap pieces of two closed triangle meshes: volume, centroid, closest surface points.

Works on concave meshes as they are. For meshes A and B (body frames, relative pose
x_A = R x_B + t) the kernel `overlap_pieces`:

1. walks both OBB trees together and finds every triangle pair whose surfaces cross
   (segment-triangle tests of each triangle's edges against the other triangle). Each
   crossing tells which end of the edge lies inside the other solid;
2. floods "inside" from those vertices over the mesh adjacency, so the part of each
   surface that lies inside the other solid is known exactly, however concave;
3. splits the local triangles into connected pieces (union-find); two condyles pressed
   into two facets give two pieces, each with its own centroid and force;
4. per piece, volume and centroid. Exact (grid_n = 0, the default): by the divergence
   theorem over the piece's boundary, which is A's surface inside B plus B's inside A:
   whole inside triangles, and on each crossing triangle the inside parts of its edges
   closed by the triangle-triangle intersection segments (fans of signed cones from a
   nearby origin). This is the volume and centre of mass of the polyhedral intersection
   itself, as a mesh boolean gives it, at a cost that follows the patch. Or (grid_n > 0)
   integrated along columns parallel to the piece's normal on an n x n grid fitted to the
   piece's footprint, from each column's crossings of A and B (approximate; kept for
   comparison);
5. finds the closest point on each surface to the centroid: P1 on A, P2 on B.

Output row per piece (A frame): [V, c(3), P1(3), P2(3), n(3), x, area], n from P1 to
P2 (the direction that pushes A out of B), x = |P1 P2|.

This module runs the steps in order; each has a module: descent.py (1, with its tests in
predicates.py; descent_cache.py decides when the recorded triangle pairs stand in for the
descent), inside.py (2), pieces.py (3, and each piece's local triangles), moments.py (4,
exact) and columns.py (4 on a column grid, also the exact path's fallback), closest.py (5),
derivative.py (each piece's pose derivative). keys.py holds the integer keys and the
union-find they share, layout.py the output columns, statuses and working-memory slots.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .closest import _closest_points
from .columns import _column_moments
from .derivative import _piece_derivative
from .descent import _descend
from .descent_cache import _cache_mode, _cache_store, _reference_motion, new_leaf_cache
from .inside import _edge_states, _flood_inside, _recrossed, _rest
from .keys import _sorted_keys, index_bits
from .layout import (CACHE_BUILD, CACHE_REFS, CACHE_USE, CLOSURE_TOL, DERIV_COLS, FALLBACK_GRID, MAX_HITS,
    MAX_PIECES, NORMAL_P1P2, NORMAL_SMOOTH, PIECE_COLS, SHIFT_X, SHIFT_Y, SHIFT_Z, STATUS_DEEP, STATUS_OK,
    STATUS_OVERFLOW, S_CR_EXIT, S_CR_KEY, S_CR_OTHER, S_CR_PAIR, S_CR_S, S_FLAG, S_GEN, S_IDX, S_INS, S_LAST,
    S_PAIR_A, S_PAIR_B, S_STATE, S_VSTAMP, S_VX, S_XPT, S_XPT_PAIR)
from .moments import _exact_moments
from .pieces import _join_pieces, _local_triangles

# the kernel's interface: the output layout, statuses and cache come with it
__all__ = ["overlap_pieces", "overlap_with_derivatives", "new_leaf_cache", "MAX_PIECES", "PIECE_COLS",
           "DERIV_COLS", "NORMAL_P1P2", "NORMAL_SMOOTH", "STATUS_OK", "STATUS_OVERFLOW", "STATUS_DEEP"]


_NO_DERIVATIVES = np.zeros((0, DERIV_COLS))


def overlap_pieces(A, B, R, t, grid_n, out, diag, normal_mode, leaves, meta):
    """`overlap_with_derivatives` without the derivatives (the arguments are documented there).
    Plain Python, for Python callers (kernels call overlap_with_derivatives): numba optimizes
    a kernel again with all it calls linked in, ~8 s more of a first run's compile for a
    jitted wrapper."""
    return overlap_with_derivatives(A, B, R, t, grid_n, out, diag, normal_mode, leaves, meta, _NO_DERIVATIVES)


@njit(cache=True)
def overlap_with_derivatives(A, B, R, t, grid_n, out, diag, normal_mode, leaves, meta, dout):
    """Overlap pieces of meshes A and B (tuples in `geometry.MESH_FIELDS` order).

    R (3,3), t (3,): pose of B's frame in A's frame. out (MAX_PIECES, PIECE_COLS) is
    overwritten. leaves, meta: the pair's descent cache (`new_leaf_cache`; margin 0 =
    off): while B has moved less than the margin since the descent was recorded, the
    recorded candidate triangle pairs are tested instead of descending the trees (same
    result, less work). diag (8,) int64 receives counts: node pairs visited, leaf pairs,
    crossing triangle pairs, edge crossings, inside vertices of A and of B, local
    triangles, triangle pairs box-tested.
    dout (MAX_PIECES, DERIV_COLS), or no rows: receives each piece's pose derivative
    (_piece_derivative), row for row with out.
    Returns (number of pieces, status).
    """
    (vA, fA, nA, vnA, ocA, oaA, ohA, lA, rA, sA, cA, oA, vvaA, vviA, vtaA, vtiA, trA, wA) = A
    (vBb, fB, nBb, vnB, ocB, oaB, ohB, lB, rB, sB, cB, oB, vvaB, vviB, vtaB, vtiB, trB, wB) = B
    nvA = vA.shape[0]
    nvB = vBb.shape[0]
    nfA = fA.shape[0]
    nfB = fB.shape[0]
    bitsA = index_bits(nvA)
    bitsB = index_bits(nvB)
    t = np.array([t[0] + SHIFT_X, t[1] + SHIFT_Y, t[2] + SHIFT_Z])
    # working memory (geometry.SCRATCH_FIELDS); a new generation invalidates the stamps
    wA[S_GEN][0] += 1
    wB[S_GEN][0] += 1
    genB = wB[S_GEN][0]
    vb, vb_stamp = wB[S_VX], wB[S_VSTAMP]
    stateA = wA[S_STATE]              # 0 unknown, 1 inside B, 2 outside B (0 between calls)
    stateB = wB[S_STATE]              # 0 unknown, 1 inside A, 2 outside A
    wc = wA if nfA >= nfB else wB     # crossing buffers: cap >= 4 (nfA + nfB) + 64
    pair_a, pair_b, xpt, xpt_pair = wc[S_PAIR_A], wc[S_PAIR_B], wc[S_XPT], wc[S_XPT_PAIR]
    cr_key, cr_s, cr_exit = wc[S_CR_KEY], wc[S_CR_S], wc[S_CR_EXIT]
    cr_pair, cr_other = wc[S_CR_PAIR], wc[S_CR_OTHER]
    cap = pair_a.shape[0]
    # --- 1. simultaneous OBB-tree descent; exact edge-crossing tests of the triangle pairs
    mode, moved = _cache_mode(ocA, oaA, ohA, ocB, oaB, ohB, R, t, meta)
    if mode == CACHE_USE:
        ref_nm, slot = _reference_motion(R, t, meta, moved)
    else:
        ref_nm, slot = np.zeros(CACHE_REFS, np.int64), 0
    npair, nx, ncr, nvisit, nleaf, status, nrec, ntest = _descend(
        A, B, R, t, vb, vb_stamp, pair_a, pair_b, xpt, xpt_pair, cr_key, cr_s, cr_exit, cr_pair, cr_other,
        mode, leaves, int(meta[0]), meta[1], ref_nm, slot)
    if mode == CACHE_BUILD:
        _cache_store(vBb, fB, oB, leaves, R, t, nrec, meta)
    diag[0] = nvisit
    diag[1] = nleaf
    diag[2] = npair
    diag[3] = ncr
    diag[7] = ntest
    if npair == 0:
        return 0, status
    if status == STATUS_OVERFLOW or ncr >= cap or nx >= cap:
        # more crossings than the buffers hold (8 per triangle of the larger mesh): a
        # crossing may then name a pair that was not stored, so stop here, at rest
        return 0, STATUS_OVERFLOW
    # --- 2. inside regions: edge ends from the crossings, then the flood
    seedA = np.empty(2 * ncr, np.int64)
    seedB = np.empty(2 * ncr, np.int64)
    order, table, nsa, nsb = _edge_states(cr_key[:ncr], cr_s[:ncr], cr_exit[:ncr], stateA, stateB,
                                   bitsA, bitsB, seedA, seedB)
    crossed = np.empty(ncr, np.int64)   # the crossings' keys, grouped
    for k in range(ncr):
        crossed[k] = cr_key[order[k]]
    # guard against a flood that escapes (penetration deeper than the local model):
    # at most half of a mesh can lie inside the other one in a thin overlap. The flood
    # numbers each mesh's inside regions in idxA / idxB (read only where stateA/stateB == 1,
    # inside, so they need no clearing), which the pieces then join
    insA = wA[S_INS]
    insB = wB[S_INS]
    idxA = wA[S_IDX]
    idxB = wB[S_IDX]
    # sides as int64, not literals: numba would compile a version per literal
    sideA, sideB = np.int64(0), np.int64(1)
    diag[4], ncompA = _flood_inside(stateA, vvaA, vviA, max(2048, nvA // 2), seedA, nsa, insA, idxA,
                                    _recrossed(crossed, ncr, stateA, bitsA, sideA), table, crossed, sideA, bitsA)
    diag[5], ncompB = _flood_inside(stateB, vvaB, vviB, max(2048, nvB // 2), seedB, nsb, insB, idxB,
                                    _recrossed(crossed, ncr, stateB, bitsB, sideB), table, crossed, sideB, bitsB)
    if diag[4] < 0 or diag[5] < 0:
        stateA[:] = 0
        stateB[:] = 0
        return 0, STATUS_DEEP
    # inside vertices in index order: items are numbered as a scan of all vertices would
    insA = _sorted_keys(insA[:diag[4]])
    insB = _sorted_keys(insB[:diag[5]])
    # --- 3. pieces (crossing pairs and inside regions joined) and their local triangles
    item_piece, npiece, full = _join_pieces(npair, pair_a, pair_b, insA, insB, idxA, idxB, stateA, stateB,
                                            ncompA, ncompB, fA, fB, ncr, crossed, order, cr_pair, cr_other,
                                            out.shape[0])
    status = STATUS_OVERFLOW if full else status
    loc_tri, loc_mesh, piece, nloc = _local_triangles(npair, pair_a, pair_b, insA, insB, idxA, idxB,
                                                      item_piece, vtaA, vtiA, vtaB, vtiB, wA[S_LAST],
                                                      wB[S_LAST], nfA, nfB)
    for it in range(nloc):  # every local B vertex in A's frame before it is read from `vb`
        if loc_mesh[it] == 1:
            for e in range(3):
                k = fB[loc_tri[it], e]
                if vb_stamp[k] != genB:
                    x, y, z = vBb[k, 0], vBb[k, 1], vBb[k, 2]
                    for i in range(3):
                        vb[k, i] = R[i, 0] * x + R[i, 1] * y + R[i, 2] * z + t[i]
                    vb_stamp[k] = genB
    diag[6] = nloc
    # the local triangles are sorted by (piece, mesh, triangle): those of piece pc on mesh
    # side are loc_tri[seg[2 pc + side]:seg[2 pc + side + 1]]
    seg = np.zeros(2 * npiece + 1, np.int64)
    for it in range(nloc):
        seg[2 * piece[it] + loc_mesh[it] + 1] += 1
    for k in range(2 * npiece):
        seg[k + 1] += seg[k]
    # --- 4. per piece: volume, centroid, normal; exact (grid_n <= 0) or column integration
    exact = grid_n <= 0
    deriv = dout.shape[0] > 0
    # momB None: numba compiles away the `momB is not None` branches, so a call without
    # derivatives runs an _exact_moments without the surface-moment code (its mere presence
    # there cost ~8 % of a call). Only this function has two versions: one of the whole
    # kernel would add ~50 s to the first run's compile
    if exact:
        if not deriv:
            accA, accB = _exact_moments(vA, fA, nA, vb, fB, nBb, R, pair_a, pair_b, npair, xpt, xpt_pair, nx,
                                        crossed, table, order, cr_s, cr_exit, cr_pair, cr_other, stateA,
                                        stateB, idxA, idxB, item_piece, loc_tri, loc_mesh, piece, nloc, npiece,
                                        wA[S_FLAG], wB[S_FLAG], None)
        else:
            momB = np.zeros((npiece, 27))
            accA, accB = _exact_moments(vA, fA, nA, vb, fB, nBb, R, pair_a, pair_b, npair, xpt, xpt_pair, nx,
                                        crossed, table, order, cr_s, cr_exit, cr_pair, cr_other, stateA,
                                        stateB, idxA, idxB, item_piece, loc_tri, loc_mesh, piece, nloc, npiece,
                                        wA[S_FLAG], wB[S_FLAG], momB)
        grid_n = FALLBACK_GRID
    hit_cnt = np.zeros(0, np.int64)       # column buffers, allocated when first needed
    hit_z = np.empty((0, MAX_HITS))
    hit_s = np.empty((0, MAX_HITS), np.int8)
    hit_m = np.empty((0, MAX_HITS), np.int8)
    out[:, :] = 0.0
    if deriv:
        dout[:, :] = 0.0
    ftri = np.full(2, -1, np.int64)      # the closest points' triangles and weights (derivatives)
    fw = np.zeros((2, 3))
    for pc in range(npiece):
        columns = not exact
        if exact:
            vol = accA[pc, 0] + accB[pc, 0]
            sv = accB[pc, 4:7] - accA[pc, 4:7]     # both sides' area vectors along n
            nn = math.sqrt(sv @ sv)
            if nn == 0.0:
                continue
            # a closed boundary has no net area vector (~1e-15 of it when all is well). A
            # gap means the inside flood strayed (surfaces lying on each other, e.g. a
            # plate's face on its head): the columns read only real crossings, so use them
            sa = accA[pc, 4:7] + accB[pc, 4:7]
            if math.sqrt(sa @ sa) > CLOSURE_TOL * nn:
                columns = True
            elif vol <= 0.0:
                continue
            else:
                n = sv / nn
                c = (accA[pc, 1:4] + accB[pc, 1:4]) / vol
                area = 0.5 * nn
        if columns:
            if hit_cnt.shape[0] == 0:
                hit_cnt = np.zeros(grid_n * grid_n, np.int64)
                hit_z = np.empty((grid_n * grid_n, MAX_HITS))
                hit_s = np.empty((grid_n * grid_n, MAX_HITS), np.int8)
                hit_m = np.empty((grid_n * grid_n, MAX_HITS), np.int8)
            vol, c, n, area, overflow = _column_moments(pc, piece, loc_tri, loc_mesh, nloc, vA, fA, vb, fB, stateA,
                                                        stateB, xpt, xpt_pair, nx, item_piece, grid_n,
                                                        hit_cnt, hit_z, hit_s, hit_m)
            if overflow:
                status = STATUS_OVERFLOW
            if vol <= 0.0:
                continue
        # --- 5. closest points on each surface to the centroid
        p1 = c.copy()
        p2 = c.copy()
        m1 = np.zeros(3)   # interpolated outward vertex normal at p1 (A) and p2 (B)
        m2 = np.zeros(3)
        ftri[:] = -1
        _closest_points(c, pc, seg, loc_tri, vA, fA, trA, vnA, vb, fB, trB, vnB, R, p1, p2, m1, m2, ftri, fw)
        dvec = p2 - p1
        x = math.sqrt(dvec @ dvec)
        nc = n
        if normal_mode == NORMAL_SMOOTH:
            # smooth-surface limit of the P1 -> P2 direction: the two interpolated normals
            sm = m2 - m1
            sn = math.sqrt(sm @ sm)
            if sn > 1e-12:
                nc = sm / sn
                x = max(0.0, dvec @ nc)
        elif x > 1e-12 and (dvec @ n) > 0.0:
            nc = dvec / x
        out[pc, 0] = vol
        out[pc, 1:4] = c
        out[pc, 4:7] = p1
        out[pc, 7:10] = p2
        out[pc, 10:13] = nc
        out[pc, 13] = x
        out[pc, 14] = area
        if deriv and not columns and ftri[0] >= 0 and ftri[1] >= 0:
            _piece_derivative(dout[pc], vol, c, momB[pc], accB[pc, 4:7], t, p1, p2, m1, m2, n, normal_mode,
                              ftri[0], fw[0], vA, fA, vnA, ftri[1], fw[1], vb, fB, vnB, R)
    # compact: drop empty pieces
    k = 0
    for pc in range(npiece):
        if out[pc, 0] > 0.0:
            if k != pc:
                out[k, :] = out[pc, :]
                if deriv:
                    dout[k, :] = dout[pc, :]
            k += 1
    for pc in range(k, npiece):
        out[pc, :] = 0.0
        if deriv:
            dout[pc, :] = 0.0
    _rest(stateA, seedA, nsa, insA)
    _rest(stateB, seedB, nsb, insB)
    return k, status
