"""Penetration volume, centroid, closest points: against closed forms and mesh booleans."""
import functools
import math

import numpy as np
import pytest
import trimesh

from finger_sim.contact import ContactMesh, penetration, penetration_pieces

R_BALL = 5.0


def cap_volume(r, h):
    return math.pi * h * h * (3 * r - h) / 3


def lens_volume(r1, r2, d):
    return math.pi * (r1 + r2 - d) ** 2 * (d * d + 2 * d * r2 - 3 * r2 * r2 + 2 * d * r1
                                           + 6 * r1 * r2 - 3 * r1 * r1) / (12 * d)


def boolean_intersection(ma, pa, mb, pb):
    """The two posed meshes' intersection by manifold3d (the independent reference)."""
    a, b = ma.copy(), mb.copy()
    a.apply_transform(pa)
    b.apply_transform(pb)
    return trimesh.boolean.intersection([a, b], engine="manifold")


def boolean_volume(ma, pa, mb, pb):
    return boolean_intersection(ma, pa, mb, pb).volume


@pytest.fixture(scope="module")
def sphere6():
    return trimesh.creation.icosphere(subdivisions=6, radius=R_BALL)


@pytest.fixture(scope="module")
def box():
    return trimesh.creation.box(extents=[20, 20, 10])  # top face at z = 5


def pressed(h):
    pa = np.eye(4)
    pa[2, 3] = 5 + R_BALL - h
    return pa


@pytest.mark.parametrize("h", [0.02, 0.05, 0.1, 0.5])
def test_sphere_into_half_space_matches_mesh_boolean(sphere6, box, h):
    pa = pressed(h)
    V, c, p1, p2, x = penetration(sphere6, pa, box, np.eye(4))
    ref = boolean_volume(sphere6, pa, box, np.eye(4))
    assert V == pytest.approx(ref, rel=0.01)
    assert x == pytest.approx(h, rel=0.01)
    # P1 on the ball's lowest point, P2 straight above it on the plane
    assert p2[2] == pytest.approx(5.0, abs=1e-9)
    assert np.hypot(c[0], c[1]) < 1e-6
    assert np.linalg.norm(p1 - p2) == pytest.approx(x, rel=1e-12)
    assert p1[2] == pytest.approx(5.0 - h, rel=0.01 * h / 5.0) and np.hypot(p1[0], p1[1]) < 0.05


@pytest.mark.parametrize("h", [0.05, 0.1, 0.5])
def test_sphere_into_half_space_matches_cap_formula(sphere6, box, h):
    """An 81,920-face icosphere (facets sit inside the true sphere by < 0.6 um) is fine
    enough for 2 % at h >= 0.05 mm; h = 0.02 mm needs one more subdivision (327k faces,
    see benchmarks/contact.py)."""
    V, *_ = penetration(sphere6, pressed(h), box, np.eye(4))
    assert V == pytest.approx(cap_volume(R_BALL, h), rel=0.02)


def test_force_direction_pushes_ball_out(sphere6, box):
    [piece] = penetration_pieces(sphere6, pressed(0.1), box, np.eye(4))
    assert piece.normal @ np.array([0, 0, 1.0]) > 0.9999


def test_lens_of_two_spheres_on_a_tilted_line():
    r1, r2, d = 5.0, 4.0, 8.8
    s1 = trimesh.creation.icosphere(subdivisions=6, radius=r1)
    s2 = trimesh.creation.icosphere(subdivisions=6, radius=r2)
    axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    pa = np.eye(4)
    pa[:3, 3] = [1.0, -2.0, 0.5]
    pb = np.eye(4)
    pb[:3, :3] = trimesh.transformations.rotation_matrix(0.7, [0.3, 0.1, 1])[:3, :3]
    pb[:3, 3] = pa[:3, 3] + d * axis
    [piece] = penetration_pieces(s1, pa, s2, pb)
    assert piece.volume == pytest.approx(lens_volume(r1, r2, d), rel=0.02)
    assert piece.volume == pytest.approx(boolean_volume(s1, pa, s2, pb), rel=0.01)
    off = piece.centroid - pa[:3, 3]
    assert np.linalg.norm(off - (off @ axis) * axis) < 1e-3   # on the centre line
    assert piece.normal @ (-axis) > 0.999                     # pushes sphere 1 away from 2
    assert piece.depth == pytest.approx(r1 + r2 - d, rel=0.02)


def test_two_disjoint_pieces_each_get_their_own_centroid():
    """Two 'condyles' pressed into one plate: two pieces, never one centroid in the gap."""
    ball = trimesh.creation.icosphere(subdivisions=5, radius=3.0)
    two = trimesh.util.concatenate([ball.copy().apply_translation([-5, 0, 0]),
                                    ball.copy().apply_translation([5, 0, 0])])
    plate = trimesh.creation.box(extents=[30, 10, 4])  # top at z = 2
    pa = np.eye(4)
    pa[2, 3] = 2 + 3.0 - 0.1
    pieces = penetration_pieces(two, pa, plate, np.eye(4))
    assert len(pieces) == 2
    xs = sorted(p.centroid[0] for p in pieces)
    assert xs == pytest.approx([-5, 5], abs=1e-3)
    for p in pieces:
        assert p.volume == pytest.approx(cap_volume(3.0, 0.1), rel=0.03)


