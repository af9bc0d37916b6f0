"""Contact meshes: the per-body arrays the contact kernels read (vertices, faces,
normals, AABB tree, adjacency), built once at compile time in the body frame.

A `ContactMesh`'s arrays are never written after construction (only its scratch is); `arrays()` returns the tuple the
numba kernels take (see `MESH_FIELDS` for its order and shapes).
"""
from __future__ import annotations

import hashlib
import os
import threading
import types

import numpy as np
from numba import njit

from ..packing import pack_arrays

LEAF_SIZE = 4  # triangles per BVH leaf: small leaves keep the contact cost near the patch size

# Order and shapes of the tuple handed to numba kernels.
MESH_FIELDS = (
    "vert",       # (nv, 3) float64  vertex positions, body frame (mm)
    "face",       # (nf, 3) int64    vertex indices, counter-clockwise seen from outside
    "face_n",     # (nf, 3) float64  unit outward normals
    "vert_n",     # (nv, 3) float64  unit outward vertex normals (angle-free area weighting)
    "node_c",     # (nn, 3) float64  OBB centres
    "node_ax",    # (nn, 3, 3) float64  OBB axes as rows (unit, orthogonal)
    "node_h",     # (nn, 3) float64  OBB half extents along those axes
    "node_left",  # (nn,)   int64    left child, -1 for a leaf
    "node_right", # (nn,)   int64    right child, -1 for a leaf
    "node_start", # (nn,)   int64    first entry of the leaf in `tri_order`
    "node_count", # (nn,)   int64    number of triangles in the leaf (0 for inner nodes)
    "tri_order",  # (nf,)   int64    triangle indices grouped by leaf
    "vv_adr",     # (nv+1,) int64    CSR offsets of vertex -> neighbour vertices
    "vv_idx",     # (nvv,)  int64    neighbour vertex indices
    "vt_adr",     # (nv+1,) int64    CSR offsets of vertex -> incident triangles
    "vt_idx",     # (nvt,)  int64    incident triangle indices
    "tri_r",      # (nf,)   float64  reach of each triangle from its first corner (mm): a
                  #                  bound that lets the closest-point search skip triangles
    "scratch",    # tuple in SCRATCH_FIELDS order: the contact kernel's working memory
)

# Working memory of `volume.overlap_pieces`, allocated once per mesh: allocating it per
# call (mmap, page faults) cost more than the overlap itself. Between calls the state,
# flag and `last` arrays hold their resting values (0, 0, -1); the stamp arrays are valid
# where they equal the mesh's current generation `gen[0]`, which each call advances.
# The kernels are not re-entrant (no nogil, and one process per sweep worker).
SCRATCH_FIELDS = (
    "gen",        # (1,)    int64    generation counter of the stamps
    "state",      # (nv,)   int8     vertex inside (1) / outside (2) the other solid, 0 at rest
    "idx",        # (nv,)   int64    item number of an inside vertex
    "ins",        # (nv,)   int64    flood queue: the inside vertices
    "vstamp",     # (nv,)   int64    generation of `vx`
    "vx",         # (nv, 3) float64  vertices in the other mesh's frame (as mesh B)
    "fstamp",     # (nf,)   int64    generation of `fbox`, `fn` (by tri_order slot)
    "fbox",       # (nf, 6) float64  triangle AABB in A's frame
    "fn",         # (nf, 3) float64  face normal in A's frame (as mesh B)
    "last",       # (nf,)   int64    last local-triangle key stored, -1 at rest
    "flag",       # (nf,)   int8     triangle is in a crossing pair, 0 at rest
    "nstamp",     # (nn,)   int64    generation of `nc`, `nax`
    "nc",         # (nn, 3) float64  OBB centres in A's frame (as mesh B)
    "nax",        # (nn, 3, 3) float64  OBB axes in A's frame (as mesh B)
    "pair_a",     # (cap,)  int64    crossing triangle pairs (A, B); cap = 8 nf + 64; the
    "pair_b",     # (cap,)  int64    mesh of a pair with more faces lends these buffers
    "xpt",        # (cap, 3) float64 crossing points, A frame
    "xpt_pair",   # (cap,)  int64    pair of each crossing point
    "cr_key",     # (cap,)  int64    edge crossings: edge key
    "cr_s",       # (cap,)  float64  position along lo -> hi
    "cr_exit",    # (cap,)  int8     1 if lo -> hi leaves the other solid there
    "cr_pair",    # (cap,)  int64    pair that found it
    "cr_other",   # (cap,)  int64    the crossed triangle (other mesh)
)


