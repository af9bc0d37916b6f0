"""Scene validation: a catalogue of malformed scenes, each rejected with a message that
names the file, the line, the exact field path, what was found and what is allowed;
several problems reported at once; YAML syntax errors with their line; and a fuzz test
(random YAML-able data never raises anything but SpecError)."""
import copy
import os
from pathlib import Path
import re

import numpy as np
import pytest
import trimesh
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from finger_sim.spec import SpecError, load_scene, validate_scene

BASE = {
    "name": "base",
    "integrator": {"dt": 1.0e-3, "t_end": 0.1, "output_dt": 0.01},
    "limits": {"max_penetration": 0.5},
    "bodies": {
        "base": {"mesh": {"primitive": "box", "extents": [20, 20, 2]}, "fixed": True,
                 "position": [0, 0, -1]},
        "ball": {"mesh": {"primitive": "sphere", "radius": 2, "subdivisions": 1}, "density": 1.9,
                 "position": [0, 0, 2.5]},
    },
    "joints": {"hinge": {"type": "revolute", "parent": "base", "child": "ball", "anchor": [0, 0, 2.5],
                         "axis": [0, 0, 1]},
               "slider": {"type": "prismatic", "parent": "world", "child": "ball", "anchor": [0, 0, 2.5],
                          "axis": [1, 0, 0]}},
    "contacts": [{"bodies": ["ball", "base"], "stiffness": 100}],
    "elements": {"lig": {"type": "ligament", "stiffness": 50, "eps_star": 0.03,
                         "points": [{"body": "base", "point": [5, 0, 0]}, {"body": "ball", "point": [0, 0, 1]}]}},
    "loads": [{"type": "point_force", "body": "ball", "point": [0, 0, 0], "direction": [0, 0, -1], "value": 1.0},
              {"type": "joint_displacement", "joint": "slider", "table": [[0, 0], [1, 0.1]]}],
}


def write(tmp_path, scene, name="scene.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(scene, sort_keys=False))
    return p


def problems_for(path):
    with pytest.raises(SpecError) as ei:
        load_scene(path)
    return ei.value.problems


def test_base_scene_is_valid(tmp_path):
    spec = load_scene(write(tmp_path, BASE))
    assert set(spec["bodies"]) == {"base", "ball"}
    assert spec["contacts"][0]["name"] == "ball_base"


def test_example_scene_is_valid():
    here = os.path.dirname(__file__)
    spec = load_scene(os.path.join(here, "..", "examples", "socket.yaml"))
    assert spec["bodies"]["ball"]["density"] == 1.9


# --- mesh files used by the catalogue ---------------------------------------------
def _sheet(tmp_path):
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 5], [6, 5, 5], [5, 6, 7.0]])
    p = tmp_path / "sheet.stl"
    trimesh.Trimesh(v, [[0, 1, 2], [3, 4, 5]], process=False).export(p)
    return "sheet.stl"


def _garbage(tmp_path):
    p = tmp_path / "garbage.stl"
    p.write_bytes(np.random.default_rng(3).bytes(3000))
    return "garbage.stl"


def _folder(tmp_path):
    (tmp_path / "folder.stl").mkdir()
    return "folder.stl"


def _good_mesh(tmp_path):
    p = tmp_path / "good.stl"
    trimesh.creation.icosphere(subdivisions=1, radius=2.0).export(p)
    return "good.stl"


def mesh_file(maker):
    def mutate(s, tmp_path):
        s["bodies"]["ball"]["mesh"] = {"file": maker(tmp_path) if callable(maker) else maker}
    return mutate


def setp(path, value):
    """Mutation: set a nested key ('a.b.c', list indices as ints) to value."""
    keys = path.split(".")

    def mutate(s, _tmp):
        d = s
        for k in keys[:-1]:
            d = d[int(k)] if isinstance(d, list) else d[k]
        last = keys[-1]
        if isinstance(d, list):
            d[int(last)] = value
        else:
            d[last] = value
    return mutate


