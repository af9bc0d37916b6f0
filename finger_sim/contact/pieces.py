"""Step 3 of the overlap kernel: the pieces (crossing triangle pairs and inside vertices
joined by union-find into connected overlap regions) and each piece's local triangles."""
from __future__ import annotations

import numpy as np
from numba import njit

from .keys import _edge_ends, _edge_key, _find, _key_first, _sorted_keys, _union, index_bits


@njit(cache=True)
def _join_inside(parent, ins, vva, vvi, state, idx, recrossed, table, crossed, side, bits):
    """Join each inside vertex of one mesh (side 0 A, 1 B) to its inside neighbours, unless
    recrossed (some crossed edge has both ends inside) and their edge is one of the crossed."""
    for kv in range(ins.shape[0]):
        v = ins[kv]
        for k in range(vva[v], vva[v + 1]):
            wv = vvi[k]
            if state[wv] == 1 and wv > v and (not recrossed or _key_first(table, crossed, _edge_key(side, v, wv, bits)) < 0):
                _union(parent, idx[v], idx[wv])


@njit(cache=True)
def _join_pieces(npair, pair_a, pair_b, insA, insB, idxA, idxB, stateA, stateB, vvaA, vviA, vvaB, vviB,
                 fA, fB, bitsA, bitsB, ncr, crossed, order, table, cr_pair, cr_other, max_pieces):
    """The piece of every item (crossing pair k, then inside vertex insA[k] of A, then
    insB[k] of B; -1 past max_pieces), numbering the inside vertices' items in idxA / idxB.
    crossed: the crossings' edge keys grouped by `order` (keys._group_keys; `table` its
    hash). Returns (item_piece, npiece, full): full when there were more pieces than
    max_pieces."""
    ninA = insA.shape[0]
    ninB = insB.shape[0]
    full = False
    # Items: crossing triangle pairs, then inside vertices of A, then of B. Pairs sharing
    # an edge crossing are consecutive on one intersection loop; inside vertices join their
    # neighbours and the pairs of their triangles. Triangles are never items themselves:
    # one large triangle may carry two separate pieces.
    nitem = npair
    for k in range(ninA):
        idxA[insA[k]] = nitem
        nitem += 1
    for k in range(ninB):
        idxB[insB[k]] = nitem
        nitem += 1
    parent = np.arange(nitem)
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
    # inside neighbours join, unless their edge crosses the other surface (it leaves and
    # re-enters). Such an edge has both ends inside; when no crossed edge has, no lookup is
    # needed (thousands of inside edges against a handful of crossed ones). The pair loop
    # below still joins a crossing pair to every inside vertex of its triangles, so the two
    # ends of such an edge do end in one piece (tests/test_contact.py, the strict xfail)
    reA = False
    reB = False
    for k in range(ncr):
        key = crossed[k]
        if key >= 0:
            lo, hi = _edge_ends(key, bitsA)
            if stateA[lo] == 1 and stateA[hi] == 1:
                reA = True
        else:
            lo, hi = _edge_ends(key, bitsB)
            if stateB[lo] == 1 and stateB[hi] == 1:
                reB = True
    # sides as int64, not literals: numba would compile a version per literal
    _join_inside(parent, insA, vvaA, vviA, stateA, idxA, reA, table, crossed, np.int64(0), bitsA)
    _join_inside(parent, insB, vvaB, vviB, stateB, idxB, reB, table, crossed, np.int64(1), bitsB)
    for k in range(npair):
        for e in range(3):
            va = fA[pair_a[k], e]
            if stateA[va] == 1:
                _union(parent, k, idxA[va])
            vbv = fB[pair_b[k], e]
            if stateB[vbv] == 1:
                _union(parent, k, idxB[vbv])
    piece_of_root = np.full(nitem, -1, np.int64)
    item_piece = np.empty(nitem, np.int64)
    npiece = np.int64(0)    # not the literal 0: numba would compile its callees for that type too
    for it in range(nitem):
        r = _find(parent, it)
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
    ne = _add_around(ekey, ne, insA, idxA, vtaA, vtiA, lastA, item_piece, np.int64(0), fbits)   # as _join_inside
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
