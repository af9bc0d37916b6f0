"""Scene YAML -> validated spec (plain dicts in YAML units); every error names file:line: field.

The validator collects every problem it finds and raises one `SpecError` listing them
all. Each problem reads ``FILE:LINE: FIELD.PATH: found ...; expected ...`` (the line is
left out when it is not known, e.g. for a missing key the line of its parent is used).
Values keep their YAML units (mm, N, s, g, degrees); `compile.py` converts them through
`units.py`.

Mesh files are checked at validation time: they must exist, be readable and load as a
closed solid through `finger_sim.geometry.scan.load_bone_mesh` (a `MeshError` becomes a
spec problem naming the field). Pass ``check_meshes=False`` to `validate_scene` to skip
the loading (the existence checks stay).
"""
from __future__ import annotations

import difflib
import logging
import math
import os
import re
import reprlib
import warnings
from pathlib import Path
from typing import Any

import yaml

log = logging.getLogger("finger_sim.spec")


class SpecError(ValueError):
    """A user input error: the message names the file, the field and what was expected."""

    def __init__(self, problems: list[str]):
        self.problems = list(problems)
        super().__init__("\n".join(self.problems))


_repr = reprlib.Repr()
_repr.maxlevel, _repr.maxlist, _repr.maxtuple, _repr.maxdict = 3, 6, 6, 4
_repr.maxstring, _repr.maxother, _repr.maxlong = 50, 50, 40


def _show(v: Any, n: int = 60) -> str:
    """A short repr of a found value, for messages (bounded work even for huge values)."""
    s = _repr.repr(v)
    return s if len(s) <= n else s[:n - 3] + "..."


def _is_number(v: Any) -> bool:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return False
    try:
        return math.isfinite(v)
    except OverflowError:          # an int too large for a float
        return False


def _parent(path: str) -> str:
    """'a.b[2].c' -> 'a.b[2]' -> 'a.b' -> 'a' -> ''."""
    m = re.match(r"^(.*)(\.[^.\[\]]*|\[\d+\])$", path)
    return m.group(1) if m else ""


class _Checker:
    def __init__(self, source: str, lines: dict | None = None):
        self.source = source
        self.problems: list[str] = []
        self.lines = lines or {}

    def line_of(self, path: str):
        p = path[len("scene."):] if path.startswith("scene.") else path
        while p:
            if p in self.lines:
                return self.lines[p]
            p = _parent(p)
        return None

    def fail(self, path: str, msg: str, line: int | None = None):
        line = line or self.line_of(path)
        if path.startswith("scene."):       # top-level fields are named without a prefix
            path = path[len("scene."):]
        where = f"{self.source}:{line}" if line else self.source
        self.problems.append(f"{where}: {path}: {msg}")

    # --- typed getters: return the value or the default (after recording a problem)
    def number(self, d: dict, key: str, path: str, default=None, required=False,
               min_value=None, positive=False, max_value=None, integer=False):
        what = "an integer" if integer else "a number"
        if key not in d or d[key] is None:
            if required:
                self.fail(f"{path}.{key}", f"missing; expected {what}")
            return default
        v = d[key]
        if not _is_number(v):
            self.fail(f"{path}.{key}", f"found {_show(v)}; expected a finite {what[2:] if integer else 'number'}")
            return default
        if integer and v != int(v):
            self.fail(f"{path}.{key}", f"found {v!r}; expected an integer")
            return default
        if positive and v <= 0:
            self.fail(f"{path}.{key}", f"found {v!r}; expected a positive {what[2:] if integer else 'number'}")
            return default
        if min_value is not None and v < min_value:
            self.fail(f"{path}.{key}", f"found {v!r}; expected >= {min_value}")
            return default
        if max_value is not None and v > max_value:
            self.fail(f"{path}.{key}", f"found {v!r}; expected <= {max_value}")
            return default
        return int(v) if integer else float(v)

    def vector(self, d: dict, key: str, path: str, n=3, default=None, required=False, nonzero=False):
        if key not in d or d[key] is None:
            if required:
                self.fail(f"{path}.{key}", f"missing; expected a list of {n} numbers")
            return default
        v = d[key]
        if not isinstance(v, (list, tuple)) or len(v) != n or not all(_is_number(x) for x in v):
            self.fail(f"{path}.{key}", f"found {_show(v)}; expected a list of {n} finite numbers")
            return default
        out = [float(x) for x in v]
        if nonzero and sum(x * x for x in out) < 1e-18:
            self.fail(f"{path}.{key}", f"found {_show(v)}; expected a non-zero direction")
            return default
        return out

    def choice(self, d: dict, key: str, path: str, options, default=None, required=False):
        if key not in d:
            if required:
                self.fail(f"{path}.{key}", f"missing; expected one of {list(options)}")
            return default
        v = d[key]
        if not isinstance(v, str) or v not in options:
            self.fail(f"{path}.{key}", f"found {_show(v)}; expected one of {list(options)}")
            return default
        return v

    def boolean(self, d: dict, key: str, path: str, default: bool) -> bool:
        if key not in d or d[key] is None:
            return default
        v = d[key]
        if not isinstance(v, bool):
            self.fail(f"{path}.{key}", f"found {_show(v)}; expected true or false")
            return default
        return v

    def mapping(self, d: Any, path: str, allow_none=False) -> dict:
        if d is None and allow_none:
            return {}
        if not isinstance(d, dict):
            self.fail(path, f"found {type(d).__name__} {_show(d)}; expected a mapping (key: value)")
            return {}
        return d

    def sequence(self, d: dict, key: str, path: str) -> list:
        v = d.get(key)
        if v is None:
            return []
        if not isinstance(v, list):
            self.fail(path, f"found {type(v).__name__} {_show(v)}; expected a list (- item)")
            return []
        return v

    def known_keys(self, d: dict, path: str, allowed):
        for k in d:
            if k not in allowed:
                hint = difflib.get_close_matches(str(k), sorted(allowed), n=1)
                dym = f" (did you mean {hint[0]!r}?)" if hint else ""
                self.fail(f"{path}.{k}", f"found unknown key {_show(k)}{dym}; expected one of the allowed keys {sorted(allowed)}")

    def name_ok(self, name: Any, path: str, what: str) -> bool:
        if not isinstance(name, str) or not name.strip():
            self.fail(path, f"found {what} name {_show(name)}; expected a non-empty text name")
            return False
        return True


