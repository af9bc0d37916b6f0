"""The finger model builder: params/finger.yaml (structures by landmark name) -> scene spec.

Bodies, joints, contacts, ligaments, ORL, FDP and the palmar-plate force of MODEL.md
sections 1-4 are generated from the bone meshes, their landmark files and
meshes/assembly.yaml. Every attachment is a landmark name (plus an optional offset in
mm, body frame); nothing is a bare coordinate. The result is an ordinary scene dict
that `spec.validate_scene` checks and `compile.compile_scene` compiles.
"""
from __future__ import annotations

from pathlib import Path

from ..spec import SpecError, load_yaml, read_yaml

SIDES = ("ulnar", "radial")
JOINT_BONES = {"pip": ("pp", "mp", "vp_pip"), "dip": ("mp", "dp", "vp_dip")}
# element -> (landmark on the proximal bone, landmark on the distal bone or plate)
LIGAMENT_SITES = {
    "pcl_dorsal": ("pcl_origin_dorsal_{s}", "pcl_insertion_dorsal_{s}"),
    "pcl_central": ("pcl_origin_central_{s}", "pcl_insertion_central_{s}"),
    "pcl_palmar": ("pcl_origin_palmar_{s}", "pcl_insertion_palmar_{s}"),
    "acl_dorsal": ("acl_origin_{s}", "acl_insertion_{s}"),
    "check_rein": ("cr_{j}_{s}", "cr_attach_{s}"),     # proximal bone diaphysis -> plate
}


class Landmarks:
    """Landmark points of every body (mm, body frame), loaded from <mesh dir>/*_landmarks.yaml."""

    def __init__(self, mesh_dir: Path, assembly: dict):
        self.points = {}
        for body, entry in assembly["bodies"].items():
            d = load_yaml((mesh_dir / entry["landmarks"]).read_text())
            self.points[body] = {k: [float(x) for x in v] for k, v in d["landmarks"].items()}

    def get(self, body: str, name: str, where: str, offset=None):
        try:
            p = list(self.points[body][name])
        except KeyError:
            known = sorted(self.points.get(body, {}))
            raise SpecError([f"{where}: body {body!r} has no landmark {name!r}; known: {known}"])
        if offset is not None:
            p = [a + float(b) for a, b in zip(p, offset)]
        return p


def _world(assembly, body, p):
    """Point in a body frame -> PP (world) frame at the assembled pose (frames are parallel)."""
    pos = assembly["bodies"][body]["position"]
    return [a + b for a, b in zip(pos, p)]


FINGER_KEYS = {"name", "kind", "meshes", "density", "mass_scale", "contact", "integrator", "limits",
               "plate_force", "ligaments", "orl", "fdp", "drive", "load_ramp_s", "hinge", "welds", "holds",
               "gravity", "protocols", "estimates", "pose", "rest_lengths"}
ELEMENT_KEYS = {"type", "k", "eps_star", "enabled", "scale", "rest_length", "damping"}


def is_finger_params(data) -> bool:
    """A finger parameter file (params/finger.yaml style) rather than a generic scene."""
    return isinstance(data, dict) and (data.get("kind") == "finger" or "ligaments" in data)


def _mesh_set(finger: dict, base_dir: Path):
    """(mesh folder, its assembly.yaml, its landmarks) of a finger parameter mapping."""
    mesh_dir = (base_dir / finger.get("meshes", "../meshes")).resolve()
    assembly = load_yaml((mesh_dir / "assembly.yaml").read_text())
    return mesh_dir, assembly, Landmarks(mesh_dir, assembly)


