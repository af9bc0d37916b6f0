"""Where numba caches the compiled kernels: a directory named by a digest of the package's
source, so an edit to any module recompiles every kernel that may depend on it.

numba keys a function's cache on its own file only. A kernel compiled with another module's
function inside it (dynamics calling the contact kernel of contact/volume.py, a force law
of forces/) keeps that function's old code after the other file is edited, and which
version runs then depends on which cache a process happened to load first. Named by the
digest, a changed package gets a new, empty directory instead.

The directory is `finger_sim/__pycache__/numba-<digest>` (or, if the package directory is
not writable, `~/.cache/finger_sim/numba-<digest>`; under `$NUMBA_CACHE_DIR` when that is
set). The two most recent other such directories are kept, older ones removed.
"""
from __future__ import annotations

import hashlib
import os
import re
import shutil
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent
KEEP_OLD = 2            # earlier digests' directories kept (switching between two branches)
_NAME = re.compile(r"numba-[0-9a-f]{16}$")


def source_digest(root: Path = PACKAGE) -> str:
    """16 hex digits of SHA-256 over every .py file of the package (path and bytes)."""
    h = hashlib.sha256()
    for p in sorted(root.rglob("*.py")):
        h.update(p.relative_to(root).as_posix().encode())
        h.update(b"\0")
        h.update(p.read_bytes())
        h.update(b"\0")
    return h.hexdigest()[:16]


def cache_dir(digest: str, root: Path = PACKAGE) -> Path:
    """The directory for this source digest of the package at root (module docstring)."""
    user = os.environ.get("NUMBA_CACHE_DIR")
    if user:
        return Path(user) / f"{root.name}-{digest}"
    base = root / "__pycache__"
    try:
        base.mkdir(exist_ok=True)
        if os.access(base, os.W_OK):
            return base / f"numba-{digest}"
    except OSError:
        pass
    return Path.home() / ".cache" / root.name / f"numba-{digest}"


def _prune(current: Path) -> None:
    """Remove all but the KEEP_OLD most recently used sibling digest directories."""
    try:
        old = [p for p in current.parent.iterdir() if p != current and p.is_dir() and _NAME.match(p.name)]
    except OSError:
        return
    old.sort(key=lambda p: p.stat().st_mtime, reverse=True)
    for p in old[KEEP_OLD:]:
        shutil.rmtree(p, ignore_errors=True)


def use_source_keyed_cache(root: Path = PACKAGE) -> Path:
    """Point numba's cache at the directory of the source of the package at root. Must run
    before any module with cached kernels is imported: numba fixes a function's cache
    location when it is decorated. Returns the directory."""
    import numba
    root = Path(root)
    d = cache_dir(source_digest(root), root)
    d.mkdir(parents=True, exist_ok=True)
    os.utime(d)                       # most recently used, for _prune
    numba.config.CACHE_DIR = str(d)
    if not os.environ.get("NUMBA_CACHE_DIR"):
        _prune(d)
    return d
