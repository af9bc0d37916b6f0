"""The tree descent's exact tests and distance bounds of triangles and boxes (OBB overlap,
edge side, separating-axis gaps) and the nm form the descent cache stores a gap in: scalars
in and out, for the hot loop of `descent._descend` (an array view per call costs reference
counting there)."""
from __future__ import annotations

import math

from numba import njit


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
