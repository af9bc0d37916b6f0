"""Articular contact: overlap volume of two meshes and the ADAMS-style force law."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .geometry import ContactMesh, geometry_key
from .volume import (MAX_PIECES, NORMAL_P1P2, NORMAL_SMOOTH, PIECE_COLS, STATUS_OK, new_leaf_cache,
                     overlap_pieces)

DEFAULT_GRID = 0  # 0: exact polyhedral overlap; N > 0: an N x N column grid per piece (older, approximate)


@dataclass
class Penetration:
    """One connected overlap piece, world frame, mm."""
    volume: float          # mm^3
    centroid: np.ndarray   # (3,)
    p1: np.ndarray         # (3,) closest point on mesh A's surface to the centroid
    p2: np.ndarray         # (3,) closest point on mesh B's surface
    normal: np.ndarray     # (3,) unit, P1 -> P2: pushes A out of B
    depth: float           # x = |P1 P2|, mm
    area: float            # footprint area of the piece, mm^2


_MESH_CACHE: dict = {}


def _as_contact_mesh(mesh, name):
    """ContactMesh of a trimesh, built once per distinct geometry (keyed by its bytes)."""
    if isinstance(mesh, ContactMesh):
        return mesh
    v = np.ascontiguousarray(mesh.vertices, float)
    f = np.ascontiguousarray(mesh.faces, np.int64)
    key = geometry_key(v, f)
    cm = _MESH_CACHE.get(key)
    if cm is None:
        if len(_MESH_CACHE) > 32:
            _MESH_CACHE.clear()
        cm = _MESH_CACHE[key] = ContactMesh(v, f, name=name)
    return cm


def penetration_pieces(mesh_a, pose_a, mesh_b, pose_b, grid_n: int = DEFAULT_GRID, normal: str = "p1p2"):
    """All overlap pieces of two closed meshes (trimesh or ContactMesh) at 4x4 poses (mm)."""
    a = _as_contact_mesh(mesh_a, "mesh_a")
    b = _as_contact_mesh(mesh_b, "mesh_b")
    if b is a:      # one geometry on both sides: the kernel needs two working memories
        b = ContactMesh(a.vert, a.face, name="mesh_b")
    pa = np.asarray(pose_a, float)
    pb = np.asarray(pose_b, float)
    Ra, ta = pa[:3, :3], pa[:3, 3]
    Rb, tb = pb[:3, :3], pb[:3, 3]
    R = np.ascontiguousarray(Ra.T @ Rb)
    t = np.ascontiguousarray(Ra.T @ (tb - ta))
    out = np.zeros((MAX_PIECES, PIECE_COLS))
    mode = NORMAL_SMOOTH if normal == "smooth" else NORMAL_P1P2
    n, status = overlap_pieces(a.arrays(), b.arrays(), R, t, grid_n, out, np.zeros(8, np.int64), mode,
                               *new_leaf_cache())
    if status != STATUS_OK:
        import warnings
        warnings.warn(f"contact between {a.name} and {b.name}: status {status} (incomplete result)")
    pieces = []
    for row in out[:n]:
        w = lambda v: Ra @ v + ta
        pieces.append(Penetration(float(row[0]), w(row[1:4]), w(row[4:7]), w(row[7:10]),
                                  Ra @ row[10:13], float(row[13]), float(row[14])))
    return pieces


def penetration(mesh_a, pose_a, mesh_b, pose_b, grid_n: int = DEFAULT_GRID):
    """Total overlap of two meshes: (volume mm^3, centroid, p1, p2, depth mm).

    With several pieces, volume is their sum, centroid the volume-weighted mean and
    p1, p2, depth those of the largest piece (use `penetration_pieces` for all of them).
    Returns (0.0, None, None, None, 0.0) when the meshes do not overlap.
    """
    pieces = penetration_pieces(mesh_a, pose_a, mesh_b, pose_b, grid_n)
    if not pieces:
        return 0.0, None, None, None, 0.0
    vol = sum(p.volume for p in pieces)
    cen = sum(p.volume * p.centroid for p in pieces) / vol
    big = max(pieces, key=lambda p: p.volume)
    return vol, cen, big.p1, big.p2, big.depth
