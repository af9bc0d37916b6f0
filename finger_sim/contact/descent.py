"""Step 1 of the overlap kernel: the simultaneous OBB-tree descent of two meshes and the
exact edge-crossing tests of the triangle pairs it reaches (or of the descent cache's
recorded pairs)."""
from __future__ import annotations

import numpy as np
from numba import njit

from .keys import _record, index_bits
from .layout import (CACHE_BUILD, CACHE_USE, STATUS_OK, STATUS_OVERFLOW, S_FBOX, S_FN, S_FSTAMP, S_GEN,
    S_NAX, S_NC, S_NSTAMP)
from .predicates import _edge_side, _gap_nm, _obb_disjoint, _tri_box, _triangle_gap


@njit(cache=True)
def _rows_to_test(tris, n, ref_nm, slot, rows):
    """The recorded triangle pairs (rows of tris[:n]) a cached call tests, in order, into
    rows; returns their count. A pair farther apart, at its gap's reference pose, than B has
    moved since (ref_nm) cannot touch: skipped, its gap rebased when that pose is the ring's
    slot this call replaces. A tested pair's gap becomes the one its test finds, at this pose
    (0 until then). A loop of its own: inside the descent's loop a row cost ~3.6 ns, and a
    recording holds 10-20k rows (pip at the adapted margin), most of them skipped."""
    m = 0
    for k in range(n):
        ref = tris[k, 3]
        g = tris[k, 2]
        if g > ref_nm[ref]:
            if ref == slot:
                tris[k, 2] = g - ref_nm[ref]
            continue
        tris[k, 2] = 0
        tris[k, 3] = slot
        rows[m] = k
        m += 1
    return m