def test_apart_gives_zeros():
    s = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    pb = np.eye(4)
    pb[0, 3] = 2.01
    assert penetration(s, np.eye(4), s, pb) == (0.0, None, None, None, 0.0)


def test_result_is_invariant_under_a_common_rigid_motion(box):
    s = trimesh.creation.icosphere(subdivisions=5, radius=R_BALL)
    pa = pressed(0.1)
    T = trimesh.transformations.rotation_matrix(1.1, [1, -2, 0.5])
    T[:3, 3] = [3, -7, 11]
    V0, c0, *_ , x0 = penetration(s, pa, box, np.eye(4))
    V1, c1, *_ , x1 = penetration(s, T @ pa, box, T)
    assert V1 == pytest.approx(V0, rel=1e-9)
    assert x1 == pytest.approx(x0, rel=1e-9)
    assert np.allclose(T[:3, :3] @ c0 + T[:3, 3], c1, atol=1e-9)


def test_concave_socket_volume_matches_boolean():
    """A ball sunk off-centre into a concave cavity: volume as the mesh boolean says."""
    from finger_sim.compile import primitive_mesh
    sock = primitive_mesh({"primitive": "socket", "radius": 8, "inner_radius": 5.3, "subdivisions": 4})
    ball = trimesh.creation.icosphere(subdivisions=4, radius=5.0)
    pa = np.eye(4)
    pa[:3, 3] = [0.2, -0.1, -0.36]
    V, c, p1, p2, x = penetration(ball, pa, sock, np.eye(4))
    assert V == pytest.approx(boolean_volume(ball, pa, sock, np.eye(4)), rel=0.01)
    expected = np.linalg.norm(pa[:3, 3]) + 5.0 - 5.3   # eccentric ball in the cavity
    assert x == pytest.approx(expected, rel=0.05)


@pytest.mark.parametrize("offset, angle", [([0.2, -0.1, -0.36], 0.0), ([0.05, 0.3, -0.33], 0.7),
                                           ([-0.4, 0.0, -0.2], 2.1)])
def test_closest_points_are_the_nearest_points_of_each_whole_surface(offset, angle):
    """P1 and P2 (the kernel searches only the piece's own triangles, skipping those whose
    reach cannot come nearer) are the points of each whole mesh nearest to the centroid, as
    trimesh's independent closest-point query finds them."""
    from finger_sim.compile import primitive_mesh
    sock = primitive_mesh({"primitive": "socket", "radius": 8, "inner_radius": 5.3, "subdivisions": 4})
    ball = trimesh.creation.icosphere(subdivisions=4, radius=5.0)
    pa = trimesh.transformations.rotation_matrix(angle, [0.3, 1.0, -0.2])
    pa[:3, 3] = offset
    V, c, p1, p2, x = penetration(ball, pa, sock, np.eye(4))
    assert V > 0
    posed = ball.copy()
    posed.apply_transform(pa)
    for mesh, p in ((posed, p1), (sock, p2)):
        q, d, _ = trimesh.proximity.closest_point(mesh, [c])
        assert np.linalg.norm(p - c) == pytest.approx(d[0], rel=1e-9, abs=1e-12)
        assert np.allclose(p, q[0], atol=1e-7)


def test_descent_cache_gives_the_plain_descent_result_and_skips_the_descent():
    """Along a path of small relative motions (a ball sliding and turning in a socket) the
    cached evaluation equals the plain one exactly while B moved less than the margin, and
    rebuilds past it; the reused calls visit no tree nodes beyond the recorded leaves."""
    from finger_sim.compile import primitive_mesh
    from finger_sim.contact.volume import MAX_PIECES, PIECE_COLS, new_leaf_cache, overlap_pieces
    from scipy.spatial.transform import Rotation
    ball = ContactMesh.from_trimesh(trimesh.creation.icosphere(subdivisions=3, radius=5.0))
    sock = ContactMesh.from_trimesh(primitive_mesh({"primitive": "socket", "radius": 8, "inner_radius": 5.3,
                                                    "subdivisions": 3}))
    A, B = ball.arrays(), sock.arrays()
    leaves, meta = new_leaf_cache(0.05)
    rebuilt = reused = skipped = 0
    for k in range(40):
        R = Rotation.from_rotvec([0.0004 * k, -0.0002 * k, 0.0001 * k]).as_matrix()
        t = np.array([0.0008 * k, -0.0004 * k, 0.36 + 0.0002 * k])      # socket frame in the ball's
        plain, cached = np.zeros((MAX_PIECES, PIECE_COLS)), np.zeros((MAX_PIECES, PIECE_COLS))
        d0, d1 = np.zeros(8, np.int64), np.zeros(8, np.int64)
        n0, s0 = overlap_pieces(A, B, R, t, 32, plain, d0, 0, *new_leaf_cache())
        before = meta[0], meta[11:14].copy()
        n1, s1 = overlap_pieces(A, B, R, t, 32, cached, d1, 0, leaves, meta)
        assert (n1, s1) == (n0, s0) and n0 >= 1
        np.testing.assert_array_equal(cached[:n1], plain[:n0])
        # the same crossing triangle pairs
        assert d1[2] == d0[2]
        if np.array_equal(before[1], meta[11:14]) and before[0] >= 0:
            reused += 1
            # no tree descended: only the recorded candidate triangle pairs are box-tested,
            # those nearer than B has moved since the recording (the rest cannot touch)
            assert d1[0] == 0 and 0 < d1[7] <= meta[0]
            skipped = max(skipped, meta[0] - d1[7])
        else:
            rebuilt += 1
            assert d1[1] >= d0[1]     # the plain descent's leaf pairs and those near them
    # (re-recording every few calls, the margin grows: 3 rebuilds here, 4 at a fixed 0.05 mm)
    assert reused >= 20 and rebuilt >= 2 and skipped > 0


