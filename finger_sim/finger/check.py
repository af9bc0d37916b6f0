"""Check of a finger parameter mapping's own fields before the scene is built: every problem
at once, named as the user wrote it (`params/finger.yaml:8: density.bone: ...`, or the
`--set` edit or overlay file that gave the value), not as the generated scene calls it.

The scene validator (spec.py) still checks the built scene; this catches what would make
the builder fail, be ignored, or be blamed on a generated name: unknown keys, the mesh
folder, densities, mass scale, start pose, rest lengths, contact laws, each ligament / ORL
/ FDP entry, the plate hinge and force, welds and holds, the drive, and protocol settings.
"""
from __future__ import annotations

from pathlib import Path

from ..spec import SpecError, _Checker, _is_number, _show, read_yaml
from .overlay import parse_set

ANGLE_RANGE = (-90.0, 180.0)      # deg, a start pose or rest angle a joint can be put in
# each protocol's settings (protocols.<name>.<key>), as the protocols read them
PROTOCOL_OPTIONS = {
    "flexion": {"rate", "end", "max_force", "max_depth", "stall_mm", "stall_deg", "max_offset"},
    "rest": {"t_end", "tol_deg"},
    "estimate-ligaments": {"tol", "max_iter", "hold_s", "steps", "seat_force", "start", "range", "write",
                           "start_pose", "residual_tol"},      # the last two retired (a warning)
    "force-hold": {"forces", "holds", "t_end", "drag"},
    "pcl-dorsal-cut": {"dip_angle", "force", "hold_s", "t_end", "drag"},
    "orl-sweep": {"scales", "lead_deg", "slope_range"},
    "acl-length": {"across_plate_mm"},
    "joint-moments": {"angles", "top"},
    "fha": {"joints", "smooth_order", "step_deg"},
    "moment-arms": {f"{j}_{k}" for j in ("pip", "dip") for k in ("ranges", "radius_mm", "thickness_mm")},
    "coordination": {"range"},
    "force-angle": {"forces", "step_deg"},
    "palmar-plate": {"gap_tol_mm"},
    "critical-angle-2d": {"sides", "step_deg", "theta_range"},
}
LIGAMENT_VALUES = {               # key: (lower bound, bound included)
    "k": (0.0, False), "eps_star": (0.0, False), "rest_length": (0.0, False),
    "damping": (0.0, True), "scale": (0.0, True)}


class _Where:
    """Where a field's value came from: the last --set or overlay that gave it, else the file."""

    def __init__(self, source: str, lines: dict, overlays, sets):
        self.file = _Checker(source, lines)       # its line_of: the field's line, or its parent's
        self.sets = [(".".join(parse_set(s)[0]), s) for s in sets or ()]
        self.files = list(overlays or ())
        self.overlays = None        # read on the first problem only

    def __call__(self, path: str) -> str:
        for key, text in reversed(self.sets):
            if path == key or path.startswith(key + ".") or key.startswith(path + "."):
                return f"--set {text}"
        if self.overlays is None:
            self.overlays = []
            for f in self.files:
                data, lines = read_yaml(f)
                self.overlays.append((data, _Checker(str(f), lines)))
        parts = path.split(".")
        for data, file in reversed(self.overlays):
            node = data
            for p in parts:
                if not isinstance(node, dict) or p not in node:
                    break
                node = node[p]
            else:
                return _at(file, path)
        return _at(self.file, path)


def _at(file: _Checker, path: str) -> str:
    line = file.line_of(path)
    return f"{file.source}:{line}" if line else file.source