def _compose(text: str) -> tuple[dict, list[tuple[str, str, int]]]:
    """(field path -> line number, [(path, duplicate-key message, line)]), best effort."""
    out: dict = {}
    dups: list = []
    try:
        node = yaml.compose(text, Loader=_CSafeLoader)
    except yaml.YAMLError:
        return out, dups

    walked: set = set()

    def walk(n, path, depth=0):
        if depth > 200 or id(n) in walked:      # an alias is walked once (no YAML "billion laughs")
            return
        if isinstance(n, (yaml.MappingNode, yaml.SequenceNode)):
            walked.add(id(n))
        if isinstance(n, yaml.MappingNode):
            seen: dict = {}
            for k, v in n.value:
                kv = k.value if isinstance(k, yaml.ScalarNode) else "?"
                p = f"{path}.{kv}" if path else str(kv)
                line = k.start_mark.line + 1
                if kv in seen and kv != "<<":
                    dups.append((p, f"duplicate key {kv!r} (first at line {seen[kv]}); "
                                    "YAML would keep only the last one; expected each key once", line))
                else:
                    seen[kv] = line
                    out.setdefault(p, line)
                walk(v, p, depth + 1)
        elif isinstance(n, yaml.SequenceNode):
            for i, v in enumerate(n.value):
                p = f"{path}[{i}]"
                out.setdefault(p, v.start_mark.line + 1)
                walk(v, p, depth + 1)
    walk(node, "")
    return out, dups


def _line_map(text: str) -> dict:
    """Field path -> line number, for error messages (best effort)."""
    return _compose(text)[0]


def _read_text(path: Path, what: str = "a scene YAML file") -> str:
    try:
        return path.read_text(encoding="utf-8")
    except IsADirectoryError:
        raise SpecError([f"{path}: is a folder; expected {what}"])
    except FileNotFoundError:
        raise SpecError([f"{path}: file not found; expected {what}"])
    except OSError as e:
        raise SpecError([f"{path}: cannot read file ({e.strerror or e})"])
    except UnicodeDecodeError as e:
        line = path.read_bytes()[:e.start].count(b"\n") + 1
        raise SpecError([f"{path}:{line}: not UTF-8 text (byte {e.object[e.start]:#04x}); "
                         "expected a YAML text file"])


# libyaml's parser where PyYAML has it: ~10x faster than the pure-Python one on the model's
# files (a finger run reads ~30 kB of YAML; 0.2 s of a run's start). Its error messages are
# terser ("found character that cannot start any token", without the tab), so a file it
# rejects is parsed again by the Python parser for the message.
_CSafeLoader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class _Loader(yaml.SafeLoader):
    """SafeLoader that also reads 1e4 and 3.0e4 as numbers (YAML 1.2; PyYAML's 1.1 rules make
    them strings unless the exponent has a sign, a trap for every stiffness in a file)."""


class _FastLoader(_CSafeLoader):
    """_Loader's rules on libyaml's parser."""


for _L in (_Loader, _FastLoader):
    _L.add_implicit_resolver(
        "tag:yaml.org,2002:float",
        re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
        list("-+0123456789."))


def load_yaml(text: str):
    """The data of a YAML text by _Loader's rules (libyaml's parser when present); raises
    yaml.YAMLError on bad YAML (for files a user edits, read_yaml names file and line)."""
    return yaml.load(text, Loader=_FastLoader)


