"""Scene YAML -> validated spec (plain dicts in YAML units); every error names file:field.

The validator collects every problem it finds and raises one `SpecError` listing them
all. Values keep their YAML units (mm, N, s, g, degrees); `compile.py` converts them
through `units.py`.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import yaml


class SpecError(ValueError):
    """A user input error: the message names the file, the field and what was expected."""

    def __init__(self, problems: list[str]):
        self.problems = list(problems)
        super().__init__("\n".join(self.problems))


class _Checker:
    def __init__(self, source: str, lines: dict | None = None):
        self.source = source
        self.problems: list[str] = []
        self.lines = lines or {}

    def fail(self, path: str, msg: str):
        line = self.lines.get(path)
        where = f"{self.source}:{line}" if line else self.source
        self.problems.append(f"{where}: {path}: {msg}")

    # --- typed getters: return the value or None (after recording a problem)
    def number(self, d: dict, key: str, path: str, default=None, required=False,
               min_value=None, positive=False):
        if key not in d or d[key] is None:
            if required:
                self.fail(f"{path}.{key}", "missing; expected a number")
            return default
        v = d[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            self.fail(f"{path}.{key}", f"found {v!r}; expected a finite number")
            return default
        if positive and v <= 0:
            self.fail(f"{path}.{key}", f"found {v}; expected a positive number")
            return default
        if min_value is not None and v < min_value:
            self.fail(f"{path}.{key}", f"found {v}; expected >= {min_value}")
            return default
        return float(v)

    def vector(self, d: dict, key: str, path: str, n=3, default=None, required=False):
        if key not in d or d[key] is None:
            if required:
                self.fail(f"{path}.{key}", f"missing; expected a list of {n} numbers")
            return default
        v = d[key]
        if (not isinstance(v, (list, tuple)) or len(v) != n or
                not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)):
            self.fail(f"{path}.{key}", f"found {v!r}; expected a list of {n} numbers")
            return default
        return [float(x) for x in v]

    def choice(self, d: dict, key: str, path: str, options, default=None, required=False):
        if key not in d:
            if required:
                self.fail(f"{path}.{key}", f"missing; expected one of {list(options)}")
            return default
        v = d[key]
        if v not in options:
            self.fail(f"{path}.{key}", f"found {v!r}; expected one of {list(options)}")
            return default
        return v

    def mapping(self, d: Any, path: str) -> dict:
        if not isinstance(d, dict):
            self.fail(path, f"found {type(d).__name__} {d!r:.60}; expected a mapping")
            return {}
        return d

    def known_keys(self, d: dict, path: str, allowed):
        for k in d:
            if k not in allowed:
                self.fail(f"{path}.{k}", f"unknown key; allowed keys are {sorted(allowed)}")


def _line_map(text: str) -> dict:
    """Field path -> line number, for error messages (best effort)."""
    out = {}
    try:
        node = yaml.compose(text)
    except yaml.YAMLError:
        return out

    def walk(n, path):
        if isinstance(n, yaml.MappingNode):
            for k, v in n.value:
                p = f"{path}.{k.value}" if path else str(k.value)
                out[p] = k.start_mark.line + 1
                walk(v, p)
        elif isinstance(n, yaml.SequenceNode):
            for i, v in enumerate(n.value):
                p = f"{path}[{i}]"
                out[p] = v.start_mark.line + 1
                walk(v, p)
    walk(node, "")
    return out


def read_yaml(path: str | Path) -> tuple[dict, dict]:
    """Parse a YAML file into (mapping, line map). Raises SpecError on any failure."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise SpecError([f"{path}: cannot read file ({e.strerror or e})"])
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f"{path}:{mark.line + 1}" if mark else str(path)
        raise SpecError([f"{where}: not valid YAML ({getattr(e, 'problem', e)})"])
    if not isinstance(data, dict):
        raise SpecError([f"{path}: top level must be a mapping, found {type(data).__name__}"])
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
                "friction_velocity", "normal", "cache_margin"}
ELEMENT_KEYS = {"type", "points", "stiffness", "eps_star", "rest_length", "damping",
                "tension_only", "enabled", "scale"}
