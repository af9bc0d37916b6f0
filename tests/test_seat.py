"""Seat of the PIP and DIP joints, checked statically with the contact code.

The geometry issue: "At the assembled extended pose the MP base facets sit on the PP
condyles with a small uniform clearance, and a compressive load along the long axis
finds a stable seat (the ridge in the groove resists sideways sliding)."

The distal bone (MP on PP, DP on MP) is placed at its assembly pose and pushed
proximally along -x of the proximal bone by the joint clearance plus a small
interference; then it is shifted sideways (z) or dorsally/palmarly (y), keeping the
compression. The contact force of a piece is K x along its normal (K = 1000 N/mm) on
the distal bone (mesh A of `penetration_pieces`).

Checked: one overlap piece per condyle (centroids on either side of the midline) also
under a 0.1 mm interference (the groove relief of params/geometry.yaml keeps the
median-ridge crest off the groove bottom, so the two condyle contacts never merge into
one piece whose centroid would lie in the groove); a net force that points distally
(resisting compression) and grows with the interference; a lateral force opposing a
+-0.1 mm sideways shift; a dorsal-palmar force opposing a dorsal-palmar shift without a
sideways kick. With the default P1->P2 normal the restoring lateral force is correct in
sign at the tested shifts but not a smooth function of the shift (the closest points of
the curved, thin overlap land on different facets); the "smooth" normal gives a
monotone restoring force over the whole scan, checked too.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml

from finger_sim.contact import penetration_pieces
from finger_sim.geometry import parametric as pm

REPO = Path(__file__).resolve().parents[1]
MESHES = REPO / "meshes"
K = 1000.0  # N/mm
JOINTS = {"pip": ("pp", "mp"), "dip": ("mp", "dp")}


@pytest.fixture(scope="module")
def bones():
    assert (MESHES / "assembly.yaml").exists(), f"{MESHES} lacks its assembly.yaml (the committed meshes)"
    asm = yaml.safe_load(open(MESHES / "assembly.yaml"))
    meshes = {b: trimesh.load(MESHES / f"{b}.stl") for b in ("pp", "mp", "dp")}
    pos = {b: np.asarray(asm["bodies"][b]["position"], float) for b in meshes}
    for b in meshes:
        assert asm["bodies"][b]["quaternion"] == [1.0, 0.0, 0.0, 0.0]
    params = pm.load_params()
    return meshes, pos, params


def _pose(p):
    T = np.eye(4)
    T[:3, 3] = p
    return T


def seat(bones, joint, push, dz=0.0, dy=0.0, normal="p1p2"):
    """Pieces and net force on the distal bone, pushed proximally by clearance + push."""
    meshes, pos, params = bones
    prox, dist = JOINTS[joint]
    c = params["clearance"][joint]
    Tp = _pose(pos[prox])
    Td = _pose(pos[dist] + np.array([-(c + push), dy, dz]))
    pieces = penetration_pieces(meshes[dist], Td, meshes[prox], Tp, normal=normal)
    F = np.zeros(3)
    for p in pieces:
        F += K * p.depth * p.normal
    return pieces, F


@pytest.mark.parametrize("joint", ["pip", "dip"])
def test_clearance_at_assembly(bones, joint):
    """Extended pose: no contact; 0.01 mm short of the clearance still none."""
    c = bones[2]["clearance"][joint]
    assert seat(bones, joint, -c)[0] == []
    assert seat(bones, joint, -0.01)[0] == []


@pytest.mark.parametrize("joint", ["pip", "dip"])
def test_compression_seats_on_both_condyles(bones, joint):
    fx = []
    for push in (0.03, 0.05, 0.1):
        pieces, F = seat(bones, joint, push)
        z = sorted(p.centroid[2] for p in pieces)
        assert len(pieces) == 2, (joint, push, z)
        assert z[0] < -0.5 and z[1] > 0.5, (joint, push, z)      # one piece per condyle
        for p in pieces:
            assert p.normal[0] > 0.8, (joint, push, p.normal)   # each pushes the distal bone distally
        assert F[0] > 0.0                                          # resists the compression
        assert abs(F[1]) < 0.05 * F[0] and abs(F[2]) < 0.05 * F[0], (joint, push, F)
        # the two condyles share the load about equally
        f = [K * p.depth for p in pieces]
        assert min(f) > 0.7 * max(f), (joint, push, f)
        fx.append(F[0])
    assert fx[0] < fx[1] < fx[2], fx                               # stiffer as it is pressed in


@pytest.mark.parametrize("normal", ["p1p2", "smooth"])
@pytest.mark.parametrize("push", [0.03, 0.05])
@pytest.mark.parametrize("joint", ["pip", "dip"])
def test_sideways_shift_is_restored(bones, joint, push, normal):
    """The ridge in the groove: a +-0.1 mm shift along z is pushed back."""
    for dz in (+0.1, -0.1):
        pieces, F = seat(bones, joint, push, dz=dz, normal=normal)
        z = [p.centroid[2] for p in pieces]
        assert min(z) < 0.0 < max(z), (joint, dz, z)
        assert F[0] > 0.0
        restoring = -np.sign(dz) * F[2]
        if normal == "smooth":
            assert restoring > 0.2 * F[0], (joint, push, dz, F)
        else:
            assert restoring > 2.0, (joint, push, dz, F)


@pytest.mark.parametrize("normal", ["p1p2", "smooth"])
@pytest.mark.parametrize("push", [0.03, 0.05])
@pytest.mark.parametrize("joint", ["pip", "dip"])
def test_dorsal_palmar_shift_is_resisted(bones, joint, push, normal):
    for dy in (0.05, -0.05, 0.1, -0.1):
        pieces, F = seat(bones, joint, push, dy=dy, normal=normal)
        z = [p.centroid[2] for p in pieces]
        assert min(z) < -0.5 and max(z) > 0.5, (joint, dy, z)    # still seated on both condyles
        assert F[0] > 0.0
        assert -np.sign(dy) * F[1] > 0.1 * F[0], (joint, push, dy, F)   # pushed back
        # no sideways kick. With P1 -> P2 one condyle's closest points can land on facets
        # 0.03 mm apart sideways across an x = 0.08 mm overlap (DIP, push 0.05, dy -0.1:
        # that piece's normal leans 0.44 sideways, the net 27 %): the law as written on a
        # faceted mesh; the smooth normal is held to 10 %
        kick = 0.1 if normal == "smooth" else 0.3
        assert abs(F[2]) < kick * np.linalg.norm(F), (joint, push, dy, F)


@pytest.mark.parametrize("joint", ["pip", "dip"])
def test_lateral_restoring_force_smooth_normal_scan(bones, joint):
    """With smooth normals the lateral force is restoring and monotone over +-0.15 mm."""
    dzs = np.round(np.arange(-0.15, 0.1501, 0.025), 4)
    fz = []
    for dz in dzs:
        pieces, F = seat(bones, joint, 0.04, dz=dz, normal="smooth")
        assert len(pieces) >= 2
        fz.append(F[2])
    fz = np.asarray(fz)
    nz = dzs != 0
    assert np.all(fz[nz] * dzs[nz] < 0), dict(zip(dzs, fz.round(1)))
    assert np.all(np.diff(fz) < 0), dict(zip(dzs, fz.round(1)))
    # lateral stiffness about 300-600 N/mm (about 40-60 N at 0.1 mm)
    k = -np.polyfit(dzs, fz, 1)[0]
    assert 300.0 < k < 600.0, k


@pytest.mark.parametrize("joint", ["pip", "dip"])
def test_ridge_crest_clearance(bones, joint):
    """The relieved crest of the median ridge keeps more than the facet clearance from the
    groove bottom (why the two condyle contacts stay separate pieces)."""
    meshes, pos, params = bones
    prox, dist = JOINTS[joint]
    c = params["clearance"][joint]
    depth = params["groove_relief"][joint]["depth"]
    head = meshes[prox].copy()
    head.apply_translation(pos[prox] - pos[dist])           # distal bone frame
    v = meshes[dist].vertices
    hp = dict(params[prox]["head"], axis_x=0.0)
    zs, rho = pm._notch_profile(hp, c)
    z0 = zs[np.argmin(rho)]                                  # bottom of the (dilated) notch
    r = np.hypot(v[:, 0], v[:, 1])
    crest = v[(np.abs(v[:, 2] - z0) < 0.03) & (r < hp["condyle_radius_radial"] + 1.0) & (v[:, 0] > 0.0)]
    assert len(crest) > 10
    _, d, _ = trimesh.proximity.closest_point(head, crest)
    # without the relief the crest came as close as the facets (0.144 / 0.116 mm)
    assert d.min() > c + 0.5 * depth, (d.min(), c, depth)