def delp(path):
    keys = path.split(".")

    def mutate(s, _tmp):
        d = s
        for k in keys[:-1]:
            d = d[int(k)] if isinstance(d, list) else d[k]
        del d[keys[-1]]
    return mutate


def both(*muts):
    def mutate(s, tmp_path):
        for m in muts:
            m(s, tmp_path)
    return mutate


# (id, mutation, exact field path named in the message, a word the message must contain)
CATALOGUE = [
    ("unknown-top-key", setp("colour", "red"), "colour", "allowed keys"),
    ("unknown-body-key", setp("bodies.ball.densty", 2.0), "bodies.ball.densty", "density"),
    ("unknown-mesh-key", setp("bodies.ball.mesh.radus", 2.0), "bodies.ball.mesh.radus", "radius"),
    ("unknown-contact-key", setp("contacts.0.stifness", 1.0), "contacts[0].stifness", "stiffness"),
    ("unknown-point-key", setp("elements.lig.points.0.pos", [0, 0, 0]), "elements.lig.points[0].pos", "allowed"),
    ("negative-density", setp("bodies.ball.density", -1.0), "bodies.ball.density", "positive"),
    ("density-is-text", setp("bodies.ball.density", "heavy"), "bodies.ball.density", "'heavy'"),
    ("density-is-bool", setp("bodies.ball.density", True), "bodies.ball.density", "True"),
    ("density-is-nan", setp("bodies.ball.density", float("nan")), "bodies.ball.density", "finite"),
    ("density-and-mass", setp("bodies.ball.mass", 3.0), "bodies.ball", "exactly one of density"),
    ("no-density-no-mass", delp("bodies.ball.density"), "bodies.ball", "exactly one of density"),
    ("missing-mesh", delp("bodies.ball.mesh"), "bodies.ball.mesh", "missing"),
    ("mesh-neither-primitive-nor-file", setp("bodies.ball.mesh", {"radius": 2}), "bodies.ball.mesh",
     "'primitive' or a 'file'"),
    ("unknown-primitive", setp("bodies.ball.mesh.primitive", "cube"), "bodies.ball.mesh.primitive", "sphere"),
    ("negative-radius", setp("bodies.ball.mesh.radius", -2), "bodies.ball.mesh.radius", "positive"),
    ("missing-radius", delp("bodies.ball.mesh.radius"), "bodies.ball.mesh.radius", "missing"),
    ("subdivisions-not-integer", setp("bodies.ball.mesh.subdivisions", 2.5), "bodies.ball.mesh.subdivisions",
     "integer"),
    ("subdivisions-too-many", setp("bodies.ball.mesh.subdivisions", 12), "bodies.ball.mesh.subdivisions", "<="),
    ("extents-two-numbers", setp("bodies.base.mesh.extents", [20, 20]), "bodies.base.mesh.extents", "3"),
    ("negative-extent", setp("bodies.base.mesh.extents", [20, -20, 2]), "bodies.base.mesh.extents", "positive"),
    ("socket-inner-too-big", setp("bodies.base.mesh", {"primitive": "socket", "radius": 5, "inner_radius": 6}),
     "bodies.base.mesh.inner_radius", "inner_radius < radius"),
    ("position-two-numbers", setp("bodies.ball.position", [0, 0]), "bodies.ball.position", "3"),
    ("position-has-text", setp("bodies.ball.position", [0, "x", 0]), "bodies.ball.position", "numbers"),
    ("zero-quaternion", setp("bodies.ball.quaternion", [0, 0, 0, 0]), "bodies.ball.quaternion", "non-zero"),
    ("orientation-and-quaternion", both(setp("bodies.ball.quaternion", [1, 0, 0, 0]),
                                        setp("bodies.ball.orientation", [0, 0, 0])),
     "bodies.ball.quaternion", "only one"),
    ("fixed-is-text", setp("bodies.base.fixed", "yes"), "bodies.base.fixed", "true or false"),
    ("negative-inertia-scale", setp("bodies.ball.inertia_scale", -1), "bodies.ball.inertia_scale", "positive"),
    ("body-named-world", setp("bodies.world", {"mesh": {"primitive": "sphere", "radius": 1}, "mass": 1}),
     "bodies.world", "fixed frame"),
    ("body-not-a-mapping", setp("bodies.ball", [1, 2, 3]), "bodies.ball", "mapping"),
    ("no-bodies", setp("bodies", {}), "bodies", "at least one body"),
    ("bodies-is-a-list", setp("bodies", ["ball"]), "bodies", "mapping"),
    ("mesh-file-missing", mesh_file("nowhere.stl"), "bodies.ball.mesh.file", "does not exist"),
    ("mesh-file-is-folder", mesh_file(_folder), "bodies.ball.mesh.file", "not a regular file"),
    ("mesh-file-garbage", mesh_file(_garbage), "bodies.ball.mesh.file", "garbage.stl"),
    ("mesh-file-not-watertight", mesh_file(_sheet), "bodies.ball.mesh.file", "closed"),
    ("mesh-file-bad-suffix", mesh_file("bone.txt"), "bodies.ball.mesh.file", ".stl"),
    ("mesh-file-not-text", mesh_file(42), "bodies.ball.mesh.file", "path"),
    ("mesh-file-bad-units", both(mesh_file(_good_mesh), setp("bodies.ball.mesh.units", "inch")),
     "bodies.ball.mesh.units", "'mm'"),
    ("joint-to-itself", setp("joints.hinge.child", "base"), "joints.hinge.child", "itself"),
    ("joint-unknown-parent", setp("joints.hinge.parent", "palm"), "joints.hinge.parent", "'palm'"),
    ("joint-missing-child", delp("joints.hinge.child"), "joints.hinge.child", "missing"),
    ("joint-bad-type", setp("joints.hinge.type", "hinge"), "joints.hinge.type", "revolute"),
    ("joint-missing-anchor", delp("joints.hinge.anchor"), "joints.hinge.anchor", "missing"),
    ("joint-zero-axis", setp("joints.hinge.axis", [0, 0, 0]), "joints.hinge.axis", "non-zero"),
    ("joint-negative-stiffness", setp("joints.hinge.stiffness", -5), "joints.hinge.stiffness", "positive"),
    ("joint-negative-damping", setp("joints.hinge.damping", -5), "joints.hinge.damping", ">= 0"),
    ("contact-unknown-body", setp("contacts.0.bodies", ["ball", "palm"]), "contacts[0].bodies[1]", "'palm'"),
    ("contact-with-world", setp("contacts.0.bodies", ["world", "ball"]), "contacts[0].bodies[0]", "'world'"),
    ("contact-one-body", setp("contacts.0.bodies", ["ball"]), "contacts[0].bodies", "two body names"),
    ("contact-with-itself", setp("contacts.0.bodies", ["ball", "ball"]), "contacts[0].bodies", "itself"),
    ("contact-negative-stiffness", setp("contacts.0.stiffness", -100), "contacts[0].stiffness", "positive"),
    ("contact-bad-normal", setp("contacts.0.normal", "up"), "contacts[0].normal", "smooth"),
    ("contact-grid-text", setp("contacts.0.grid", "fine"), "contacts[0].grid", "integer"),
    ("contacts-not-a-list", setp("contacts", {"bodies": ["ball", "base"]}), "contacts", "list"),
    ("contact-not-a-mapping", setp("contacts.0", "ball-base"), "contacts[0]", "mapping"),
    ("duplicate-contact-name", setp("contacts", [{"bodies": ["ball", "base"]}, {"bodies": ["ball", "base"]}]),
     "contacts[1].name", "unique"),
    ("path-one-point", setp("elements.lig.points", [{"body": "ball", "point": [0, 0, 0]}]),
     "elements.lig.points", "at least 2 points"),
    ("path-not-a-list", setp("elements.lig.points", "ball"), "elements.lig.points", "at least 2 points"),
    ("path-unknown-body", setp("elements.lig.points.1.body", "palm"), "elements.lig.points[1].body", "'palm'"),
    ("path-point-missing", delp("elements.lig.points.1.point"), "elements.lig.points[1].point", "missing"),
    ("path-zero-length", setp("elements.lig.points", [{"body": "world", "point": [1, 2, 3]},
                                                      {"body": "base", "point": [1, 2, 4]}]),
     "elements.lig.points", "0 mm"),
    ("element-negative-stiffness", setp("elements.lig.stiffness", -50), "elements.lig.stiffness", "positive"),
    ("element-missing-stiffness", delp("elements.lig.stiffness"), "elements.lig.stiffness", "missing"),
    ("ligament-missing-eps-star", delp("elements.lig.eps_star"), "elements.lig.eps_star", "missing"),
    ("negative-rest-length", setp("elements.lig.rest_length", -3.0), "elements.lig.rest_length", "positive"),
    ("rest-length-text", setp("elements.lig.rest_length", "long"), "elements.lig.rest_length", "'initial'"),
    ("element-bad-type", setp("elements.lig.type", "muscle"), "elements.lig.type", "ligament"),
    ("tension-only-text", setp("elements.lig.tension_only", "no"), "elements.lig.tension_only", "true or false"),
    ("load-zero-direction", setp("loads.0.direction", [0, 0, 0]), "loads[0].direction", "non-zero"),
    ("load-value-and-table", setp("loads.0.table", [[0, 1]]), "loads[0]", "exactly one of value, table, ramp"),
    ("load-decreasing-table", both(delp("loads.0.value"), setp("loads.0.table", [[1, 0], [0, 1]])),
     "loads[0].table", "non-decreasing"),
    ("load-unknown-body", setp("loads.0.body", "palm"), "loads[0].body", "'palm'"),
    ("load-on-world", setp("loads.0.body", "world"), "loads[0].body", "world"),
    ("drive-on-revolute", setp("loads.1.joint", "hinge"), "loads[1].joint", "prismatic"),
    ("drive-unknown-joint", setp("loads.1.joint", "knee"), "loads[1].joint", "'knee'"),
    ("ramp-missing-rate", both(delp("loads.0.value"), setp("loads.0.ramp", {"end": 2.0})),
     "loads[0].ramp.rate", "missing"),
    ("bad-load-type", setp("loads.0.type", "torque"), "loads[0].type", "point_force"),
    ("theta-out-of-range", setp("integrator.theta", 0.2), "integrator.theta", "0.5 <= theta"),
    ("negative-dt", setp("integrator.dt", -1e-3), "integrator.dt", "positive"),
    ("dt-min-above-dt-max", setp("integrator.dt_min", 1.0), "integrator.dt_min", "dt_min <= dt_max"),
    ("unknown-integrator-key", setp("integrator.step", 1e-3), "integrator.step", "allowed"),
    ("retry-shrink-below-one", setp("integrator.retry_shrink", 1.0), "integrator.retry_shrink", ">= 1.01"),
    ("grow-newton-fraction", setp("integrator.grow_newton", 2.5), "integrator.grow_newton", "integer"),
    ("stiffness-every-zero", setp("integrator.stiffness_every", 0), "integrator.stiffness_every", "positive"),
    ("no-descent-unknown", setp("integrator.no_descent", "retry"), "integrator.no_descent", "continue"),
    ("residual-tol-moment-negative", setp("integrator.residual_tol_moment", -1), "integrator.residual_tol_moment",
     ">= 0"),
    ("integrator-is-a-list", setp("integrator", [1, 2]), "integrator", "mapping"),
    ("zero-penetration-limit", setp("limits.max_penetration", 0), "limits.max_penetration", "positive"),
    ("gravity-two-numbers", setp("gravity", [0, -9810]), "gravity", "3"),
]