def _parse(text: str, path) -> dict:
    try:
        try:
            data = load_yaml(text)
        except yaml.YAMLError:
            data = yaml.load(text, Loader=_Loader)      # the Python parser's message, or its data
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None) or getattr(e, "context_mark", None)
        where = f"{path}:{mark.line + 1}" if mark else str(path)
        col = f" at column {mark.column + 1}" if mark else ""
        what = getattr(e, "problem", None) or str(e)
        ctx = getattr(e, "context", None)
        ctx = f" {ctx}" if ctx else ""
        raise SpecError([f"{where}: not valid YAML{col}: {what}{ctx}"])
    except RecursionError:
        raise SpecError([f"{path}: YAML nested too deeply"])
    if data is None:
        raise SpecError([f"{path}: file is empty; expected a scene mapping (bodies: ...)"])
    if not isinstance(data, dict):
        raise SpecError([f"{path}:1: top level: found {type(data).__name__}; expected a mapping (bodies: ...)"])
    return data


def read_yaml(path: str | Path, what: str = "a scene YAML file") -> tuple[dict, dict]:
    """Parse a YAML file into (mapping, line map). Raises SpecError on any failure (`what`
    the file should be, for the message)."""
    path = Path(path)
    text = _read_text(path, what)
    data = _parse(text, path)
    return data, _line_map(text)


SCENE_KEYS = {"name", "gravity", "integrator", "bodies", "joints", "contacts", "elements",
              "loads", "output", "limits"}
BODY_KEYS = {"mesh", "density", "mass", "position", "orientation", "quaternion", "velocity",
             "angular_velocity", "fixed", "inertia_scale"}
MESH_KEYS = {"primitive", "radius", "subdivisions", "extents", "height", "sections", "file",
             "units", "inner_radius", "cavity_depth", "transform", "scale"}
JOINT_KEYS = {"type", "parent", "child", "anchor", "axis", "stiffness", "rotational_stiffness",
              "damping", "rotational_damping", "angle"}
CONTACT_KEYS = {"bodies", "stiffness", "exponent", "damping", "friction", "grid", "name",
                "friction_velocity", "normal", "damping_depth"}
ELEMENT_KEYS = {"type", "points", "stiffness", "eps_star", "rest_length", "damping",
                "tension_only", "enabled", "scale"}
POINT_KEYS = {"body", "point"}
LOAD_KEYS = {"type", "joint", "body", "point", "direction", "frame", "value", "table", "ramp"}
INTEGRATOR_KEYS = {"dt", "dt_min", "dt_max", "theta", "t_end", "output_dt", "newton_tol",
                   "max_newton", "max_depth_step", "dt_force", "position_tol", "jacobian",
                   "solver", "force_tol", "torque_tol", "static_dt", "max_move", "stabilization",
                   "drag", "residual_tol", "cache_margin", "grow_newton", "retry_shrink",
                   "stiffness_every", "no_descent", "residual_tol_moment", "stall_tol",
                   "trust_rotation", "contact_stiffness"}
LIMIT_KEYS = {"max_penetration", "box", "max_speed"}
PRIMITIVES = ("sphere", "box", "cylinder", "socket")
MESH_SUFFIXES = (".stl", ".obj", ".ply")
MAX_SUBDIVISIONS = 7        # icosphere 4^7 * 20 = 330k triangles
# accepted by the schema but not used by compile.py (yet): validated, with a warning
IGNORED_MESH_KEYS = ("sections", "cavity_depth", "transform", "scale")


def _check_table(c: _Checker, d: dict, path: str):
    """A time function: `value` (constant), `table` [[t, v], ...] or `ramp`."""
    n = sum(k in d for k in ("value", "table", "ramp"))
    if n != 1:
        found = [k for k in ("value", "table", "ramp") if k in d]
        c.fail(path, f"found {found or 'none'}; expected exactly one of value, table, ramp")
        return None
    if "value" in d:
        v = c.number(d, "value", path, required=True)
        return None if v is None else [[0.0, v]]
    if "table" in d:
        tab = d["table"]
        ok = (isinstance(tab, list) and len(tab) >= 1 and
              all(isinstance(r, (list, tuple)) and len(r) == 2 and all(_is_number(x) for x in r) for r in tab))
        if not ok:
            c.fail(f"{path}.table", f"found {_show(tab)}; expected a list of [time_s, value] pairs of finite numbers")
            return None
        ts = [float(r[0]) for r in tab]
        if any(b < a for a, b in zip(ts, ts[1:])):
            c.fail(f"{path}.table", f"found times {_show(ts)}; expected non-decreasing times")
            return None
        return [[float(a), float(b)] for a, b in tab]
    r = c.mapping(d["ramp"], f"{path}.ramp")
    c.known_keys(r, f"{path}.ramp", {"rate", "start_time", "start", "end"})
    rate = c.number(r, "rate", f"{path}.ramp", required=True, positive=True)
    t0 = c.number(r, "start_time", f"{path}.ramp", default=0.0, min_value=0.0)
    s0 = c.number(r, "start", f"{path}.ramp", default=0.0)
    s1 = c.number(r, "end", f"{path}.ramp", required=True)
    if None in (rate, t0, s0, s1):
        return None
    return [[0.0, s0], [t0, s0], [t0 + abs(s1 - s0) / rate, s1]]