def build_scene(finger: dict, source: str, base_dir: Path) -> dict:
    """Scene dict (YAML units) from a finger parameter mapping."""
    unknown = sorted(set(finger) - FINGER_KEYS)
    if unknown:
        raise SpecError([f"{source}: {k}: unknown key; expected one of {sorted(FINGER_KEYS)}" for k in unknown])
    mesh_dir, assembly, lm = _mesh_set(finger, base_dir)
    dens = finger.get("density", {})
    # quasi-static mass scaling: inertia forces stay negligible at flexion rates, and heavier
    # bodies let the implicit steps grow (results must not change when the ramp is halved)
    mscale = float(finger.get("mass_scale", 1.0))
    scene: dict = {"name": finger.get("name", "finger"), "integrator": dict(finger.get("integrator", {})),
                   "limits": dict(finger.get("limits", {})), "gravity": finger.get("gravity", [0, 0, 0])}
    bodies = {}
    for body, entry in assembly["bodies"].items():
        b = {"mesh": {"file": str(mesh_dir / entry["mesh"]), "units": "mm"},
             "position": entry["position"], "quaternion": entry["quaternion"]}
        if body == "pp":
            b["fixed"] = True
        else:
            b["density"] = mscale * dens.get("plate" if body.startswith("vp") else "bone", 1.9)
        bodies[body] = b
    # the FDP slider: a small block on PP whose axial position is the FDP excursion
    slider_at = lm.get("pp", "fdp_slider", f"{source}: fdp")
    bodies["fdp_slider"] = {"mesh": {"primitive": "box", "extents": [2.0, 1.0, 1.0]},
                            "density": mscale * dens.get("slider", 1.0),
                            "position": _world(assembly, "pp", slider_at)}
    scene["bodies"] = bodies
    joints = {}
    for plate, h in assembly["hinges"].items():
        anchor = _world(assembly, h["parent"], lm.get(h["parent"], h["point_in_parent"], f"{source}: hinges"))
        joints[f"{plate}_hinge"] = {"type": "revolute", "parent": h["parent"], "child": plate,
                                    "anchor": anchor, "axis": h["axis"], **(finger.get("hinge") or {})}
    joints["fdp_slide"] = {"type": "prismatic", "parent": "pp", "child": "fdp_slider",
                           "anchor": bodies["fdp_slider"]["position"], "axis": [-1.0, 0.0, 0.0]}
    welds = finger.get("welds") or {}
    for key, jtype in (("welds", "weld"), ("holds", "hold")):
        for name in finger.get(key) or {}:
            if name not in JOINT_BONES or (jtype == "hold" and name in welds):
                raise SpecError([f"{source}: {key}.{name}: expected pip or dip"
                                 + (", not also welded" if jtype == "hold" else "")])
            prox, dist, _ = JOINT_BONES[name]
            # the bones are posed at its angle (see _pose): a weld holds that pose rigidly, a
            # hold only the flexion (the bones still seat)
            joints[f"{name}_{jtype}"] = {"type": jtype, "parent": prox, "child": dist,
                                         "anchor": bodies[dist]["position"], "axis": [0.0, 0.0, -1.0]}
    scene["joints"] = joints
    c = dict(finger.get("contact", {}))
    pairs = [("mp", "pp", "pip"), ("dp", "mp", "dip"), ("vp_pip", "pp", "vp_pip"), ("vp_dip", "mp", "vp_dip")]
    # per pair: contact.pairs.<name> overrides the shared values; enabled: false drops it
    per_pair = c.pop("pairs", None) or {}
    bad = sorted(set(per_pair) - {n for _, _, n in pairs})
    if bad or not all(isinstance(v, dict) for v in per_pair.values()):
        raise SpecError([f"{source}: contact.pairs: found {sorted(per_pair)}; expected mappings under "
                         f"{[n for _, _, n in pairs]}"])
    # a welded joint's bones are one rigid body: their contact would only be an internal
    # force (and, posed rigidly past the flexion recess, a spurious penetration), so it goes
    welded = set(finger.get("welds") or {})
    scene["contacts"] = []
    for a, b, n in pairs:
        own = {**c, **per_pair.get(n, {})}
        if n not in welded and own.pop("enabled", True):
            scene["contacts"].append({"name": n, "bodies": [a, b], **own})
    elements = {}
    ligs = finger.get("ligaments", {})
    for j, (prox, dist, plate) in JOINT_BONES.items():
        for el, sides in (ligs.get(j) or {}).items():
            if el not in LIGAMENT_SITES:
                raise SpecError([f"{source}: ligaments.{j}.{el}: unknown element; expected one of "
                                 f"{sorted(LIGAMENT_SITES)}"])
            for s in SIDES:
                par = (sides or {}).get(s)
                if par is None:
                    continue
                where = f"{source}: ligaments.{j}.{el}.{s}"
                o_name, i_name = (x.format(s=s, j=j) for x in LIGAMENT_SITES[el])
                b_in = plate if el == "check_rein" else dist
                pts = [{"body": prox, "point": lm.get(prox, o_name, where)},
                       {"body": b_in, "point": lm.get(b_in, i_name, where)}]
                elements[f"{j}_{el}_{s}"] = _element(par, pts, where, _path_length(assembly, pts))
    orl = finger.get("orl") or {}
    for s in SIDES:
        if orl.get(s) is None:
            continue
        where = f"{source}: orl.{s}"
        pts = [{"body": "dp", "point": lm.get("dp", f"terminal_tendon_{s}", where)}]
        pts += [{"body": "mp", "point": lm.get("mp", f"orl_path_{k}_{s}", where)} for k in range(2, 10)]
        pts.append({"body": "pp", "point": lm.get("pp", f"orl_{s}", where)})
        elements[f"orl_{s}"] = _element(orl[s], pts, where, _path_length(assembly, pts))
    fdp = finger.get("fdp")
    if fdp is not None:
        where = f"{source}: fdp"
        route = ([("dp", "fdp_insertion")] + [("vp_dip", f"a5_pulley_{k}") for k in (1, 2)] +
                 [("mp", f"a4_pulley_{k}") for k in (1, 2, 3, 4)] +
                 [("vp_pip", f"a3_pulley_{k}") for k in (1, 2)] + [("pp", "a2_pulley")])
        pts = [{"body": b, "point": lm.get(b, n, where)} for b, n in route]
        pts.append({"body": "fdp_slider", "point": [0.0, 0.0, 0.0]})
        elements["fdp"] = _element(fdp, pts, where)
    scene["elements"] = elements
    loads = []
    pf = float(finger.get("plate_force", 0.1))
    for plate in ("vp_pip", "vp_dip"):
        if pf > 0:
            p = lm.get(plate, "normal_point", f"{source}: plate_force")
            d = lm.get(plate, "normal_dir", f"{source}: plate_force")
            # presses the plate onto the condyles: along its dorsal normal, 2 x 0.1 N (both sides)
            # ramped in over `load_ramp_s`: the light plates would otherwise be thrown at the heads
            ramp = float(finger.get("load_ramp_s", 0.05))
            loads.append({"type": "point_force", "body": plate, "point": p, "direction": d,
                          "frame": "body", "table": [[0.0, 0.0], [ramp, 2 * pf]]})
    drive = finger.get("drive")
    if drive is not None:
        # drive.type: displacement (slider position, mm) or force (FDP tension, N); without
        # it a ramp/table is a displacement and a value a force
        d = dict(drive)
        kind = d.pop("type", None) or ("displacement" if "ramp" in d or "table" in d else "force")
        if kind not in ("displacement", "force"):
            raise SpecError([f"{source}: drive.type: found {kind!r}; expected displacement or force"])
        loads.append({"type": "joint_displacement" if kind == "displacement" else "joint_force",
                      "joint": "fdp_slide", **d})
    scene["loads"] = loads
    at = {"bodies": {b: {"position": v["position"]} for b, v in bodies.items()}}
    scene["_explicit_rest"] = {n for n, e in elements.items() if isinstance(e.get("rest_length"), (int, float))}
    for e in elements.values():
        if not isinstance(e.get("rest_length"), (int, float)):
            # rest lengths belong to the extended assembly, whatever pose the run starts in
            e["rest_length"] = _path_length(at, e["points"])
    _rest_pose_lengths(scene, finger, assembly, lm, source)
    _pose(scene, finger, assembly, lm, source)
    scene.pop("_explicit_rest")
    return scene