def check_params(finger: dict, source: str, base_dir: Path, lines=None, overlays=(), sets=()) -> None:
    """Raise SpecError listing every problem of `finger`'s own fields (see the module)."""
    where = _Where(source, lines, overlays, sets)
    problems = []

    def fail(path, msg):
        problems.append(f"{where(path)}: {path}: {msg}")

    def number(d, key, path, lo=None, strict=False, hi=None, null_ok=False):
        if key not in d or (d[key] is None and null_ok):
            return
        v = d[key]
        bound = "" if lo is None else (f" > {lo:g}" if strict else f" >= {lo:g}")
        if hi is not None:
            bound = f" between {lo:g} and {hi:g}"
        if not _is_number(v) or (lo is not None and (v < lo or (strict and v == lo))) or (hi is not None and v > hi):
            fail(f"{path}.{key}" if path else key, f"found {_show(v)}; expected a number{bound}")

    def mapping(d, key, path, keys=None, null_ok=True):
        if key not in d or (d[key] is None and null_ok):
            return {}
        v = d[key]
        if not isinstance(v, dict):
            fail(path, f"found {_show(v)}; expected a mapping" + (f" of {', '.join(sorted(keys))}" if keys else ""))
            return {}
        for k in sorted(set(v) - set(keys or v), key=str):
            fail(f"{path}.{k}", f"unknown key; expected one of {sorted(keys)}")
        return v

    from .builder import FINGER_KEYS
    for k in sorted(set(finger) - FINGER_KEYS, key=str):
        fail(str(k), f"unknown key; expected one of {sorted(FINGER_KEYS)}")
    meshes = finger.get("meshes", "../meshes")
    if not isinstance(meshes, str):
        fail("meshes", f"found {_show(meshes)}; expected a folder name (relative to {base_dir})")
    else:
        folder = (Path(base_dir) / meshes).resolve()
        if not (folder / "assembly.yaml").is_file():
            what = "does not exist" if not folder.exists() else "has no assembly.yaml"
            fail("meshes", f"found {_show(meshes)}, but {folder} {what}; expected a mesh folder written by "
                           f"finger-sim make-geometry (pp/mp/dp/vp_pip/vp_dip meshes, landmarks, assembly.yaml), "
                           f"relative to {base_dir}")
    # null is "not given" only where the builder falls back to a default for it
    dens = mapping(finger, "density", "density", {"bone", "plate", "slider"}, null_ok=False)
    for k in ("bone", "plate", "slider"):
        number(dens, k, "density", 0.0, strict=True)
    number(finger, "mass_scale", "", 0.0, strict=True)
    pose = mapping(finger, "pose", "pose", {"pip", "dip"})
    for j in ("pip", "dip"):
        number(pose, j, "pose", ANGLE_RANGE[0], hi=ANGLE_RANGE[1])
    rl = mapping(finger, "rest_lengths", "rest_lengths", {"mode", "pip", "dip", "range", "steps"})
    if rl.get("mode", "extended") not in ("extended", "rest_pose", "range"):
        fail("rest_lengths.mode", f"found {_show(rl['mode'])}; expected extended, rest_pose or range")
    for j in ("pip", "dip"):
        number(rl, j, "rest_lengths", ANGLE_RANGE[0], hi=ANGLE_RANGE[1], null_ok=False)
    rng = mapping(rl, "range", "rest_lengths.range", {"pip", "dip"})
    for j in ("pip", "dip"):
        number(rng, j, "rest_lengths.range", 0.0, strict=True, null_ok=False)
    if "steps" in rl and not (isinstance(rl["steps"], int) and not isinstance(rl["steps"], bool) and rl["steps"] >= 1):
        fail("rest_lengths.steps", f"found {_show(rl['steps'])}; expected an integer >= 1")
    hinge = mapping(finger, "hinge", "hinge", {"stiffness", "rotational_stiffness", "damping", "rotational_damping"})
    for k in ("stiffness", "rotational_stiffness"):
        number(hinge, k, "hinge", 0.0, strict=True)
    for k in ("damping", "rotational_damping"):
        number(hinge, k, "hinge", 0.0)
    number(finger, "plate_force", "", 0.0)
    number(finger, "load_ramp_s", "", 0.0, strict=True)
    for key in ("welds", "holds"):
        for j, w in mapping(finger, key, key, {"pip", "dip"}).items():
            if not isinstance(w, dict) or set(w) - {"angle"}:
                fail(f"{key}.{j}", f"found {_show(w)}; expected {{angle: degrees}}")
            else:
                number(w, "angle", f"{key}.{j}", ANGLE_RANGE[0], hi=ANGLE_RANGE[1])
            if key == "holds" and j in (finger.get("welds") or {}):
                fail(f"holds.{j}", "the joint is also welded; expected a weld or a hold, not both")
    drive = mapping(finger, "drive", "drive", {"type", "ramp", "table", "value"})
    if drive.get("type", "displacement") not in ("displacement", "force"):
        fail("drive.type", f"found {_show(drive['type'])}; expected displacement or force")
    ramp = mapping(drive, "ramp", "drive.ramp", {"rate", "start_time", "start", "end"})
    number(ramp, "rate", "drive.ramp", 0.0, strict=True)
    number(ramp, "start_time", "drive.ramp", 0.0)
    for k in ("start", "end"):
        number(ramp, k, "drive.ramp")
    number(drive, "value", "drive")
    est = finger.get("estimates")
    if est is not None and not isinstance(est, str):
        fail("estimates", f"found {_show(est)}; expected a file name beside the params file, or null")
    contact = mapping(finger, "contact", "contact", null_ok=False)
    pairs = mapping(contact, "pairs", "contact.pairs", {"pip", "dip", "vp_pip", "vp_dip"})
    laws = [("contact", contact)] + [(f"contact.pairs.{n}", v) for n, v in pairs.items() if isinstance(v, dict)]
    for n, v in pairs.items():
        if v is not None and not isinstance(v, dict):
            fail(f"contact.pairs.{n}", f"found {_show(v)}; expected a mapping of the contact law's values")
    for path, law in laws:
        number(law, "stiffness", path, 0.0, strict=True)
        number(law, "exponent", path, 0.0, strict=True)
        number(law, "damping", path, 0.0)
    for name, o in mapping(finger, "protocols", "protocols", set(PROTOCOL_OPTIONS)).items():
        mapping({name: o}, name, f"protocols.{name}", PROTOCOL_OPTIONS.get(name))
    from .builder import ELEMENT_KEYS, JOINT_BONES, LIGAMENT_SITES, SIDES
    entries = []
    for j, structs in mapping(finger, "ligaments", "ligaments", set(JOINT_BONES), null_ok=False).items():
        if structs is None:
            continue
        if not isinstance(structs, dict):
            fail(f"ligaments.{j}", f"found {_show(structs)}; expected a mapping of {', '.join(sorted(LIGAMENT_SITES))}")
            continue
        for name, sides in structs.items():
            if name not in LIGAMENT_SITES:
                fail(f"ligaments.{j}.{name}", f"unknown element; expected one of {sorted(LIGAMENT_SITES)}")
                continue
            entries += [(f"ligaments.{j}.{name}.{side}", e)
                        for side, e in mapping(structs, name, f"ligaments.{j}.{name}", set(SIDES)).items()]
    entries += [(f"orl.{side}", e) for side, e in mapping(finger, "orl", "orl", set(SIDES)).items()]
    if finger.get("fdp") is not None:
        entries.append(("fdp", finger["fdp"]))
    for path, e in entries:
        if e is None:
            continue
        if not isinstance(e, dict):
            fail(path, f"found {_show(e)}; expected a mapping of {', '.join(sorted(ELEMENT_KEYS))}")
            continue
        for k in sorted(set(e) - ELEMENT_KEYS, key=str):
            fail(f"{path}.{k}", f"unknown key; expected one of {sorted(ELEMENT_KEYS)}")
        for k, (lo, incl) in LIGAMENT_VALUES.items():
            if k == "rest_length" and isinstance(e.get(k), str):
                continue            # a named rest length (e.g. initial): the builder resolves it
            number(e, k, path, lo, strict=not incl)
        if "enabled" in e and not isinstance(e["enabled"], bool):
            fail(f"{path}.enabled", f"found {_show(e['enabled'])}; expected true or false")
    if problems:
        raise SpecError(problems)