def test_cache_gaps_are_lower_bounds_at_their_reference_poses_and_spare_tests():
    """Along a Newton-like path (a ball in its socket drifting, each pose visited with
    micron jitter and six finite-difference nudges), every cached call equals the plain
    descent bit for bit; every recorded pair's stored gap is at most its triangles' true
    distance (python-fcl, exact triangle-triangle) at its reference pose; and re-basing a
    tested pair's gap on the pose that tested it tests far fewer pairs than the recording's
    gaps against the motion since the recording would."""
    import fcl
    from finger_sim.compile import primitive_mesh
    from finger_sim.contact.descent_cache import _cache_mode
    from finger_sim.contact.layout import CACHE_RING, SHIFT_X, SHIFT_Y, SHIFT_Z
    from finger_sim.contact.volume import MAX_PIECES, PIECE_COLS, new_leaf_cache, overlap_pieces
    from scipy.spatial.transform import Rotation
    ball = ContactMesh.from_trimesh(trimesh.creation.icosphere(subdivisions=3, radius=5.0))
    sock = ContactMesh.from_trimesh(primitive_mesh({"primitive": "socket", "radius": 8, "inner_radius": 5.3,
                                                    "subdivisions": 3}))
    A, B = ball.arrays(), sock.arrays()
    shift = np.array([SHIFT_X, SHIFT_Y, SHIFT_Z])
    leaves, meta = new_leaf_cache(0.05)
    rng = np.random.default_rng(3)
    out, ref = np.zeros((MAX_PIECES, PIECE_COLS)), np.zeros((MAX_PIECES, PIECE_COLS))
    d0, d1 = np.zeros(8, np.int64), np.zeros(8, np.int64)
    tested = by_recording = checked = 0
    rec_gap = None

    def tri_distance(ka, kb, R, t):
        ta, tb = A[11][ka], B[11][kb]
        pa = A[0][A[1][ta]]
        pb = B[0][B[1][tb]] @ R.T + t
        objs = []
        for pts in (pa, pb):
            m = fcl.BVHModel()
            m.beginModel(3, 1)
            m.addSubModel(pts, np.array([[0, 1, 2]]))
            m.endModel()
            objs.append(fcl.CollisionObject(m, fcl.Transform()))
        return fcl.distance(objs[0], objs[1], fcl.DistanceRequest(), fcl.DistanceResult())

    for k in range(12):
        base_rv = np.array([0.0003, -0.0002, 0.0001]) * k
        base_t = np.array([0.0006, -0.0003, 0.36 + 0.0002 * k])
        for it in range(8):
            rv, t = base_rv.copy(), base_t.copy()
            if it < 2:
                t += rng.normal(0, 0.002, 3)                  # Newton iterates about the pose
            elif it >= 2:
                j = it - 2                                    # one-sided nudges, one dof each
                (t if j < 3 else rv)[j % 3] += 2e-4 if j < 3 else 4e-5
            R = Rotation.from_rotvec(rv).as_matrix()
            mode, moved = _cache_mode(*A[4:7], *B[4:7], R, t + shift, meta)
            n0, s0 = overlap_pieces(A, B, R, t, 0, ref, d0, 0, *new_leaf_cache())
            n1, s1 = overlap_pieces(A, B, R, t, 0, out, d1, 0, leaves, meta)
            assert (n1, s1) == (n0, s0) and n0 >= 1
            np.testing.assert_array_equal(out[:n1], ref[:n0])
            nrec = int(meta[0])
            if mode == 1:                                    # recorded now: the recording's gaps
                rec_gap = leaves[:nrec, 2].copy()
                assert np.all(leaves[:nrec, 3] == 0)
                continue
            tested += d1[7]
            by_recording += int(np.sum(rec_gap <= math.ceil(moved * 1e6) + 1))
            # the pairs this call re-based (reference = this call's ring slot): the stored gap
            # is a lower bound of the distance now
            mine = np.flatnonzero(leaves[:nrec, 3] == int(meta[CACHE_RING]))
            for r in rng.choice(mine, size=min(25, len(mine)), replace=False):
                ka, kb, g = leaves[r, 0], leaves[r, 1], leaves[r, 2]
                assert g * 1e-6 <= tri_distance(ka, kb, R, t + shift) + 1e-9
                checked += 1
    assert checked > 500 and tested > 0
    assert tested < 0.6 * by_recording