# --- small rotation helpers (plain Python; same conventions as quat.py)
def _quat_mat(q):
    n = math.sqrt(sum(x * x for x in q))
    w, x, y, z = (c / n for c in q)
    return [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]


def _euler_mat(deg):
    """Fixed-axis x, then y, then z (scipy 'xyz'): R = Rz Ry Rx."""
    a, b, g = (math.radians(v) for v in deg)
    ca, sa, cb, sb, cg, sg = math.cos(a), math.sin(a), math.cos(b), math.sin(b), math.cos(g), math.sin(g)
    return [[cg * cb, cg * sb * sa - sg * ca, cg * sb * ca + sg * sa],
            [sg * cb, sg * sb * sa + cg * ca, sg * sb * ca - cg * sa],
            [-sb, cb * sa, cb * ca]]


def _world_point(body: dict | None, p):
    if body is None:        # world
        return list(p)
    if body.get("quaternion") is not None:
        R = _quat_mat(body["quaternion"])
    elif body.get("orientation") is not None:
        R = _euler_mat(body["orientation"])
    else:
        R = [[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]]
    o = body["position"]
    return [o[i] + sum(R[i][k] * p[k] for k in range(3)) for i in range(3)]


def _check_mesh_file(c: _Checker, m: dict, p: str, base_dir: Path, check_meshes: bool) -> dict:
    mesh = dict(m)
    fv = m["file"]
    units = c.choice(m, "units", f"{p}.mesh", ("mm", "m", "cm", "um"), default="mm")
    mesh["units"] = units if units is not None else "mm"
    if not isinstance(fv, str) or not fv.strip():
        c.fail(f"{p}.mesh.file", f"found {_show(fv)}; expected the path of an STL, OBJ or PLY file")
        mesh["file"] = str(fv)
        return mesh
    f = Path(fv).expanduser()
    f = f if f.is_absolute() else base_dir / f
    mesh["file"] = str(f)
    try:
        if f.suffix.lower() not in MESH_SUFFIXES:
            c.fail(f"{p}.mesh.file", f"found {fv!r} (format {f.suffix or 'none'!r}); "
                                     f"expected a file ending in {', '.join(MESH_SUFFIXES)}")
        elif not f.exists():
            c.fail(f"{p}.mesh.file", f"found {fv!r}, but mesh file {f} does not exist; expected an existing file")
        elif not f.is_file():
            c.fail(f"{p}.mesh.file", f"found {fv!r}, but {f} is not a regular file; expected a mesh file")
        elif not os.access(f, os.R_OK):
            c.fail(f"{p}.mesh.file", f"found {fv!r}, but mesh file {f} is not readable (permission denied); "
                                     "expected a readable file")
        elif check_meshes and units is not None:
            from .geometry.scan import MeshError, load_bone_mesh
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                try:
                    load_bone_mesh(f, units=units)
                except MeshError as e:
                    c.fail(f"{p}.mesh.file", f"found an unusable mesh: {e}; "
                                             "expected a readable, closed (watertight) triangle mesh")
                except (OSError, ValueError) as e:
                    c.fail(f"{p}.mesh.file", f"found an unusable mesh: {f}: {e}; "
                                             "expected a readable, closed (watertight) triangle mesh")
            for w in caught:
                log.warning("%s: %s.mesh.file: %s", c.source, p, w.message)
    except OSError as e:      # e.g. a name too long for the file system
        c.fail(f"{p}.mesh.file", f"found {_show(fv)}, which cannot be checked ({e.strerror or e}); "
                                 "expected the path of a mesh file")
    return mesh