POINT_KEYS = {"body", "point"}
LOAD_KEYS = {"type", "joint", "body", "point", "direction", "frame", "value", "table", "ramp"}
INTEGRATOR_KEYS = {"dt", "dt_min", "dt_max", "theta", "t_end", "output_dt", "newton_tol",
                   "max_newton", "max_depth_step", "dt_force", "position_tol"}
LIMIT_KEYS = {"max_penetration", "box", "max_speed"}
PRIMITIVES = ("sphere", "box", "cylinder", "socket")


def _check_table(c: _Checker, d: dict, path: str):
    """A time function: `value` (constant), `table` [[t, v], ...] or `ramp`."""
    n = sum(k in d for k in ("value", "table", "ramp"))
    if n != 1:
        c.fail(path, "expected exactly one of value, table, ramp")
        return None
    if "value" in d:
        v = c.number(d, "value", path, required=True)
        return None if v is None else [[0.0, v]]
    if "table" in d:
        tab = d["table"]
        ok = (isinstance(tab, list) and len(tab) >= 1 and
              all(isinstance(r, (list, tuple)) and len(r) == 2 and
                  all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in r) for r in tab))
        if not ok:
            c.fail(f"{path}.table", f"found {tab!r:.60}; expected a list of [time_s, value] pairs")
            return None
        ts = [float(r[0]) for r in tab]
        if any(b < a for a, b in zip(ts, ts[1:])):
            c.fail(f"{path}.table", "times must be non-decreasing")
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