@pytest.mark.parametrize("lumpy_is_b", [True, False])
def test_cache_catches_a_far_lump_swinging_into_contact(lumpy_is_b):
    """A ball resting on a plate, with a small lump 0.1 mm above the plate 6.5 mm away (more
    than the 0.05 mm margin: not recorded). Tilting about the contact brings the lump down.
    While the cache is reused its result must be the plain descent's, and the lump's second
    piece must appear; a bound over the region the recording reached (the ball's contact)
    reused the cache here and missed it."""
    from scipy.spatial.transform import Rotation
    from finger_sim.contact.volume import MAX_PIECES, PIECE_COLS, new_leaf_cache, overlap_pieces
    ball = trimesh.creation.icosphere(subdivisions=4, radius=5.0)
    ball.apply_translation([0, 0, 9.99])                 # 0.01 mm into the plate's top (z = 5)
    lump = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
    lump.apply_translation([6.5, 0, 6.1])                # 0.1 mm above it
    lumpy = ContactMesh.from_trimesh(trimesh.util.concatenate([ball, lump])).arrays()
    plate = trimesh.creation.box(extents=[20, 20, 10])
    for _ in range(4):
        plate = plate.subdivide()
    plate = ContactMesh.from_trimesh(plate).arrays()
    A, B = (plate, lumpy) if lumpy_is_b else (lumpy, plate)
    pivot = np.array([0.0, 0.0, 5.0])
    leaves, meta = new_leaf_cache(0.05)
    out, ref, d = np.zeros((MAX_PIECES, PIECE_COLS)), np.zeros((MAX_PIECES, PIECE_COLS)), np.zeros(8, np.int64)
    seen = set()
    for k, th in enumerate(np.linspace(0.0, 0.03, 16)):
        # B turned about the contact point, tipping the lump (A's frame) towards the plate
        R = Rotation.from_rotvec([0.0, th if lumpy_is_b else -th, 0.0]).as_matrix()
        t = pivot - R @ pivot
        if k == 0:
            overlap_pieces(A, B, R, t, 32, out, d, 0, leaves, meta)      # records
            continue
        n, _ = overlap_pieces(A, B, R, t, 32, out, d, 0, leaves.copy(), meta.copy())
        n0, _ = overlap_pieces(A, B, R, t, 32, ref, d, 0, *new_leaf_cache())
        assert n == n0
        np.testing.assert_array_equal(out[:n], ref[:n0])
        seen.add(n0)
    assert seen == {1, 2}           # the lump came into contact along the path


def test_cache_motion_bound_is_the_largest_motion_where_both_meshes_can_be():
    """`moved` bounds the displacement, since the recording, of every point of B that can
    touch A. Two bounds, computed here from the two poses: the largest displacement of a
    point lying in both meshes' root boxes now (the corners of the boxes' intersection; it
    decides whether the recording is still complete, and is at least the motion of every
    socket vertex in those boxes), and of a point in the box of B's recorded triangles (B's
    frame; the patch). The filter takes the smaller: at least every recorded vertex's motion."""
    from finger_sim.compile import primitive_mesh
    from finger_sim.contact.descent_cache import _cache_mode
    from finger_sim.contact.volume import MAX_PIECES, PIECE_COLS, new_leaf_cache, overlap_pieces
    from scipy.spatial.transform import Rotation
    sock = primitive_mesh({"primitive": "socket", "radius": 8, "inner_radius": 5.3, "subdivisions": 3})
    ball = trimesh.creation.icosphere(subdivisions=3, radius=5.0)
    A, B = ContactMesh.from_trimesh(ball).arrays(), ContactMesh.from_trimesh(sock).arrays()
    leaves, meta = new_leaf_cache(0.05)
    R0, t0 = np.eye(3), np.array([0.0, 0.0, 0.36])
    overlap_pieces(A, B, R0, t0, 0, np.zeros((MAX_PIECES, PIECE_COLS)), np.zeros(8, np.int64), 0, leaves, meta)
    dR = Rotation.from_rotvec([0.0008, -0.0004, 0.0002]).as_matrix()
    pivot = np.array([0.0, 0.0, -0.36])
    R, t = dR @ R0, dR @ (t0 - pivot) + pivot
    mode, moved = _cache_mode(*A[4:7], *B[4:7], R, t, meta)
    assert mode == 2                                  # CACHE_USE: within the margin
    now = sock.vertices @ R.T + t                     # socket vertices in the ball's frame now

    def root_corners(mesh):                           # the 8 corners of a mesh's root box
        c, ax, h = mesh[4][0], mesh[5][0], mesh[6][0]
        return np.array([c + sum((1 if k >> j & 1 else -1) * h[j] * ax[j] for j in range(3)) for k in range(8)])
    ca, cb = root_corners(A), root_corners(B) @ R.T + t
    lo = np.maximum(ca.min(0), cb.min(0))             # their axis-aligned bounds intersected
    hi = np.minimum(ca.max(0), cb.max(0))
    disp = lambda y: np.linalg.norm(y - ((y - t) @ R @ R0.T + t0), axis=-1)
    corners = np.array([[hi[0] if k & 1 else lo[0], hi[1] if k & 2 else lo[1], hi[2] if k & 4 else lo[2]]
                        for k in range(8)])
    inside = np.all((now >= lo - 1e-9) & (now <= hi + 1e-9), axis=1)
    root = disp(corners).max()
    # the recorded socket triangles' vertices and their box in the socket's frame
    rec = np.unique(sock.faces[B[11][leaves[:int(meta[0]), 1]]])
    zlo, zhi = sock.vertices[rec].min(0), sock.vertices[rec].max(0)
    zc = np.array([[zhi[0] if k & 1 else zlo[0], zhi[1] if k & 2 else zlo[1], zhi[2] if k & 4 else zlo[2]]
                   for k in range(8)])
    zdisp = lambda z: np.linalg.norm(z @ R.T + t - (z @ R0.T + t0), axis=-1)
    patch = zdisp(zc).max()
    assert inside.sum() > 50 and len(rec) > 50 and root >= disp(now[inside]).max()
    assert moved == pytest.approx(min(root, patch), rel=1e-9)
    assert moved >= zdisp(sock.vertices[rec]).max()
    assert patch < root            # the patch is smaller than the meshes' common box


