"""Post-processing of a finished (or partial) run folder: animations, VTK export, reports.

A run folder is what ``finger-sim run SCENE --out DIR`` writes: ``DIR/timeseries.csv`` and
``DIR/run.json``. This module re-creates the compiled Model of the run and reads the poses
and element forces of every sample:

    model = load_run_model(run_dir)          # generic scene or finger parameter file
    data = load_run_data(run_dir, model)     # t, poses (user body frames), element forces
    V = posed_vertices(model, data, b, k)    # mesh of body b at sample k, world mm
    P = element_points(model, data, e, k)    # path points of element e at sample k, world mm

Poses in the CSV are those of the user's body frame (origin in world mm, unit quaternion
wxyz body -> world): a point p given in the user frame is at ``R(q) @ p + origin``.
Bodies without pose columns (``world``) have the identity pose.
"""
from __future__ import annotations

import json
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..analysis.fha import quat_to_matrix  # batched (..., 4) -> (..., 3, 3)

__all__ = ["RunData", "load_run_info", "resolve_run_file", "run_scene_path", "load_run_model",
           "load_run_data", "quat_to_matrix", "posed_vertices", "element_points", "element_user_points"]


def _spec_error(msg: str):
    from ..spec import SpecError
    return SpecError([msg])


def load_run_info(run_dir) -> dict:
    """run.json of a run folder as a dict (SpecError if it is missing or unreadable)."""
    p = Path(run_dir) / "run.json"
    try:
        return json.loads(p.read_text())
    except FileNotFoundError:
        raise _spec_error(f"{p}: not found; expected a run folder written by 'finger-sim run'")
    except (OSError, ValueError) as e:
        raise _spec_error(f"{p}: cannot read it ({e})")


def resolve_run_file(run_dir, name) -> Path | None:
    """A path recorded in run.json (relative to the directory `finger-sim run` was started
    in, which is unknown) -> an existing file: tried as given (current directory), then
    relative to the run folder and its parents, then relative to the repository root."""
    p = Path(name)
    if p.is_absolute():
        return p if p.exists() else None
    run_dir = Path(run_dir).resolve()
    bases = [Path.cwd(), run_dir, *run_dir.parents, Path(__file__).resolve().parents[2]]
    for base in bases:
        q = base / p
        if q.exists():
            return q
    return None


def run_scene_path(run_dir, info: dict | None = None) -> Path:
    info = load_run_info(run_dir) if info is None else info
    scene = info.get("scene")
    if not scene:
        raise _spec_error(f"{Path(run_dir) / 'run.json'}: no 'scene' entry")
    path = resolve_run_file(run_dir, scene)
    if path is None:
        raise _spec_error(f"{Path(run_dir) / 'run.json'}: scene: found {scene!r}; expected an existing "
                          f"file (relative to the current directory or the run folder)")
    return path


