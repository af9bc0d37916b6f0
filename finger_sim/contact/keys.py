"""Integer keys of the overlap kernel and their bookkeeping: mesh edges packed into one
int64 (A's >= 0, B's < 0) and grouped by an open-addressing hash, non-negative keys (inside
vertices; (piece, mesh, triangle) of the local triangles) sorted by a radix sort, and the
union-find that joins items into pieces."""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def _find(parent, i):
    while parent[i] != i:
        parent[i] = parent[parent[i]]
        i = parent[i]
    return i


@njit(cache=True, inline="always")
def _union(parent, i, j):
    ri = _find(parent, i)
    rj = _find(parent, j)
    if ri != rj:
        if ri < rj:
            parent[rj] = ri
        else:
            parent[ri] = rj


@njit(cache=True, inline="always")
def index_bits(n):
    """Bits that hold the indices 0 .. n - 1: keys pack two of them as (lo << bits) | hi,
    which sorts as lo * n + hi does but decodes with a shift and a mask (an integer division
    by a run-time n costs ~15 cycles, and a cached call decoded a few thousand keys)."""
    b = 1
    while (1 << b) < n:
        b += 1
    return b


@njit(cache=True, inline="always")
def _edge_key(mesh, lo, hi, bits):
    """Key of edge lo < hi of mesh A (>= 0) or B (< 0). A's keys sort by (lo, hi), B's before
    them in reverse (lo, hi) order: the order of the (lo * n + hi) keys they replace."""
    code = (lo << bits) | hi
    return code if mesh == 0 else -(code + 1)


@njit(cache=True, inline="always")
def _edge_ends(key, bits):
    """(lo, hi) of an edge key of a mesh with index_bits `bits`: the inverse of _edge_key."""
    code = key if key >= 0 else -key - 1
    return code >> bits, code & ((1 << bits) - 1)


@njit(cache=True, inline="always")
def _record(mesh, pi, qi, bits, s, leaving):
    """A crossing of edge pi->qi (of `mesh`; `leaving`: pi is inside) at s along the edge in
    canonical lo->hi direction: (key, s, exit)."""
    if pi < qi:
        lo, hi, ex = pi, qi, leaving
    else:
        lo, hi, ex = qi, pi, not leaving
    return _edge_key(mesh, lo, hi, bits), s, 1 if ex else 0


@njit(cache=True)
def _sorted_keys(keys):
    """keys (non-negative int64; the kernel's are < 2^40) sorted ascending by an LSD radix
    sort, at most 11 bits a pass.
    Equal keys are equal values, so the result is np.sort's; on the few thousand nearly
    sorted keys of a large patch np.sort's quicksort took ~100 us, this ~10."""
    n = keys.shape[0]
    if n < 64:
        return np.sort(keys)
    kmax = 0
    for i in range(n):
        if keys[i] > kmax:
            kmax = keys[i]
    # as few passes of at most 11 bits as kmax needs, their digits equally wide: a pass costs
    # n plus its 2^width counts (zeroed and summed), and the kernel's keys (vertex or
    # triangle indices, with a piece and side above) are 12-20 bits wide
    nbits = 1
    while (kmax >> nbits) > 0:
        nbits += 1
    npass = (nbits + 10) // 11
    width = (nbits + npass - 1) // npass
    nd = 1 << width
    mask = nd - 1
    a = keys.copy()
    b = np.empty(n, np.int64)
    count = np.empty(nd + 1, np.int64)
    shift = 0
    for _ in range(npass):
        count[:] = 0
        for i in range(n):
            count[((a[i] >> shift) & mask) + 1] += 1
        for d in range(nd):
            count[d + 1] += count[d]
        for i in range(n):
            d = (a[i] >> shift) & mask
            b[count[d]] = a[i]
            count[d] += 1
        a, b = b, a
        shift += width
    return a


@njit(cache=True)
def _group_keys(keys):
    """(order, table) for edge keys of either sign: order lists the indices of `keys` with
    equal keys together (groups in order of first occurrence, indices ascending within a
    group), and table is an open-addressing hash of keys[order] -> index of each key's first
    occurrence there (`_key_first`). The joins and the edge parts look up thousands of edges
    per call: a binary search each made a cached evaluation 5-11 % slower. Nothing needs the
    groups in key order, and this is ~5x faster than np.argsort on the ~650 crossings of a
    cached pip call (where the argsort was ~13 % of the call)."""
    n = keys.shape[0]
    size = 64
    while size < 2 * n:
        size *= 2
    table = np.full(size, -1, np.int64)   # slot -> group, then -> the group's first index
    mask = size - 1
    group = np.empty(n, np.int64)
    gkey = np.empty(n, np.int64)
    start = np.zeros(n + 1, np.int64)
    ng = 0
    for i in range(n):
        key = keys[i]
        h = _key_slot(key, mask)
        while True:
            g = table[h]
            if g < 0:
                g = ng
                table[h] = g
                gkey[g] = key
                ng += 1
                break
            if gkey[g] == key:
                break
            h = (h + 1) & mask
        group[i] = g
        start[g + 1] += 1
    for g in range(ng):
        start[g + 1] += start[g]
    for h in range(size):
        if table[h] >= 0:
            table[h] = start[table[h]]
    order = np.empty(n, np.int64)
    for i in range(n):
        g = group[i]
        order[start[g]] = i
        start[g] += 1
    return order, table


@njit(cache=True, inline="always")
def _key_slot(key, mask):
    h = key * 2654435761
    return (h ^ (h >> 29)) & mask


@njit(cache=True, inline="always")
def _key_first(table, grouped_keys, key):
    """Index of key's first occurrence in the grouped keys (hashed by `_group_keys`), or -1."""
    mask = table.shape[0] - 1
    h = _key_slot(key, mask)
    while True:
        g = table[h]
        if g < 0:
            return -1
        if grouped_keys[g] == key:
            return g
        h = (h + 1) & mask