def joint_axes(finger: dict, source: str, base_dir: Path) -> dict:
    """{joint: (proximal bone, point, distal bone, point)}: the joint's axis centre in both
    bones' mesh frames (they coincide at the assembly). Their distance in a run is how far
    the joint has slid off its axis (finger/measures.py)."""
    _, assembly, lm = _mesh_set(finger, base_dir)
    out = {}
    for j, (prox, dist) in (("pip", ("pp", "mp")), ("dip", ("mp", "dp"))):
        c = lm.get(prox, f"{j}_axis_center", f"{source}: {j}")
        w = _world(assembly, prox, c)
        out[j] = (prox, list(c), dist, [a - b for a, b in zip(w, assembly["bodies"][dist]["position"])])
    return out


def _rot_z(deg):
    import math
    a = math.radians(deg)
    return [[math.cos(a), -math.sin(a), 0.0], [math.sin(a), math.cos(a), 0.0], [0.0, 0.0, 1.0]]


_SOLIDS: dict = {}


def _solid(path):
    """manifold3d solid of a mesh file, loaded once per path and process."""
    import trimesh
    from ..geometry.primitives import manifold_from_arrays
    key = str(path)
    if key not in _SOLIDS:
        m = trimesh.load(path)
        _SOLIDS[key] = manifold_from_arrays(m.vertices, m.faces)
    return _SOLIDS[key]


