"""Step 2 of the overlap kernel: which vertices of each mesh lie inside the other solid,
from the edge crossings (their first and last crossing) flooded over the mesh adjacency."""
from __future__ import annotations

from numba import njit

from .keys import _edge_ends, _edge_key, _group_keys, _key_first


@njit(cache=True)
def _rest(state, seeds, nseed, inside):
    """Back to the resting state 0: the classified edge ends and the flooded vertices."""
    for k in range(nseed):
        state[seeds[k]] = 0
    for k in range(inside.shape[0]):
        state[inside[k]] = 0


@njit(cache=True)
def _edge_states(cr_key, cr_s, cr_exit, stateA, stateB, bitsA, bitsB, seedA, seedB):
    """Inside/outside of edge ends from the first and last crossing along each edge.

    An edge may cross the other surface more than once (a long edge over a small
    bump); its ends are classified by the crossing nearest to each of them.
    Every classified vertex goes to seedA / seedB (with repeats), so nothing later
    has to scan all vertices. Returns (order, table) of `_group_keys(cr_key)`, n seeds A,
    n seeds B.
    """
    order, table = _group_keys(cr_key)
    n = order.shape[0]
    nsa = 0
    nsb = 0
    i = 0
    while i < n:
        key = cr_key[order[i]]
        j = i
        kmin = order[i]
        kmax = order[i]
        while j < n and cr_key[order[j]] == key:
            k = order[j]
            if cr_s[k] < cr_s[kmin]:
                kmin = k
            if cr_s[k] > cr_s[kmax]:
                kmax = k
            j += 1
        # each branch writes its own mesh's states: an alias `st = stateA` would cost a
        # reference-count increment and decrement per edge (numba)
        s_lo = 1 if cr_exit[kmin] == 1 else 2
        s_hi = 2 if cr_exit[kmax] == 1 else 1
        if key >= 0:
            lo, hi = _edge_ends(key, bitsA)
            stateA[lo] = s_lo
            stateA[hi] = s_hi
            seedA[nsa] = lo
            seedA[nsa + 1] = hi
            nsa += 2
        else:
            lo, hi = _edge_ends(key, bitsB)
            stateB[lo] = s_lo
            stateB[hi] = s_hi
            seedB[nsb] = lo
            seedB[nsb + 1] = hi
            nsb += 2
        i = j
    return order, table, nsa, nsb


@njit(cache=True)
def _recrossed(crossed, ncr, state, bits, side):
    """Whether some crossed edge of one mesh (side 0 A: keys >= 0, 1 B: < 0) has both ends
    inside: it leaves the other solid and re-enters. Only then can an inside-inside edge be a
    crossed one, and the flood must look its edges up."""
    for k in range(ncr):
        key = crossed[k]
        if (key >= 0) == (side == 0):
            lo, hi = _edge_ends(key, bits)
            if state[lo] == 1 and state[hi] == 1:
                return True
    return False


@njit(cache=True)
def _flood_inside(state, vv_adr, vv_idx, limit, seeds, nseed, queue, label, recrossed, table, crossed, side,
                  bits):
    """Spread state 1 (inside) from the seeds to unknown (0) neighbours, one connected region
    at a time: label[v] numbers the region of each inside vertex, regions being connected
    through edges that do not cross the other surface (`recrossed`: some crossed edge has both
    ends inside, so inside-inside edges are looked up in the crossings' keys `crossed` by
    `table`; an edge to an unknown vertex is never crossed, its ends would be classified). The
    pieces join regions instead of every inside edge's two ends. The inside vertices end up in
    queue[:count]. Returns (count, regions), or (-1, 0) past limit."""
    nq = 0
    head = 0
    ncomp = 0
    for s in range(nseed):
        i = seeds[s]
        if state[i] != 1:
            continue              # outside, or reached already (3 while flooding)
        state[i] = 3
        label[i] = ncomp
        queue[nq] = i
        nq += 1
        while head < nq:
            v = queue[head]
            head += 1
            for k in range(vv_adr[v], vv_adr[v + 1]):
                w = vv_idx[k]
                sw = state[w]
                if sw == 0 or (sw == 1 and (not recrossed or _key_first(
                        table, crossed, _edge_key(side, min(v, w), max(v, w), bits)) < 0)):
                    if nq >= limit:
                        return -1, 0
                    state[w] = 3
                    label[w] = ncomp
                    queue[nq] = w
                    nq += 1
        ncomp += 1
    for k in range(nq):
        state[queue[k]] = 1
    return nq, ncomp