@njit(cache=True)
def _descend(A, B, R, t, vb, vb_stamp, pair_a, pair_b, xpt, xpt_pair,
             cr_key, cr_s, cr_exit, cr_pair, cr_other, mode, tris, ntris_in, margin, ref_nm, slot):
    """Step 1 of the overlap kernel: simultaneous OBB-tree descent and the exact
    edge-crossing tests of the triangle pairs in overlapping leaves. Fills the pair,
    crossing-point and edge-crossing buffers (capacity `cap` = their length).
    mode CACHE_OFF: the plain descent. CACHE_BUILD: the descent with B's boxes grown by
    `margin`, recording in `tris` (DFS order; -1 if it overflows) every triangle pair
    (slots in tri_order) of the leaf pairs reached whose boxes overlap with B's grown by
    the margin, unless B's triangle lies wholly beyond the margin on one side of A's
    triangle's plane or along another separating axis (moving < margin it cannot cross
    it), with that separation (`_triangle_gap`); only the pairs the plain descent reaches
    are tested. CACHE_USE: no descent; of the first
    `ntris_in` recorded triangle pairs (a superset of the touching ones while B moved
    < margin) those nearer, at their reference pose, than B has moved since (`ref_nm`, nm,
    from `_reference_motion`) are tested, in the same order, so the result is the same as
    the plain descent's. Each tested pair's gap becomes the one its test finds (the box
    gap, or the other triangle's distance from the plane that separates them; else 0) at
    this call's pose, reference `slot`; an untested pair whose reference is `slot` (the
    ring pose this call replaced) keeps its gap less the motion since.
    One loop takes the next triangle pair, from the list or from the leaf pair being
    walked, so the exact test exists once; everything is written out because a helper
    taking arrays costs reference counting per call in this loop.
    Returns (npair, nx, ncr, node pairs visited, leaf pairs, status, pairs recorded,
    triangle pairs box-tested)."""
    (vA, fA, nA, vnA, ocA, oaA, ohA, lA, rA, sA, cA, oA, vvaA, vviA, vtaA, vtiA, trA, wA) = A
    (vBb, fB, nBb, vnB, ocB, oaB, ohB, lB, rB, sB, cB, oB, vvaB, vviB, vtaB, vtiB, trB, wB) = B
    bitsA = index_bits(vA.shape[0])
    bitsB = index_bits(vBb.shape[0])
    cap = pair_a.shape[0]
    status = STATUS_OK
    npair = 0
    nx = 0
    ncr = 0
    ntest = 0
    # B's boxes and triangles in A's frame, computed on first use (each is visited many
    # times; the stamps keep the per-call cost proportional to what the descent touches).
    # Triangle data is indexed by slot in tri_order, so a leaf's entries are contiguous.
    use = mode == CACHE_USE
    build = mode == CACHE_BUILD
    genA = wA[S_GEN][0]
    genB = wB[S_GEN][0]
    bstamp, bc, bu = wB[S_NSTAMP], wB[S_NC], wB[S_NAX]
    tstamp, tbox, tnrm = wB[S_FSTAMP], wB[S_FBOX], wB[S_FN]
    astamp, abox = wA[S_FSTAMP], wA[S_FBOX]
    nvisit = 0
    nleaf = 0
    stack = np.empty((1 if use else 4096, 2), np.int64)      # 64 kB: only when descending
    rows = np.empty(ntris_in if use else 0, np.int32)
    tv = np.empty((6, 3))             # corners of the triangle pair under test
    td = np.empty(6)                  # their distances from the other triangle's plane
    stack[0, 0] = 0
    stack[0, 1] = 0
    ns = 0 if use else 1
    kc = 0
    row = 0
    nrow = _rows_to_test(tris, ntris_in, ref_nm, slot, rows) if use else 0
    nrec = 0
    grow = margin if build else 0.0
    in_leaf = False                   # walking the triangle pairs of leaf pair (ia, ib)
    touching = True
    ka = 0
    kb = 0
    ka_end = 0
    kb_lo = 0
    kb_end = 0
    while True:
        # --- the next candidate triangle pair (ka, kb): slots in tri_order
        if use:
            if kc >= nrow:
                break
            row = rows[kc]
            kc += 1
            ka = tris[row, 0]
            kb = tris[row, 1]
        elif in_leaf:
            kb += 1
            if kb >= kb_end:
                kb = kb_lo
                ka += 1
                if ka >= ka_end:
                    in_leaf = False
                    continue
        else:
            if ns == 0:
                break
            ns -= 1
            ia = stack[ns, 0]
            ib = stack[ns, 1]
            nvisit += 1
            if bstamp[ib] != genB:
                for i in range(3):
                    bc[ib, i] = R[i, 0] * ocB[ib, 0] + R[i, 1] * ocB[ib, 1] + R[i, 2] * ocB[ib, 2] + t[i]
                for j in range(3):
                    for i in range(3):
                        bu[ib, j, i] = R[i, 0] * oaB[ib, j, 0] + R[i, 1] * oaB[ib, j, 1] + R[i, 2] * oaB[ib, j, 2]
                bstamp[ib] = genB
            if _obb_disjoint(bc[ib, 0] - ocA[ia, 0], bc[ib, 1] - ocA[ia, 1], bc[ib, 2] - ocA[ia, 2],
                             oaA[ia, 0, 0], oaA[ia, 0, 1], oaA[ia, 0, 2], oaA[ia, 1, 0], oaA[ia, 1, 1],
                             oaA[ia, 1, 2], oaA[ia, 2, 0], oaA[ia, 2, 1], oaA[ia, 2, 2],
                             bu[ib, 0, 0], bu[ib, 0, 1], bu[ib, 0, 2], bu[ib, 1, 0], bu[ib, 1, 1],
                             bu[ib, 1, 2], bu[ib, 2, 0], bu[ib, 2, 1], bu[ib, 2, 2],
                             ohA[ia, 0], ohA[ia, 1], ohA[ia, 2], ohB[ib, 0] + grow, ohB[ib, 1] + grow,
                             ohB[ib, 2] + grow):
                continue
            leafA = cA[ia] > 0
            leafB = cB[ib] > 0
            if leafA and leafB:
                touching = True
                if build:
                    # near enough to record; tested only if the plain descent reaches it
                    touching = not _obb_disjoint(
                        bc[ib, 0] - ocA[ia, 0], bc[ib, 1] - ocA[ia, 1], bc[ib, 2] - ocA[ia, 2],
                        oaA[ia, 0, 0], oaA[ia, 0, 1], oaA[ia, 0, 2], oaA[ia, 1, 0], oaA[ia, 1, 1],
                        oaA[ia, 1, 2], oaA[ia, 2, 0], oaA[ia, 2, 1], oaA[ia, 2, 2],
                        bu[ib, 0, 0], bu[ib, 0, 1], bu[ib, 0, 2], bu[ib, 1, 0], bu[ib, 1, 1],
                        bu[ib, 1, 2], bu[ib, 2, 0], bu[ib, 2, 1], bu[ib, 2, 2],
                        ohA[ia, 0], ohA[ia, 1], ohA[ia, 2], ohB[ib, 0], ohB[ib, 1], ohB[ib, 2])
                if touching:
                    nleaf += 1
                in_leaf = True
                ka = sA[ia]
                ka_end = sA[ia] + cA[ia]
                kb_lo = sB[ib]
                kb_end = sB[ib] + cB[ib]
                kb = kb_lo - 1
                continue
            if ns + 2 > stack.shape[0]:
                status = STATUS_OVERFLOW
                continue
            # split the node with the larger box (a leaf cannot be split)
            ea = ohA[ia, 0]
            eb = ohB[ib, 0]
            if leafB or (not leafA and ea >= eb):
                stack[ns, 0] = lA[ia]
                stack[ns, 1] = ib
                stack[ns + 1, 0] = rA[ia]
                stack[ns + 1, 1] = ib
            else:
                stack[ns, 0] = ia
                stack[ns, 1] = lB[ib]
                stack[ns + 1, 0] = ia
                stack[ns + 1, 1] = rB[ib]
            ns += 2
            continue
        # --- boxes of the pair's triangles in A's frame, once per call
        ta = oA[ka]
        tb = oB[kb]
        i0 = fA[ta, 0]
        i1 = fA[ta, 1]
        i2 = fA[ta, 2]
        j0 = fB[tb, 0]
        j1 = fB[tb, 1]
        j2 = fB[tb, 2]
        if astamp[ka] != genA:
            (abox[ka, 0], abox[ka, 1], abox[ka, 2],
             abox[ka, 3], abox[ka, 4], abox[ka, 5]) = _tri_box(
                vA[i0, 0], vA[i0, 1], vA[i0, 2], vA[i1, 0], vA[i1, 1], vA[i1, 2],
                vA[i2, 0], vA[i2, 1], vA[i2, 2])
            astamp[ka] = genA
        if tstamp[kb] != genB:
            for e in range(3):
                k = fB[tb, e]
                if vb_stamp[k] != genB:
                    x, y, z = vBb[k, 0], vBb[k, 1], vBb[k, 2]
                    for i in range(3):
                        vb[k, i] = R[i, 0] * x + R[i, 1] * y + R[i, 2] * z + t[i]
                    vb_stamp[k] = genB
            (tbox[kb, 0], tbox[kb, 1], tbox[kb, 2],
             tbox[kb, 3], tbox[kb, 4], tbox[kb, 5]) = _tri_box(
                vb[j0, 0], vb[j0, 1], vb[j0, 2], vb[j1, 0], vb[j1, 1], vb[j1, 2],
                vb[j2, 0], vb[j2, 1], vb[j2, 2])
            for i in range(3):
                tnrm[kb, i] = R[i, 0] * nBb[tb, 0] + R[i, 1] * nBb[tb, 1] + R[i, 2] * nBb[tb, 2]
            tstamp[kb] = genB
        if build:
            if (abox[ka, 0] > tbox[kb, 3] + grow or tbox[kb, 0] - grow > abox[ka, 3] or
                    abox[ka, 1] > tbox[kb, 4] + grow or tbox[kb, 1] - grow > abox[ka, 4] or
                    abox[ka, 2] > tbox[kb, 5] + grow or tbox[kb, 2] - grow > abox[ka, 5]):
                continue
            na0 = nA[ta, 0]
            na1 = nA[ta, 1]
            na2 = nA[ta, 2]
            da0 = (vb[j0, 0] - vA[i0, 0]) * na0 + (vb[j0, 1] - vA[i0, 1]) * na1 + (vb[j0, 2] - vA[i0, 2]) * na2
            da1 = (vb[j1, 0] - vA[i0, 0]) * na0 + (vb[j1, 1] - vA[i0, 1]) * na1 + (vb[j1, 2] - vA[i0, 2]) * na2
            da2 = (vb[j2, 0] - vA[i0, 0]) * na0 + (vb[j2, 1] - vA[i0, 1]) * na1 + (vb[j2, 2] - vA[i0, 2]) * na2
            g_a = max(0.0, min(da0, da1, da2), -max(da0, da1, da2))   # B's gap from A's plane
            if g_a > grow:
                pass        # beyond the margin on one side of A's plane: not recorded
            elif nrec >= 0 and nrec < tris.shape[0]:
                gap = _triangle_gap(
                    vA[i0, 0], vA[i0, 1], vA[i0, 2], vA[i1, 0], vA[i1, 1], vA[i1, 2],
                    vA[i2, 0], vA[i2, 1], vA[i2, 2], vb[j0, 0], vb[j0, 1], vb[j0, 2],
                    vb[j1, 0], vb[j1, 1], vb[j1, 2], vb[j2, 0], vb[j2, 1], vb[j2, 2],
                    na0, na1, na2, tnrm[kb, 0], tnrm[kb, 1], tnrm[kb, 2], g_a, grow)
                if gap <= grow:     # else beyond the margin along a separating axis
                    tris[nrec, 0] = ka
                    tris[nrec, 1] = kb
                    tris[nrec, 2] = _gap_nm(gap)
                    nrec += 1
            else:
                nrec = -1
            if not touching:
                continue
        ntest += 1
        if (abox[ka, 0] > tbox[kb, 3] or tbox[kb, 0] > abox[ka, 3] or abox[ka, 1] > tbox[kb, 4] or
                tbox[kb, 1] > abox[ka, 4] or abox[ka, 2] > tbox[kb, 5] or tbox[kb, 2] > abox[ka, 5]):
            if use:
                tris[row, 2] = _gap_nm(max(abox[ka, 0] - tbox[kb, 3], tbox[kb, 0] - abox[ka, 3],
                                              abox[ka, 1] - tbox[kb, 4], tbox[kb, 1] - abox[ka, 4],
                                              abox[ka, 2] - tbox[kb, 5], tbox[kb, 2] - abox[ka, 5]))
            continue
        # --- exact test of the pair
        ax0, ay0, az0 = vA[i0, 0], vA[i0, 1], vA[i0, 2]
        ax1, ay1, az1 = vA[i1, 0], vA[i1, 1], vA[i1, 2]
        ax2, ay2, az2 = vA[i2, 0], vA[i2, 1], vA[i2, 2]
        bx0, by0, bz0 = vb[j0, 0], vb[j0, 1], vb[j0, 2]
        bx1, by1, bz1 = vb[j1, 0], vb[j1, 1], vb[j1, 2]
        bx2, by2, bz2 = vb[j2, 0], vb[j2, 1], vb[j2, 2]
        nb0 = tnrm[kb, 0]
        nb1 = tnrm[kb, 1]
        nb2 = tnrm[kb, 2]
        # plane rejection (Moller 1997) on the sides the edge tests below use: no edge of a
        # triangle whose corners all lie on one side of the other's plane changes side, and
        # then no edge of the other can pass through it either (it would meet that plane
        # inside the first triangle). A vertex within rounding of the plane could make the
        # second half disagree with the per-edge tests, but the generic shift keeps vertices
        # ~1e-12 mm off; testing both halves first cost 5-10 % of a cached pair evaluation
        na0 = nA[ta, 0]
        na1 = nA[ta, 1]
        na2 = nA[ta, 2]
        da0 = (bx0 - ax0) * na0 + (by0 - ay0) * na1 + (bz0 - az0) * na2
        da1 = (bx1 - ax0) * na0 + (by1 - ay0) * na1 + (bz1 - az0) * na2
        da2 = (bx2 - ax0) * na0 + (by2 - ay0) * na1 + (bz2 - az0) * na2
        s0 = da0 < 0.0
        if s0 == (da1 < 0.0) and s0 == (da2 < 0.0):
            if use:           # B's triangle lies wholly on one side of A's plane
                tris[row, 2] = _gap_nm(min(abs(da0), abs(da1), abs(da2)))
            continue
        db0 = (ax0 - bx0) * nb0 + (ay0 - by0) * nb1 + (az0 - bz0) * nb2
        db1 = (ax1 - bx0) * nb0 + (ay1 - by0) * nb1 + (az1 - bz0) * nb2
        db2 = (ax2 - bx0) * nb0 + (ay2 - by0) * nb1 + (az2 - bz0) * nb2
        s1 = db0 < 0.0
        if s1 == (db1 < 0.0) and s1 == (db2 < 0.0):
            if use:
                tris[row, 2] = _gap_nm(min(abs(db0), abs(db1), abs(db2)))
            continue
        # edges of A's triangle through B's triangle, then B's through A's; corners go
        # through `tv` (scalars, no array views in this loop)
        tv[0, 0], tv[0, 1], tv[0, 2] = ax0, ay0, az0
        tv[1, 0], tv[1, 1], tv[1, 2] = ax1, ay1, az1
        tv[2, 0], tv[2, 1], tv[2, 2] = ax2, ay2, az2
        tv[3, 0], tv[3, 1], tv[3, 2] = bx0, by0, bz0
        tv[4, 0], tv[4, 1], tv[4, 2] = bx1, by1, bz1
        tv[5, 0], tv[5, 1], tv[5, 2] = bx2, by2, bz2
        td[0], td[1], td[2] = db0, db1, db2     # A's corners from B's plane
        td[3], td[4], td[5] = da0, da1, da2     # B's corners from A's plane
        crossed = False
        for e in range(6):
            if e < 3:
                cp = e
                cq = (e + 1) % 3
                co = 3
                mesh = 0
                pi = fA[ta, cp]
                qi = fA[ta, cq]
                bits = bitsA
                other = tb
                c0, c1, c2 = fB[tb, 0], fB[tb, 1], fB[tb, 2]
            else:
                cp = e
                cq = 3 + (e - 2) % 3
                co = 0
                mesh = 1
                pi = fB[tb, cp - 3]
                qi = fB[tb, cq - 3]
                bits = bitsB
                other = ta
                c0, c1, c2 = fA[ta, 0], fA[ta, 1], fA[ta, 2]
            # the edge crosses the other triangle's plane where its ends' sides differ. A
            # vertex's side of a plane is one number (its distance `td`, the same whichever
            # of its edges is tested; 0 counts as outside), so a vertex near the other
            # surface is inside for all its edges or for none: per-edge rounding (Moller-
            # Trumbore's s) made one inside for one edge and outside for the next
            dp = td[cp]
            dq = td[cq]
            p_in = dp < 0.0
            if p_in == (dq < 0.0):
                continue
            # ... and passes through the triangle where its line has all three edges on one
            # side (the segment taken in index order, so both triangles of the edge agree)
            if pi < qi:
                px, py, pz = tv[cp, 0], tv[cp, 1], tv[cp, 2]
                qx, qy, qz = tv[cq, 0], tv[cq, 1], tv[cq, 2]
            else:
                px, py, pz = tv[cq, 0], tv[cq, 1], tv[cq, 2]
                qx, qy, qz = tv[cp, 0], tv[cp, 1], tv[cp, 2]
            w0 = _edge_side(px, py, pz, qx, qy, qz, tv[co, 0], tv[co, 1], tv[co, 2],
                            tv[co + 1, 0], tv[co + 1, 1], tv[co + 1, 2], c0, c1)
            if w0 != _edge_side(px, py, pz, qx, qy, qz, tv[co + 1, 0], tv[co + 1, 1], tv[co + 1, 2],
                                tv[co + 2, 0], tv[co + 2, 1], tv[co + 2, 2], c1, c2):
                continue
            if w0 != _edge_side(px, py, pz, qx, qy, qz, tv[co + 2, 0], tv[co + 2, 1], tv[co + 2, 2],
                                tv[co, 0], tv[co, 1], tv[co, 2], c2, c0):
                continue
            # where, from the lower-index end: the edge's two triangles find the same point
            # bit for bit, whichever of their crossings the later stages keep
            if pi < qi:
                s = min(1.0, max(0.0, dp / (dp - dq)))
            else:
                s = min(1.0, max(0.0, dq / (dq - dp)))
            x0 = px + s * (qx - px)
            x1 = py + s * (qy - py)
            x2 = pz + s * (qz - pz)
            crossed = True
            if ncr < cap:
                cr_key[ncr], cr_s[ncr], cr_exit[ncr] = _record(mesh, pi, qi, bits, s, p_in)
                cr_pair[ncr] = npair
                cr_other[ncr] = other
                ncr += 1
            if nx < cap:
                xpt[nx, 0] = x0
                xpt[nx, 1] = x1
                xpt[nx, 2] = x2
                xpt_pair[nx] = npair
                nx += 1
        if crossed:
            if npair < cap:
                pair_a[npair] = ta
                pair_b[npair] = tb
                npair += 1
            else:
                status = STATUS_OVERFLOW
    return npair, nx, ncr, nvisit, nleaf, status, nrec if not use else ntris_in, ntest