def _model_contact_mesh(body):
    """(ContactMesh, body-frame origin in the file's frame) of a body as the compiled model
    holds it (compile.body_contact_mesh). Cached per mesh entry."""
    from ..compile import body_contact_mesh, load_mesh
    key = (repr(sorted(body["mesh"].items())), bool(body.get("fixed")))
    if key not in _MODEL_MESHES:
        _MODEL_MESHES[key] = body_contact_mesh(load_mesh(body["mesh"], "seat"), bool(body.get("fixed")),
                                               str(body["mesh"].get("file")))
    return _MODEL_MESHES[key]


_MODEL_MESHES: dict = {}    # (ContactMesh, COM offset) per mesh entry, see _model_contact_mesh
_SEATS: dict = {}      # seated plate transforms, per geometry and pose (see _pose_transforms)
K_SEAT = 300          # half-degrees: a plate hangs up to ~150 deg back from its bone in deep flexion


def _seat_plate(bodies, hinge, plate, head_body, T):
    """The plate turned back about its hinge up to 150 deg to the first angle (0.5 deg
    resolution) where it clears the head. Overlaps are exact CSG volumes: a plate turned
    with its distal bone can lie deep inside the head, beyond what the contact kernel models."""
    import numpy as np
    import trimesh
    parent = hinge["parent"]
    Rp, tp = T[parent]
    a = Rp @ np.array(hinge["anchor"], float) + tp
    ax = Rp @ np.array(hinge["axis"], float)
    R0, t0 = T[plate]

    def origin(b, R, t):         # where body b's mesh origin goes under (R, t)
        return R @ np.array(bodies[b]["position"], float) + t

    def placed(b, R, t):
        M = np.zeros((3, 4))
        M[:, :3] = R
        M[:, 3] = origin(b, R, t)
        return _solid(bodies[b]["mesh"]["file"]).transform(M)

    head = placed(head_body, *T[head_body])
    body = placed(plate, R0, t0)

    def turned(k):                       # k half-degrees back about the hinge
        Tk = trimesh.transformations.rotation_matrix(np.radians(0.5 * k), ax, a)
        return Tk[:3, :3] @ R0, Tk[:3, :3] @ (t0 - a) + a, np.ascontiguousarray(Tk[:3, :])

    def overlap(k):
        return (head ^ body.transform(turned(k)[2])).volume()

    def kernel(k):
        """(surface crossings found, inside flood leaked) by the contact kernel at k, on the
        meshes as the model holds them (same loader, free bodies about their COM: at a grazing
        pose the verdict depends on vertex order and rounding). It finds crossings where CSG
        finds no volume when the plate's conforming face lies on the head (deep flexion), and
        its inside flood can leak there."""
        from ..contact.volume import MAX_PIECES, PIECE_COLS, STATUS_DEEP, new_leaf_cache, overlap_pieces
        Rk, tk, _ = turned(k)
        Rh, th = T[head_body]
        (pa, ca), (pb, cb) = _model_contact_mesh(bodies[plate]), _model_contact_mesh(bodies[head_body])
        ta = origin(plate, Rk, tk) + Rk @ ca
        tb = origin(head_body, Rh, th) + Rh @ cb
        diag = np.zeros(8, np.int64)
        _, status = overlap_pieces(pa.arrays(), pb.arrays(), np.ascontiguousarray(Rk.T @ Rh),
                                   np.ascontiguousarray(Rk.T @ (tb - ta)), 16, np.zeros((MAX_PIECES, PIECE_COLS)),
                                   diag, 0, *new_leaf_cache())
        return diag[2] > 0, status == STATUS_DEEP

    def seat(j):
        """The first clear half-degree j; a grazing seat is pressed into the head instead, by
        the fraction of the last half-degree that gives an overlap of 1e-4 to 1e-3 mm^3 (a
        few um deep), which the contact resolves in its first steps. Where the kernel's flood
        leaks at that pressed seat (on some triangulations; the run would stop at t = 0), the
        clear seat j, or the first half-degree beyond it where the flood holds."""
        if j == 0 or not kernel(j)[0]:
            return turned(j)[:2]
        lo, hi = j - 1.0, float(j)              # overlap at lo, clear at hi
        for _ in range(30):
            mid = 0.5 * (lo + hi)
            v = overlap(mid)
            if 1e-4 <= v <= 1e-3:
                break
            lo, hi = (mid, hi) if v > 1e-3 else (lo, mid)
        else:
            mid = lo
        if not kernel(mid)[1]:
            return turned(mid)[:2]
        for k in range(j, min(j + 20, K_SEAT) + 1):
            if overlap(k) <= 1e-6 and not kernel(k)[1]:
                return turned(k)[:2]
        import warnings
        warnings.warn(f"{plate}: no seat within 10 deg past the first clear angle where the contact "
                      "kernel's inside flood holds; the run will likely stop at t = 0", stacklevel=2)
        return turned(mid)[:2]

    # 2-deg steps to the first clear angle, then the first clear half-degree before it;
    # beyond the joint's range no angle clears: the least overlap then
    least = (np.inf, 0)
    for k in range(0, K_SEAT + 1, 4):
        v = overlap(k)
        if v <= 1e-6:
            for j in range(max(0, k - 3), k):
                if overlap(j) <= 1e-6:
                    return seat(j)
            return seat(k)
        least = min(least, (v, k))
    return turned(least[1])[:2]


