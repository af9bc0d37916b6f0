"""joint-moments: the moment every structure exerts about the PIP and DIP along a flexion run.

Answers "which structure makes this joint move like that": at each sample of a recorded
flexion (``--from DIR``, else a flexion is run first) the model of that run is posed as
recorded and each structure's loads are evaluated alone: every ligament, the ORL and the
FDP (path elements), every contact pair, the plate forces. The moment of a structure about
a joint is the moment of its loads on the bodies distal to the joint (PIP: every body but
PP and the FDP slider; DIP: DP and VP_DIP), about the joint's axis centre on the proximal
bone and along its flexion axis (the proximal bone's -z, MODEL.md section 5), so positive
flexes the joint and negative resists flexion:

    M_j = sum_{b distal to j} ((x_b - c_j) x f_b + tau_b) . a_j        (N mm)

For a path element this is -T dL/d(theta_j) (virtual work). Velocities are taken as zero,
so these are the elastic and contact moments (no damping, no inertia). The plate forces
(MODEL.md section 4: 0.1 N pressing each plate onto its condyles) have no reaction body in
the model, so they act on a joint as an external load: the DIP plate's, ~25 mm from the PIP
axis, resists PIP flexion by a few N mm. ``net`` is the sum
of every load of the model (joints and gravity included): in a quasi-static run it is close
to zero, and its size against the FDP's moment says how quasi-static the run was.

Writes DIR/joint_moments.csv (t_s, pip/dip flexion, ``<structure>_<joint>_moment_Nmm``),
joint_moments_<joint>.png and summary.json: per joint, at 30 / 45 / 60 / 90 deg of that
joint's flexion (where reached), every structure's moment and the largest resisting ones.
Settings (protocols.joint-moments): angles ([30, 45, 60, 90] deg), top (4).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from ..dynamics import Evaluation, evaluate, pair_loads
from ..finger.measures import joint_axis_points
from ..forces.body_force import point_forces
from ..forces.path import path_forces
from ..io import recorded_state
from ..spec import SpecError
from .analyses import load_run, monotone_part, pose_columns, require_columns, write_table
from .common import Context, compile_params, interp_at, write_summary
from .figures import line_plot

JOINT_BODIES = {"pip": ("pp", "mp"), "dip": ("mp", "dp")}
# bodies that do not turn with a joint's distal bone: the ground side of the joint
PROXIMAL = {"pip": {"world", "pp", "fdp_slider"}, "dip": {"world", "pp", "fdp_slider", "mp", "vp_pip"}}
ANGLES_DEG = (30.0, 45.0, 60.0, 90.0)


def run_model(ctx: Context, folder: Path):
    """The compiled model of the run in `folder` (its params_used.yaml: the model that made
    those samples, so edits given to joint-moments itself do not apply), else of ctx.params."""
    f = folder / "params_used.yaml"
    params, source = ctx.params, str(ctx.params_path)
    if f.is_file():
        try:
            params, source = yaml.safe_load(f.read_text()), str(f)
        except yaml.YAMLError as e:
            raise SpecError([f"{f}: not readable YAML ({e})"])
    model, _ = compile_params(params, source, ctx.params_path.parent)
    return model


class JointMoments:
    """Per-structure moments about each joint for a model posed at recorded states."""

    def __init__(self, model):
        m = self.m = model
        names = m.body_names
        for j, (p, d) in JOINT_BODIES.items():
            if p not in names or d not in names:
                raise SpecError([f"joint-moments: the model has no bodies {p!r} and {d!r} (joint {j})"])
        axes = joint_axis_points(m)
        self.axes = {j: axes[j] for j in JOINT_BODIES if j in axes}
        missing = [j for j in JOINT_BODIES if j not in self.axes]
        if missing:
            raise SpecError([f"joint-moments: the model has no axis centre for {missing} (builder.joint_axes)"])
        self.distal = {j: np.array([b for b, n in enumerate(names) if n not in PROXIMAL[j]], dtype=np.int64)
                       for j in JOINT_BODIES}
        self.structures = (list(m.elem_names) + list(m.pair_names)
                           + (["plate_forces"] if len(m.pf_body) else []))
        self.mesh_packs = [mm.packed for mm in m.meshes]
        self.ev = Evaluation(m)

    def _moment(self, j, x, rot, f, tau):
        i, pi, _, _ = self.axes[j]
        c = x[i] + rot[i] @ pi
        a = -rot[i][:, 2]                         # flexion = rotation about -z of the proximal bone
        d = self.distal[j]
        return float(np.sum((np.cross(x[d] - c, f[d]) + tau[d]) @ a))

    def at(self, t, x, q):
        """{structure: {joint: N mm}} plus 'net' (every load of the model) at the pose (x, q)."""
        m, ev = self.m, self.ev
        v = np.zeros_like(x)
        w = np.zeros_like(x)
        evaluate(m, t, x, q, v, w, ev, self.mesh_packs)
        out = {"net": {j: self._moment(j, x, ev.rot, ev.f, ev.tau) for j in JOINT_BODIES}}
        rot = ev.rot                              # evaluate's rotation matrices of these q
        f = np.zeros((m.nbody, 3))
        tau = np.zeros((m.nbody, 3))
        ne = len(m.elem_names)
        scratch = [np.zeros(ne) for _ in range(4)]
        for e, name in enumerate(m.elem_names):
            scale = np.zeros(ne)
            scale[e] = m.elem_scale[e]
            f[:] = 0.0
            tau[:] = 0.0
            path_forces(m.elem_law, m.elem_k, m.elem_l0, m.elem_eps_star, m.elem_damping, m.elem_tension_only,
                        scale, m.elem_adr, m.elem_num, m.path_body, m.path_pos, x, rot, v, w, f, tau, *scratch)
            out[name] = {j: self._moment(j, x, rot, f, tau) for j in JOINT_BODIES}
        for p, name in enumerate(m.pair_names):
            f[:] = 0.0
            tau[:] = 0.0
            pair_loads(m, p, self.mesh_packs, x, rot, v, w, f, tau, np.zeros_like(ev.pair_pieces[p]))
            out[name] = {j: self._moment(j, x, rot, f, tau) for j in JOINT_BODIES}
        if len(m.pf_body):
            f[:] = 0.0                            # ev.pf_mag: evaluate's plate-force magnitudes at t
            tau[:] = 0.0
            point_forces(m.pf_body, m.pf_point, m.pf_dir, m.pf_frame, ev.pf_mag, x, rot, f, tau)
            out["plate_forces"] = {j: self._moment(j, x, rot, f, tau) for j in JOINT_BODIES}
        return out


def moments_along(model, data):
    """{column name: array}: t_s, the flexions and every <structure>_<joint>_moment_Nmm."""
    jm = JointMoments(model)
    n = len(data["t_s"])
    cols = {"t_s": np.asarray(data["t_s"], float), "pip_flexion_deg": np.asarray(data["pip_flexion_deg"], float),
            "dip_flexion_deg": np.asarray(data["dip_flexion_deg"], float)}
    names = jm.structures + ["net"]
    for s in names:
        for j in JOINT_BODIES:
            cols[f"{s}_{j}_moment_Nmm"] = np.zeros(n)
    for k in range(n):
        x, q = recorded_state(model, data, k)
        res = jm.at(float(data["t_s"][k]), x, q)
        for s in names:
            for j in JOINT_BODIES:
                cols[f"{s}_{j}_moment_Nmm"][k] = res[s][j]
    return cols, jm.structures


def _summary_at(cols, structures, j, angle, top):
    """Every structure's moment about joint j where its flexion (monotone part) passes angle."""
    th = cols[f"{j}_flexion_deg"]
    idx = monotone_part(th)
    if len(idx) < 2 or not (th[idx][0] <= angle <= th[idx][-1]):
        return None
    at = {s: interp_at(th[idx], cols[f"{s}_{j}_moment_Nmm"][idx], angle) for s in structures + ["net"]}
    resisting = sorted((s for s in structures if at[s] < 0.0), key=lambda s: at[s])[:top]
    total_res = sum(at[s] for s in structures if at[s] < 0.0)
    return {"moments_Nmm": at, "largest_resisting": [
        {"structure": s, "moment_Nmm": at[s], "share_of_resisting": at[s] / total_res if total_res else None}
        for s in resisting]}


