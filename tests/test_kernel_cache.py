"""The kernels' numba cache is keyed by the package's source (finger_sim.kernel_cache), and the
meshes' trees are kept beside it (contact.geometry.mesh_tree)."""
from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import finger_sim
from finger_sim import kernel_cache

ROOT = Path(__file__).resolve().parents[1]


def test_digest_follows_every_source_file(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "a.py").write_text("x = 1\n")
    (tmp_path / "sub" / "b.py").write_text("y = 2\n")
    d0 = kernel_cache.source_digest(tmp_path)
    assert kernel_cache.source_digest(tmp_path) == d0 and len(d0) == 16
    (tmp_path / "sub" / "b.py").write_text("y = 3\n")
    d1 = kernel_cache.source_digest(tmp_path)
    (tmp_path / "sub" / "b.py").rename(tmp_path / "sub" / "c.py")      # same bytes, other module
    d2 = kernel_cache.source_digest(tmp_path)
    (tmp_path / "notes.txt").write_text("not source")
    assert len({d0, d1, d2}) == 3 and kernel_cache.source_digest(tmp_path) == d2


def test_package_kernels_cache_under_the_digest_directory():
    import finger_sim.contact.volume as V
    import finger_sim.dynamics as D
    d = finger_sim.KERNEL_CACHE_DIR
    assert d.name.endswith(kernel_cache.source_digest())
    for f in (V.overlap_with_derivatives, D.pair_contact):
        assert Path(f._cache._cache_path).is_relative_to(d)


def test_prune_keeps_the_most_recent_old_directories(tmp_path):
    dirs = []
    for k in range(5):
        p = tmp_path / f"numba-{k:016x}"
        p.mkdir()
        os.utime(p, (1000 + k, 1000 + k))
        dirs.append(p)
    other = tmp_path / "numba-not-a-digest"
    other.mkdir()
    kernel_cache._prune(dirs[0])
    kept = sorted(p.name for p in tmp_path.iterdir())
    assert kept == sorted([dirs[0].name, dirs[4].name, dirs[3].name, other.name])


def _run(pkg_parent, env):
    r = subprocess.run([sys.executable, "-c", "import pkg.a; print(pkg.a.f())"], cwd=pkg_parent, env=env,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return int(r.stdout.split()[-1])


def test_editing_a_called_module_recompiles_the_caller(tmp_path):
    """numba keys a cache on the function's own file: a.f, cached with b.g compiled into it,
    keeps returning the old g after b.py is edited. Keyed by the source digest, it returns
    the new one."""
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text(textwrap.dedent("""
        from pathlib import Path
        from finger_sim.kernel_cache import use_source_keyed_cache
        use_source_keyed_cache(Path(__file__).parent)
        """))
    (pkg / "a.py").write_text(textwrap.dedent("""
        from numba import njit
        from .b import g

        @njit(cache=True)
        def f():
            return g() + 10
        """))
    (pkg / "b.py").write_text("from numba import njit\n\n\n@njit(cache=True)\ndef g():\n    return 1\n")
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    env.pop("NUMBA_CACHE_DIR", None)
    assert _run(tmp_path, env) == 11
    assert any((pkg / "__pycache__").glob("numba-*/**/*.nbc"))     # it was cached there
    time.sleep(0.01)
    (pkg / "b.py").write_text("from numba import njit\n\n\n@njit(cache=True)\ndef g():\n    return 2\n")
    assert _run(tmp_path, env) == 12


def test_mesh_trees_are_kept_per_geometry_and_built_again_when_damaged(monkeypatch):
    """A mesh's OBB tree is written to the kernel-cache folder under its geometry digest and
    read back as the same arrays a build gives (read, not built: a build would fail here);
    a damaged file is built again and rewritten."""
    import trimesh
    from finger_sim.contact import geometry as G
    mesh = trimesh.creation.icosphere(subdivisions=2, radius=3.21)     # a geometry of this test's own
    vert = np.ascontiguousarray(mesh.vertices, np.float64)
    face = np.ascontiguousarray(mesh.faces, np.int64)
    key = G.geometry_key(vert, face)
    path = finger_sim.KERNEL_CACHE_DIR / "mesh_trees" / f"{key.hex()}.npz"
    path.unlink(missing_ok=True)
    ref = G.mesh_tree(vert, face)                # no key: built, nothing kept
    assert not path.exists()

    def same(tree):
        assert len(tree) == len(ref)
        for a, b in zip(tree, ref):
            assert a.dtype == b.dtype
            np.testing.assert_array_equal(a, b)

    try:
        same(G.mesh_tree(vert, face, key))       # built and kept
        assert path.exists()
        with monkeypatch.context() as mp:
            mp.setattr(G, "build_bvh", lambda *a: pytest.fail("the kept tree was built again"))
            same(G.mesh_tree(vert, face, key))
        path.write_bytes(b"not an npz file")
        same(G.mesh_tree(vert, face, key))       # damaged: built again ...
        with monkeypatch.context() as mp:        # ... and rewritten whole
            mp.setattr(G, "build_bvh", lambda *a: pytest.fail("the rewritten tree was built again"))
            same(G.mesh_tree(vert, face, key))
        other = np.ascontiguousarray(face[:-4])  # a file that does not fit the mesh is not used
        np.savez(path, **dict(zip(G.TREE_FIELDS, G.mesh_tree(vert, other))))
        same(G.mesh_tree(vert, face, key))
    finally:
        path.unlink(missing_ok=True)