def _pose_transforms(scene, assembly, lm, pose, source):
    """Rigid transform (R, t) per body (world point -> R p + t) that flexes the PIP and DIP
    by pose[j] degrees from the assembly, plates seated on their heads."""
    import numpy as np
    bodies = scene["bodies"]
    T = {b: (np.eye(3), np.zeros(3)) for b in bodies}
    distal = {"pip": ("mp", "vp_pip", "dp", "vp_dip"), "dip": ("dp", "vp_dip")}
    centre = {"pip": np.array(_world(assembly, "pp", lm.get("pp", "pip_axis_center", f"{source}: pose"))),
              "dip": np.array(_world(assembly, "mp", lm.get("mp", "dip_axis_center", f"{source}: pose")))}
    for j in ("pip", "dip"):
        if not pose.get(j):
            continue
        Rm, tm = T[JOINT_BONES[j][0]]
        c = Rm @ centre[j] + tm                     # the axis centre moves with the proximal bone
        Rj = np.array(_rot_z(-pose[j]))
        for b in distal[j]:
            R, t = T[b]
            T[b] = (Rj @ R, Rj @ (t - c) + c)
    # a plate turned with its distal bone would cut into the proximal head: turn it back
    # about its hinge until it just clears the head (it slides under the head in flexion)
    for j, plate in (("pip", "vp_pip"), ("dip", "vp_dip")):
        if plate in bodies and any(pose.get(k) for k in ("pip", "dip")):
            head, hinge = JOINT_BONES[j][0], scene["joints"][f"{plate}_hinge"]
            # the seat depends on geometry and pose only: every model built in a process
            # (overlays, sweeps, the range-mode rest lengths) reuses it
            key = (str(bodies[plate]["mesh"]["file"]), str(bodies[head]["mesh"]["file"]),
                   tuple(bodies[plate]["position"]), tuple(bodies[head]["position"]),
                   tuple(hinge["anchor"]), tuple(hinge["axis"]), hinge["parent"],
                   *(a.tobytes() for b in (plate, head, hinge["parent"]) for a in T[b]))
            if key not in _SEATS:
                _SEATS[key] = _seat_plate(bodies, hinge, plate, head, T)
            T[plate] = _SEATS[key]
    return T


def _posed_lengths(scene, T):
    """Length (mm) of every ligament path with the bodies moved by the transforms T."""
    import numpy as np
    bodies = scene["bodies"]
    out = {}
    for name, e in scene["elements"].items():
        w = []
        for p in e["points"]:
            R, t = T[p["body"]]
            w.append(R @ (np.array(bodies[p["body"]]["position"], float) + np.array(p["point"], float)) + t)
        out[name] = float(sum(np.linalg.norm(b - a) for a, b in zip(w[:-1], w[1:])))
    return out


