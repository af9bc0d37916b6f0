"""The descent cache of one mesh pair: whether the triangle pairs `descent._descend` recorded
still cover every touching one (a rigorous bound on how far B has moved since), the motion
bounds per reference pose by which `_descend` skips the ones that cannot touch, and the
recording's pose and box (`_cache_store`)."""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .layout import (ADAPT_LIFE, ADAPT_RANGE, ADAPT_STEP, CACHE_BASE, CACHE_BUILD, CACHE_LIFE, CACHE_META,
    CACHE_OFF, CACHE_REFS, CACHE_RING, CACHE_USE)


@njit(cache=True)
def _cache_mode(ocA, oaA, ohA, ocB, oaB, ohB, R, t, meta):
    """(mode, moved): CACHE_USE if the recorded triangle pairs still cover every touching
    one, with `moved` (mm) bounding how far any point of B that can touch A now has moved
    relative to A since the recording pose (meta[2:11] R0, meta[11:14] t0): then a pair
    touching now was within `moved` at the recording, so it was recorded (every pair within
    the margin is) and is tested (only pairs nearer than `moved` are).
    A touching point y (A's frame) lies in both meshes' root boxes, so in their
    intersection; the point of B now at y was at R0 R^T (y - t) + t0, a displacement affine
    in y whose norm is largest at a corner of that box (`_touch_motion`). The bound holds
    for any meshes and poses; one over the region the recording reached does not (a lump of
    B more than the margin away can swing in: tests/test_contact.py).
    The meshes come as their trees' node centres, axes and half extents (`MESH_FIELDS` oc, oa,
    oh), not as their tuples: numba reference-counts each array of a tuple argument, ~40 a
    mesh with its working memory, at every call."""
    margin = meta[1]
    if margin <= 0.0:
        return CACHE_OFF, 0.0
    if meta[0] < 0.0:
        return CACHE_BUILD, 0.0
    moved = _touch_motion(ocA, oaA, ohA, ocB, oaB, ohB, R, t, meta)
    if moved <= margin:
        # the filter may use any bound on the recorded triangles' motion: every pair touching
        # now is recorded. Their box (B's frame, meta[14:20]) is the size of the patch, not
        # of the bones, so under rotation its bound is the tighter (point z of B moved by
        # (R - R0) z + t - t0)
        local = _corner_max(R[0, 0] - meta[2], R[0, 1] - meta[3], R[0, 2] - meta[4],
                            R[1, 0] - meta[5], R[1, 1] - meta[6], R[1, 2] - meta[7],
                            R[2, 0] - meta[8], R[2, 1] - meta[9], R[2, 2] - meta[10],
                            t[0] - meta[11], t[1] - meta[12], t[2] - meta[13], meta[14:20])
        meta[CACHE_LIFE] += 1
        return CACHE_USE, min(moved, local)
    _adapt_margin(meta, meta[CACHE_LIFE] < ADAPT_LIFE[0], meta[CACHE_LIFE] > ADAPT_LIFE[1])
    return CACHE_BUILD, 0.0


@njit(cache=True)
def _adapt_margin(meta, grow, shrink):
    """The margin for the next recording: ADAPT_STEP times larger (grow) or smaller (shrink),
    within ADAPT_RANGE times the margin asked for. A recording costs ~10-15 reused calls (a
    descent of every node pair within the margin, each triangle pair's gap bounded), and a
    wider margin makes each reused call test more pairs; one outlived by 12-30 calls measured
    best. The ball turning in its socket (examples/socket.yaml, 1 s, its 6,289 pair calls
    replayed) re-recorded 1,911 times at a fixed 0.05 mm, 8.6 s; 487 at 0.1 mm, 6.6 s; 211 at
    0.15 mm, 6.4 s; adapting from 0.05 mm, 205 times, 6.6 s. The default flexion's calls took
    2.22 s fixed and 2.20 s adapting (pip re-recorded 73 times instead of 171). Steps that
    jump (a retried step, a spinning body) re-record whatever the margin, hence the cap.
    The result does not depend on the margin, only the cost."""
    base = meta[CACHE_BASE]
    if base <= 0.0:
        return
    if grow:
        meta[1] = min(meta[1] * ADAPT_STEP, base * ADAPT_RANGE[1])
    elif shrink:
        meta[1] = max(meta[1] / ADAPT_STEP, base * ADAPT_RANGE[0])


@njit(cache=True)
def _touch_motion(ocA, oaA, ohA, ocB, oaB, ohB, R, t, meta):
    """Largest displacement since the recording pose of a point of B that lies, now, in
    both meshes' root boxes (see `_cache_mode`): the corners of the intersection of A's
    root box and B's root box, both as axis-aligned boxes in A's frame. (Descending to the
    overlapping node pairs tightened it by < 10 % on the finger's pairs and cost 10-400 us.)"""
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
def _cache_store(vB, fB, oB, tris, R, t, nrec, meta):
    """Record the pose of the recording descent (or no recording, when it overflowed), as
    the reference pose of every recorded pair's gap, and the box, in B's frame, of B's
    recorded triangles (empty when none is)."""
    meta[CACHE_LIFE] = 0.0
    if nrec < 0:
        meta[0] = -1.0
        _adapt_margin(meta, False, True)    # more pairs than the cache holds: a narrower band
        return
    meta[0] = float(nrec)
    for i in range(3):
        for j in range(3):
            meta[2 + 3 * i + j] = R[i, j]
        meta[11 + i] = t[i]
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
    margin (mm) 0 turns the cache off; the margin in use adapts around it (`_adapt_margin`)."""
    meta = np.zeros(CACHE_META)
    meta[0] = -1.0
    meta[1] = margin
    meta[CACHE_BASE] = margin
    return np.zeros((capacity if margin > 0 else 1, 4), np.int32), meta
