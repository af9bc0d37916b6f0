"""Step 3 of the overlap kernel: the pieces (crossing triangle pairs and inside vertices
joined by union-find into connected overlap regions) and each piece's local triangles."""
from __future__ import annotations

import numpy as np
from numba import njit

from .keys import _find, _sorted_keys, _union, index_bits


@njit(cache=True)
def _join_pieces(npair, pair_a, pair_b, insA, insB, idxA, idxB, stateA, stateB, ncompA, ncompB,
                 fA, fB, ncr, crossed, order, cr_pair, cr_other, max_pieces):
    """The piece of every item (crossing pair k, then inside vertex insA[k] of A, then
    insB[k] of B; -1 past max_pieces), numbering the inside vertices' items in idxA / idxB,
    which hold on entry the inside region of each inside vertex (`_flood_inside`: ncompA,
    ncompB regions). crossed: the crossings' edge keys grouped by `order`
    (keys._group_keys). Returns (item_piece, npiece, full): full when there were more
    pieces than max_pieces."""
    ninA = insA.shape[0]
    ninB = insB.shape[0]
    full = False
    # Items: crossing triangle pairs, then inside vertices of A, then of B. Pairs sharing
    # an edge crossing are consecutive on one intersection loop; inside vertices join their
    # neighbours (the flood's regions: neighbours joined unless their edge crosses the
    # other surface, leaving and re-entering) and the pairs of their triangles. The
    # union-find runs on pairs and regions, not vertices (~1k inside vertices of a large
    # patch). Triangles are never items themselves: one large triangle may carry two
    # separate pieces.
    parent = np.arange(npair + ncompA + ncompB)
    # crossings of one edge through one triangle (same key, same crossed triangle):
    # `order` groups equal keys; groups are tiny, so compare within them pairwise
    i = 0
    while i < ncr:
        j = i + 1
        while j < ncr and crossed[j] == crossed[i]:
            j += 1
        for a in range(i, j):
            for b in range(a + 1, j):
                if cr_other[order[a]] == cr_other[order[b]]:
                    _union(parent, cr_pair[order[a]], cr_pair[order[b]])
        i = j
    # a crossing pair joins every inside vertex of its triangles, so the two ends of an
    # edge that leaves and re-enters do end in one piece (tests/test_contact.py, the
    # strict xfail)
    for k in range(npair):
        for e in range(3):
            va = fA[pair_a[k], e]
            if stateA[va] == 1:
                _union(parent, k, npair + idxA[va])
            vbv = fB[pair_b[k], e]
            if stateB[vbv] == 1:
                _union(parent, k, npair + ncompA + idxB[vbv])
    # pieces numbered in item order, as a union-find on the items themselves would
    nitem = npair + ninA + ninB
    piece_of_root = np.full(npair + ncompA + ncompB, -1, np.int64)
    item_piece = np.empty(nitem, np.int64)
    npiece = np.int64(0)    # not the literal 0: numba would compile its callees for that type too
    for it in range(nitem):
        if it < npair:
            r = _find(parent, it)
        elif it < npair + ninA:
            v = insA[it - npair]
            r = _find(parent, npair + idxA[v])
            idxA[v] = it
        else:
            v = insB[it - npair - ninA]
            r = _find(parent, npair + ncompA + idxB[v])
            idxB[v] = it
        if piece_of_root[r] < 0:
            if npiece >= max_pieces:
                full = True
                item_piece[it] = -1
                continue
            piece_of_root[r] = npiece
            npiece += 1
        item_piece[it] = piece_of_root[r]
    return item_piece, npiece, full


@njit(cache=True)
def _add_around(ekey, ne, ins, idx, vta, vti, last, item_piece, side, fbits):
    """Keys (piece, side, triangle) of the triangles around the inside vertices `ins` of one
    mesh (side 0 A, 1 B) appended to ekey[ne:], a triangle's repeat within a piece skipped
    through `last`. Returns the new count."""
    for kv in range(ins.shape[0]):
        v = ins[kv]
        pc = item_piece[idx[v]]
        if pc >= 0:
            for k in range(vta[v], vta[v + 1]):
                tri = vti[k]
                key = ((pc * 2 + side) << fbits) | tri
                if last[tri] != key:
                    last[tri] = key
                    ekey[ne] = key
                    ne += 1
    return ne


@njit(cache=True)
def _local_triangles(npair, pair_a, pair_b, insA, insB, idxA, idxB, item_piece, vtaA, vtiA, vtaB, vtiB,
                     lastA, lastB, nfA, nfB):
    """Each piece's local triangles: the triangles of its crossing pairs and those around its
    inside vertices, once each, sorted by (piece, mesh, triangle). lastA / lastB: per-triangle
    scratch, -1 between calls (and left so). Returns (loc_tri, loc_mesh, piece, nloc)."""
    ninA = insA.shape[0]
    ninB = insB.shape[0]
    # local triangles of each piece: (piece, mesh, triangle), duplicates removed
    nent = 2 * npair
    for k in range(ninA):
        nent += vtaA[insA[k] + 1] - vtaA[insA[k]]
    for k in range(ninB):
        nent += vtaB[insB[k] + 1] - vtaB[insB[k]]
    fbits = index_bits(max(nfA, nfB))     # keys (piece, mesh, triangle) = ((2 piece + mesh) << fbits) | triangle
    fmask = (1 << fbits) - 1
    ekey = np.empty(nent, np.int64)
    # last key stored per triangle: drops most repeats before the sort (a triangle with
    # several inside vertices); the rest go after sorting
    ne = 0
    for k in range(npair):
        pc = item_piece[k]
        if pc >= 0:
            ka = ((pc * 2 + 0) << fbits) | pair_a[k]
            kb = ((pc * 2 + 1) << fbits) | pair_b[k]
            if lastA[pair_a[k]] != ka:
                lastA[pair_a[k]] = ka
                ekey[ne] = ka
                ne += 1
            if lastB[pair_b[k]] != kb:
                lastB[pair_b[k]] = kb
                ekey[ne] = kb
                ne += 1
    ne = _add_around(ekey, ne, insA, idxA, vtaA, vtiA, lastA, item_piece, np.int64(0), fbits)   # sides as in _join_pieces
    ne = _add_around(ekey, ne, insB, idxB, vtaB, vtiB, lastB, item_piece, np.int64(1), fbits)
    for k in range(ne):
        if (ekey[k] >> fbits) & 1 == 0:
            lastA[ekey[k] & fmask] = -1
        else:
            lastB[ekey[k] & fmask] = -1
    ekey = _sorted_keys(ekey[:ne])
    loc_tri = np.empty(ne, np.int64)
    loc_mesh = np.empty(ne, np.int8)
    piece = np.empty(ne, np.int64)
    nloc = np.int64(0)      # as npiece
    for k in range(ne):
        if k > 0 and ekey[k] == ekey[k - 1]:
            continue
        loc_tri[nloc] = ekey[k] & fmask
        code = ekey[k] >> fbits
        loc_mesh[nloc] = code % 2
        piece[nloc] = code // 2
        nloc += 1
    return loc_tri, loc_mesh, piece, nloc
