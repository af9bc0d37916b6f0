"""contact.distance.surface_distance against python-fcl's mesh distance (an independent
BVH implementation), against the analytic gap of two spheres, and on crossing surfaces."""
import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from finger_sim.contact import ContactMesh
from finger_sim.contact.distance import surface_distance, triangle_distance
from finger_sim.contact.geometry import fcl_bvh


def fcl_distance(ma, mb, R, t):
    import fcl
    a = fcl.CollisionObject(fcl_bvh(ma.vert, ma.face), fcl.Transform(np.eye(3), np.zeros(3)))
    b = fcl.CollisionObject(fcl_bvh(mb.vert, mb.face), fcl.Transform(R, t))
    return float(fcl.distance(a, b, fcl.DistanceRequest(), fcl.DistanceResult()))


def brute_distance(ma, mb, R, t):
    vb = ma.vert, mb.vert @ R.T + t
    return min(triangle_distance(vb[0][fa], vb[1][fb]) for fa in ma.face for fb in mb.face)


@pytest.fixture(scope="module")
def torus():
    # concave: a sphere near the hole is nearest to the inner rim, not to the hull
    return ContactMesh.from_trimesh(trimesh.creation.torus(6.0, 2.0, major_sections=48, minor_sections=24))


@pytest.fixture(scope="module")
def ball():
    return ContactMesh.from_trimesh(trimesh.creation.icosphere(subdivisions=3, radius=1.5))


@pytest.mark.parametrize("seed", range(6))
def test_distance_matches_fcl_on_a_ball_by_a_torus(torus, ball, seed):
    rng = np.random.default_rng(seed)
    R = Rotation.random(random_state=seed).as_matrix()
    # centres in and around the torus' hole and tube, none crossing
    for _ in range(4):
        t = rng.uniform([-9.0, -9.0, -5.0], [9.0, 9.0, 5.0])
        ref = fcl_distance(torus, ball, R, t)
        if ref <= 0.0:
            continue
        d, ta, tb = surface_distance(torus.arrays(), ball.arrays(), R, t, -1, -1)
        assert d == pytest.approx(ref, rel=1e-9, abs=1e-12)
        assert triangle_distance(torus.vert[torus.face[ta]], (ball.vert @ R.T + t)[ball.face[tb]]) == pytest.approx(d, rel=1e-12)
        # a hint (here an arbitrary pair) only bounds the search: the same distance
        assert surface_distance(torus.arrays(), ball.arrays(), R, t, seed * 7, seed * 3)[0] == d
        assert surface_distance(torus.arrays(), ball.arrays(), R, t, ta, tb)[0] == d


def test_distance_of_two_spheres_is_the_gap_of_their_inscribed_polyhedra():
    s = trimesh.creation.icosphere(subdivisions=4, radius=2.0)
    m = ContactMesh.from_trimesh(s)
    for gap in (0.001, 0.05, 1.0):
        t = np.array([4.0 + gap, 0.0, 0.0])
        d, _, _ = surface_distance(m.arrays(), m.arrays(), np.eye(3), t, -1, -1)
        # facets lie inside the sphere by at most r (1 - cos(edge angle / 2)): the gap can
        # only be larger than the spheres', by at most twice that
        sag = 2.0 * (1.0 - np.cos(0.5 * s.edges_unique_length.max() / 2.0))
        assert gap - 1e-12 <= d <= gap + 2 * sag
        assert d == pytest.approx(fcl_distance(m, m, np.eye(3), t), rel=1e-9)


def test_small_meshes_match_every_triangle_pair():
    a = ContactMesh.from_trimesh(trimesh.creation.box((2.0, 1.0, 0.5)))
    b = ContactMesh.from_trimesh(trimesh.creation.icosphere(subdivisions=1, radius=0.7))
    for seed in range(8):
        R = Rotation.random(random_state=100 + seed).as_matrix()
        t = np.random.default_rng(seed).normal(size=3) * 2.0
        d, _, _ = surface_distance(a.arrays(), b.arrays(), R, t, -1, -1)
        assert d == pytest.approx(brute_distance(a, b, R, t), rel=1e-12, abs=1e-14)


def test_crossing_surfaces_are_at_distance_zero(torus, ball):
    # the ball's centre on the tube's outer surface: the surfaces cross
    d, ta, tb = surface_distance(torus.arrays(), ball.arrays(), np.eye(3), np.array([8.0, 0.0, 0.0]), -1, -1)
    assert d == 0.0 and ta >= 0 and tb >= 0
    # the ball wholly inside the tube (centre on its centre circle): the surfaces are apart
    # by about the radii's difference, 2 - 1.5
    d, _, _ = surface_distance(torus.arrays(), ball.arrays(), np.eye(3), np.array([6.0, 0.0, 0.0]), -1, -1)
    assert 0.4 < d < 0.5 + 1e-9
    assert d == pytest.approx(fcl_distance(torus, ball, np.eye(3), np.array([6.0, 0.0, 0.0])), rel=1e-9)
    # an edge through a face's interior, no edge pair or corner at distance 0
    P = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    Q = np.array([[0.2, 0.2, -1.0], [0.2, 0.2, 1.0], [5.0, 5.0, 0.0]])
    assert triangle_distance(P, Q) == 0.0
    assert triangle_distance(P, Q + [0.0, 0.0, 1.5]) == pytest.approx(0.5)


def test_flat_triangles_are_their_edges():
    """A triangle with two coincident corners, or collinear ones, has no face: its distance is
    its edges' (the face terms would divide 0 by 0)."""
    Q = np.array([[0.5, 1.0, 0.0], [0.5, 2.0, 0.0], [0.6, 1.0, 1.0]])
    for P in (np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]),
              np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [1.0, 0.0, 0.0]])):
        assert triangle_distance(P, Q) == pytest.approx(1.0, rel=1e-12)     # (0.5, 0, 0) to (0.5, 1, 0)
        assert triangle_distance(Q, P) == pytest.approx(1.0, rel=1e-12)
    # a mesh carrying such a face: the distance is still every triangle pair's least
    box = trimesh.creation.box((1.0, 1.0, 1.0))
    a = ContactMesh(box.vertices, np.vstack([box.faces, [[0, 0, 1]]]))
    b = ContactMesh.from_trimesh(trimesh.creation.icosphere(subdivisions=1, radius=0.3))
    t = np.array([0.2, 0.1, 1.4])
    d, _, _ = surface_distance(a.arrays(), b.arrays(), np.eye(3), t, -1, -1)
    assert d == pytest.approx(brute_distance(a, b, np.eye(3), t), rel=1e-12)