def load_run_model(run_dir):
    """The compiled Model of a run folder.

    The scene named in run.json is re-loaded: a finger parameter file (params/finger.yaml
    style) is built from DIR/params_used.yaml when the run wrote one (protocol runs: the
    parameters exactly as simulated), else with finger.builder.load_finger and the run's
    "overlays" and "sets" if run.json lists them; any other file is a generic scene."""
    from ..compile import compile_scene
    from ..finger.builder import is_finger_params, load_finger
    from ..spec import load_scene, read_yaml, validate_scene
    info = load_run_info(run_dir)
    path = run_scene_path(run_dir, info)
    data, _ = read_yaml(path)
    used = Path(run_dir) / "params_used.yaml"
    if is_finger_params(data):
        if used.is_file():          # a protocol run: the exact (edited) parameters it simulated
            import yaml
            from ..finger.builder import build_scene
            scene = build_scene(yaml.safe_load(used.read_text()), str(path), path.parent)
        else:
            overlays = []
            for ov in info.get("overlays") or []:
                q = resolve_run_file(run_dir, ov)
                if q is None:
                    raise _spec_error(f"{Path(run_dir) / 'run.json'}: overlays: {ov!r} not found")
                overlays.append(str(q))
            scene = load_finger(path, overlays, list(info.get("sets") or []))
        spec = validate_scene(scene, str(path), base_dir=path.parent)
    else:
        spec = load_scene(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return compile_scene(spec, meta={"source": str(path), "run_dir": str(run_dir)})


@dataclass
class RunData:
    """Samples of a run: t (n,), origin (n, nbody, 3) mm, quat (n, nbody, 4) wxyz of the
    user body frames (identity for bodies without columns), element force / length / strain
    (n, nelem; NaN where the CSV has no column)."""
    t: np.ndarray
    origin: np.ndarray
    quat: np.ndarray
    elem_force: np.ndarray
    elem_length: np.ndarray
    elem_strain: np.ndarray
    columns: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        return len(self.t)


def load_run_data(run_dir, model) -> RunData:
    from ..io import read_csv
    p = Path(run_dir) / "timeseries.csv"
    try:
        cols = read_csv(p)
    except FileNotFoundError:
        raise _spec_error(f"{p}: not found; expected the time series of a run")
    except ValueError as e:
        raise _spec_error(str(e))
    if "t_s" not in cols:
        raise _spec_error(f"{p}: no t_s column")
    t = cols["t_s"]
    n, nb, ne = len(t), model.nbody, len(model.elem_names)
    origin = np.zeros((n, nb, 3))
    quat = np.zeros((n, nb, 4))
    quat[:, :, 0] = 1.0
    for b, name in enumerate(model.body_names):
        keys = [f"{name}_{s}" for s in ("x_mm", "y_mm", "z_mm", "qw", "qx", "qy", "qz")]
        if all(k in cols for k in keys):
            origin[:, b] = np.column_stack([cols[k] for k in keys[:3]])
            q = np.column_stack([cols[k] for k in keys[3:]])
            quat[:, b] = q / np.linalg.norm(q, axis=1, keepdims=True)

    def elem(suffix):
        a = np.full((n, ne), np.nan)
        for e, name in enumerate(model.elem_names):
            if f"{name}_{suffix}" in cols:
                a[:, e] = cols[f"{name}_{suffix}"]
        return a
    return RunData(t, origin, quat, elem("force_N"), elem("length_mm"), elem("strain"), cols)


def pose(data: RunData, b: int, k: int):
    """(R, origin) of body b's user frame at sample k."""
    return quat_to_matrix(data.quat[k, b]), data.origin[k, b]


def posed_vertices(model, data: RunData, b: int, k: int, vertices=None) -> np.ndarray:
    """Vertices (user frame; default: the body's mesh) moved to their world position at sample k."""
    if vertices is None:
        vertices = model.mesh_user[model.body_mesh[b]].vertices
    R, o = pose(data, b, k)
    return np.asarray(vertices, float) @ R.T + o


def element_user_points(model, e: int):
    """(bodies, points in the user body frames) of the path of element e."""
    a, m = int(model.elem_adr[e]), int(model.elem_num[e])
    bodies = np.asarray(model.path_body[a:a + m], int)
    return bodies, np.asarray(model.path_pos[a:a + m], float) + model.body_com[bodies]


def element_points(model, data: RunData, e: int, k: int) -> np.ndarray:
    """Path points of element e at sample k, world mm (m, 3)."""
    bodies, pts = element_user_points(model, e)
    R = quat_to_matrix(data.quat[k, bodies])              # (m, 3, 3)
    return np.einsum("mij,mj->mi", R, pts) + data.origin[k, bodies]


def sample_indices(n: int, every: int = 1) -> list:
    """Every `every`-th sample, always including the last one."""
    every = max(1, int(every))
    idx = list(range(0, n, every))
    if n and idx[-1] != n - 1:
        idx.append(n - 1)
    return idx