@pytest.mark.parametrize("case,mutate,field,word", CATALOGUE, ids=[c[0] for c in CATALOGUE])
def test_bad_input_catalogue(tmp_path, case, mutate, field, word):
    scene = copy.deepcopy(BASE)
    mutate(scene, tmp_path)
    path = write(tmp_path, scene)
    probs = problems_for(path)
    hits = [p for p in probs if re.search(rf": {re.escape(field)}: ", p)]
    assert hits, f"no problem names {field!r}: {probs}"
    msg = hits[0]
    # FILE:LINE: field: found ... ; expected ...
    assert re.match(rf"^{re.escape(str(path))}:\d+: {re.escape(field)}: ", msg), msg
    assert "expected" in msg and ("found" in msg or "missing" in msg), msg
    assert word in msg, msg


def test_catalogue_is_big_enough():
    assert len(CATALOGUE) >= 25


def test_line_numbers_point_at_the_field(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text("bodies:\n  ball:\n    mesh: {primitive: sphere, radius: 1}\n"
                 "    density: -3\n    colour: red\n")
    probs = problems_for(p)
    assert any(q.startswith(f"{p}:4: bodies.ball.density: found -3") for q in probs), probs
    assert any(q.startswith(f"{p}:5: bodies.ball.colour: found unknown key 'colour'") for q in probs), probs


def test_every_problem_is_reported_at_once(tmp_path):
    scene = copy.deepcopy(BASE)
    scene["bodies"]["ball"]["density"] = -1
    scene["bodies"]["ball"]["colour"] = "red"
    scene["joints"]["hinge"]["child"] = "base"
    scene["contacts"][0]["bodies"] = ["ball", "palm"]
    scene["elements"]["lig"]["points"] = scene["elements"]["lig"]["points"][:1]
    scene["loads"][0]["direction"] = [0, 0, 0]
    scene["integrator"]["theta"] = 2.0
    scene["bodies"]["ball"]["mesh"] = {"file": "nowhere.stl"}
    path = write(tmp_path, scene)
    probs = problems_for(path)
    expected = ["bodies.ball.density", "bodies.ball.colour", "joints.hinge.child", "contacts[0].bodies[1]",
                "elements.lig.points", "loads[0].direction", "integrator.theta", "bodies.ball.mesh.file"]
    for field in expected:
        assert any(f": {field}: " in p for p in probs), (field, probs)
    assert len(probs) == len(expected), probs
    assert all(p.startswith(f"{path}:") for p in probs)


def test_duplicate_yaml_keys_are_reported(tmp_path):
    p = tmp_path / "dup.yaml"
    p.write_text("bodies:\n  ball:\n    mesh: {primitive: sphere, radius: 1}\n    mass: 1\n"
                 "  ball:\n    mesh: {primitive: sphere, radius: 2}\n    mass: 2\n")
    probs = problems_for(p)
    assert any(q.startswith(f"{p}:5: bodies.ball: duplicate key 'ball' (first at line 2)") for q in probs), probs


def test_yaml_syntax_error_names_the_line(tmp_path):
    p = tmp_path / "broken.yaml"
    p.write_text("name: x\nbodies:\n  ball: {mesh: {primitive: sphere, radius: 1}, mass: 1\n"
                 "integrator:\n  dt: 1e-3\n")
    probs = problems_for(p)
    assert len(probs) == 1
    m = re.match(rf"^{re.escape(str(p))}:(\d+): not valid YAML", probs[0])
    assert m, probs
    assert int(m.group(1)) in (3, 4), probs
    q = tmp_path / "tab.yaml"
    q.write_text("bodies:\n\tball: {}\n")
    assert re.match(rf"^{re.escape(str(q))}:2: not valid YAML", problems_for(q)[0])


@pytest.mark.parametrize("content,word", [(b"", "empty"), (b"- a\n- b\n", "mapping"),
                                          (b"\xff\xfe bodies", "UTF-8"), (b"42\n", "mapping")])
def test_unusable_files(tmp_path, content, word):
    p = tmp_path / "s.yaml"
    p.write_bytes(content)
    probs = problems_for(p)
    assert len(probs) == 1 and probs[0].startswith(str(p)) and word in probs[0], probs


def test_missing_and_folder_scene(tmp_path):
    assert "not found" in problems_for(tmp_path / "nope.yaml")[0]
    assert "folder" in problems_for(tmp_path)[0]


def test_unreadable_mesh_file(tmp_path, monkeypatch):
    name = _good_mesh(tmp_path)
    os.chmod(tmp_path / name, 0)
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        # root reads any file: the permission check is made to see what a user would
        real = os.access
        monkeypatch.setattr(os, "access", lambda f, mode, *a, **k: False if Path(f).name == name and mode == os.R_OK
                            else real(f, mode, *a, **k))
    scene = copy.deepcopy(BASE)
    scene["bodies"]["ball"]["mesh"] = {"file": name}
    probs = problems_for(write(tmp_path, scene))
    assert any(": bodies.ball.mesh.file: " in p and "not readable" in p for p in probs), probs


def test_good_mesh_file_is_accepted(tmp_path):
    scene = copy.deepcopy(BASE)
    scene["bodies"]["ball"]["mesh"] = {"file": _good_mesh(tmp_path), "units": "mm"}
    spec = load_scene(write(tmp_path, scene))
    assert spec["bodies"]["ball"]["mesh"]["file"] == str(tmp_path / "good.stl")


def test_huge_integer_is_a_spec_error():
    scene = copy.deepcopy(BASE)
    scene["bodies"]["ball"]["density"] = 10 ** 400
    with pytest.raises(SpecError, match=r"bodies\.ball\.density"):
        validate_scene(scene, "t.yaml")


# --- fuzz: nothing but SpecError (or a valid spec) --------------------------------
scalars = (st.none() | st.booleans() | st.integers(-10 ** 6, 10 ** 6) | st.integers()
           | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=8)
           | st.sampled_from(["world", "ball", "base", "hinge", "slider", "lig", "initial", "sphere", "box",
                              "revolute", "prismatic", "weld", "ligament", "spring", "point_force",
                              "joint_displacement", "joint_force", "smooth", "body", "mm"]))
