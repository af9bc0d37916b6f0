"""Layout shared by the overlap kernel's stages: output columns, capacities, modes,
statuses, the generic shift, and the slots of a mesh's working memory by name."""
from __future__ import annotations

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
CACHE_BASE = CACHE_RING + 1 + 12 * (CACHE_REFS - 1)   # meta slot of the margin asked for
CACHE_LIFE = CACHE_BASE + 1                          # meta slot: calls that reused the recording
CACHE_META = CACHE_LIFE + 1
# meta: [n recorded (-1 none), margin, R0 (9), t0 (3) (reference pose 0), box of B's recorded
#        triangles (6), ring cursor, reference poses 1 to CACHE_REFS - 1, margin asked for,
#        calls that reused the recording]
# The margin in use adapts (descent_cache._adapt_margin) so that a recording serves
# ADAPT_LIFE[0] to ADAPT_LIFE[1] calls, by ADAPT_STEP per re-recording, within ADAPT_RANGE
# times the margin asked for
ADAPT_LIFE = (12, 30)
ADAPT_STEP = 1.25
ADAPT_RANGE = (0.5, 4.0)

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

DERIV_COLS = 61         # per piece: ok flag, dx (6), dP1 (3 x 6), dP2 (3 x 6), dn (3 x 6)