def protocol(ctx: Context) -> int:
    opts = ctx.protocol_options("joint-moments")
    angles = [float(a) for a in opts.get("angles", ANGLES_DEG)]
    top = int(opts.get("top", 4))
    need = ["t_s", "pip_flexion_deg", "dip_flexion_deg"]
    data, folder = load_run(ctx, need, "joint-moments")
    model = run_model(ctx, folder)
    require_columns(data, [c for b, name in enumerate(model.body_names) if model.body_free[b]
                           for c in pose_columns(name)], folder, "joint-moments")
    cols, structures = moments_along(model, data)
    out = Path(ctx.out)
    write_table(out / "joint_moments.csv", cols)
    s = {"from": str(folder), "structures": structures}
    lines = []
    for j in JOINT_BODIES:
        th = cols[f"{j}_flexion_deg"]
        idx = monotone_part(th)
        fdp = cols.get(f"fdp_{j}_moment_Nmm")
        net = cols[f"net_{j}_moment_Nmm"][idx]
        s[j] = {f"at_{a:g}_deg": _summary_at(cols, structures, j, a, top) for a in angles}
        if fdp is not None and len(idx):
            s[j]["net_over_fdp_max"] = float(np.max(np.abs(net)) / max(np.max(np.abs(fdp[idx])), 1e-12))
        # the structures that matter: the largest |moment| anywhere on the monotone part
        peak = {st: float(np.max(np.abs(cols[f"{st}_{j}_moment_Nmm"][idx]))) if len(idx) else 0.0
                for st in structures}
        shown = sorted(structures, key=lambda st: -peak[st])[:8]
        line_plot(out / f"joint_moments_{j}.png", [th[idx]] * (len(shown) + 1),
                  [cols[f"{st}_{j}_moment_Nmm"][idx] for st in shown] + [net], shown + ["net"],
                  f"{j.upper()} flexion (deg)", "moment about the joint (N mm, + flexes)",
                  f"Moments about the {j.upper()} (largest 8 structures)")
        for a in angles:
            r = s[j][f"at_{a:g}_deg"]
            if r and r["largest_resisting"]:
                lines.append(f"{j.upper()} {a:g} deg: " + ", ".join(
                    f"{e['structure']} {e['moment_Nmm']:.1f}" for e in r["largest_resisting"]) + " N mm")
    write_summary(out, s)
    print("joint-moments (resisting, largest first):\n  " + "\n  ".join(lines))
    return 0