@functools.cache
def _exact_cases():
    from finger_sim.compile import primitive_mesh
    ball = trimesh.creation.icosphere(subdivisions=4, radius=5.0)
    box = trimesh.creation.box(extents=[20, 20, 10])
    sock = primitive_mesh({"primitive": "socket", "radius": 8, "inner_radius": 5.3, "subdivisions": 4})
    small = trimesh.creation.icosphere(subdivisions=3, radius=4.0)
    pb = np.eye(4)
    pb[:3, :3] = trimesh.transformations.rotation_matrix(0.7, [0.3, 0.1, 1])[:3, :3]
    pb[:3, 3] = [1.0, 8.0, -0.5]
    off = np.eye(4)
    off[:3, 3] = [0.2, -0.1, -0.36]
    two = trimesh.util.concatenate([trimesh.creation.icosphere(subdivisions=3, radius=3.0).apply_translation([s, 0, 0])
                                    for s in (-5, 5)])
    tilted = trimesh.transformations.rotation_matrix(0.01, [0, 1, 0])
    tilted[2, 3] = 5 + 3.0 - 0.1
    return {
        "ball-box-0.02": (ball, pressed(0.02), box, np.eye(4)),
        "ball-box-0.5": (ball, pressed(0.5), box, np.eye(4)),
        "lens-tilted": (ball, np.eye(4), small, pb),
        "ball-in-socket": (ball, off, sock, np.eye(4)),
        "two-condyles": (two, tilted, box, np.eye(4)),   # unequal pieces
    }


@pytest.mark.parametrize("case", list(_exact_cases()))
def test_exact_overlap_is_the_polyhedral_intersection(case):
    """The default (exact) overlap integrates the divergence theorem over the boundary of
    the two meshes' intersection, so it is the mesh boolean's volume and centre of mass
    (manifold3d, an independent computation) to round-off, on concave meshes and on
    several pieces alike."""
    ma, pa, mb, pb = _exact_cases()[case]
    ref = boolean_intersection(ma, pa, mb, pb)
    pieces = penetration_pieces(ma, pa, mb, pb)
    V = sum(p.volume for p in pieces)
    c = sum(p.volume * p.centroid for p in pieces) / V
    assert V == pytest.approx(ref.volume, rel=2e-5)
    assert np.linalg.norm(c - ref.center_mass) < 1e-5
    for p in pieces:    # each piece's normal points out of B, its area is the footprint
        assert p.area > 0
        assert np.linalg.norm(p.normal) == pytest.approx(1.0)
    if case != "lens-tilted" and case != "ball-in-socket":
        # B is the box: the footprint is the boolean's faces on its top face (z = 5), and the
        # normal is near +z (P1 P2 between facets of the ball, a few degrees off)
        top = (np.abs(ref.triangles_center[:, 2] - 5.0) < 1e-9) & (ref.face_normals[:, 2] > 0.999999)
        assert sum(p.area for p in pieces) == pytest.approx(ref.area_faces[top].sum(), rel=1e-5)
        assert all(p.normal[2] > 0.99 for p in pieces)


def test_column_grid_converges_to_the_exact_overlap():
    ma, pa, mb, pb = _exact_cases()["ball-in-socket"]
    exact = penetration(ma, pa, mb, pb)[0]
    err = [abs(penetration(ma, pa, mb, pb, grid_n=g)[0] / exact - 1) for g in (16, 64, 256)]
    assert err[2] < err[0] and err[2] < 2e-3 and err[1] < 1e-2


