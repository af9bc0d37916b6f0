"""Parametric bone geometry of a LEFT third digit: PP, MP, DP and the PIP/DIP palmar plates.

Body frames (every mesh and landmark file is written in its body's own frame, mm)
---------------------------------------------------------------------------------
* x = long axis of the bone, pointing distal;
* y = dorsal;
* z = x cross y. For a LEFT hand this points RADIAL (towards the thumb); -z is ulnar.
* Origins:
    - PP: centre of its base (the deepest point of the proximal, MCP glenoid cavity);
    - MP: centre of the PIP flexion axis = midpoint of the centres of curvature of the
      two PP head condyles (PP landmarks ``pip_condyle_center_radial/_ulnar``);
    - DP: centre of the DIP flexion axis (midpoint of the MP head condyle centres);
    - VP_PIP / VP_DIP (palmar plates): the hinge point, middle of the hinge line at the
      plate's distal attachment (MP base palmar lip / DP base palmar lip); axes
      parallel to the bone it hinges to (MP / DP) at the extended pose.
* The flexion axes are parallel to z (landmarks ``pip_axis_dir`` / ``dip_axis_dir`` =
  +z). With y dorsal and x distal, FLEXION (distal bone moving palmarly) is a
  rotation about -z, i.e. a negative rotation about +z.

Assembled extended pose (``meshes/assembly.yaml``): all frames parallel; the MP origin
sits at the PP landmark ``pip_axis_center``, the DP origin at the MP landmark
``dip_axis_center``, VP_PIP at the MP landmark ``vp_pip_hinge`` and VP_DIP at the DP
landmark ``vp_dip_hinge``. Poses are given in the PP frame (position mm, quaternion wxyz).

Construction (manifold3d CSG, deterministic)
--------------------------------------------
* shafts: lofts through superellipse cross-sections (elliptic dorsally, flat palmarly);
* heads: each condyle is a torus-like barrel about the flexion axis (sagittal radius Rs,
  coronal radius Rc, flat lateral face); the convex hull of each barrel with a half of
  the neck section gives the condyle + neck; the two condyles leave an intercondylar
  groove of depth Rc - sqrt(Rc^2 - zc^2); a sphere subtracted from each lateral face
  makes the lateral concavity (collateral ligament origin). The barrel polygons are
  sampled uniformly in angle, with a facet (not an edge) facing distally;
* bases (MP, DP): a base block (loft end + palmar lip + tubercles) MINUS the proximal
  head dilated by the joint clearance (the barrel polyhedra with every facet moved out
  by c: exact offsets of the articular facets at every resolution): the concave facets
  then match the condyles with a uniform clearance c and the median ridge fills the
  groove; the crest of the ridge is relieved (``groove_relief``: a thin barrel about
  the axis at the notch bottom added to the carving tool), so that it stays clearly
  farther from the groove bottom than the facets from the condyles and a compressed
  joint touches in one overlap piece per condyle; mesh edges of the base that cross
  the notch plane are bisected to <= ``groove_edge_max`` (no edge joins the two facets);
  the lip is trimmed at an angle about the flexion axis where the palmar plate begins;
* flexion recesses: the distal base (and copies scaled about the axis by (1 + c/Rs)^+-1) is swept
  about the flexion axis over the documented flexion range and subtracted from the
  proximal bone: a subcondylar (palmar neck) recess, so that the bones can flex about
  the axis without interpenetrating (the dilated condyle barrels are excluded from the
  sweep, so the articular surfaces stay as built);
* palmar plates: (convex hull of the head dilated by c + t) minus (head dilated by c), kept inside an
  angular sector about the flexion axis from just proximal to the lip to the plate's
  proximal end, and inside |z| <= plate half-width. Their concave dorsal face rides on
  the head with clearance c at the extended pose.

Every dimension is a named parameter in ``params/geometry.yaml`` with its source.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
import copy

import numpy as np
import yaml
import manifold3d as mf
import trimesh

from . import primitives as pr

REPO_ROOT = Path(__file__).resolve().parents[2]
DEFAULT_PARAMS = REPO_ROOT / "params" / "geometry.yaml"
DEFAULT_OUT = REPO_ROOT / "meshes"

BODIES = ("pp", "mp", "dp", "vp_pip", "vp_dip")
SIDES = (("radial", +1.0), ("ulnar", -1.0))

FRAME_DOC = ("x distal (long axis), y dorsal, z = x cross y (radial, left hand); "
             "origin: {origin}")
ORIGIN_DOC = {
    "pp": "centre of the PP base (deepest point of the MCP glenoid)",
    "mp": "PIP flexion axis centre (midpoint of the PP head condyle centres)",
    "dp": "DIP flexion axis centre (midpoint of the MP head condyle centres)",
    "vp_pip": "hinge point of the PIP palmar plate (middle of its hinge line on the MP palmar lip); axes parallel to MP",
    "vp_dip": "hinge point of the DIP palmar plate (middle of its hinge line on the DP palmar lip); axes parallel to DP",
}


@dataclass
class Geometry:
    meshes: dict = field(default_factory=dict)      # body -> trimesh.Trimesh (body frame)
    landmarks: dict = field(default_factory=dict)   # body -> {name: [x, y, z]}
    measures: dict = field(default_factory=dict)    # body -> {name: float}
    poses: dict = field(default_factory=dict)       # body -> (position(3), quat wxyz(4)) in PP frame


def load_params(path=None) -> dict:
    path = Path(path) if path is not None else DEFAULT_PARAMS
    with open(path) as fh:
        return yaml.safe_load(fh)


# ----------------------------------------------------------------------------- heads
def _head_axis(hp: dict) -> np.ndarray:
    """Axis centre (midpoint of the two condyle centres) of a head."""
    dxu = float(hp.get("condyle_offset_x_ulnar", 0.0))
    return np.array([hp["axis_x"] + 0.5 * dxu, hp["axis_y"], 0.0])


def _condyle_centres(hp: dict) -> dict:
    dxu = float(hp.get("condyle_offset_x_ulnar", 0.0))
    zc = hp["condyle_z"]
    return {"radial": np.array([hp["axis_x"], hp["axis_y"], +zc]),
            "ulnar": np.array([hp["axis_x"] + dxu, hp["axis_y"], -zc])}


def _head_solid(hp: dict, neck: dict, grow: float, n: int) -> mf.Manifold:
    """Both condyles (each hulled with its half of the neck section), dilated by grow."""
    n_prof = max(6, n // 4)
    cen = _condyle_centres(hp)
    Rc, zc, hw = hp["coronal_radius"], hp["condyle_z"], hp["half_width"]
    w, hd, hpp, pe = neck["section"]
    ring = pr.superellipse_ring(n, neck["cy"], w + 2 * grow, hd + grow, hpp + grow, pe)
    neck_pts = np.column_stack([np.full(len(ring), neck["x"]), ring[:, 0], ring[:, 1]])
    parts = []
    for side, s in SIDES:
        Rs = hp[f"condyle_radius_{side}"]
        if s > 0:
            h_lo, h_hi = -zc, hw - zc
        else:
            h_lo, h_hi = -(hw - zc), zc
        bp = pr.barrel_points(cen[side], Rs, Rc, h_lo, h_hi, n, n_prof, grow)
        half = neck_pts[s * neck_pts[:, 2] >= -1e-6]
        parts.append(pr.hull(np.vstack([bp, half])))
    return parts[0] + parts[1]


def _barrels(hp: dict, grow: float, n: int) -> mf.Manifold:
    """The two condyle barrels alone (no neck), dilated by grow."""
    n_prof = max(6, n // 4)
    cen = _condyle_centres(hp)
    Rc, zc, hw = hp["coronal_radius"], hp["condyle_z"], hp["half_width"]
    parts = []
    for side, s in SIDES:
        h_lo, h_hi = (-zc, hw - zc) if s > 0 else (-(hw - zc), zc)
        parts.append(pr.hull(pr.barrel_points(cen[side], hp[f"condyle_radius_{side}"], Rc, h_lo, h_hi,
                                              n, n_prof, grow)))
    return parts[0] + parts[1]


def _notch_profile(hp: dict, grow: float):
    """Radius about the flexion axis of the union of the two condyle barrels dilated by
    grow, sampled over -zc <= z <= zc (the intercondylar notch and its flanks)."""
    cen = _condyle_centres(hp)
    Rc, zc, hw = hp["coronal_radius"], hp["condyle_z"], hp["half_width"]
    z = np.linspace(-zc, zc, 4001)
    rho = np.full_like(z, -np.inf)
    for side, s in SIDES:
        h = z - cen[side][2]
        lo, hi = ((-zc, hw - zc) if s > 0 else (-(hw - zc), zc))
        ok = (h >= lo - grow) & (h <= hi + grow)
        r = hp[f"condyle_radius_{side}"] - Rc + np.sqrt(np.maximum((Rc + grow) ** 2 - h ** 2, 0.0))
        rho = np.where(ok, np.maximum(rho, r), rho)
    return z, rho


def _groove_relief(hp: dict, grow: float, relief: dict, n: int) -> mf.Manifold:
    """Relief of the median-ridge crest (head frame), added to the carving tool of the
    distal base: a thin barrel about the flexion axis, centred on the bottom of the
    intercondylar notch of the head dilated by grow, reaching relief["depth"] beyond it
    with a round coronal profile of radius relief["coronal_radius"]. The crest of the
    ridge becomes a shallow rounded channel (clearance to the groove bottom = notch
    clearance + depth), while the flanks of the ridge and the facets keep the uniform
    clearance grow. A body of revolution about the axis (flexion is unaffected), its
    polygon vertices at the same angles as the barrels'; its profile is sampled finely
    so that the channel carries vertices between the two flanks (mesh edges never span
    the channel from one facet to the other)."""
    depth = float(relief.get("depth", 0.0)) if relief else 0.0
    if depth <= 0.0:
        return mf.Manifold()
    rc = float(relief["coronal_radius"])
    z, rho = _notch_profile(hp, grow)
    i = int(np.argmin(rho))
    z0, r_rel = float(z[i]), float(rho[i]) + depth
    h = min(0.8 * rc, hp["condyle_z"])
    n_prof = max(9, int(np.ceil(2 * h / 0.04)) | 1)
    A = _head_axis(hp)
    return pr.hull(pr.barrel_points((A[0], A[1], z0), r_rel, rc, -h, h, n, n_prof))


def _concavities(hp: dict, n: int) -> mf.Manifold:
    A = _head_axis(hp)
    R, d = hp["concavity_radius"], hp["concavity_depth"]
    ox, oy = hp["concavity_offset"]
    out = []
    for side, s in SIDES:
        c = (A[0] + ox, A[1] + oy, s * (hp["half_width"] + R - d))
        out.append(pr.sphere(c, R, n))
    return out[0] + out[1]


def _tubercle_pair(spec, n, both=True):
    """Tubercle(s): [x, y, |z|, r] sphere or [x, y, |z|, ax, ay, az] ellipsoid (semi-axes);
    mirrored to -z unless z == 0."""
    x, y, z = spec[:3]
    ax = spec[3:] if len(spec) == 6 else [spec[3]] * 3

    def one(zz):
        e = mf.Manifold.sphere(1.0, max(8, n)).scale(tuple(float(a) for a in ax))
        return e.translate((float(x), float(y), float(zz)))

    if z == 0 or not both:
        return one(z)
    return one(z) + one(-z)


def _lip(specs, n):
    pts = []
    for x, y, z, r in specs:
        for s in (1, -1):
            pts.append(pr.sphere((x, y, s * z), r, n))
    return mf.Manifold.batch_hull(pts)


def _neck(bone: dict, hp_axis_x: float) -> dict:
    st = np.asarray(bone["stations"], dtype=float)
    x = hp_axis_x + bone["neck_x_from_axis"]
    return {"x": x, "cy": float(st[-1, 1]), "section": bone["neck"]}


def _shaft(bone: dict, neck: dict, n: int, start_round: float, grow: float = 0.0):
    """Shaft loft up to (and 1 mm into) the head hull, optionally dilated by grow."""
    st = [[r[0], r[1], r[2] + 2 * grow, r[3] + grow, r[4] + grow, r[5]] for r in bone["stations"]]
    w, hd, hpp, pe = neck["section"]
    w, hd, hpp = w + 2 * grow, hd + grow, hpp + grow
    st.append([neck["x"], neck["cy"], w, hd, hpp, pe])
    st.append([neck["x"] + 1.0, neck["cy"], 0.9 * w, 0.9 * hd, 0.9 * hpp, pe])
    return pr.loft(st, n, start_round=start_round, end_round=1.0)


# ----------------------------------------------------------------------------- build
def build_geometry(params: dict, resolution: int | None = None) -> Geometry:
    P = copy.deepcopy(params)
    n = int(resolution if resolution is not None else P.get("resolution", 48))
    if n < 12:
        raise ValueError("resolution must be >= 12 segments per circle")
    ns = max(12, n // 2)                   # small spheres (tubercles)
    cl_pip, cl_dip = P["clearance"]["pip"], P["clearance"]["dip"]
    pp, mp, dp = P["pp"], P["mp"], P["dp"]

    # --- PP (PP frame)
    hpip = dict(pp["head"])
    tip_x = pp["base_x"] + pp["length"]
    hpip["axis_x"] = tip_x - hpip["condyle_radius_radial"]
    A_pip = _head_axis(hpip)
    neck_pp = _neck(pp, hpip["axis_x"])
    pp_solid = _shaft(pp, neck_pp, n, pp["base_round"]) + _head_solid(hpip, neck_pp, 0.0, n)
    pp_solid = pp_solid + _tubercle_pair(pp["base_tubercles"]["lateral"], ns) \
        + _tubercle_pair(pp["base_tubercles"]["palmar_lateral"], ns)
    pp_solid = pp_solid - _concavities(hpip, n)
    Rg = pp["glenoid_radius"]
    pp_solid = pp_solid - pr.sphere((-Rg, 0.0, 0.0), Rg, n)
    relief = P.get("groove_relief", {})
    pip_tool_c = _head_solid(hpip, neck_pp, cl_pip, n) \
        + _groove_relief(hpip, cl_pip, relief.get("pip"), n)          # PP frame

    # --- MP (MP frame): base carved by the PP head dilated by the PIP clearance
    hdip = dict(mp["head"])
    A_dip = _head_axis(hdip)
    neck_mp = _neck(mp, hdip["axis_x"])
    mp_solid = _shaft(mp, neck_mp, n, mp["base_round"]) + _head_solid(hdip, neck_mp, 0.0, n)
    mp_solid = mp_solid + _lip(mp["palmar_lip"], ns) \
        + _tubercle_pair(mp["dorsal_tubercle"], ns) \
        + _tubercle_pair(mp["lateral_tubercle"], ns) \
        + _tubercle_pair(mp["palmar_lateral_tubercle"], ns)
    tA = tuple(float(v) for v in -A_pip)
    mp_solid = mp_solid - pip_tool_c.translate(tA)
    vpp = P["palmar_plates"]["vp_pip"]
    mp_solid = mp_solid - pr.wedge_prism((0.0, 0.0), vpp["proximal_angle"] - 15.0,
                                         mp["lip_end_angle"], 14.0, 14.0, n)
    mp_solid = mp_solid - _concavities(hdip, n)
    dip_tool_c = _head_solid(hdip, neck_mp, cl_dip, n) \
        + _groove_relief(hdip, cl_dip, relief.get("dip"), n)          # MP frame

    # --- DP (DP frame)
    dp_st = [list(r) for r in dp["stations"]]
    dp_solid = pr.loft(dp_st, n, start_round=dp["base_round"], end_round=dp["tip_round"])
    dp_solid = dp_solid + _lip(dp["palmar_lip"], ns) \
        + _tubercle_pair(dp["dorsal_tubercle"], ns) \
        + _tubercle_pair(dp["lateral_tubercle"], ns) \
        + _tubercle_pair(dp["palmar_lateral_tubercle"], ns) \
        + _tubercle_pair(dp["palmar_tubercle"], ns) \
        + _tubercle_pair(dp["ungual_processes"], ns)
    tB = tuple(float(v) for v in -A_dip)
    dp_solid = dp_solid - dip_tool_c.translate(tB)
    vpd = P["palmar_plates"]["vp_dip"]
    dp_solid = dp_solid - pr.wedge_prism((0.0, 0.0), vpd["proximal_angle"] - 15.0,
                                         dp["lip_end_angle"], 10.0, 10.0, n)

    # --- flexion recesses: carve from the proximal bone everything the distal bone's base
    # would hit when flexed about the joint axis over the documented range (subcondylar
    # fossa palmar to the neck); the distal base and copies scaled about the axis by
    # (1 + c/Rs)^(+-1) are swept, so the recess keeps a margin of about the joint clearance
    # around the base's path (distal bone's frame, origin on the axis).
    def recess(base_solid, hp, cl, spec):
        zone = mf.Manifold.cube((spec["base_zone"] + 20.0, 60.0, 60.0), False).translate((-20.0, -30.0, -30.0))
        base = base_solid ^ zone
        sig = 1.0 + cl / hp["condyle_radius_ulnar"]
        scaled = (base, base.scale((sig, sig, 1.0)), base.scale((1.0 / sig, 1.0 / sig, 1.0)))  # radial only
        k = max(1, int(np.ceil(spec["range_deg"] / spec["step_deg"])))
        copies = [b.rotate((0.0, 0.0, -spec["range_deg"] * i / k)) for i in range(1, k + 1) for b in scaled]
        return mf.Manifold.batch_boolean(copies, mf.OpType.Add)

    P_rec = P["flexion_recess"]

    # --- palmar plates (built in the proximal bone's frame, then moved to the hinge)
    def plate(bone, hp, neck, A, cl, spec, lip_end):
        """(bone dilated by cl + t) - (bone dilated by cl), palmar to the axis, between the
        plane x = x_prox and the ray at lip_end - gap, |z| <= half width."""
        t = spec["thickness"]

        def grown(g):
            return _head_solid(hp, neck, g, n) + _shaft(bone, neck, n, 0.0, g)

        # outer (palmar) face: convex hull of the dilated head -> smooth, no groove;
        # inner (dorsal) face: the head and neck dilated by the clearance -> concave,
        # matching both condyles and the groove
        outer = _head_solid(hp, neck, cl + t, n).hull() + _shaft(bone, neck, n, 0.0, cl + t)
        ring = outer - grown(cl)
        a_dist = lip_end - spec["gap_to_lip_deg"]
        big = 4.0 * hp["half_width"] + 10.0
        Rs_mean = 0.5 * (hp["condyle_radius_radial"] + hp["condyle_radius_ulnar"])
        r_mid = Rs_mean + cl + 0.5 * t
        x_prox = A[0] + r_mid * np.cos(np.radians(spec["proximal_angle"]))
        wedge = pr.wedge_prism((A[0], A[1]), -180.0, a_dist, big, spec["half_width"], n)
        y_top = A[1] - spec["dorsal_limit"]
        keep = mf.Manifold.cube((big, big, 2 * big), False).translate((x_prox, y_top - big, -big))
        # palmar region: y <= y_top - drop (z / hw)^2, so the proximal, membranous part of
        # the plate does not climb the sides of the neck
        hw = spec["half_width"]
        zz = np.linspace(-hw, hw, 25)
        prof = [(float(z), float(y_top - spec["edge_drop"] * (z / hw) ** 2)) for z in zz]
        prof += [(hw, y_top - big), (-hw, y_top - big)]
        cs = mf.CrossSection([np.array(prof[::-1], dtype=np.float64)])
        region = mf.Manifold.extrude(cs, 2 * big).rotate((0.0, 90.0, 0.0)).translate((x_prox - big, 0.0, 0.0))
        solid = ring ^ wedge ^ keep ^ region
        th = np.radians(lip_end - 0.5 * spec["gap_to_lip_deg"])
        H = A + r_mid * np.array([np.cos(th), np.sin(th), 0.0])
        return solid, H, x_prox

    vp_pip_solid, H_pip_pp, xp_pip = plate(pp, hpip, neck_pp, A_pip, cl_pip, vpp, mp["lip_end_angle"])
    vp_dip_solid, H_dip_mp, xp_dip = plate(mp, hdip, neck_mp, A_dip, cl_dip, vpd, dp["lip_end_angle"])

    def plate_fossa(plate_solid, H, A, spec):
        """Where the plate lies in deep flexion (proximal bone frame): the plate tilted
        tilt_deg palmar about its hinge, its hinge carried along the hinge's circle about the
        axis from from_deg to the recess range. The plate's attached end follows the distal
        base around the head while the plate hangs proximally along the neck; without this
        subcondylar fossa the plate wedges between the distal lip and the neck (PIP ~65 deg)."""
        tilt, a0 = spec.get("plate_tilt_deg"), spec.get("plate_from_deg")
        if tilt is None:
            return mf.Manifold()
        a1 = spec["range_deg"]
        k = max(1, int(np.ceil((a1 - a0) / spec["step_deg"])))
        Hc = tuple(float(v) for v in -H)
        tilted = plate_solid.translate(Hc).rotate((0.0, 0.0, float(tilt)))    # about the hinge
        r = H - A
        copies = []
        for i in range(k + 1):
            th = np.radians(-(a0 + (a1 - a0) * i / k))
            Hth = A + np.array([r[0] * np.cos(th) - r[1] * np.sin(th), r[0] * np.sin(th) + r[1] * np.cos(th), 0.0])
            copies.append(tilted.translate(tuple(float(v) for v in Hth)))
        fossa = mf.Manifold.batch_boolean(copies, mf.OpType.Add)
        # it ends short of the shaft's pulley and check-rein sites (x from the axis)
        x0 = A[0] + spec.get("plate_x_min", -1e3)
        return fossa ^ mf.Manifold.cube((200.0, 200.0, 200.0), False).translate((float(x0), -100.0, -100.0))

    def carve(bone_solid, base_solid, plate_solid, H, A, hp, cl, spec):
        """The proximal bone minus the swept distal base and the plate's fossa, but never its
        condyles: the condyle barrels dilated by half the clearance (bodies of revolution
        about the axis) are kept, so the recess stays >= c/2 from the distal base."""
        keep = _barrels(hp, 0.5 * cl, n)
        sweep = recess(base_solid, hp, cl, spec).translate(tuple(float(v) for v in A))
        return bone_solid - (sweep - keep) - (plate_fossa(plate_solid, H, A, spec) - keep)

    pp_solid = carve(pp_solid, mp_solid, vp_pip_solid, H_pip_pp, A_pip, hpip, cl_pip, P_rec["pip"])
    mp_solid = carve(mp_solid, dp_solid, vp_dip_solid, H_dip_mp, A_dip, hdip, cl_dip, P_rec["dip"])

    vp_pip_solid = vp_pip_solid.translate(tuple(float(v) for v in -H_pip_pp))
    vp_dip_solid = vp_dip_solid.translate(tuple(float(v) for v in -H_dip_mp))

    # distal bases: no mesh edge may span the median ridge from one facet to the other
    # (e.g. across the planar lip-end face): a contact kernel that joins the overlap of
    # adjacent inside vertices would merge the two condyle pieces through such an edge.
    # Edges near the base that cross the notch plane are bisected down to groove_edge_max.
    def ridge_edges(hp, cl, zone):
        zs, rho = _notch_profile(hp, cl)
        z0 = float(zs[np.argmin(rho)])
        r_max = max(hp["condyle_radius_radial"], hp["condyle_radius_ulnar"]) + cl + 1.0

        def select(p, q):
            m = 0.5 * (p + q)
            a, b = p[:, 2] - z0, q[:, 2] - z0
            crosses = ((a < -1e-4) & (b > 1e-4)) | ((a > 1e-4) & (b < -1e-4))
            return crosses & (np.hypot(m[:, 0], m[:, 1]) < r_max) & (m[:, 0] < zone)
        return select

    split_spec = {"mp": ridge_edges(hpip, cl_pip, P_rec["pip"]["base_zone"]),
                  "dp": ridge_edges(hdip, cl_dip, P_rec["dip"]["base_zone"])}

    G = Geometry()
    for name, solid in (("pp", pp_solid), ("mp", mp_solid), ("dp", dp_solid),
                        ("vp_pip", vp_pip_solid), ("vp_dip", vp_dip_solid)):
        if solid.status() != mf.Error.NoError or solid.is_empty():
            raise RuntimeError(f"CSG failed for {name}: {solid.status()}")
        if solid.decompose().__len__() != 1:
            raise RuntimeError(f"{name} is not a single connected solid")
        # collapse CSG slivers (edges << 1e-3 mm) so that float32 STL round trips stay manifold
        tm = pr.manifold_to_trimesh(solid.simplify(1e-3))
        if name in split_spec:
            tm = pr.split_edges(tm, split_spec[name], P.get("groove_edge_max", 0.25))
        if not (tm.is_watertight and tm.is_winding_consistent and tm.volume > 0):
            raise RuntimeError(f"{name}: generated mesh is not a closed, outward-oriented solid")
        G.meshes[name] = tm

    H_pip_mp = H_pip_pp - A_pip          # hinge in the MP frame
    H_dip_dp = H_dip_mp - A_dip          # hinge in the DP frame
    ident = [1.0, 0.0, 0.0, 0.0]
    G.poses = {
        "pp": (np.zeros(3), ident),
        "mp": (A_pip.copy(), ident),
        "dp": (A_pip + A_dip, ident),
        "vp_pip": (A_pip + H_pip_mp, ident),
        "vp_dip": (A_pip + A_dip + H_dip_dp, ident),
    }
    # plate proximal end planes in the plate frames
    xp_pip_vp = xp_pip - H_pip_pp[0]
    xp_dip_vp = xp_dip - H_dip_mp[0]
    _landmarks(G, P, hpip, hdip, A_pip, A_dip, H_pip_mp, H_dip_dp, xp_pip_vp, xp_dip_vp)
    return G


# ----------------------------------------------------------------------------- landmarks
def _lat_hit(mesh, x, y, s, offset=0.0):
    """Point of the lateral surface on side s (+1 radial, -1 ulnar) at (x, y)."""
    p, nrm = pr.ray_first_hit(mesh, (x, y, s * 40.0), (0.0, 0.0, -s))
    if p is None:
        raise RuntimeError(f"no lateral surface at x={x}, y={y}")
    return p + offset * nrm


def _vert_hit(mesh, x, z, dorsal: bool, offset=0.0):
    sgn = 1.0 if dorsal else -1.0
    p, nrm = pr.ray_first_hit(mesh, (x, sgn * 40.0, z), (0.0, -sgn, 0.0))
    if p is None:
        raise RuntimeError(f"no {'dorsal' if dorsal else 'palmar'} surface at x={x}, z={z}")
    return p + offset * nrm


def _radial_hit(mesh, A, ang_deg, z, outer=True):
    """Surface point of a plate along the ray at angle ang about the axis through A."""
    u = np.array([np.cos(np.radians(ang_deg)), np.sin(np.radians(ang_deg)), 0.0])
    if outer:
        p, nrm = pr.ray_first_hit(mesh, A + 30.0 * u + [0, 0, z], -u)
    else:
        p, nrm = pr.ray_first_hit(mesh, A + [0, 0, z], u)
    if p is None:
        raise RuntimeError("plate ray missed")
    return p


def _joint_landmarks(L, mesh, hp, A, joint, lm, cr_x_from_axis):
    """Proximal-member landmarks of a joint (PP head for 'pip', MP head for 'dip')."""
    cen = _condyle_centres(hp)
    L[f"{joint}_axis_center"] = A
    L[f"{joint}_axis_dir"] = np.array([0.0, 0.0, 1.0])
    for side, s in SIDES:
        L[f"{joint}_condyle_center_{side}"] = cen[side]
    ox, oy = hp["concavity_offset"]
    rarc = hp["ligament_arc_radius"]
    for side, s in SIDES:
        cx, cy = A[0] + ox, A[1] + oy
        L[f"lateral_concavity_{side}"] = _lat_hit(mesh, cx, cy, s)
        for part, ang in lm["pcl_arc_angles"].items():
            a = np.radians(ang)
            L[f"pcl_origin_{part}_{side}"] = _lat_hit(mesh, cx + rarc * np.cos(a), cy + rarc * np.sin(a), s)
        a = np.radians(lm["acl_arc"]["angle"])
        ra = rarc * lm["acl_arc"]["radius_factor"]
        L[f"acl_origin_{side}"] = _lat_hit(mesh, cx + ra * np.cos(a), cy + ra * np.sin(a), s)
    # check-rein site: palmar-lateral diaphysis
    xc = A[0] + cr_x_from_axis
    pal = _vert_hit(mesh, xc, 0.0, dorsal=False)
    for side, s in SIDES:
        L[f"cr_{joint}_{side}"] = _lat_hit(mesh, xc, pal[1] + 0.6, s)
    # head thickness (bony), through the radial condyle centre
    zr = cen["radial"][2]
    top = _vert_hit(mesh, A[0], zr, dorsal=True)
    bot = _vert_hit(mesh, A[0], zr, dorsal=False)
    L["head_dorsal"], L["head_palmar"] = top, bot
    return float(top[1] - bot[1])


def _distal_base_landmarks(L, mesh, spec_ins, bone, joint, lm):
    for side, s in SIDES:
        for part, (x, y) in spec_ins.items():
            L[f"pcl_insertion_{part}_{side}"] = _lat_hit(mesh, x, y, s)
        x, y, z, ax, ay, az = bone["palmar_lateral_tubercle"]
        # summit of the palmar-lateral tubercle (palmar-lateral direction on the ellipsoid)
        q = np.array([x, y - 0.5 * ay, s * (z + 0.87 * az)])
        cp, _, _ = pr.closest_points(mesh, q[None])
        L[f"acl_insertion_{side}"] = cp[0]


def _pulley_angles(lm, joint):
    """The plate's two pulley angles (deg about the joint axis) for `joint`: one list for
    both plates, or {pip: [..], dip: [..]}."""
    a = lm["plate_pulley_angles"]
    return a[joint] if isinstance(a, dict) else a


def _plate_landmarks(mesh, hp, spec, lm, A, x_prox, pulley_names, pulley_angles):
    """Plate landmarks; A = joint axis centre in the plate frame."""
    L = {"hinge": np.zeros(3)}
    off = lm["fdp_offset_plate"]
    for name, ang in zip(pulley_names, pulley_angles):
        p = _radial_hit(mesh, A, ang, 0.0, outer=True)
        u = (p - A) / np.linalg.norm((p - A)[:2])
        u[2] = 0.0
        L[name] = p + off * u / np.linalg.norm(u)
    hw = spec["half_width"]
    for side, s in SIDES:
        zc = s * (hw - lm["cr_attach_inset"])
        top = _vert_hit(mesh, x_prox + 0.15, zc, dorsal=True)     # concave (inner) face
        bot = _vert_hit(mesh, x_prox + 0.15, zc, dorsal=False)    # palmar face
        L[f"cr_attach_{side}"] = np.array([x_prox, 0.5 * (top[1] + bot[1]), zc])
        a2 = np.radians(lm["acl_palmar_angle"])
        pin = _radial_hit(mesh, A, lm["acl_palmar_angle"], 0.0, outer=False)
        pout = _radial_hit(mesh, A, lm["acl_palmar_angle"], 0.0, outer=True)
        rm = 0.5 * (np.linalg.norm((pin - A)[:2]) + np.linalg.norm((pout - A)[:2]))
        L[f"acl_palmar_{side}"] = A + np.array([rm * np.cos(a2), rm * np.sin(a2), s * hw])
    pn = _radial_hit(mesh, A, lm["plate_normal_angle"], 0.0, outer=True)
    u = np.array([np.cos(np.radians(lm["plate_normal_angle"])), np.sin(np.radians(lm["plate_normal_angle"])), 0.0])
    L["normal_point"] = pn
    L["normal_dir"] = -u            # force on the plate: towards the head (onto the condyles)
    L["joint_axis_center"] = A
    return L


def _landmarks(G, P, hpip, hdip, A_pip, A_dip, H_pip_mp, H_dip_dp, xp_pip, xp_dip):
    lm = P["landmarks"]
    pp_m, mp_m, dp_m = G.meshes["pp"], G.meshes["mp"], G.meshes["dp"]

    # ---------------- PP
    L = {"origin": np.zeros(3)}
    t_pip = _joint_landmarks(L, pp_m, hpip, A_pip, "pip", lm, lm["check_rein_pip_x_from_axis"])
    xa2 = A_pip[0] + lm["a2_x_from_axis"]
    pal = _vert_hit(pp_m, xa2, 0.0, dorsal=False)
    L["a2_pulley"] = np.array([xa2, pal[1] - lm["fdp_offset_pp"], 0.0])
    L["fdp_slider"] = np.array([lm["fdp_slider_x"], pal[1] - lm["fdp_offset_pp"], 0.0])
    xo, zo = lm["orl_pp"]
    for side, s in SIDES:
        p = _lat_hit(pp_m, A_pip[0] + xo, pal[1] + 0.9, s, offset=lm["orl_offset"])
        L[f"orl_{side}"] = p
    L["head_tip"] = np.array([P["pp"]["base_x"] + P["pp"]["length"], A_pip[1], hpip["condyle_z"]])
    G.landmarks["pp"] = L
    G.measures["pp"] = {"pip_head_thickness": t_pip,
                        "pip_joint_thickness_external": P["joint_thickness"]["pip"]}

    # ---------------- MP
    L = {"origin": np.zeros(3)}
    _distal_base_landmarks(L, mp_m, lm["pcl_insertion_pip"], P["mp"], "pip", lm)
    t_dip = _joint_landmarks(L, mp_m, hdip, A_dip, "dip", lm, lm["check_rein_dip_x_from_axis"])
    L["vp_pip_hinge"] = H_pip_mp
    for i, x in enumerate(lm["a4_x"], start=1):
        p = _vert_hit(mp_m, x, 0.0, dorsal=False)
        L[f"a4_pulley_{i}"] = np.array([x, p[1] - lm["fdp_offset_mp"], 0.0])
    x2, y2 = lm["orl_mp_start"]
    x2, y2 = A_dip[0] + x2, A_dip[1] + y2
    x9, y9 = lm["orl_mp_end"]
    for side, s in SIDES:
        for k in range(2, 10):
            f = (k - 2) / 7.0
            x, y = x2 + f * (x9 - x2), y2 + f * (y9 - y2)
            L[f"orl_path_{k}_{side}"] = _lat_hit(mp_m, x, y, s, offset=lm["orl_offset"])
    G.landmarks["mp"] = L
    G.measures["mp"] = {"dip_head_thickness": t_dip,
                        "dip_joint_thickness_external": P["joint_thickness"]["dip"]}

    # ---------------- DP
    L = {"origin": np.zeros(3)}
    _distal_base_landmarks(L, dp_m, lm["pcl_insertion_dip"], P["dp"], "dip", lm)
    L["vp_dip_hinge"] = H_dip_dp
    L["fdp_insertion"] = _vert_hit(dp_m, lm["fdp_insertion_x"], 0.0, dorsal=False)
    # ORL point 1: lateral border of the terminal tendon over the DIP joint, fixed to DP,
    # dorsal to the DIP axis: orl_offset above the dorsal surface of the MP head (or of the
    # DP base if that is higher) at x = tx (DP frame)
    tx, tz = lm["terminal_tendon"]
    for side, s in SIDES:
        ys = []
        for mesh, shift in ((mp_m, A_dip), (dp_m, np.zeros(3))):
            try:
                ys.append(_vert_hit(mesh, tx + shift[0], s * tz, dorsal=True)[1] - shift[1])
            except RuntimeError:
                pass
        L[f"terminal_tendon_{side}"] = np.array([tx, max(ys) + lm["orl_offset"], s * tz])
    L["tuft_tip"] = np.array([float(dp_m.bounds[1][0]), float(P["dp"]["stations"][-1][1]), 0.0])
    G.landmarks["dp"] = L

    # ---------------- plates (joint axis centre expressed in the plate frame)
    A_in_vp_pip = -(H_pip_mp)                 # MP origin (= PIP axis) relative to the hinge
    A_in_vp_dip = -(H_dip_dp)
    G.landmarks["vp_pip"] = _plate_landmarks(G.meshes["vp_pip"], hpip, P["palmar_plates"]["vp_pip"],
                                             lm, A_in_vp_pip, xp_pip, ("a3_pulley_1", "a3_pulley_2"),
                                             _pulley_angles(lm, "pip"))
    G.landmarks["vp_dip"] = _plate_landmarks(G.meshes["vp_dip"], hdip, P["palmar_plates"]["vp_dip"],
                                             lm, A_in_vp_dip, xp_dip, ("a5_pulley_1", "a5_pulley_2"),
                                             _pulley_angles(lm, "dip"))

    for b in BODIES:
        m = G.meshes[b]
        G.measures.setdefault(b, {})
        G.measures[b]["volume_mm3"] = float(m.volume)
        G.measures[b]["length_x"] = float(m.extents[0])
        G.measures[b]["triangles"] = int(len(m.faces))


# ----------------------------------------------------------------------------- output
def _r(v, nd=4):
    return [round(float(x), nd) + 0.0 for x in np.asarray(v, dtype=float)]


def write_geometry(G: Geometry, out_dir) -> dict:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {}
    for b in BODIES:
        p = out / f"{b}.stl"
        pr.write_binary_stl(G.meshes[b], p, b)
        paths[b] = p
        lp = out / f"{b}_landmarks.yaml"
        doc = {"body": b,
               "frame": FRAME_DOC.format(origin=ORIGIN_DOC[b]),
               "units": "mm",
               "mesh": p.name,
               "landmarks": {k: _r(v) for k, v in G.landmarks[b].items()},
               "measures": {k: (round(v, 4) if isinstance(v, float) else v)
                            for k, v in G.measures.get(b, {}).items()}}
        with open(lp, "w") as fh:
            yaml.safe_dump(doc, fh, sort_keys=False, default_flow_style=None, width=120)
        paths[f"{b}_landmarks"] = lp
    asm = {"frame": "PP body frame at the extended pose (x distal, y dorsal, z radial for the left hand)",
           "units": "mm",
           "quaternion": "wxyz, body frame -> PP frame",
           "bodies": {b: {"mesh": f"{b}.stl", "landmarks": f"{b}_landmarks.yaml",
                          "position": _r(G.poses[b][0]), "quaternion": _r(G.poses[b][1], 6)}
                      for b in BODIES},
           "hinges": {"vp_pip": {"parent": "mp", "point_in_parent": "vp_pip_hinge", "axis": [0.0, 0.0, 1.0]},
                      "vp_dip": {"parent": "dp", "point_in_parent": "vp_dip_hinge", "axis": [0.0, 0.0, 1.0]}}}
    ap = out / "assembly.yaml"
    with open(ap, "w") as fh:
        yaml.safe_dump(asm, fh, sort_keys=False, default_flow_style=None, width=120)
    paths["assembly"] = ap
    return paths


def make_geometry(params_path=None, out_dir=None, resolution=None) -> dict:
    """Generate the meshes, landmark files and assembly.yaml. Returns {key: Path}:
    keys 'pp', 'mp', 'dp', 'vp_pip', 'vp_dip' (STL), '<body>_landmarks', 'assembly'."""
    params = load_params(params_path)
    G = build_geometry(params, resolution)
    return write_geometry(G, out_dir if out_dir is not None else DEFAULT_OUT)