def new_scratch(nv: int, nf: int, nn: int) -> tuple:
    """The scratch arrays' initial contents in SCRATCH_FIELDS order, as read-only broadcasts
    (no memory: pack_arrays writes them into the mesh's buffers)."""
    cap = 8 * nf + 64

    def z(shape, dtype=np.float64, value=0):
        return np.broadcast_to(np.asarray(value, dtype), shape)
    i8, i64 = np.int8, np.int64
    return (z(1, i64), z(nv, i8), z(nv, i64), z(nv, i64), z(nv, i64), z((nv, 3)), z(nf, i64), z((nf, 6)),
            z((nf, 3)), z(nf, i64, -1), z(nf, i8), z(nn, i64), z((nn, 3)), z((nn, 3, 3)), z(cap, i64),
            z(cap, i64), z((cap, 3)), z(cap, i64), z(cap, i64), z(cap), z(cap, i8), z(cap, i64), z(cap, i64))


# Packed form of a mesh for the kernel called from Python once per contact pair and force
# evaluation (law.pair_contact): numba unboxes each array argument on every call, and a mesh
# is 40 arrays (17 + its scratch): an empty kernel taking two meshes' tuples cost ~17 us a
# call, one taking them packed ~4 us. Packed, a mesh is 6 arrays (packing.pack_arrays: its
# fields back to back in one buffer per dtype, the fields views of them, so the tuple form
# `arrays()` and the packed form are the same memory); unpack_mesh rebuilds the tuple inside
# numba.


@njit(cache=True, inline="always")
def _vec(buf, lay, k):
    return buf[lay[k, 0]:lay[k, 0] + lay[k, 1]]


@njit(cache=True, inline="always")
def _rows(buf, lay, k, m):
    return buf[lay[k, 0]:lay[k, 0] + lay[k, 1] * m].reshape((lay[k, 1], m))


@njit(cache=True, inline="always")
def _frames(buf, lay, k):
    return buf[lay[k, 0]:lay[k, 0] + lay[k, 1] * 9].reshape((lay[k, 1], 3, 3))


@njit(cache=True)
def unpack_mesh(fs, js, fw, jw, bw, lay):
    """The tuple `ContactMesh.arrays()` (MESH_FIELDS, scratch in SCRATCH_FIELDS order) from
    the packed form `ContactMesh.packed`: float64 / int64 buffers of the fixed arrays, float64
    / int64 / int8 buffers of the scratch, layout rows in that order (tests check the two
    forms are the same memory)."""
    scratch = (_vec(jw, lay, 17), _vec(bw, lay, 18), _vec(jw, lay, 19), _vec(jw, lay, 20),
               _vec(jw, lay, 21), _rows(fw, lay, 22, 3), _vec(jw, lay, 23), _rows(fw, lay, 24, 6),
               _rows(fw, lay, 25, 3), _vec(jw, lay, 26), _vec(bw, lay, 27), _vec(jw, lay, 28),
               _rows(fw, lay, 29, 3), _frames(fw, lay, 30), _vec(jw, lay, 31), _vec(jw, lay, 32),
               _rows(fw, lay, 33, 3), _vec(jw, lay, 34), _vec(jw, lay, 35), _vec(fw, lay, 36),
               _vec(bw, lay, 37), _vec(jw, lay, 38), _vec(jw, lay, 39))
    return (_rows(fs, lay, 0, 3), _rows(js, lay, 1, 3), _rows(fs, lay, 2, 3), _rows(fs, lay, 3, 3),
            _rows(fs, lay, 4, 3), _frames(fs, lay, 5), _rows(fs, lay, 6, 3), _vec(js, lay, 7),
            _vec(js, lay, 8), _vec(js, lay, 9), _vec(js, lay, 10), _vec(js, lay, 11), _vec(js, lay, 12),
            _vec(js, lay, 13), _vec(js, lay, 14), _vec(js, lay, 15), _vec(fs, lay, 16), scratch)