def test_a_column_past_its_crossing_capacity_reports_an_overflow():
    """A rack (a spine with eight thin shelves) stood in a box's top face: one overlap piece,
    whose columns along its normal (z) cross 16 shelf faces, more than a column keeps
    (MAX_HITS). The exact volume is the rack's below the face (manifold3d's volume less the
    spine above it); the column grid cannot hold the crossings and must say so (status
    overflow) rather than return a volume from the crossings it kept."""
    import manifold3d as m3
    from finger_sim.contact.layout import MAX_HITS, STATUS_OK, STATUS_OVERFLOW
    from finger_sim.contact.volume import MAX_PIECES, PIECE_COLS, new_leaf_cache, overlap_pieces

    def box(lo, hi):
        return m3.Manifold.cube(tuple(np.subtract(hi, lo))).translate(tuple(lo))

    rack = box((-0.3, -1.0, -3.2), (0.3, 1.0, 2.0))
    for k in range(8):
        z = -0.35 - 0.35 * k
        rack = rack + box((-0.3, -1.0, z - 0.1), (5.0, 1.0, z))
    assert 16 > MAX_HITS
    mesh = rack.to_mesh()
    B = ContactMesh.from_trimesh(trimesh.Trimesh(mesh.vert_properties[:, :3], mesh.tri_verts))
    A = trimesh.creation.box(extents=(20.0, 20.0, 10.0))
    A.apply_translation((0.3, 0.2, -5.0))                       # top face at z = 0
    A = ContactMesh.from_trimesh(A)
    out = np.zeros((MAX_PIECES, PIECE_COLS))
    diag = np.zeros(8, np.int64)
    n, status = overlap_pieces(A.arrays(), B.arrays(), np.eye(3), np.zeros(3), 0, out, diag, 0,
                               *new_leaf_cache())
    assert (n, status) == (1, STATUS_OK)
    # (the mesh's vertices come as float32: 1e-7 of the exact volume)
    assert out[0, 0] == pytest.approx(rack.volume() - 0.6 * 2.0 * 2.0, rel=1e-6)
    n, status = overlap_pieces(A.arrays(), B.arrays(), np.eye(3), np.zeros(3), 16, out, diag, 0,
                               *new_leaf_cache())
    assert status == STATUS_OVERFLOW