def _rest_pose_lengths(scene, finger, assembly, lm, source):
    """Rest lengths from the mechanostat (MODEL.md section 3) on the rigidly posed bones, for
    every ligament (not the FDP) without an explicit rest_length:

    - mode rest_pose ({mode: rest_pose, pip: 30, dip: 15}): strain eps*/4 at the rest pose
      with the table's eps*: l0 = l_rest / (1 + eps*/4);
    - mode range (also range: {pip: 100, dip: 80}, steps: 20): l_rest at the rest pose and
      l_max the longest length over the range of motion, both joints flexed together from
      extension to the range's angles; then eps* = 4 (l_max - l_rest) / (5 l_rest - l_max),
      l0 = 4 l_rest / (eps* + 4), so each ligament has strain eps*/4 at rest and 5 eps*/4 at
      its longest. A ligament that is longest at rest keeps the table's eps*. This is the
      geometric start of the estimate-ligaments iteration, with no simulation.

    The default, mode extended, takes the length at the extended assembly (zero strain)."""
    from ..forces.ligament import estimate_parameters
    rl = finger.get("rest_lengths") or {}
    mode = rl.get("mode", "extended")
    if mode == "extended":
        return
    if mode not in ("rest_pose", "range"):
        raise SpecError([f"{source}: rest_lengths.mode: found {mode!r}; expected extended, rest_pose or range"])
    todo = [name for name, e in scene["elements"].items()
            if e.get("type") == "ligament" and name != "fdp" and name not in scene.get("_explicit_rest", ())]
    if not todo:
        return      # every ligament has its own rest length (the estimates file): no posing needed
    pose = {"pip": float(rl.get("pip", 30.0)), "dip": float(rl.get("dip", 15.0))}
    rest = _posed_lengths(scene, _pose_transforms(scene, assembly, lm, pose, source))
    longest = dict(rest)
    if mode == "range":
        rng = rl.get("range") or {}
        end = {"pip": float(rng.get("pip", 100.0)), "dip": float(rng.get("dip", 80.0))}
        n = int(rl.get("steps", 20))
        if n < 1 or any(v <= 0 for v in end.values()):
            raise SpecError([f"{source}: rest_lengths.range/steps: expected positive angles and steps >= 1"])
        for k in range(n + 1):
            s = k / n
            L = _posed_lengths(scene, _pose_transforms(scene, assembly, lm,
                                                       {j: s * a for j, a in end.items()}, source))
            longest = {name: max(longest[name], L[name]) for name in L}
    for name in todo:
        e = scene["elements"][name]
        l_rest, l_max = rest[name], longest[name]
        if mode == "range" and l_max > l_rest * (1.0 + 1e-6):
            e["eps_star"], e["rest_length"] = estimate_parameters(l_rest, l_max)
        else:
            e["rest_length"] = 4.0 * l_rest / (float(e["eps_star"]) + 4.0)