def validate_scene(data: dict, source: str = "<scene>", lines: dict | None = None,
                   base_dir: Path | None = None) -> dict:
    """Check a scene mapping; return it normalised (defaults filled). Raises SpecError."""
    c = _Checker(source, lines)
    base_dir = Path(base_dir or ".")
    data = c.mapping(data, "scene")
    c.known_keys(data, "scene", SCENE_KEYS)
    out: dict = {"name": str(data.get("name", Path(source).stem))}
    out["gravity"] = c.vector(data, "gravity", "scene", default=[0.0, 0.0, 0.0])

    integ = c.mapping(data.get("integrator", {}), "integrator")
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
        "dt_force": c.number(integ, "dt_force", "integrator", default=1e-6, positive=True),
        "max_depth_step": c.number(integ, "max_depth_step", "integrator", default=0.02, positive=True),
        "max_newton": int(c.number(integ, "max_newton", "integrator", default=10, positive=True) or 10),
    }
    th = out["integrator"]["theta"]
    if th is not None and not 0.5 <= th <= 1.0:
        c.fail("integrator.theta", f"found {th}; expected 0.5 <= theta <= 1")

    lim = c.mapping(data.get("limits", {}), "limits")
    c.known_keys(lim, "limits", LIMIT_KEYS)
    out["limits"] = {
        "max_penetration": c.number(lim, "max_penetration", "limits", default=1.0, positive=True),
        "box": c.number(lim, "box", "limits", default=1000.0, positive=True),
        "max_speed": c.number(lim, "max_speed", "limits", default=1e5, positive=True),
    }

    bodies_in = c.mapping(data.get("bodies", {}), "bodies")
    if not bodies_in:
        c.fail("bodies", "missing or empty; expected at least one body")
    bodies = {}
    for name, b in bodies_in.items():
        p = f"bodies.{name}"
        if name == "world":
            c.fail(p, "'world' is reserved for the fixed frame")
            continue
        b = c.mapping(b, p)
        c.known_keys(b, p, BODY_KEYS)
        m = c.mapping(b.get("mesh", {}), f"{p}.mesh")
        if "mesh" not in b:
            c.fail(f"{p}.mesh", "missing; expected {primitive: ...} or {file: ...}")
        c.known_keys(m, f"{p}.mesh", MESH_KEYS)
        mesh = dict(m)
        if "file" in m:
            f = Path(str(m["file"]))
            f = f if f.is_absolute() else base_dir / f
            if not f.is_file():
                c.fail(f"{p}.mesh.file", f"mesh file {f} does not exist")
            mesh["file"] = str(f)
            mesh["units"] = c.choice(m, "units", f"{p}.mesh", ("mm", "m", "cm", "um"), default="mm")
        elif "primitive" in m:
            prim = c.choice(m, "primitive", f"{p}.mesh", PRIMITIVES, required=True)
            if prim in ("sphere", "cylinder", "socket"):
                mesh["radius"] = c.number(m, "radius", f"{p}.mesh", required=True, positive=True)
            if prim == "box":
                mesh["extents"] = c.vector(m, "extents", f"{p}.mesh", required=True)
                if mesh["extents"] and min(mesh["extents"]) <= 0:
                    c.fail(f"{p}.mesh.extents", "expected three positive lengths (mm)")
            if prim == "cylinder":
                mesh["height"] = c.number(m, "height", f"{p}.mesh", required=True, positive=True)
            if prim == "socket":
                mesh["inner_radius"] = c.number(m, "inner_radius", f"{p}.mesh", required=True, positive=True)
            mesh["subdivisions"] = int(c.number(m, "subdivisions", f"{p}.mesh", default=4, positive=True) or 4)
        elif "mesh" in b:
            c.fail(f"{p}.mesh", "expected a 'primitive' or a 'file' entry")
        fixed = b.get("fixed", False)
        if not isinstance(fixed, bool):
            c.fail(f"{p}.fixed", f"found {fixed!r}; expected true or false")
        if not fixed and ("density" in b) == ("mass" in b):
            c.fail(p, "a free body needs exactly one of density (g/cm^3) or mass (g)")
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
                c.fail(f"{p}.quaternion", "expected a non-zero quaternion [w, x, y, z]")
        bodies[name] = body
    out["bodies"] = bodies
    names = set(bodies) | {"world"}

    def body_ref(d, key, path, required=True):
        v = d.get(key)
        if v is None:
            if required:
                c.fail(f"{path}.{key}", "missing; expected a body name")
            return None
        if v not in names:
            c.fail(f"{path}.{key}", f"unknown body {v!r}; known bodies: {sorted(names)}")
            return None
        return v

    joints = {}
    for name, j in c.mapping(data.get("joints", {}), "joints").items():
        p = f"joints.{name}"
        j = c.mapping(j, p)
        c.known_keys(j, p, JOINT_KEYS)
        jt = c.choice(j, "type", p, ("revolute", "prismatic", "weld"), required=True)
        par = body_ref(j, "parent", p)
        chi = body_ref(j, "child", p)
        if par is not None and par == chi:
            c.fail(p, f"a joint cannot connect {par!r} to itself")
        axis = c.vector(j, "axis", p, default=[0.0, 0.0, 1.0])
        if axis is not None and sum(x * x for x in axis) < 1e-18:
            c.fail(f"{p}.axis", "expected a non-zero direction")
        joints[name] = {
            "type": jt, "parent": par, "child": chi,
            "anchor": c.vector(j, "anchor", p, required=(jt != "weld"), default=None),
            "axis": axis,
            "stiffness": c.number(j, "stiffness", p, default=1e6, positive=True),
            "rotational_stiffness": c.number(j, "rotational_stiffness", p, default=1e8, positive=True),
            "damping": c.number(j, "damping", p, default=None, min_value=0.0),
            "rotational_damping": c.number(j, "rotational_damping", p, default=None, min_value=0.0),
            "angle": c.number(j, "angle", p, default=None),
        }
    out["joints"] = joints

    contacts = []
    for i, ct in enumerate(data.get("contacts", []) or []):
        p = f"contacts[{i}]"
        ct = c.mapping(ct, p)
        c.known_keys(ct, p, CONTACT_KEYS)
        bs = ct.get("bodies")
        if not (isinstance(bs, list) and len(bs) == 2):
            c.fail(f"{p}.bodies", f"found {bs!r}; expected two body names")
            continue
        for k, bn in enumerate(bs):
            if bn not in bodies:
                c.fail(f"{p}.bodies[{k}]", f"unknown body {bn!r}; known bodies: {sorted(bodies)}")
        if bs[0] == bs[1]:
            c.fail(f"{p}.bodies", "a body cannot contact itself")
        contacts.append({
            "name": str(ct.get("name", f"{bs[0]}_{bs[1]}")), "bodies": list(bs),
            "stiffness": c.number(ct, "stiffness", p, default=1000.0, positive=True),
            "exponent": c.number(ct, "exponent", p, default=1.0, positive=True),
            "damping": c.number(ct, "damping", p, default=1.0, min_value=0.0),
            "friction": c.number(ct, "friction", p, default=0.0, min_value=0.0),
            "friction_velocity": c.number(ct, "friction_velocity", p, default=0.1, positive=True),
            "grid": int(c.number(ct, "grid", p, default=48, positive=True) or 48),
            "normal": c.choice(ct, "normal", p, ("p1p2", "smooth"), default="p1p2"),
            "cache_margin": c.number(ct, "cache_margin", p, default=0.0, min_value=0.0),
        })
    out["contacts"] = contacts

    elements = {}
    for name, e in c.mapping(data.get("elements", {}), "elements").items():
        p = f"elements.{name}"
        e = c.mapping(e, p)
        c.known_keys(e, p, ELEMENT_KEYS)
        et = c.choice(e, "type", p, ("ligament", "spring"), required=True)
        pts = e.get("points")
        plist = []
        if not isinstance(pts, list) or len(pts) < 2:
            c.fail(f"{p}.points", f"found {pts!r:.60}; expected a list of at least 2 points")
        else:
            for k, pt in enumerate(pts):
                pp = f"{p}.points[{k}]"
                pt = c.mapping(pt, pp)
                c.known_keys(pt, pp, POINT_KEYS)
                plist.append({"body": body_ref(pt, "body", pp),
                              "point": c.vector(pt, "point", pp, required=True)})
        rl = e.get("rest_length", "initial")
        if rl != "initial":
            rl = c.number(e, "rest_length", p, positive=True)
        el = {
            "type": et, "points": plist, "rest_length": rl,
            "stiffness": c.number(e, "stiffness", p, required=True, positive=True),
            "eps_star": c.number(e, "eps_star", p, required=(et == "ligament"), positive=True),
            "damping": c.number(e, "damping", p, default=None, min_value=0.0),
            "tension_only": bool(e.get("tension_only", et == "ligament")),
            "enabled": bool(e.get("enabled", True)),
            "scale": c.number(e, "scale", p, default=1.0, min_value=0.0),
        }
        elements[name] = el
    out["elements"] = elements

    loads = []
    for i, ld in enumerate(data.get("loads", []) or []):
        p = f"loads[{i}]"
        ld = c.mapping(ld, p)
        c.known_keys(ld, p, LOAD_KEYS)
        lt = c.choice(ld, "type", p, ("joint_displacement", "joint_force", "point_force"), required=True)
        item = {"type": lt, "table": _check_table(c, ld, p)}
        if lt in ("joint_displacement", "joint_force"):
            jn = ld.get("joint")
            if jn not in joints:
                c.fail(f"{p}.joint", f"unknown joint {jn!r}; known joints: {sorted(joints)}")
            elif joints[jn]["type"] != "prismatic":
                c.fail(f"{p}.joint", f"{lt} needs a prismatic joint; {jn!r} is {joints[jn]['type']}")
            item["joint"] = jn
        else:
            item["body"] = body_ref(ld, "body", p)
            if item["body"] == "world":
                c.fail(f"{p}.body", "a point force acts on a body, not on 'world'")
            item["point"] = c.vector(ld, "point", p, default=[0.0, 0.0, 0.0])
            item["direction"] = c.vector(ld, "direction", p, required=True)
            item["frame"] = c.choice(ld, "frame", p, ("body", "world"), default="world")
        loads.append(item)
    out["loads"] = loads
    if c.problems:
        raise SpecError(c.problems)
    return out


def load_scene(path: str | Path) -> dict:
    """Read and validate a scene YAML file."""
    data, lines = read_yaml(path)
    return validate_scene(data, str(path), lines, base_dir=Path(path).parent)
