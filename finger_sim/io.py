"""Results on disk: the time-series CSV (appended and flushed per sample) and run.json
(written atomically). Column names carry their units."""
from __future__ import annotations

import csv
import hashlib
import json
import os
import platform
from pathlib import Path

import numpy as np

from .units import angle_to_deg


def _fmt(v) -> str:
    return repr(float(v)) if isinstance(v, (float, np.floating)) else str(v)


class Recorder:
    """Writes one CSV row per output sample. Extra columns come from `extra(sim)`.

    Each row is flushed to the operating system as soon as it is made, so a run that is
    killed (even with SIGKILL) leaves a CSV whose complete rows are all there; `close()`
    also fsyncs. Values are written with repr() so identical runs give identical bytes."""

    def __init__(self, model, path: str | Path, extra=None):
        self.m = model
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.extra = extra
        self._fh = open(self.path, "w", newline="")
        self._w = csv.writer(self._fh)
        self.columns = None
        self.rows = 0

    def header(self, extra_cols):
        m = self.m
        cols = ["t_s"]
        for b in m.body_names[1:]:
            cols += [f"{b}_x_mm", f"{b}_y_mm", f"{b}_z_mm", f"{b}_qw", f"{b}_qx", f"{b}_qy", f"{b}_qz"]
        for e in m.elem_names:
            cols += [f"{e}_length_mm", f"{e}_strain", f"{e}_force_N"]
        for j, jt in zip(m.joint_names, m.joint_type):
            pos = f"{j}_position_mm" if jt == 1 else f"{j}_angle_deg"
            cols += [pos, f"{j}_force_N", f"{j}_error_mm", f"{j}_error_deg"]
        for p in m.pair_names:
            cols += [f"{p}_force_N", f"{p}_depth_mm", f"{p}_volume_mm3", f"{p}_pieces"]
        cols += ["kinetic_energy_Nmm", "potential_energy_Nmm"]
        return cols + list(extra_cols)

    def row(self, sim) -> dict:
        m, ev = self.m, sim.ev
        vals = [sim.t]
        for b in range(1, m.nbody):
            o, q = sim.frame_pose(b)
            vals += list(o) + list(q)
        for e in range(len(m.elem_names)):
            L = ev.elem_len[e]
            vals += [L, (L - m.elem_l0[e]) / m.elem_l0[e], ev.elem_tension[e]]
        for j in range(len(m.joint_names)):
            pos = ev.joint_pos[j] if m.joint_type[j] == 1 else angle_to_deg(ev.joint_pos[j])
            vals += [pos, ev.joint_force[j], ev.joint_err_lin[j], angle_to_deg(ev.joint_err_rot[j])]
        for p in range(len(m.pair_names)):
            vals += [ev.pair_force[p], ev.pair_depth[p], ev.pair_volume[p], int(ev.pair_npieces[p])]
        vals += [sim.kinetic_energy(), float(ev.elem_energy.sum() + ev.pair_energy.sum())]
        return vals

    def sample(self, sim):
        extra = self.extra(sim) if self.extra else {}
        vals = [_fmt(v) for v in self.row(sim) + list(extra.values())]
        if self.columns is None:
            self.columns = self.header(extra.keys())
            self._w.writerow(self.columns)
        self._w.writerow(vals)
        self._fh.flush()        # a killed run keeps every complete row
        self.rows += 1

    def close(self):
        if not self._fh.closed:
            try:
                self._fh.flush()
                os.fsync(self._fh.fileno())
            finally:
                self._fh.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def read_csv(path) -> dict:
    """Read a time-series CSV into {column: np.ndarray}.

    Safe on the file of a run that was killed while writing: only complete rows count
    (a last line without its newline, or with the wrong number of fields, is dropped)."""
    with open(path, newline="") as fh:
        text = fh.read()
    if not text.endswith("\n"):
        text = text[:text.rfind("\n") + 1]      # an unfinished last line
    lines = text.splitlines()
    if not lines:
        raise ValueError(f"{path}: no complete header line (empty or unfinished CSV)")
    r = csv.reader(lines)
    head = next(r)
    rows = []
    for row in r:
        if len(row) != len(head):
            continue
        try:
            rows.append([float(x) for x in row])
        except ValueError:
            continue
    data = np.array(rows, dtype=float) if rows else np.zeros((0, len(head)))
    return {h: data[:, i] for i, h in enumerate(head)}


def recorded_state(model, data: dict, k: int):
    """(x COM mm (nbody, 3), q wxyz (nbody, 4)) at row k of a time series: the inverse of the
    Recorder's body columns (frame origin o = x - R c, c the COM in the body frame). Bodies
    without columns (the world) keep their initial pose."""
    from .quat import quat_to_mat
    x, q = model.body_x0.copy(), model.body_q0.copy()
    for b, name in enumerate(model.body_names):
        if f"{name}_qw" not in data:
            continue
        qb = np.array([data[f"{name}_q{c}"][k] for c in "wxyz"], dtype=float)
        q[b] = qb / np.linalg.norm(qb)
        origin = np.array([data[f"{name}_{c}_mm"][k] for c in "xyz"], dtype=float)
        x[b] = origin + quat_to_mat(q[b]) @ model.body_com[b]
    return x, q


def file_digest(paths) -> str:
    h = hashlib.sha256()
    for p in paths:
        h.update(Path(p).read_bytes())
    return h.hexdigest()


def versions() -> dict:
    import numba
    import scipy
    import trimesh
    from . import __version__
    return {"finger_sim": __version__, "python": platform.python_version(), "numpy": np.__version__,
            "scipy": scipy.__version__, "numba": numba.__version__, "trimesh": trimesh.__version__}


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, Path):
        return str(o)
    return str(o)


def write_json_atomic(path, data: dict):
    """Write JSON so that readers see either the old or the new file, never a torn one
    (temporary file in the same folder, fsync, rename)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "w") as fh:
            fh.write(json.dumps(data, indent=2, default=_json_default))
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