def _csr(rows: np.ndarray, cols: np.ndarray, n: int):
    order = np.lexsort((cols, rows))
    rows, cols = rows[order], cols[order]
    keep = np.ones(len(rows), bool)
    keep[1:] = (rows[1:] != rows[:-1]) | (cols[1:] != cols[:-1])
    rows, cols = rows[keep], cols[keep]
    adr = np.zeros(n + 1, np.int64)
    np.add.at(adr, rows + 1, 1)
    return np.cumsum(adr), cols.astype(np.int64)


def build_bvh(vert: np.ndarray, face: np.ndarray):
    """Median-split AABB tree over triangles. Returns node arrays and tri_order."""
    tri = vert[face]                       # (nf, 3, 3)
    tmin, tmax = tri.min(axis=1), tri.max(axis=1)
    cen = tri.mean(axis=1)
    nf = len(face)
    order = np.arange(nf, dtype=np.int64)
    nmin, nmax, left, right, start, count = [], [], [], [], [], []
    stack = [(0, nf, -1, 0)]  # (lo, hi, parent, is_right)
    while stack:
        lo, hi, parent, is_right = stack.pop()
        idx = order[lo:hi]
        node = len(nmin)
        nmin.append(tmin[idx].min(axis=0))
        nmax.append(tmax[idx].max(axis=0))
        left.append(-1)
        right.append(-1)
        start.append(lo)
        count.append(0)
        if parent >= 0:
            (right if is_right else left)[parent] = node
        if hi - lo <= LEAF_SIZE:
            count[node] = hi - lo
            continue
        c = cen[idx]
        axis = int(np.argmax(c.max(axis=0) - c.min(axis=0)))
        srt = idx[np.argsort(c[:, axis], kind="stable")]
        order[lo:hi] = srt
        mid = (lo + hi) // 2
        stack.append((mid, hi, node, 1))
        stack.append((lo, mid, node, 0))
    return (np.array(nmin), np.array(nmax), np.array(left, np.int64), np.array(right, np.int64),
            np.array(start, np.int64), np.array(count, np.int64), order)


@njit(cache=True)
def _node_boxes(vert, face, order, lo, hi):
    """OBB (centre, axes as rows, half extents) of each node's vertices: principal axes of
    their covariance, largest spread first, right-handed."""
    nn = lo.shape[0]
    c = np.zeros((nn, 3))
    ax = np.zeros((nn, 3, 3))
    h = np.zeros((nn, 3))
    stamp = np.full(vert.shape[0], -1, np.int64)
    idx = np.empty(vert.shape[0], np.int64)
    for i in range(nn):
        m = 0
        for k in range(lo[i], hi[i]):
            for e in range(3):
                v = face[order[k], e]
                if stamp[v] != i:
                    stamp[v] = i
                    idx[m] = v
                    m += 1
        mu = np.zeros(3)
        for k in range(m):
            mu += vert[idx[k]]
        mu /= m
        cov = np.eye(3)
        if m > 1:
            cov[:, :] = 0.0
            for k in range(m):
                d = vert[idx[k]] - mu
                for r in range(3):
                    for s in range(3):
                        cov[r, s] += d[r] * d[s]
            cov /= m - 1
        _, vecs = np.linalg.eigh(cov)
        axes = np.empty((3, 3))
        for r in range(3):
            axes[r] = vecs[:, 2 - r]
        if np.linalg.det(axes) < 0:
            axes[2] *= -1.0
        pmin = np.full(3, np.inf)
        pmax = np.full(3, -np.inf)
        for k in range(m):
            d = vert[idx[k]] - mu
            for r in range(3):
                pr = d[0] * axes[r, 0] + d[1] * axes[r, 1] + d[2] * axes[r, 2]
                pmin[r] = min(pmin[r], pr)
                pmax[r] = max(pmax[r], pr)
        mid = 0.5 * (pmin + pmax)
        for r in range(3):
            c[i, r] = mu[r] + mid[0] * axes[0, r] + mid[1] * axes[1, r] + mid[2] * axes[2, r]
            h[i, r] = 0.5 * (pmax[r] - pmin[r]) + 1e-9
        ax[i] = axes
    return c, ax, h