def test_edge_key_groups_and_table_find_what_a_stable_sort_finds():
    """The contact kernel's grouping of edge keys (keys._group_keys) against a stable
    np.argsort: keys of both signs (A's edges >= 0, B's < 0), repeats and absent keys. Each
    group is the sorted run of that key (same indices, same order), the groups follow their
    keys' first occurrence, and the hashed lookup gives the index of a key's first occurrence
    in the grouped keys, -1 for an absent key."""
    from finger_sim.contact.keys import _group_keys, _key_first
    rng = np.random.default_rng(3)
    for n in (0, 1, 5, 200, 3000):
        keys = np.concatenate([rng.integers(-10**10, 10**10, n), rng.integers(-50, 50, n // 3)])
        keys = np.concatenate([keys, keys[: n // 4]])                    # repeated keys
        rng.shuffle(keys)
        order, table = _group_keys(keys)
        grouped = keys[order]
        distinct, first = np.unique(keys, return_index=True)
        stable = np.argsort(keys, kind="stable")
        runs = {k: list(stable[keys[stable] == k]) for k in distinct}
        heads = [int(k) for k in distinct[np.argsort(first)]]            # by first occurrence
        expect = [i for k in heads for i in runs[k]]
        np.testing.assert_array_equal(order, np.array(expect, np.int64).reshape(-1))
        probes = np.concatenate([keys, rng.integers(-10**10, 10**10, 500), np.arange(-60, 60)])
        for key in probes:
            hit = np.flatnonzero(grouped == key)
            assert _key_first(table, grouped, int(key)) == (hit[0] if hit.size else -1)


def test_radix_sorted_keys_match_numpy_sort():
    """The contact kernel's key sort (keys._sorted_keys) returns np.sort's result: random,
    nearly sorted and repeated keys, short and long, up to keys of 2^40."""
    from finger_sim.contact.keys import _sorted_keys
    rng = np.random.default_rng(7)
    for n, top in ((10, 100), (63, 5000), (64, 5000), (3000, 320000), (5000, 2 ** 40)):
        keys = rng.integers(0, top, n).astype(np.int64)
        assert np.array_equal(_sorted_keys(keys), np.sort(keys))
        near = np.sort(keys)
        near[::37] = rng.integers(0, top, len(near[::37]))
        assert np.array_equal(_sorted_keys(near), np.sort(near))
        assert np.array_equal(_sorted_keys(np.repeat(keys[:n // 3 + 1], 3)), np.sort(np.repeat(keys[:n // 3 + 1], 3)))


@pytest.mark.xfail(strict=True, raises=AssertionError, reason="known limitation: a crossing triangle pair joins every inside vertex of "
                   "its two triangles, so one triangle spanning two separate overlaps merges them; here the merged "
                   "piece's opposite normals cancel and it is dropped (0 pieces). Meshes whose triangles are small "
                   "against the gap between contacts (the finger's, ~0.3 mm) are not affected. Joining each crossing "
                   "only to its edge's nearest inside end fixes this case but splits the finger's DIP contact into "
                   "facet-scale satellite pieces (2 -> 4-6 pieces, same total volume), each with its own K x force")
def test_an_edge_that_leaves_and_reenters_splits_its_ends_into_two_pieces():
    """A bar (12 triangles, edges 20 mm long) with its ends 3 mm deep in two separate cubes of
    one mesh: each long edge leaves the first cube and re-enters the second, so its two inside
    ends belong to different pieces. Two pieces of exactly 1 x 1 x 3 mm^3, centroids at
    x = +-8.5 mm (the polyhedral overlap, computed by hand)."""
    bar = trimesh.creation.box(extents=[20.0, 1.0, 1.0])
    cubes = trimesh.util.concatenate([trimesh.creation.box(extents=[4.0, 4.0, 4.0]).apply_translation([s * 9.0, 0, 0])
                                      for s in (-1, 1)])
    pose = np.eye(4)
    pose[1:3, 3] = [0.13, 0.29]      # off the cubes' face diagonals (a bar edge on one is degenerate)
    pieces = penetration_pieces(bar, pose, cubes, np.eye(4))
    assert len(pieces) == 2
    xs = sorted(p.centroid[0] for p in pieces)
    assert xs == pytest.approx([-8.5, 8.5], abs=1e-9)
    for p in pieces:
        assert p.volume == pytest.approx(3.0, rel=1e-9)


@pytest.mark.parametrize("offset", [[0.0, 0.0, 1.95], [0.5, 0.0, 1.95], [0.5, 0.25, 1.9], [0.0, 0.5, 1.5],
                                    [1.0, 0.5, 0.0], [0.5, 0.5, 0.5]])
def test_coincident_faces_and_shared_vertices_give_the_exact_box_overlap(offset):
    """Two copies of one box on a 0.5 mm grid, offset along the grid: faces coplanar, B's
    vertices exactly on A's faces and edges, edges through edges. Each crossing test used to
    decide such a vertex's side by rounding, per edge (the PIP plate, whose face is cut from
    its head, leaked its inside flood so; here 0.02-100 % volume errors). One side per
    vertex and plane, watertight edge tests and a 1e-12 mm generic shift of B make the
    overlap the exact box intersection. (The same mesh on both sides gets two working
    memories.)"""
    box = trimesh.creation.box(extents=[4, 4, 2])
    for _ in range(3):
        box = box.subdivide()
    pb = np.eye(4)
    pb[:3, 3] = offset
    lo = np.maximum([-2, -2, -1], np.array([-2, -2, -1]) + offset)
    hi = np.minimum([2, 2, 1], np.array([2, 2, 1]) + offset)
    pieces = penetration_pieces(box, np.eye(4), box, pb)
    V = sum(p.volume for p in pieces)
    assert len(pieces) == 1
    assert V == pytest.approx(np.prod(hi - lo), rel=1e-9)
    assert np.linalg.norm(pieces[0].centroid - 0.5 * (lo + hi)) < 1e-9


def test_packed_mesh_unpacks_to_the_tuple_form_in_the_same_memory():
    """law.pair_contact takes each mesh packed (6 arrays, not 40, for numba's per-call
    unboxing); the kernel's unpacked views must be the tuple form's arrays themselves: same
    dtype, shape and memory, scratch included, so both forms share the working memory."""
    from finger_sim.contact.geometry import MESH_FIELDS, SCRATCH_FIELDS, unpack_mesh
    mesh = ContactMesh.from_trimesh(trimesh.creation.icosphere(subdivisions=2, radius=2.0))
    tup = mesh.arrays()
    got = unpack_mesh(*mesh.packed)
    assert len(got) == len(MESH_FIELDS) and len(got[-1]) == len(SCRATCH_FIELDS)
    pairs = list(zip(MESH_FIELDS[:-1], tup[:-1], got[:-1])) + list(zip(SCRATCH_FIELDS, tup[-1], got[-1]))
    for name, a, b in pairs:
        assert (a.dtype, a.shape) == (b.dtype, b.shape), name
        assert a.__array_interface__["data"][0] == b.__array_interface__["data"][0], name
    # and writes through one form are seen by the other (the scratch's generation counter)
    got[-1][0][0] += 7
    assert tup[-1][0][0] == got[-1][0][0]


def test_edge_keys_sort_as_the_index_products_and_decode_with_shifts():
    """The packed edge keys ((lo << bits) | hi, B's negated) order any set of edges as the
    keys lo * n + hi (B's negated) do, so the kernel's sorts keep their order; and lo, hi
    come back with a shift and a mask."""
    from finger_sim.contact.keys import _edge_ends, _edge_key, index_bits
    rng = np.random.default_rng(3)
    for n in (3, 1000, 1024, 1025, 40961):
        bits = index_bits(n)
        assert (1 << bits) >= n and (bits == 1 or (1 << (bits - 1)) < n)
        lo = rng.integers(0, n - 1, 500)
        hi = np.minimum(lo + rng.integers(1, n, 500), n - 1)
        mesh = rng.integers(0, 2, 500)
        old = np.where(mesh == 0, lo * n + hi, -(lo * n + hi + 1))
        new = np.array([_edge_key(int(m), int(a), int(b), bits) for m, a, b in zip(mesh, lo, hi)])
        np.testing.assert_array_equal(np.argsort(old, kind="stable"), np.argsort(new, kind="stable"))
        ends = np.array([_edge_ends(int(k), bits) for k in new])
        np.testing.assert_array_equal(ends[:, 0], lo)
        np.testing.assert_array_equal(ends[:, 1], hi)


@pytest.mark.parametrize("q", [[0.3, 0.2, 0.7],       # above the face
                               [0.5, -0.4, 0.3],      # beyond edge v0-v1
                               [1.2, 0.9, -0.2],      # beyond edge v1-v2
                               [-0.5, -0.3, 0.4],     # beyond corner v0
                               [2.0, -0.2, 0.1]])     # beyond corner v1
def test_closest_point_feature_maps_are_the_derivatives_of_the_closest_point(q):
    """_feature_maps gives how the closest point P = sum w v on a triangle, and its weights w,
    move with the query point: checked against central differences of _closest_bary on the
    face, on an edge and at a corner (where P does not move)."""
    from finger_sim.contact.closest import _closest_bary
    from finger_sim.contact.derivative import _feature_maps
    V = np.array([[0.0, 0.0, 0.0], [1.0, 0.1, 0.05], [0.2, 0.9, -0.1]])
    F = np.array([[0, 1, 2]], np.int64)

    def closest(p):
        w = np.array(_closest_bary(*p, *V[0], *V[1], *V[2]))
        return w @ V, w

    q = np.array(q, float)
    P0, w0 = closest(q)
    Pm, Wm, ok = _feature_maps(w0, V, F, 0)
    assert ok
    h = 1e-6
    for a in range(3):
        e = np.zeros(3)
        e[a] = h
        (Pp, wp), (Pn, wn) = closest(q + e), closest(q - e)
        np.testing.assert_allclose(Pm[:, a], (Pp - Pn) / (2 * h), atol=1e-7)
        np.testing.assert_allclose(Wm[:, a], (wp - wn) / (2 * h), atol=1e-7)
    nz = int(np.count_nonzero(w0))
    assert (np.abs(Pm).max() == 0.0) == (nz == 1)       # at a corner P stays


def test_closest_point_feature_maps_refuse_a_degenerate_triangle():
    """A zero-area facet (three collinear corners, as a scan may hold) has no tangent plane:
    _feature_maps says so (ok False: the stiffness falls back to differences) instead of
    dividing by zero."""
    from finger_sim.contact.derivative import _feature_maps
    V = np.array([[0.0, 0.0, 0.0], [0.5, 0.25, 0.1], [1.0, 0.5, 0.2]])
    F = np.array([[0, 1, 2]], np.int64)
    assert not _feature_maps(np.array([0.3, 0.4, 0.3]), V, F, 0)[2]
    V[1] = V[0]                                         # a zero-length edge
    assert not _feature_maps(np.array([0.6, 0.4, 0.0]), V, F, 0)[2]


def test_cache_margin_adapts_to_the_motion_and_leaves_the_result_alone():
    """Each pair's descent margin adapts to how fast it moves: a ball turning in its socket
    re-records every few calls at the margin asked for, so the margin grows (up to 4x); held
    nearly still it serves many calls per recording, so the margin shrinks (down to 0.5x).
    Every cached call's result equals the plain descent's, bit for bit, whatever the margin."""
    from scipy.spatial.transform import Rotation
    from finger_sim.compile import primitive_mesh
    from finger_sim.contact.layout import ADAPT_RANGE, CACHE_BASE
    from finger_sim.contact.volume import MAX_PIECES, PIECE_COLS, new_leaf_cache, overlap_pieces
    sock = primitive_mesh({"primitive": "socket", "radius": 8, "inner_radius": 5.3, "subdivisions": 3})
    ball = trimesh.creation.icosphere(subdivisions=3, radius=5.0)
    A, B = ContactMesh.from_trimesh(ball).arrays(), ContactMesh.from_trimesh(sock).arrays()
    leaves, meta = new_leaf_cache(0.05)
    out, ref, d = np.zeros((MAX_PIECES, PIECE_COLS)), np.zeros((MAX_PIECES, PIECE_COLS)), np.zeros(8, np.int64)
    t0 = np.array([0.0, 0.0, 0.32])          # cavity 0.02 mm over the ball's bottom

    def call(th, shift):
        # the socket turned by th about the ball's centre (A's frame) and shifted
        R = Rotation.from_rotvec([th, 0.3 * th, 0.0]).as_matrix()
        t = R @ t0 + shift
        n, _ = overlap_pieces(A, B, R, t, 0, out, d, 0, leaves, meta)
        n0, _ = overlap_pieces(A, B, R, t, 0, ref, d, 0, *new_leaf_cache())
        assert n == n0 and n0 >= 1
        np.testing.assert_array_equal(out[:n], ref[:n0])

    margins = []
    for k in range(60):                  # 4 mrad a call: the band moves ~0.02 mm
        call(0.004 * k, np.zeros(3))
        margins.append(meta[1])
    assert margins[0] == 0.05 and max(margins) > 0.1
    assert max(margins) <= ADAPT_RANGE[1] * meta[CACHE_BASE] + 1e-15
    grown = meta[1]
    rng = np.random.default_rng(3)
    for k in range(400):                 # micron jitter, and 0.25 mm sideways and back every 100 calls
        call(0.24, rng.normal(scale=1e-4, size=3) + [0.25 * (k // 100 % 2), 0.0, 0.0])
    assert meta[1] < grown
    assert meta[1] >= ADAPT_RANGE[0] * meta[CACHE_BASE] - 1e-15