def _pose(scene, finger, assembly, lm, source):
    """Start flexed: `pose: {pip: deg, dip: deg}` (a welded joint at its weld's angle). The bones
    distal to a joint turn about its axis centre (a landmark), about -z: flexion positive.
    The FDP's rest length (unless given) is its length in that pose: the tendon starts just
    taut, and excursion counts from the start."""
    import numpy as np
    from ..quat import quat_from_mat, quat_mul
    pose = {}
    for j, a in (finger.get("pose") or {}).items():
        if j not in JOINT_BONES or not isinstance(a, (int, float)):
            raise SpecError([f"{source}: pose.{j}: expected pip or dip with an angle in degrees"])
        pose[j] = float(a)
    # a welded joint is held at its weld's angle, whatever the starting pose says
    for key in ("welds", "holds"):
        for j, w in (finger.get(key) or {}).items():
            a = w.get("angle", 0.0) if isinstance(w, dict) else None
            if not isinstance(w, dict) or set(w) - {"angle"} or isinstance(a, bool) or not isinstance(a, (int, float)):
                raise SpecError([f"{source}: {key}.{j}: expected {{angle: degrees}}, found {w!r}"])
            pose[j] = float(a)
    if not any(pose.values()):
        return
    bodies, joints = scene["bodies"], scene["joints"]
    T = _pose_transforms(scene, assembly, lm, pose, source)
    fdp = scene["elements"].get("fdp")
    if fdp is not None and "fdp" not in scene["_explicit_rest"]:
        # the tendon starts just taut in the posed finger, not slack by the pose's excursion
        fdp["rest_length"] = _posed_lengths(scene, T)["fdp"]
    for b, (R, t) in T.items():
        if not (np.allclose(R, np.eye(3)) and np.allclose(t, 0.0)):    # a seated plate may only translate
            body = bodies[b]
            body["position"] = (R @ np.array(body["position"], float) + t).tolist()
            body["quaternion"] = quat_mul(quat_from_mat(R), np.array(body["quaternion"], float)).tolist()
    for jn, jt in joints.items():
        R, t = T[jt["parent"]]
        jt["anchor"] = (R @ np.array(jt["anchor"], float) + t).tolist()
        if jt["type"] != "prismatic":
            jt["axis"] = (R @ np.array(jt["axis"], float)).tolist()
    if "dip_weld" in joints:
        joints["dip_weld"]["anchor"] = bodies["dp"]["position"]
    if "pip_weld" in joints:
        joints["pip_weld"]["anchor"] = bodies["mp"]["position"]


def _path_length(assembly, pts) -> float:
    """Length (mm) of a path at the assembled pose (all body frames parallel to PP's)."""
    import math
    w = [_world(assembly, p["body"], p["point"]) for p in pts]
    return sum(math.dist(a, b) for a, b in zip(w[:-1], w[1:]))


def _element(par: dict, pts: list, where: str, length0: float | None = None) -> dict:
    if not isinstance(par, dict):
        raise SpecError([f"{where}: expected a mapping with k and eps_star"])
    bad = sorted(set(par) - ELEMENT_KEYS)
    if bad:
        raise SpecError([f"{where}.{k}: unknown key; expected one of {sorted(ELEMENT_KEYS)}" for k in bad])
    e = {"type": par.get("type", "ligament"), "points": pts, "stiffness": par.get("k"),
         "eps_star": par.get("eps_star"), "enabled": par.get("enabled", True), "scale": par.get("scale", 1.0)}
    if e["type"] == "spring":
        # a linear stand-in for the ligament (the estimation's start): F = K eps, i.e.
        # k = K / l0 N/mm, tension only; K stays the ligament's (N)
        l0 = float(par["rest_length"]) if isinstance(par.get("rest_length"), (int, float)) else length0
        if not isinstance(par.get("k"), (int, float)) or not l0:
            raise SpecError([f"{where}: type spring needs k (N) and a rest length"])
        e["stiffness"] = float(par["k"]) / l0
        e["tension_only"] = True
        e.pop("eps_star")
    if "rest_length" in par:
        e["rest_length"] = par["rest_length"]
    if "damping" in par:
        e["damping"] = par["damping"]
    return e


def load_params(path: str | Path, overlays=(), sets=()) -> dict:
    """The finger parameter mapping of `path` with overlay files and --set edits applied,
    checked (finger.check: every problem at once, where the user wrote it)."""
    from .check import check_params
    from .overlay import apply_edits, deep_merge
    data, lines = read_yaml(path)
    edited = apply_edits(data, overlays, sets)
    est = edited.get("estimates")       # an edit may name another file, or none (null)
    sources = list(overlays or ())
    if isinstance(est, str) and est:
        # the estimate-ligaments output (eps*, l0 per ligament), merged under any user edit
        f = Path(path).parent / est
        if f.exists():
            edited = apply_edits(deep_merge(data, read_yaml(f)[0]), overlays, sets)
            sources.insert(0, f)
        else:       # a fresh copy before its first estimate-ligaments, or a misspelt name
            import warnings
            warnings.warn(f"{path}: estimates: {f} not found; the ligaments take the rest_lengths "
                          "mode's eps* and rest lengths", stacklevel=2)
    check_params(edited, str(path), Path(path).parent, lines, sources, sets)
    return edited


def load_finger(path: str | Path, overlays=(), sets=()) -> dict:
    """Read params/finger.yaml (+ overlays, --set edits) and return the scene dict."""
    data = load_params(path, overlays, sets)
    return build_scene(data, str(path), Path(path).parent)