def node_obbs(vert, face, order, start, count, left, right):
    """Oriented boxes per node (principal axes of the node's vertices).

    Why OBBs: facing articular surfaces are nearly conforming, so axis-aligned boxes of
    neighbouring patches overlap across the whole joint; boxes aligned with the surface
    are thin and separate as soon as the surfaces do.
    """
    # leaf ranges: an inner node covers the span of its leaves in `order`
    lo = start.copy()
    hi = start + count
    for i in range(len(start) - 1, -1, -1):  # children come after parents in the build order
        if count[i] == 0:
            lo[i] = min(lo[left[i]], lo[right[i]])
            hi[i] = max(hi[left[i]], hi[right[i]])
    return _node_boxes(np.ascontiguousarray(vert, np.float64), np.ascontiguousarray(face, np.int64),
                       np.ascontiguousarray(order, np.int64), lo, hi)


_STATIC: dict = {}     # geometry_key -> ContactMesh._static(...)

TREE_FIELDS = ("node_left", "node_right", "node_start", "node_count", "tri_order", "node_c", "node_ax", "node_h")


def mesh_tree(vert, face, key=None) -> tuple:
    """A mesh's OBB tree, TREE_FIELDS in order: built once per geometry (build_bvh,
    node_obbs: ~0.1 s a bone in Python, half a second of every finger run's start) and kept
    as KERNEL_CACHE_DIR/mesh_trees/<geometry_key>.npz. That folder is named by the package's
    source, so a change to the tree build makes a new one. A file that cannot be read or does
    not fit the mesh is built again; one that cannot be written is skipped."""
    path = None
    if key is not None:
        from .. import KERNEL_CACHE_DIR
        path = KERNEL_CACHE_DIR / "mesh_trees" / f"{key.hex()}.npz"
        try:
            with np.load(path) as z:
                tree = tuple(np.ascontiguousarray(z[f]) for f in TREE_FIELDS)
            nn = tree[0].shape[0]
            if (tree[4].shape == (len(face),) and all(a.shape[0] == nn for a in tree[:4] + tree[5:])
                    and tree[6].shape[1:] == (3, 3)):
                return tree
        except Exception:       # none yet, or a damaged or foreign file: build it
            pass
    _, _, left, right, start, count, order = build_bvh(vert, face)
    c, ax, h = node_obbs(vert, face, order, start, count, left, right)
    tree = (left, right, start, count, order, c, ax, h)
    if path is not None:
        try:
            path.parent.mkdir(exist_ok=True)
            tmp = path.with_name(f"{path.stem}.{os.getpid()}-{threading.get_ident()}.tmp.npz")
            np.savez(tmp, **dict(zip(TREE_FIELDS, tree)))
            os.replace(tmp, path)           # whole or not at all, whoever else writes it
        except OSError:
            pass
    return tree


def geometry_key(vert: np.ndarray, face: np.ndarray) -> bytes:
    """Digest of a mesh's shapes and bytes: equal for equal geometry."""
    return hashlib.sha1(repr((vert.shape, face.shape)).encode() + vert.tobytes() + face.tobytes()).digest()