def validate_scene(data: dict, source: str = "<scene>", lines: dict | None = None,
                   base_dir: Path | None = None, problems: list | None = None,
                   check_meshes: bool = True) -> dict:
    """Check a scene mapping; return it normalised (defaults filled). Raises SpecError.

    `lines` maps field paths to YAML line numbers (see `load_scene`); `problems` are
    (path, message[, line]) tuples found before (e.g. duplicate YAML keys), reported with the rest.
    Every problem is collected; one SpecError lists them all.
    """
    c = _Checker(str(source), lines)
    for item in problems or []:
        c.fail(*item)
    base_dir = Path(base_dir or ".")
    data = c.mapping(data, "scene")
    c.known_keys(data, "scene", SCENE_KEYS)
    name = data.get("name", Path(str(source)).stem)
    if not isinstance(name, (str, int, float)) or isinstance(name, bool):
        c.fail("scene.name", f"found {_show(name)}; expected a text name")
        name = Path(str(source)).stem
    out: dict = {"name": str(name)}
    out["gravity"] = c.vector(data, "gravity", "scene", default=[0.0, 0.0, 0.0])
    if "output" in data:
        c.mapping(data["output"], "output", allow_none=True)

    integ = c.mapping(data.get("integrator", {}), "integrator", allow_none=True)
    c.known_keys(integ, "integrator", INTEGRATOR_KEYS)
    out["integrator"] = {
        "dt": c.number(integ, "dt", "integrator", default=1e-3, positive=True),
        "dt_min": c.number(integ, "dt_min", "integrator", default=1e-9, positive=True),
        "dt_max": c.number(integ, "dt_max", "integrator", default=1e-2, positive=True),
        "theta": c.number(integ, "theta", "integrator", default=1.0, positive=True),
        "t_end": c.number(integ, "t_end", "integrator", default=1.0, positive=True),
        "output_dt": c.number(integ, "output_dt", "integrator", default=1e-2, positive=True),
        "newton_tol": c.number(integ, "newton_tol", "integrator", default=1e-7, positive=True),
        "position_tol": c.number(integ, "position_tol", "integrator", default=0.0, min_value=0.0),
        # residual_tol (N, and N mm for torques): a step is also done once its momentum
        # residual is this small -- the faceted contact force's own noise floor; 0 = off
        "residual_tol": c.number(integ, "residual_tol", "integrator", default=0.0, min_value=0.0),
        # residual_tol_moment (N mm): the torque part of that test, when it should differ from
        # residual_tol's number (a torque's pose error is ~ a force's times a body length)
        "residual_tol_moment": c.number(integ, "residual_tol_moment", "integrator", default=None,
                                        min_value=0.0),
        # cache_margin (mm): contact pairs reuse their tree descent while they move less than
        # this relative to each other (same results; a few Newton iterates and steps of a
        # quasi-static pull; boxes grown by it add a few per cent of leaf tests when recording);
        # each pair adapts it within 0.5-4x to its own motion (contact/descent_cache.py);
        # 0 = descend on every evaluation
        "cache_margin": c.number(integ, "cache_margin", "integrator", default=0.05, min_value=0.0),
        "jacobian": c.choice(integ, "jacobian", "integrator", ("analytic", "hybrid", "fd"), default="analytic"),
        # solver: dynamic (implicit time integration) or static (quasi-static equilibrium path)
        "solver": c.choice(integ, "solver", "integrator", ("dynamic", "static"), default="dynamic"),
        "force_tol": c.number(integ, "force_tol", "integrator", default=1e-3, positive=True),
        "torque_tol": c.number(integ, "torque_tol", "integrator", default=1e-2, positive=True),
        "static_dt": c.number(integ, "static_dt", "integrator", default=0.02, positive=True),
        "max_move": c.number(integ, "max_move", "integrator", default=0.01, positive=True),
        "stabilization": c.number(integ, "stabilization", "integrator", default=0.5, min_value=0.0),
        # drag (1/s): mass-proportional damping of every free body for quasi-static settling
        # (forces/body_force.py); it leaves equilibria unchanged and damps the transients
        "drag": c.number(integ, "drag", "integrator", default=0.0, min_value=0.0),
        "dt_force": c.number(integ, "dt_force", "integrator", default=1e-6, positive=True),
        # N (and N mm): a failed step whose best Newton iterate has every residual within
        # this is stepped across with that iterate, whatever dt (0: only at dt <= dt_force)
        "stall_tol": c.number(integ, "stall_tol", "integrator", default=0.0, min_value=0.0),
        # a Newton update turns a body by at most 0.01 rad, or (radius) by 0.01 mm at its radius
        "trust_rotation": c.choice(integ, "trust_rotation", "integrator", ("rad", "radius"), default="rad"),
        "max_depth_step": c.number(integ, "max_depth_step", "integrator", default=0.02, positive=True),
        "max_newton": c.number(integ, "max_newton", "integrator", default=10, positive=True,
                               integer=True, max_value=1000),
        # a step that converged in at most this many Newton iterations lets dt grow by 1.5
        "grow_newton": c.number(integ, "grow_newton", "integrator", default=6, positive=True,
                                integer=True, max_value=1000),
        # a failed step is retried at dt / retry_shrink
        "retry_shrink": c.number(integ, "retry_shrink", "integrator", default=4.0, min_value=1.01),
        # jacobian: hybrid refreshes its contact stiffness every this many
        # steps, and after a failed step
        "stiffness_every": c.number(integ, "stiffness_every", "integrator", default=1, positive=True,
                                    integer=True, max_value=100000),
        # when Newton's backtracking finds no descent: continue from the last update tried,
        # or fail the step at once (a force jump: the finger)
        "no_descent": c.choice(integ, "no_descent", "integrator", ("continue", "fail"), default="continue"),
        # jacobian: hybrid's contact stiffness: the exact derivative of each pair's faceted
        # loads (analytic: one overlap per pair), or its finite differences (fd: 6 per body)
        "contact_stiffness": c.choice(integ, "contact_stiffness", "integrator", ("analytic", "fd"),
                                      default="analytic"),
    }
    ig = out["integrator"]
    th = ig["theta"]
    if "theta" in integ and th is not None and not 0.5 <= th <= 1.0:
        c.fail("integrator.theta", f"found {integ['theta']!r}; expected 0.5 <= theta <= 1")
        ig["theta"] = 1.0
    if ig["dt_min"] > ig["dt_max"]:
        c.fail("integrator.dt_min", f"found dt_min {ig['dt_min']} > dt_max {ig['dt_max']}; expected dt_min <= dt_max")

    lim = c.mapping(data.get("limits", {}), "limits", allow_none=True)
    c.known_keys(lim, "limits", LIMIT_KEYS)
    out["limits"] = {
        "max_penetration": c.number(lim, "max_penetration", "limits", default=1.0, positive=True),
        "box": c.number(lim, "box", "limits", default=1000.0, positive=True),
        "max_speed": c.number(lim, "max_speed", "limits", default=1e5, positive=True),
    }

    if "bodies" not in data or data["bodies"] is None or data["bodies"] == {}:
        c.fail("scene.bodies", "missing or empty; expected a mapping with at least one body")
        bodies_in = {}
    else:
        bodies_in = c.mapping(data["bodies"], "bodies")
    bodies = {}
    for name, b in bodies_in.items():
        p = f"bodies.{name}"
        if not c.name_ok(name, p, "body"):
            continue
        if name == "world":
            c.fail(p, "found a body named 'world'; expected another name ('world' is the fixed frame)")
            continue
        b = c.mapping(b, p)
        c.known_keys(b, p, BODY_KEYS)
        if "mesh" not in b:
            c.fail(f"{p}.mesh", "missing; expected {primitive: ...} or {file: ...}")
        m = c.mapping(b.get("mesh", {}), f"{p}.mesh")
        c.known_keys(m, f"{p}.mesh", MESH_KEYS)
        mesh = dict(m)
        if "file" in m and "primitive" in m:
            c.fail(f"{p}.mesh", "found both 'file' and 'primitive'; expected exactly one of them")
        if "file" in m:
            mesh = _check_mesh_file(c, m, p, base_dir, check_meshes)
        elif "primitive" in m:
            prim = c.choice(m, "primitive", f"{p}.mesh", PRIMITIVES, required=True)
            if prim in ("sphere", "cylinder", "socket"):
                mesh["radius"] = c.number(m, "radius", f"{p}.mesh", required=True, positive=True)
            if prim == "box":
                ext = m.get("extents")
                mesh["extents"] = c.vector(m, "extents", f"{p}.mesh", required=True)
                if mesh["extents"] and min(mesh["extents"]) <= 0:
                    c.fail(f"{p}.mesh.extents", f"found {_show(ext)}; expected three positive lengths (mm)")
            if prim == "cylinder":
                mesh["height"] = c.number(m, "height", f"{p}.mesh", required=True, positive=True)
            if prim == "socket":
                mesh["inner_radius"] = c.number(m, "inner_radius", f"{p}.mesh", required=True, positive=True)
                r, ri = mesh.get("radius"), mesh.get("inner_radius")
                if r is not None and ri is not None and ri >= r:
                    c.fail(f"{p}.mesh.inner_radius", f"found {ri} >= radius {r}; expected inner_radius < radius")
            mesh["subdivisions"] = c.number(m, "subdivisions", f"{p}.mesh", default=4, positive=True,
                                            integer=True, max_value=MAX_SUBDIVISIONS) or 4
        elif "mesh" in b and isinstance(b.get("mesh"), dict):
            c.fail(f"{p}.mesh", f"found keys {sorted(map(str, m))}; expected a 'primitive' or a 'file' entry")
        if "transform" in m:
            T = m["transform"]
            if not (isinstance(T, list) and len(T) == 4 and
                    all(isinstance(r, list) and len(r) == 4 and all(_is_number(x) for x in r) for r in T)):
                c.fail(f"{p}.mesh.transform", f"found {_show(T)}; expected a 4x4 matrix (4 lists of 4 numbers)")
        c.number(m, "scale", f"{p}.mesh", positive=True)
        c.number(m, "sections", f"{p}.mesh", positive=True, integer=True, max_value=4096)
        c.number(m, "cavity_depth", f"{p}.mesh", positive=True)
        ignored = [k for k in IGNORED_MESH_KEYS if k in m]
        if ignored:
            log.warning("%s: %s.mesh: %s accepted but not used by the compiler", c.source, p, ", ".join(ignored))
        fixed = c.boolean(b, "fixed", p, False)
        if not fixed and ("density" in b) == ("mass" in b):
            found = "both density and mass" if "density" in b else "neither density nor mass"
            c.fail(p, f"found {found}; expected exactly one of density (g/cm^3) or mass (g) for a free body")
        if "orientation" in b and "quaternion" in b:
            c.fail(f"{p}.quaternion", "found both orientation and quaternion; expected only one of them")
        body = {
            "mesh": mesh, "fixed": bool(fixed),
            "density": c.number(b, "density", p, positive=True),
            "mass": c.number(b, "mass", p, positive=True),
            "position": c.vector(b, "position", p, default=[0.0, 0.0, 0.0]),
            "orientation": c.vector(b, "orientation", p, default=None),
            "quaternion": c.vector(b, "quaternion", p, n=4, default=None),
            "velocity": c.vector(b, "velocity", p, default=[0.0, 0.0, 0.0]),
            "angular_velocity": c.vector(b, "angular_velocity", p, default=[0.0, 0.0, 0.0]),
            "inertia_scale": c.number(b, "inertia_scale", p, default=1.0, positive=True),
        }
        if body["quaternion"] is not None:
            qn = math.sqrt(sum(x * x for x in body["quaternion"]))
            if qn < 1e-9:
                c.fail(f"{p}.quaternion", f"found {body['quaternion']}; expected a non-zero quaternion [w, x, y, z]")
                body["quaternion"] = None
        bodies[name] = body
    out["bodies"] = bodies
    names = set(bodies) | {"world"}
    known = sorted(names, key=str)

    def body_ref(d, key, path, required=True):
        v = d.get(key)
        if v is None:
            if required:
                c.fail(f"{path}.{key}", f"missing; expected a body name, one of {known}")
            return None
        if not isinstance(v, str) or v not in names:
            c.fail(f"{path}.{key}", f"found unknown body {_show(v)}; expected one of {known}")
            return None
        return v

    joints = {}
    for name, j in c.mapping(data.get("joints", {}), "joints", allow_none=True).items():
        p = f"joints.{name}"
        if not c.name_ok(name, p, "joint"):
            continue
        j = c.mapping(j, p)
        c.known_keys(j, p, JOINT_KEYS)
        jt = c.choice(j, "type", p, ("revolute", "prismatic", "weld", "hold"), required=True)
        par = body_ref(j, "parent", p)
        chi = body_ref(j, "child", p)
        if par is not None and par == chi:
            c.fail(f"{p}.child", f"found {chi!r}, the same body as the parent; expected a joint between two "
                                 "different bodies (a joint cannot connect a body to itself)")
        axis = c.vector(j, "axis", p, default=[0.0, 0.0, 1.0], nonzero=True)
        joints[name] = {
            "type": jt, "parent": par, "child": chi,
            "anchor": c.vector(j, "anchor", p, required=(jt not in ("weld", "hold")), default=None),
            "axis": axis if axis is not None else [0.0, 0.0, 1.0],
            "stiffness": c.number(j, "stiffness", p, default=1e6, positive=True),
            "rotational_stiffness": c.number(j, "rotational_stiffness", p, default=1e8, positive=True),
            "damping": c.number(j, "damping", p, default=None, min_value=0.0),
            "rotational_damping": c.number(j, "rotational_damping", p, default=None, min_value=0.0),
            "angle": c.number(j, "angle", p, default=None),
        }
    out["joints"] = joints

    contacts = []
    pair_names: dict = {}
    for i, ct in enumerate(c.sequence(data, "contacts", "contacts")):
        p = f"contacts[{i}]"
        ct = c.mapping(ct, p)
        c.known_keys(ct, p, CONTACT_KEYS)
        bs = ct.get("bodies")
        if not (isinstance(bs, list) and len(bs) == 2):
            c.fail(f"{p}.bodies", f"found {_show(bs)}; expected a list of two body names")
            continue
        ok = True
        for k, bn in enumerate(bs):
            if not isinstance(bn, str) or bn not in bodies:
                c.fail(f"{p}.bodies[{k}]", f"found unknown body {_show(bn)}; expected one of "
                                           f"{sorted(bodies, key=str)} (bodies with a mesh)")
                ok = False
        if ok and bs[0] == bs[1]:
            c.fail(f"{p}.bodies", f"found {bs}; expected two different bodies (a body cannot contact itself)")
        cname = ct.get("name", f"{bs[0]}_{bs[1]}")
        if not c.name_ok(cname, f"{p}.name", "contact"):
            cname = f"contact{i}"
        elif cname in pair_names:
            c.fail(f"{p}.name", f"found {cname!r}, already used by contacts[{pair_names[cname]}]; "
                                "expected a unique name (give 'name:' to tell them apart)")
        pair_names.setdefault(cname, i)
        contacts.append({
            "name": str(cname), "bodies": list(bs),
            "stiffness": c.number(ct, "stiffness", p, default=1000.0, positive=True),
            "exponent": c.number(ct, "exponent", p, default=1.0, positive=True),
            "damping": c.number(ct, "damping", p, default=1.0, min_value=0.0),
            "friction": c.number(ct, "friction", p, default=0.0, min_value=0.0),
            "friction_velocity": c.number(ct, "friction_velocity", p, default=0.1, positive=True),
            # 0: the exact overlap of the two polyhedra; N > 0: an N x N column grid per piece
            "grid": c.number(ct, "grid", p, default=0, min_value=0, integer=True, max_value=4096) or 0,
            "normal": c.choice(ct, "normal", p, ("p1p2", "smooth"), default="p1p2"),
            "damping_depth": c.number(ct, "damping_depth", p, default=0.01, min_value=0.0),
        })
    out["contacts"] = contacts

    elements = {}
    for name, e in c.mapping(data.get("elements", {}), "elements", allow_none=True).items():
        p = f"elements.{name}"
        if not c.name_ok(name, p, "element"):
            continue
        e = c.mapping(e, p)
        c.known_keys(e, p, ELEMENT_KEYS)
        et = c.choice(e, "type", p, ("ligament", "spring"), required=True)
        pts = e.get("points")
        plist = []
        if not isinstance(pts, list) or len(pts) < 2:
            n = f"{len(pts)} point(s)" if isinstance(pts, list) else _show(pts)
            c.fail(f"{p}.points", f"found {n}; expected a list of at least 2 points {{body: ..., point: [x, y, z]}}")
        else:
            for k, pt in enumerate(pts):
                pp = f"{p}.points[{k}]"
                pt = c.mapping(pt, pp)
                c.known_keys(pt, pp, POINT_KEYS)
                plist.append({"body": body_ref(pt, "body", pp),
                              "point": c.vector(pt, "point", pp, required=True)})
        rl = e.get("rest_length", "initial")
        if rl != "initial":
            if isinstance(rl, str):
                c.fail(f"{p}.rest_length", f"found {_show(rl)}; expected a positive length (mm) or 'initial'")
                rl = None
            else:
                rl = c.number(e, "rest_length", p, positive=True)
        elif plist and all(q["body"] is not None and q["point"] is not None for q in plist):
            w = [_world_point(bodies.get(q["body"]), q["point"]) for q in plist]
            length = sum(math.dist(a, b) for a, b in zip(w, w[1:]))
            if length < 1e-9:
                c.fail(f"{p}.points", "found points that all coincide at the start, so the initial rest length "
                                      "would be 0 mm; expected points apart or a rest_length > 0")
        el = {
            "type": et, "points": plist, "rest_length": rl,
            "stiffness": c.number(e, "stiffness", p, required=True, positive=True),
            "eps_star": c.number(e, "eps_star", p, required=(et == "ligament"), positive=True),
            "damping": c.number(e, "damping", p, default=None, min_value=0.0),
            "tension_only": c.boolean(e, "tension_only", p, et == "ligament"),
            "enabled": c.boolean(e, "enabled", p, True),
            "scale": c.number(e, "scale", p, default=1.0, min_value=0.0),
        }
        elements[name] = el
    out["elements"] = elements

    loads = []
    driven: dict = {}
    for i, ld in enumerate(c.sequence(data, "loads", "loads")):
        p = f"loads[{i}]"
        ld = c.mapping(ld, p)
        c.known_keys(ld, p, LOAD_KEYS)
        lt = c.choice(ld, "type", p, ("joint_displacement", "joint_force", "point_force"), required=True)
        item = {"type": lt, "table": _check_table(c, ld, p)}
        if lt in ("joint_displacement", "joint_force"):
            jn = ld.get("joint")
            if not isinstance(jn, str) or jn not in joints:
                c.fail(f"{p}.joint", f"found unknown joint {_show(jn)}; expected one of {sorted(joints, key=str)}")
            elif joints[jn]["type"] != "prismatic":
                c.fail(f"{p}.joint", f"found {jn!r}, a {joints[jn]['type']} joint; expected a prismatic joint for {lt}")
            elif jn in driven:
                c.fail(f"{p}.joint", f"found {jn!r}, already driven by loads[{driven[jn]}]; "
                                     "expected at most one drive per joint")
            else:
                driven[jn] = i
            item["joint"] = jn
        elif lt == "point_force":
            item["body"] = body_ref(ld, "body", p)
            if item["body"] == "world":
                c.fail(f"{p}.body", "found 'world'; expected a body (a point force acts on a body, not on 'world')")
            item["point"] = c.vector(ld, "point", p, default=[0.0, 0.0, 0.0])
            item["direction"] = c.vector(ld, "direction", p, required=True, nonzero=True)
            item["frame"] = c.choice(ld, "frame", p, ("body", "world"), default="world")
        loads.append(item)
    out["loads"] = loads
    if c.problems:
        raise SpecError(c.problems)
    return out


def load_scene(path: str | Path, check_meshes: bool = True) -> dict:
    """Read and validate a scene YAML file (every problem at once, as one SpecError)."""
    path = Path(path)
    text = _read_text(path)
    data = _parse(text, path)
    lines, dups = _compose(text)
    return validate_scene(data, str(path), lines, base_dir=path.parent, problems=dups,
                          check_meshes=check_meshes)
