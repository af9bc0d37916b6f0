"""Arrays stored back to back in one buffer per dtype, the arrays being views of them.

numba unboxes every array argument of a call from Python separately (~0.2 us apiece), so a
kernel called per force evaluation takes a few buffers and a layout rather than tens of
arrays (contact.geometry.unpack_mesh rebuilds a mesh's arrays inside numba); and a group of
arrays packed together copies as one block per buffer (dynamics.Evaluation.copy_from).
"""
from __future__ import annotations

import numpy as np

PACK_DTYPES = (np.dtype(np.float64), np.dtype(np.int64), np.dtype(np.int8))


def pack_arrays(arrays) -> tuple:
    """(views, buffers, layout): `arrays` (or broadcasts of their initial values) copied back
    to back into one buffer per dtype of PACK_DTYPES, the views of them in the same order,
    and layout (n, 2) int64: each array's offset in its buffer and its first dimension."""
    sizes = [0] * len(PACK_DTYPES)
    layout = np.zeros((len(arrays), 2), np.int64)
    for k, a in enumerate(arrays):
        d = PACK_DTYPES.index(a.dtype)
        layout[k] = sizes[d], a.shape[0]
        sizes[d] += a.size
    buffers = tuple(np.zeros(n, dt) for n, dt in zip(sizes, PACK_DTYPES))
    views = []
    for k, a in enumerate(arrays):
        buf = buffers[PACK_DTYPES.index(a.dtype)]
        v = buf[layout[k, 0]:layout[k, 0] + a.size].reshape(a.shape)
        v[...] = a
        views.append(v)
    return tuple(views), buffers, layout