class ContactMesh:
    """A closed triangle mesh in its body frame with the structures contact needs. Meshes
    of the same geometry share their arrays (never written after construction); each has
    its own scratch."""

    def __init__(self, vertices, faces, name: str = "mesh"):
        vert = np.ascontiguousarray(vertices, dtype=np.float64)
        face = np.ascontiguousarray(faces, dtype=np.int64)
        if vert.ndim != 2 or vert.shape[1] != 3 or face.ndim != 2 or face.shape[1] != 3:
            raise ValueError(f"{name}: vertices must be (n,3) and faces (m,3)")
        self.name = name
        key = geometry_key(vert, face)
        static = _STATIC.get(key)
        if static is None:
            static = self._static(vert, face, name, key)
            if len(_STATIC) >= 64:
                _STATIC.clear()
            _STATIC[key] = static
        self.__dict__.update(static)
        # working memory is per instance: two models built from one mesh must not share it
        self.scratch, (fw, jw, bw), lay = pack_arrays(new_scratch(len(self.vert), len(self.face), len(self.node_c)))
        # the packed form (unpack_mesh): fixed buffers, scratch buffers, both layouts
        self.packed = (self.pack_f, self.pack_i, fw, jw, bw, np.concatenate([self.pack_layout, lay]))

    @staticmethod
    def _static(vert, face, name, key=None):
        """The read-only arrays of a mesh (normals, tree, adjacency), shared by every
        ContactMesh of the same geometry: a recompile of the same model (each held settle of
        estimate-ligaments, each variant of a protocol) then skips the tree builds."""
        # copies: the caller's arrays (a trimesh's own) stay theirs
        m = types.SimpleNamespace(vert=vert.copy(), face=face.copy())
        vert, face = m.vert, m.face
        e1 = vert[face[:, 1]] - vert[face[:, 0]]
        e2 = vert[face[:, 2]] - vert[face[:, 0]]
        n = np.cross(e1, e2)
        area2 = np.linalg.norm(n, axis=1)
        m.face_n = n / np.where(area2 > 0, area2, 1.0)[:, None]
        vn = np.zeros_like(vert)
        for k in range(3):
            np.add.at(vn, face[:, k], n)   # n = 2 * area * normal: area weighting
        m.vert_n = vn / np.maximum(np.linalg.norm(vn, axis=1), 1e-300)[:, None]
        m.volume = float(np.einsum("ij,ij->i", vert[face[:, 0]], n).sum() / 6.0)
        if m.volume <= 0:
            raise ValueError(f"{name}: mesh has non-positive volume {m.volume:.3g} mm^3 "
                             "(inward normals or not closed)")
        tree = mesh_tree(vert, face, key)
        for f, a in zip(TREE_FIELDS, tree):
            setattr(m, f, a)
        nv = len(vert)
        a, b, c = face[:, 0], face[:, 1], face[:, 2]
        rows = np.concatenate([a, b, b, c, c, a])
        cols = np.concatenate([b, a, c, b, a, c])
        m.vv_adr, m.vv_idx = _csr(rows, cols, nv)
        tid = np.arange(len(face), dtype=np.int64)
        m.vt_adr, m.vt_idx = _csr(face.ravel(), np.repeat(tid, 3), nv)
        m.tri_r = np.maximum(np.linalg.norm(e1, axis=1), np.linalg.norm(e2, axis=1))
        fixed = [np.ascontiguousarray(getattr(m, f)) for f in MESH_FIELDS[:-1]]
        views, (m.pack_f, m.pack_i, _), m.pack_layout = pack_arrays(fixed)
        for f, v in zip(MESH_FIELDS[:-1], views):
            setattr(m, f, v)
        # not flagged read-only: numba would type (and compile) every kernel anew for it
        return vars(m)

    @classmethod
    def from_trimesh(cls, mesh, name: str = "mesh") -> "ContactMesh":
        return cls(mesh.vertices, mesh.faces, name=name)

    @property
    def n_faces(self) -> int:
        return len(self.face)

    def arrays(self) -> tuple:
        return tuple(getattr(self, f) for f in MESH_FIELDS)


def fcl_bvh(vertices, faces):
    """python-fcl BVHModel of a triangle mesh (the yardstick: collide, distance)."""
    import fcl
    bvh = fcl.BVHModel()
    bvh.beginModel(len(vertices), len(faces))
    bvh.addSubModel(vertices, faces)
    bvh.endModel()
    return bvh