KEYS = sorted({"name", "gravity", "integrator", "bodies", "joints", "contacts", "elements", "loads", "limits",
               "mesh", "density", "mass", "position", "quaternion", "orientation", "fixed", "primitive", "radius",
               "extents", "type", "parent", "child", "anchor", "axis", "points", "body", "point", "table",
               "value", "ramp", "direction", "rest_length", "stiffness", "eps_star", "dt", "theta", "t_end"})
keys = st.sampled_from(KEYS) | st.text(max_size=6) | st.integers(-3, 3)
yamlish = st.recursive(scalars, lambda inner: st.lists(inner, max_size=4)
                       | st.dictionaries(keys, inner, max_size=4), max_leaves=20)


def _paths(obj, prefix=()):
    yield prefix
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _paths(v, prefix + (i,))


BASE_PATHS = [p for p in _paths(BASE) if p]


@st.composite
def mutated_base(draw):
    scene = copy.deepcopy(BASE)
    for _ in range(draw(st.integers(1, 4))):
        path = draw(st.sampled_from(BASE_PATHS))
        d = scene
        try:
            for k in path[:-1]:
                d = d[k]
            op = draw(st.sampled_from(["set", "delete", "add"]))
            if op == "set":
                d[path[-1]] = draw(yamlish)
            elif op == "delete":
                del d[path[-1]]
            elif isinstance(d, dict):
                d[draw(keys)] = draw(yamlish)
            elif isinstance(d, list):
                d.append(draw(yamlish))
        except (KeyError, IndexError, TypeError):
            pass      # an earlier mutation removed or replaced the container
    return scene


def _check(data):
    try:
        out = validate_scene(data, "fuzz.yaml", check_meshes=False)
    except SpecError as e:
        assert e.problems and all(isinstance(p, str) and p.startswith("fuzz.yaml") for p in e.problems)
        return
    assert isinstance(out, dict) and out["bodies"]


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(yamlish)
def test_fuzz_random_data_only_raises_spec_error(data):
    _check(data)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated_base())
def test_fuzz_mutated_base_only_raises_spec_error(scene):
    _check(scene)
    # what survives a YAML round trip is checked the same way, with line numbers
    text = yaml.safe_dump(scene)
    from finger_sim.spec import _compose
    lines, dups = _compose(text)
    try:
        validate_scene(yaml.safe_load(text), "fuzz.yaml", lines, problems=dups, check_meshes=False)
    except SpecError:
        pass
