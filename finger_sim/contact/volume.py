"""Overlap pieces of two closed triangle meshes: volume, centroid, closest surface points.

Works on concave meshes as they are. For meshes A and B (body frames, relative pose
x_A = R x_B + t) the kernel `overlap_pieces`:

1. walks both AABB trees together and finds every triangle pair whose surfaces cross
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
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .geometry import SCRATCH_FIELDS

PIECE_COLS = 15         # V, c, p1, p2, n, x, footprint area
MAX_PIECES = 16
MAX_HITS = 12           # surface crossings kept per column
FALLBACK_GRID = 48      # columns per side where an exact piece's boundary does not close
CLOSURE_TOL = 1e-9      # net area vector of a closed piece boundary, relative

NORMAL_P1P2 = 0        # n = unit(P1 -> P2), x = |P1 P2|  (MODEL.md section 2 as written)
NORMAL_SMOOTH = 1      # n from interpolated vertex normals at P1, P2; x = (P2 - P1) . n

CACHE_OFF = 0           # descent cache modes of _descend
CACHE_BUILD = 1
CACHE_USE = 2
CACHE_REFS = 8          # reference poses of the per-pair gaps: 0 the recording's, 1-7 a ring of recent calls
CACHE_RING = 20         # meta slot of the ring cursor; the ring's poses (R 9, t 3 each) follow it
CACHE_META = CACHE_RING + 1 + 12 * (CACHE_REFS - 1)
# meta: [n recorded (-1 none), margin, R0 (9), t0 (3) (reference pose 0), box of B's recorded
#        triangles (6), ring cursor, reference poses 1 to CACHE_REFS - 1]

# slots of a mesh's working memory (geometry.SCRATCH_FIELDS), by name
(S_GEN, S_STATE, S_IDX, S_INS, S_VSTAMP, S_VX, S_FSTAMP, S_FBOX, S_FN, S_LAST, S_FLAG, S_NSTAMP, S_NC, S_NAX,
 S_PAIR_A, S_PAIR_B, S_XPT, S_XPT_PAIR, S_CR_KEY, S_CR_S, S_CR_EXIT, S_CR_PAIR, S_CR_OTHER) = (
    SCRATCH_FIELDS.index(n) for n in (
        "gen", "state", "idx", "ins", "vstamp", "vx", "fstamp", "fbox", "fn", "last", "flag", "nstamp", "nc",
        "nax", "pair_a", "pair_b", "xpt", "xpt_pair", "cr_key", "cr_s", "cr_exit", "cr_pair", "cr_other"))

# B is shifted by this much (mm) in A's frame before anything is tested: meshes built from
# one another (a plate's face cut from its head, a mesh in another's symmetry plane) put
# vertices exactly on the other surface and edges exactly through its edges, where every
# predicate is a rounding coin toss and the inside flood leaked through the gaps. A generic
# offset of ~1.6e-12 mm (~500 x the rounding of mm coordinates, a force of ~2e-9 N at
# K = 1000 N/mm) makes them generic.
SHIFT_X, SHIFT_Y, SHIFT_Z = 0.5772156649e-12, 0.9159655942e-12, 1.2020569032e-12

STATUS_OK = 0
STATUS_OVERFLOW = 1     # a scratch buffer filled up: result incomplete
STATUS_DEEP = 2         # the inside region flooded too far: penetration beyond the local model


@njit(cache=True, inline="always")
def _tri_box(ax, ay, az, bx, by, bz, cx, cy, cz):
    return (min(ax, bx, cx), min(ay, by, cy), min(az, bz, cz),
            max(ax, bx, cx), max(ay, by, cy), max(az, bz, cz))


@njit(cache=True, inline="always")
def _edge_side(px, py, pz, qx, qy, qz, ux, uy, uz, vx, vy, vz, ui, vi):
    """Side of the line p->q on which triangle edge u->v (vertex indices ui, vi) passes: the
    sign of the orientation ((u - p) x (v - p)) . (q - p), computed for the edge in index
    order and flipped for the other, so the two triangles sharing an edge get opposite
    answers from one number, and a line through the edge itself (0) goes to exactly one of
    them: watertight where a per-triangle test let rounding drop a crossing on a shared edge
    (a line in a mesh's symmetry plane) and the inside flood leaked through the gap.

    Scalars in and out: array views here cost reference counting in the hot loop."""
    if ui > vi:
        ux, uy, uz, vx, vy, vz = vx, vy, vz, ux, uy, uz
    ax, ay, az = ux - px, uy - py, uz - pz
    bx, by, bz = vx - px, vy - py, vz - pz
    w = (ay * bz - az * by) * (qx - px) + (az * bx - ax * bz) * (qy - py) + (ax * by - ay * bx) * (qz - pz)
    return (w >= 0.0) == (ui < vi)


@njit(cache=True, inline="always")
def _obb_disjoint(d0, d1, d2, a00, a01, a02, a10, a11, a12, a20, a21, a22,
                  u00, u01, u02, u10, u11, u12, u20, u21, u22, ha0, ha1, ha2, hb0, hb1, hb2):
    """True if box A (axes a, half extents ha) and box B (axes u, half extents hb, centre
    offset d from A's centre; all in A's frame) have a separating axis.

    Ericson, Real-Time Collision Detection 4.4.1: 15 candidate axes, the thin (normal)
    axes of both boxes first, as conforming surfaces mostly separate along them.
    Scalar arguments only: numba reference-counts array arguments on every call, which
    cost more than the test itself.
    """
    t0 = d0 * a00 + d1 * a01 + d2 * a02
    t1 = d0 * a10 + d1 * a11 + d2 * a12
    t2 = d0 * a20 + d1 * a21 + d2 * a22
    r20 = a20 * u00 + a21 * u01 + a22 * u02
    b20 = abs(r20) + 1e-12
    r21 = a20 * u10 + a21 * u11 + a22 * u12
    b21 = abs(r21) + 1e-12
    r22 = a20 * u20 + a21 * u21 + a22 * u22
    b22 = abs(r22) + 1e-12
    if abs(t2) > ha2 + hb0 * b20 + hb1 * b21 + hb2 * b22:
        return True
    r02 = a00 * u20 + a01 * u21 + a02 * u22
    b02 = abs(r02) + 1e-12
    r12 = a10 * u20 + a11 * u21 + a12 * u22
    b12 = abs(r12) + 1e-12
    if abs(t0 * r02 + t1 * r12 + t2 * r22) > \
            ha0 * b02 + ha1 * b12 + ha2 * b22 + hb2:
        return True
    r00 = a00 * u00 + a01 * u01 + a02 * u02
    b00 = abs(r00) + 1e-12
    r01 = a00 * u10 + a01 * u11 + a02 * u12
    b01 = abs(r01) + 1e-12
    if abs(t0) > ha0 + hb0 * b00 + hb1 * b01 + hb2 * b02:
        return True
    r10 = a10 * u00 + a11 * u01 + a12 * u02
    b10 = abs(r10) + 1e-12
    r11 = a10 * u10 + a11 * u11 + a12 * u12
    b11 = abs(r11) + 1e-12
    if abs(t1) > ha1 + hb0 * b10 + hb1 * b11 + hb2 * b12:
        return True
    if abs(t0 * r00 + t1 * r10 + t2 * r20) > \
            ha0 * b00 + ha1 * b10 + ha2 * b20 + hb0:
        return True
    if abs(t0 * r01 + t1 * r11 + t2 * r21) > \
            ha0 * b01 + ha1 * b11 + ha2 * b21 + hb1:
        return True
    if abs(t2 * r10 - t1 * r20) > \
            (ha1 * b20 + ha2 * b10) + (hb1 * b02 + hb2 * b01):
        return True
    if abs(t2 * r11 - t1 * r21) > \
            (ha1 * b21 + ha2 * b11) + (hb2 * b00 + hb0 * b02):
        return True
    if abs(t2 * r12 - t1 * r22) > \
            (ha1 * b22 + ha2 * b12) + (hb0 * b01 + hb1 * b00):
        return True
    if abs(t0 * r20 - t2 * r00) > \
            (ha2 * b00 + ha0 * b20) + (hb1 * b12 + hb2 * b11):
        return True
    if abs(t0 * r21 - t2 * r01) > \
            (ha2 * b01 + ha0 * b21) + (hb2 * b10 + hb0 * b12):
        return True
    if abs(t0 * r22 - t2 * r02) > \
            (ha2 * b02 + ha0 * b22) + (hb0 * b11 + hb1 * b10):
        return True
    if abs(t1 * r00 - t0 * r10) > \
            (ha0 * b10 + ha1 * b00) + (hb1 * b22 + hb2 * b21):
        return True
    if abs(t1 * r01 - t0 * r11) > \
            (ha0 * b11 + ha1 * b01) + (hb2 * b20 + hb0 * b22):
        return True
    if abs(t1 * r02 - t0 * r12) > \
            (ha0 * b12 + ha1 * b02) + (hb0 * b21 + hb1 * b20):
        return True
    return False



@njit(cache=True, inline="always")
def _axis_gap(ux, uy, uz, p0x, p0y, p0z, p1x, p1y, p1z, p2x, p2y, p2z,
              q0x, q0y, q0z, q1x, q1y, q1z, q2x, q2y, q2z):
    """Gap between triangles p and q along axis u (not unit): their projections' separation
    over |u|, 0 when they overlap or u is 0. Scalars only, as in the other hot-loop helpers."""
    un = math.sqrt(ux * ux + uy * uy + uz * uz)
    if un == 0.0:
        return 0.0
    a = p0x * ux + p0y * uy + p0z * uz
    b = p1x * ux + p1y * uy + p1z * uz
    c = p2x * ux + p2y * uy + p2z * uz
    d = q0x * ux + q0y * uy + q0z * uz
    e = q1x * ux + q1y * uy + q1z * uz
    f = q2x * ux + q2y * uy + q2z * uz
    return max(0.0, min(d, e, f) - max(a, b, c), min(a, b, c) - max(d, e, f)) / un


@njit(cache=True, inline="always")
def _edge_axes_gap(p0x, p0y, p0z, p1x, p1y, p1z, p2x, p2y, p2z,
                   q0x, q0y, q0z, q1x, q1y, q1z, q2x, q2y, q2z, nx, ny, nz, stop):
    """Largest gap between triangles p and q along the in-plane edge normals n x edge of p
    (unit normal n): a lower bound of their distance (projection is 1-Lipschitz). Returns
    as soon as it exceeds `stop` (then only that it does matters)."""
    g = 0.0
    for k in range(3):
        if g > stop:
            return g
        if k == 0:
            ex, ey, ez = p1x - p0x, p1y - p0y, p1z - p0z
        elif k == 1:
            ex, ey, ez = p2x - p1x, p2y - p1y, p2z - p1z
        else:
            ex, ey, ez = p0x - p2x, p0y - p2y, p0z - p2z
        g = max(g, _axis_gap(ny * ez - nz * ey, nz * ex - nx * ez, nx * ey - ny * ex,
                             p0x, p0y, p0z, p1x, p1y, p1z, p2x, p2y, p2z,
                             q0x, q0y, q0z, q1x, q1y, q1z, q2x, q2y, q2z))
    return g


@njit(cache=True, inline="always")
def _triangle_gap(ax0, ay0, az0, ax1, ay1, az1, ax2, ay2, az2, bx0, by0, bz0, bx1, by1, bz1,
                  bx2, by2, bz2, na0, na1, na2, nb0, nb1, nb2, g_a, stop):
    """Lower bound of the distance between triangles a (normal na) and b (normal nb): the
    largest separation along the two normals and the six in-plane edge normals. A pair this
    far apart cannot touch while B moves less than that; conforming surfaces overlap along
    their normals, so interior pairs of a contact patch are told apart by the edge axes.
    g_a: the separation along na, which the caller has from b's distances to a's plane.
    Returns as soon as the bound exceeds `stop` (the recording's margin: such a pair is
    not recorded, so its exact bound is not needed; 3 in 8 of a build's pairs).
    Scalars in (array views per call cost half of a descent-cache recording)."""
    g = max(g_a, _axis_gap(nb0, nb1, nb2, ax0, ay0, az0, ax1, ay1, az1, ax2, ay2, az2,
                           bx0, by0, bz0, bx1, by1, bz1, bx2, by2, bz2))
    if g > stop:
        return g
    g = max(g, _edge_axes_gap(ax0, ay0, az0, ax1, ay1, az1, ax2, ay2, az2,
                              bx0, by0, bz0, bx1, by1, bz1, bx2, by2, bz2, na0, na1, na2, stop))
    if g > stop:
        return g
    return max(g, _edge_axes_gap(bx0, by0, bz0, bx1, by1, bz1, bx2, by2, bz2,
                                 ax0, ay0, az0, ax1, ay1, az1, ax2, ay2, az2, nb0, nb1, nb2, stop))


@njit(cache=True, inline="always")
def _gap_nm(g):
    """A distance lower bound (mm) as stored: nm, rounded down."""
    return int(min(g, 1000.0) * 1e6)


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
def _rest(state, seeds, nseed, inside):
    """Back to the resting state 0: the classified edge ends and the flooded vertices."""
    for k in range(nseed):
        state[seeds[k]] = 0
    for k in range(inside.shape[0]):
        state[inside[k]] = 0


@njit(cache=True)
def _sorted_keys(keys):
    """keys (non-negative int64; the kernel's are < 2^40) sorted ascending by an LSD radix
    sort, 11 bits a pass.
    Equal keys are equal values, so the result is np.sort's; on the few thousand nearly
    sorted keys of a large patch np.sort's quicksort took ~100 us, this ~10."""
    n = keys.shape[0]
    if n < 64:
        return np.sort(keys)
    kmax = 0
    for i in range(n):
        if keys[i] > kmax:
            kmax = keys[i]
    a = keys.copy()
    b = np.empty(n, np.int64)
    count = np.empty(2049, np.int64)
    shift = 0
    while shift < 64 and (kmax >> shift) > 0:
        count[:] = 0
        for i in range(n):
            count[((a[i] >> shift) & 2047) + 1] += 1
        for d in range(2048):
            count[d + 1] += count[d]
        for i in range(n):
            d = (a[i] >> shift) & 2047
            b[count[d]] = a[i]
            count[d] += 1
        a, b = b, a
        shift += 11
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
        if key >= 0:
            lo, hi = _edge_ends(key, bitsA)
            st = stateA
            seedA[nsa] = lo
            seedA[nsa + 1] = hi
            nsa += 2
        else:
            lo, hi = _edge_ends(key, bitsB)
            st = stateB
            seedB[nsb] = lo
            seedB[nsb + 1] = hi
            nsb += 2
        st[lo] = 1 if cr_exit[kmin] == 1 else 2
        st[hi] = 2 if cr_exit[kmax] == 1 else 1
        i = j
    return order, table, nsa, nsb


@njit(cache=True)
def _flood_inside(state, vv_adr, vv_idx, limit, seeds, nseed, queue):
    """Spread state 1 (inside) from the seeds to unknown (0) neighbours. The inside
    vertices end up in queue[:count]. Returns count, or -1 past limit."""
    nq = 0
    for s in range(nseed):
        i = seeds[s]
        if state[i] == 1:
            state[i] = 3          # queued once, however often it was seeded
            queue[nq] = i
            nq += 1
    for s in range(nq):
        state[queue[s]] = 1
    head = 0
    while head < nq:
        v = queue[head]
        head += 1
        for k in range(vv_adr[v], vv_adr[v + 1]):
            w = vv_idx[k]
            if state[w] == 0:
                state[w] = 1
                if nq >= limit:
                    return -1
                queue[nq] = w
                nq += 1
    return nq


@njit(cache=True, inline="always")
def _raster(u0, v0, z0, u1, v1, z1, u2, v2, z2, sense, mesh_id,
            gu, gv, du, dv, n, hit_cnt, hit_z, hit_s, hit_m):
    """Add this triangle's crossings to the columns whose centres it covers (top-left rule).
    Each row visits only the cells of its span (the edge functions are linear along the row,
    widened by one cell for rounding), not the whole bounding box: a large triangle over
    a small patch grid costs its covered cells. Only the two cells at each end of a span take
    the exact edge tests; z comes from the triangle's plane."""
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
def _descend(A, B, R, t, vb, vb_stamp, pair_a, pair_b, xpt, xpt_pair,
             cr_key, cr_s, cr_exit, cr_pair, cr_other, mode, tris, ntris_in, margin, ref_nm, slot):
    """Step 1 of `overlap_pieces`: simultaneous OBB-tree descent and the exact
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
    stack = np.empty((4096, 2), np.int64)
    tv = np.empty((6, 3))             # corners of the triangle pair under test
    td = np.empty(6)                  # their distances from the other triangle's plane
    stack[0, 0] = 0
    stack[0, 1] = 0
    ns = 0 if use else 1
    kc = 0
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
            if kc >= ntris_in:
                break
            kc += 1
            ref = tris[kc - 1, 3]
            if tris[kc - 1, 2] > ref_nm[ref]:
                # farther apart than B has moved since the gap's reference pose: cannot touch
                if ref == slot:       # that pose is replaced by this call's: rebase the gap
                    tris[kc - 1, 2] -= ref_nm[ref]
                continue
            tris[kc - 1, 2] = 0       # tested here: the gap its test finds, at this pose
            tris[kc - 1, 3] = slot
            ka = tris[kc - 1, 0]
            kb = tris[kc - 1, 1]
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
                tris[kc - 1, 2] = _gap_nm(max(abox[ka, 0] - tbox[kb, 3], tbox[kb, 0] - abox[ka, 3],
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
                tris[kc - 1, 2] = _gap_nm(min(abs(da0), abs(da1), abs(da2)))
            continue
        db0 = (ax0 - bx0) * nb0 + (ay0 - by0) * nb1 + (az0 - bz0) * nb2
        db1 = (ax1 - bx0) * nb0 + (ay1 - by0) * nb1 + (az1 - bz0) * nb2
        db2 = (ax2 - bx0) * nb0 + (ay2 - by0) * nb1 + (az2 - bz0) * nb2
        s1 = db0 < 0.0
        if s1 == (db1 < 0.0) and s1 == (db2 < 0.0):
            if use:
                tris[kc - 1, 2] = _gap_nm(min(abs(db0), abs(db1), abs(db2)))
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


@njit(cache=True)
def _cache_mode(A, B, R, t, meta):
    """(mode, moved): CACHE_USE if the recorded triangle pairs still cover every touching
    one, with `moved` (mm) bounding how far any point of B that can touch A now has moved
    relative to A since the recording pose (meta[2:11] R0, meta[11:14] t0): then a pair
    touching now was within `moved` at the recording, so it was recorded (every pair within
    the margin is) and is tested (only pairs nearer than `moved` are).
    A touching point y (A's frame) lies in both meshes' root boxes, so in their
    intersection; the point of B now at y was at R0 R^T (y - t) + t0, a displacement affine
    in y whose norm is largest at a corner of that box (`_touch_motion`). The bound holds
    for any meshes and poses; one over the region the recording reached does not (a lump of
    B more than the margin away can swing in: tests/test_contact.py)."""
    margin = meta[1]
    if margin <= 0.0:
        return CACHE_OFF, 0.0
    if meta[0] < 0.0:
        return CACHE_BUILD, 0.0
    moved = _touch_motion(A, B, R, t, meta)
    if moved <= margin:
        # the filter may use any bound on the recorded triangles' motion: every pair touching
        # now is recorded. Their box (B's frame, meta[14:20]) is the size of the patch, not
        # of the bones, so under rotation its bound is the tighter (point z of B moved by
        # (R - R0) z + t - t0)
        local = _corner_max(R[0, 0] - meta[2], R[0, 1] - meta[3], R[0, 2] - meta[4],
                            R[1, 0] - meta[5], R[1, 1] - meta[6], R[1, 2] - meta[7],
                            R[2, 0] - meta[8], R[2, 1] - meta[9], R[2, 2] - meta[10],
                            t[0] - meta[11], t[1] - meta[12], t[2] - meta[13], meta[14:20])
        return CACHE_USE, min(moved, local)
    return CACHE_BUILD, 0.0


@njit(cache=True)
def _touch_motion(A, B, R, t, meta):
    """Largest displacement since the recording pose of a point of B that lies, now, in
    both meshes' root boxes (see `_cache_mode`): the corners of the intersection of A's
    root box and B's root box, both as axis-aligned boxes in A's frame. (Descending to the
    overlapping node pairs tightened it by < 10 % on the finger's pairs and cost 10-400 us.)"""
    ocA, oaA, ohA = A[4], A[5], A[6]
    ocB, oaB, ohB = B[4], B[5], B[6]
    box = np.empty(6)
    for i in range(3):
        ca = ocA[0, i]
        xa = abs(oaA[0, 0, i]) * ohA[0, 0] + abs(oaA[0, 1, i]) * ohA[0, 1] + abs(oaA[0, 2, i]) * ohA[0, 2]
        cb = R[i, 0] * ocB[0, 0] + R[i, 1] * ocB[0, 1] + R[i, 2] * ocB[0, 2] + t[i]
        xb = 0.0
        for j in range(3):   # B's axis j in A's frame, component i
            xb += abs(R[i, 0] * oaB[0, j, 0] + R[i, 1] * oaB[0, j, 1] + R[i, 2] * oaB[0, j, 2]) * ohB[0, j]
        box[i] = max(ca - xa, cb - xb)
        box[3 + i] = min(ca + xa, cb + xb)
        if box[i] > box[3 + i]:
            return 0.0      # the root boxes are apart: nothing can touch
    # S = R0 R^T; the point of B now at y moved by (I - S) y + S t - t0
    s00 = meta[2] * R[0, 0] + meta[3] * R[0, 1] + meta[4] * R[0, 2]
    s01 = meta[2] * R[1, 0] + meta[3] * R[1, 1] + meta[4] * R[1, 2]
    s02 = meta[2] * R[2, 0] + meta[3] * R[2, 1] + meta[4] * R[2, 2]
    s10 = meta[5] * R[0, 0] + meta[6] * R[0, 1] + meta[7] * R[0, 2]
    s11 = meta[5] * R[1, 0] + meta[6] * R[1, 1] + meta[7] * R[1, 2]
    s12 = meta[5] * R[2, 0] + meta[6] * R[2, 1] + meta[7] * R[2, 2]
    s20 = meta[8] * R[0, 0] + meta[9] * R[0, 1] + meta[10] * R[0, 2]
    s21 = meta[8] * R[1, 0] + meta[9] * R[1, 1] + meta[10] * R[1, 2]
    s22 = meta[8] * R[2, 0] + meta[9] * R[2, 1] + meta[10] * R[2, 2]
    e0 = s00 * t[0] + s01 * t[1] + s02 * t[2] - meta[11]
    e1 = s10 * t[0] + s11 * t[1] + s12 * t[2] - meta[12]
    e2 = s20 * t[0] + s21 * t[1] + s22 * t[2] - meta[13]
    return _corner_max(1.0 - s00, -s01, -s02, -s10, 1.0 - s11, -s12, -s20, -s21, 1.0 - s22, e0, e1, e2, box)


@njit(cache=True, inline="always")
def _corner_max(d00, d01, d02, d10, d11, d12, d20, d21, d22, e0, e1, e2, box):
    """Largest |D p + e| over the corners p of the box box[0:3] - box[3:6]."""
    worst = 0.0
    for corner in range(8):
        px = box[3] if corner & 1 else box[0]
        py = box[4] if corner & 2 else box[1]
        pz = box[5] if corner & 4 else box[2]
        u0 = d00 * px + d01 * py + d02 * pz + e0
        u1 = d10 * px + d11 * py + d12 * pz + e1
        u2 = d20 * px + d21 * py + d22 * pz + e2
        worst = max(worst, u0 * u0 + u1 * u1 + u2 * u2)
    return math.sqrt(worst)


@njit(cache=True)
def _cache_store(B, tris, R, t, nrec, meta):
    """Record the pose of the recording descent (or no recording, when it overflowed), as
    the reference pose of every recorded pair's gap, and the box, in B's frame, of B's
    recorded triangles (empty when none is)."""
    if nrec < 0:
        meta[0] = -1.0
        return
    meta[0] = float(nrec)
    for i in range(3):
        for j in range(3):
            meta[2 + 3 * i + j] = R[i, j]
        meta[11 + i] = t[i]
    vB, fB, oB = B[0], B[1], B[11]
    for i in range(3):
        meta[14 + i] = 0.0
        meta[17 + i] = 0.0
    meta[CACHE_RING] = 0.0      # the ring of recent calls starts empty
    first = True
    for k in range(nrec):
        tris[k, 3] = 0
        tb = oB[tris[k, 1]]
        for e in range(3):
            v = fB[tb, e]
            for i in range(3):
                c = vB[v, i]
                if first or c < meta[14 + i]:
                    meta[14 + i] = c
                if first or c > meta[17 + i]:
                    meta[17 + i] = c
            first = False


@njit(cache=True)
def _reference_motion(R, t, meta, moved):
    """(bound per reference pose, slot): nm bounds (rounded up, + 1) on how far any recorded
    triangle of B has moved since each of the cache's reference poses (the recording's:
    `moved` from `_cache_mode`; the ring's: over the box of B's recorded triangles), and the
    ring slot this call's pose replaces (stored here). A recorded pair whose gap, at its
    reference pose, exceeds that pose's bound cannot touch now; a pair this call tests gets
    its gap as the test finds it, at this pose. In a Newton iteration or a finite-difference
    refresh the pose moves by microns between calls, so a pair tested once is skipped until
    the motion since then reaches its gap, instead of until the motion since the recording
    does (half of all recorded pairs were tested at a 0.05 mm margin)."""
    ref_nm = np.empty(CACHE_REFS, np.int64)
    box = meta[14:20]
    for j in range(CACHE_REFS):
        if j == 0:
            m = moved
        else:
            o = CACHE_RING + 1 + 12 * (j - 1)
            m = _corner_max(R[0, 0] - meta[o], R[0, 1] - meta[o + 1], R[0, 2] - meta[o + 2],
                            R[1, 0] - meta[o + 3], R[1, 1] - meta[o + 4], R[1, 2] - meta[o + 5],
                            R[2, 0] - meta[o + 6], R[2, 1] - meta[o + 7], R[2, 2] - meta[o + 8],
                            t[0] - meta[o + 9], t[1] - meta[o + 10], t[2] - meta[o + 11], box)
        ref_nm[j] = int(math.ceil(min(m, 1000.0) * 1e6)) + 1
    slot = int(meta[CACHE_RING]) % (CACHE_REFS - 1) + 1
    meta[CACHE_RING] = slot
    o = CACHE_RING + 1 + 12 * (slot - 1)
    for i in range(3):
        for j in range(3):
            meta[o + 3 * i + j] = R[i, j]
        meta[o + 9 + i] = t[i]
    return ref_nm, slot


def new_leaf_cache(margin=0.0, capacity=200000):
    """(tris, meta) for `overlap_pieces`: the recorded candidate triangle pairs of one mesh
    pair (tri_order slots of A and B, a lower bound of their distance in nm, and the
    reference pose, 0 to CACHE_REFS - 1 in meta, at which that bound holds) and the poses.
    margin (mm) 0 turns the cache off."""
    meta = np.zeros(CACHE_META)
    meta[0] = -1.0
    meta[1] = margin
    return np.zeros((capacity if margin > 0 else 1, 4), np.int32), meta


@njit(cache=True, inline="always")
def _add_cone(acc, pc, ox, oy, oz, ax, ay, az, px, py, pz, qx, qy, qz):
    """Signed cone from O over triangle (a, p, q): acc[pc] += [V, V*centroid (3),
    area vector (3)]. The cones over an oriented closed surface sum to its volume
    and first moment (divergence theorem)."""
    ux, uy, uz = ax - ox, ay - oy, az - oz
    vx, vy, vz = px - ox, py - oy, pz - oz
    wx, wy, wz = qx - ox, qy - oy, qz - oz
    vol = (ux * (vy * wz - vz * wy) + uy * (vz * wx - vx * wz) + uz * (vx * wy - vy * wx)) / 6.0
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
    gx = (ax + px + qx) / 3.0
    gy = (ay + py + qy) / 3.0
    gz = (az + pz + qz) / 3.0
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
    mxx = (ax * ax + px * px + qx * qx + Sx * Sx) / 12.0
    myy = (ay * ay + py * py + qy * qy + Sy * Sy) / 12.0
    mzz = (az * az + pz * pz + qz * qz + Sz * Sz) / 12.0
    mxy = (ax * ay + px * py + qx * qy + Sx * Sy) / 12.0
    mxz = (ax * az + px * pz + qx * qz + Sx * Sz) / 12.0
    myz = (ay * az + py * pz + qy * qz + Sy * Sz) / 12.0
    for k in range(3):
        sk = s0 if k == 0 else (s1 if k == 1 else s2)
        o = 9 + 6 * k
        mom[pc, o] += mxx * sk
        mom[pc, o + 1] += myy * sk
        mom[pc, o + 2] += mzz * sk
        mom[pc, o + 3] += mxy * sk
        mom[pc, o + 4] += mxz * sk
        mom[pc, o + 5] += myz * sk


@njit(cache=True, inline="always")
def _edge_inside_parts(V, f, tri, mesh, bits, state, idx, item_piece, crossed, table, order, cr_s, cr_exit,
                       cr_pair, cr_other, ox, oy, oz, accA, accB, buf_s, buf_e, buf_p, buf_o, momB):
    """The parts of triangle `tri`'s edges inside the other solid, as cones of the fan
    from its first corner (the triangle's share of the overlap's boundary along its edges)."""
    acc = accA if mesh == 0 else accB
    i0 = f[tri, 0]
    ax, ay, az = V[i0, 0], V[i0, 1], V[i0, 2]
    nmax = buf_s.shape[0]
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
    for k in range(npair):
        ta = pair_a[k]
        if inpA[ta] == 1:
            inpA[ta] = 2
            _edge_inside_parts(vA, fA, ta, 0, bitsA, stateA, idxA, item_piece, crossed, table, order, cr_s, cr_exit,
                               cr_pair, cr_other, ox, oy, oz, accA, accB, buf_s, buf_e, buf_p, buf_o, momB)
        tb = pair_b[k]
        if inpB[tb] == 1:
            inpB[tb] = 2
            _edge_inside_parts(vb, fB, tb, 1, bitsB, stateB, idxB, item_piece, crossed, table, order, cr_s, cr_exit,
                               cr_pair, cr_other, ox, oy, oz, accA, accB, buf_s, buf_e, buf_p, buf_o, momB)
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


DERIV_COLS = 61         # per piece: ok flag, dx (6), dP1 (3 x 6), dP2 (3 x 6), dn (3 x 6)


@njit(cache=True, inline="always")
def _skew_into(M, c0, r, sign):
    """M[:, c0:c0 + 3] += sign [r]x (the matrix of r x .)."""
    M[0, c0 + 1] -= sign * r[2]
    M[0, c0 + 2] += sign * r[1]
    M[1, c0 + 0] += sign * r[2]
    M[1, c0 + 2] -= sign * r[0]
    M[2, c0 + 0] -= sign * r[1]
    M[2, c0 + 1] += sign * r[0]


@njit(cache=True)
def _feature_maps(w, V, F, tri):
    """Closest point P = sum w_a v_a on triangle tri, found for a query point q: how P and
    the weights w move with q (first order, the triangle fixed): dP = Pm dq, dw = Wm dq.
    On the face (all w > 0) P is q projected on the plane, on an edge (one w = 0) on the edge
    line, at a corner (two w = 0) P stays. Returns (Pm, Wm, ok); ok False on a degenerate
    (zero-area, or zero-length edge) feature, which has no such derivative."""
    Pm = np.zeros((3, 3))
    Wm = np.zeros((3, 3))
    i0, i1, i2 = F[tri, 0], F[tri, 1], F[tri, 2]
    nz = 0
    for a in range(3):
        if w[a] != 0.0:
            nz += 1
    if nz == 3:
        e1 = np.array([V[i1, 0] - V[i0, 0], V[i1, 1] - V[i0, 1], V[i1, 2] - V[i0, 2]])
        e2 = np.array([V[i2, 0] - V[i0, 0], V[i2, 1] - V[i0, 1], V[i2, 2] - V[i0, 2]])
        g11, g12, g22 = e1 @ e1, e1 @ e2, e2 @ e2
        nu = np.cross(e1, e2)
        det = nu @ nu             # = g11 g22 - g12^2, without its cancellation
        if not det > 1e-20 * g11 * g22:
            return Pm, Wm, False
        nu /= math.sqrt(det)
        for i in range(3):
            for j in range(3):
                Pm[i, j] = (1.0 if i == j else 0.0) - nu[i] * nu[j]
            Wm[1, i] = (g22 * e1[i] - g12 * e2[i]) / det
            Wm[2, i] = (g11 * e2[i] - g12 * e1[i]) / det
            Wm[0, i] = -Wm[1, i] - Wm[2, i]
    elif nz == 2:
        ia = 0 if w[0] != 0.0 else 1
        ib = 2 if w[2] != 0.0 else 1
        va, vb = F[tri, ia], F[tri, ib]
        e = np.array([V[vb, 0] - V[va, 0], V[vb, 1] - V[va, 1], V[vb, 2] - V[va, 2]])
        L2 = e @ e
        if not L2 > 0.0:
            return Pm, Wm, False
        for i in range(3):
            for j in range(3):
                Pm[i, j] = e[i] * e[j] / L2
            Wm[ib, i] = e[i] / L2
            Wm[ia, i] = -e[i] / L2
    return Pm, Wm, True


@njit(cache=True)
def _piece_derivative(d, vol, c, mom, sv, t, p1, p2, m1, m2, n_piece, normal_mode, tri1, w1, vA, fA, vnA,
                      tri2, w2, vb, fB, vnB, R):
    """d (DERIV_COLS,) <- how one piece's depth x, closest points P1, P2 and normal n move
    when body B moves by a small twist (a mm, theta rad) about its COM t, all in A's frame:
    d = [ok, dx/d(a, theta) (6), dP1 (3 x 6), dP2 (3 x 6), dn (3 x 6)] (row-major blocks).
    The centroid c = M / V moves as B's surface inside A does (Reynolds transport: dV =
    int_SB u.n dA, dM = int_SB y (u.n) dA, u = a + theta x (y - t); mom and sv are the
    surface moments and area vector of that surface, _add_surface_moments); each closest
    point follows c on its feature (face, edge, corner: _feature_maps), P2 and the normal
    at it also move with B; then n and x as overlap_pieces forms them. ok = 0 where that
    form has no derivative here (the piece normal n_piece as the fallback of either mode, a
    degenerate facet): use finite differences."""
    d[:] = 0.0
    dV = np.zeros(6)
    dM = np.zeros((3, 6))
    T = np.zeros((3, 3))
    for j in range(3):
        for l in range(3):
            T[j, l] = mom[3 * j + l]
    Q = np.zeros((3, 3, 3))
    for k in range(3):
        o = 9 + 6 * k
        Q[0, 0, k] = mom[o]
        Q[1, 1, k] = mom[o + 1]
        Q[2, 2, k] = mom[o + 2]
        Q[0, 1, k] = Q[1, 0, k] = mom[o + 3]
        Q[0, 2, k] = Q[2, 0, k] = mom[o + 4]
        Q[1, 2, k] = Q[2, 1, k] = mom[o + 5]
    X = np.zeros((3, 3))            # int (y - t)_j n_k dA
    for j in range(3):
        for k in range(3):
            X[j, k] = T[j, k] - t[j] * sv[k]
    for l in range(3):
        dV[l] = sv[l]
    dV[3] = X[1, 2] - X[2, 1]
    dV[4] = X[2, 0] - X[0, 2]
    dV[5] = X[0, 1] - X[1, 0]
    for i in range(3):
        for l in range(3):
            dM[i, l] = T[i, l]
        Y = np.zeros((3, 3))        # int y_i (y - t)_j n_k dA
        for j in range(3):
            for k in range(3):
                Y[j, k] = Q[i, j, k] - t[j] * T[i, k]
        dM[i, 3] = Y[1, 2] - Y[2, 1]
        dM[i, 4] = Y[2, 0] - Y[0, 2]
        dM[i, 5] = Y[0, 1] - Y[1, 0]
    dc = np.zeros((3, 6))
    for i in range(3):
        for l in range(6):
            dc[i, l] = (dM[i, l] - c[i] * dV[l]) / vol
    # P1 on A (fixed)
    Pm, Wm, ok1 = _feature_maps(w1, vA, fA, tri1)
    dP1 = Pm @ dc
    VN = np.zeros((3, 3))
    for a in range(3):
        for i in range(3):
            VN[i, a] = vnA[fA[tri1, a], i]
    dm1 = VN @ (Wm @ dc)
    # P2 on B: follows c relative to B, then moves with B
    dcr = dc.copy()
    for i in range(3):
        dcr[i, i] -= 1.0
    _skew_into(dcr, 3, c - t, 1.0)          # - d(theta x (c - t)) = + [c - t]x theta
    Pm, Wm, ok2 = _feature_maps(w2, vb, fB, tri2)
    if not (ok1 and ok2):
        return
    dP2 = Pm @ dcr
    for i in range(3):
        dP2[i, i] += 1.0
    _skew_into(dP2, 3, p2 - t, -1.0)
    for a in range(3):
        vn = vnB[fB[tri2, a]]
        for i in range(3):
            VN[i, a] = R[i, 0] * vn[0] + R[i, 1] * vn[1] + R[i, 2] * vn[2]
    dm2 = VN @ (Wm @ dcr)
    _skew_into(dm2, 3, m2, -1.0)            # theta x m2
    dvec = p2 - p1
    ddv = dP2 - dP1
    if normal_mode == NORMAL_SMOOTH:
        sm = m2 - m1
        sn = math.sqrt(sm @ sm)
        if sn <= 1e-12:
            return
        nc = sm / sn
        dsm = (dm2 - dm1) / sn
    else:
        x = math.sqrt(dvec @ dvec)
        if x <= 1e-12 or dvec @ n_piece <= 0.0:
            return                          # overlap_pieces then uses the piece normal
        nc = dvec / x
        dsm = ddv / x
    dn = dsm - np.outer(nc, nc @ dsm)
    if dvec @ nc > 0.0:
        dx = nc @ ddv + dvec @ dn
    else:
        dx = np.zeros(6)                    # x clamped at 0
    d[0] = 1.0
    d[1:7] = dx
    for i in range(3):
        d[7 + 6 * i:13 + 6 * i] = dP1[i]
        d[25 + 6 * i:31 + 6 * i] = dP2[i]
        d[43 + 6 * i:49 + 6 * i] = dn[i]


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
            status = STATUS_OVERFLOW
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
    mode, moved = _cache_mode(A, B, R, t, meta)
    if mode == CACHE_USE:
        ref_nm, slot = _reference_motion(R, t, meta, moved)
    else:
        ref_nm, slot = np.zeros(CACHE_REFS, np.int64), 0
    npair, nx, ncr, nvisit, nleaf, status, nrec, ntest = _descend(
        A, B, R, t, vb, vb_stamp, pair_a, pair_b, xpt, xpt_pair, cr_key, cr_s, cr_exit, cr_pair, cr_other,
        mode, leaves, int(meta[0]), meta[1], ref_nm, slot)
    if mode == CACHE_BUILD:
        _cache_store(B, leaves, R, t, nrec, meta)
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
    seedA = np.empty(2 * ncr, np.int64)
    seedB = np.empty(2 * ncr, np.int64)
    order, table, nsa, nsb = _edge_states(cr_key[:ncr], cr_s[:ncr], cr_exit[:ncr], stateA, stateB,
                                   bitsA, bitsB, seedA, seedB)
    # --- 2. inside regions
    # guard against a flood that escapes (penetration deeper than the local model):
    # at most half of a mesh can lie inside the other one in a thin overlap
    insA = wA[S_INS]
    insB = wB[S_INS]
    diag[4] = _flood_inside(stateA, vvaA, vviA, max(2048, nvA // 2), seedA, nsa, insA)
    diag[5] = _flood_inside(stateB, vvaB, vviB, max(2048, nvB // 2), seedB, nsb, insB)
    if diag[4] < 0 or diag[5] < 0:
        stateA[:] = 0
        stateB[:] = 0
        return 0, STATUS_DEEP
    # inside vertices in index order: items are numbered as a scan of all vertices would
    insA = _sorted_keys(insA[:diag[4]])
    insB = _sorted_keys(insB[:diag[5]])
    ninA = insA.shape[0]
    ninB = insB.shape[0]
    # --- 3. pieces. Items: crossing triangle pairs, then inside vertices of A, then of B.
    # Pairs sharing an edge crossing are consecutive on one intersection loop; inside
    # vertices join their neighbours and the pairs of their triangles. Triangles are
    # never items themselves: one large triangle may carry two separate pieces.
    # idxA/idxB are read only where stateA/stateB == 1 (inside), so need no clearing.
    idxA = wA[S_IDX]
    idxB = wB[S_IDX]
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
    crossed = np.empty(ncr, np.int64)
    for k in range(ncr):
        crossed[k] = cr_key[order[k]]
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
    for kv in range(ninA):
        v = insA[kv]
        for k in range(vvaA[v], vvaA[v + 1]):
            wv = vviA[k]
            if stateA[wv] == 1 and wv > v and (not reA or _key_first(table, crossed, _edge_key(0, v, wv, bitsA)) < 0):
                _union(parent, idxA[v], idxA[wv])
    for kv in range(ninB):
        v = insB[kv]
        for k in range(vvaB[v], vvaB[v + 1]):
            wv = vviB[k]
            if stateB[wv] == 1 and wv > v and (not reB or _key_first(table, crossed, _edge_key(1, v, wv, bitsB)) < 0):
                _union(parent, idxB[v], idxB[wv])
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
            if npiece >= out.shape[0]:
                status = STATUS_OVERFLOW
                item_piece[it] = -1
                continue
            piece_of_root[r] = npiece
            npiece += 1
        item_piece[it] = piece_of_root[r]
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
    lastA = wA[S_LAST]                # -1 between calls
    lastB = wB[S_LAST]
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
    for kv in range(ninA):
        v = insA[kv]
        pc = item_piece[idxA[v]]
        if pc >= 0:
            for k in range(vtaA[v], vtaA[v + 1]):
                tri = vtiA[k]
                key = ((pc * 2 + 0) << fbits) | tri
                if lastA[tri] != key:
                    lastA[tri] = key
                    ekey[ne] = key
                    ne += 1
    for kv in range(ninB):
        v = insB[kv]
        pc = item_piece[idxB[v]]
        if pc >= 0:
            for k in range(vtaB[v], vtaB[v + 1]):
                tri = vtiB[k]
                key = ((pc * 2 + 1) << fbits) | tri
                if lastB[tri] != key:
                    lastB[tri] = key
                    ekey[ne] = key
                    ne += 1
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
