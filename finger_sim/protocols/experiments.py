"""Protocols that simulate model variants: P6 force-hold, P7 pcl-dorsal-cut, P8 orl-sweep,
P10 acl-length (PROTOCOLS.md). Settings under params `protocols.<name>` (or --set)."""
from __future__ import annotations

import copy

import numpy as np

from .common import (Context, flexion_settings, full_flexion_stop, interp_at, reference_at, settled_stop, simulate,
                     write_rows, write_summary)
from .figures import line_plot
from .flexion import run_flexion


# Force control leaves the slow flexion mode of the (mass-scaled) finger underdamped: it
# swings through its equilibrium for seconds. Drag (integrator.drag, 1/s) damps it without
# moving the equilibrium; 40 1/s settles a 2 N hold to 0.05 deg in 0.6 s, 20 1/s overshoots.
FORCE_DRAG = 40.0
TURN_DROP_MM = 0.05   # a turning point is a maximum the length then falls below by this


def turning_point(L, drop):
    """Index of the first local maximum of L (it lengthens, then shortens past it) that L
    then falls below by at least `drop` before it rises above it again; None if none.
    Why not the two-sided prominence: after the dorsal cut the length wobbles by micrometres
    before it shortens, and a 3 um difference moved a prominence-0.01 pick from 42 to 78 deg;
    a global maximum would pick the loaded end of the range instead."""
    L = np.asarray(L, float)
    for i in range(1, len(L) - 1):
        if L[i] >= L[i - 1] and L[i] > L[i + 1]:
            for j in range(i + 1, len(L)):
                if L[j] > L[i]:
                    break
                if L[i] - L[j] >= drop:
                    return i
    return None


def with_drag(params, drag):
    """params with integrator.drag set to `drag` (1/s) unless they give one (in place)."""
    params["integrator"] = {"drag": drag, **(params.get("integrator") or {})}
    return params


def force_params(params, table, hold=None, drag=FORCE_DRAG):
    """Params for FDP force control by `table` ([t s, F N] rows), one joint optionally welded;
    integrator.drag set to `drag` unless the params give one."""
    p = with_drag(copy.deepcopy(params), drag)
    p["drive"] = {"type": "force", "table": table}
    if hold:
        p.setdefault("welds", {})[hold["joint"]] = {"angle": float(hold["angle"])}
    return p


# --- P6 force-hold
def force_hold(ctx: Context) -> int:
    """Constant FDP force F (ramped in over 0.1 s), all joints free, or one joint welded at
    an angle: the equilibrium PIP and DIP angles. Options: forces (N), holds, t_end (s,
    default 2; each variant stops once settled), drag (1/s, FORCE_DRAG)."""
    opts = ctx.protocol_options("force-hold")
    forces = [float(f) for f in opts.get("forces", [2.0, 13.2])]
    holds = opts.get("holds", [None, {"joint": "dip", "angle": 90.0}, {"joint": "pip", "angle": 90.0}])
    t_end = ctx.t_end or float(opts.get("t_end", 2.0))
    rows, code, failed, curves = [], 0, {}, []
    for F in forces:
        for hold in holds:
            tag = f"F{F:g}N" + (f"_{hold['joint']}{hold['angle']:g}" if hold else "_free")
            p = force_params(ctx.params, [[0.0, 0.0], [0.1, F]], hold, float(opts.get("drag", FORCE_DRAG)))
            c, data, info, _ = simulate(ctx, p, ctx.out / tag, t_end, stop=settled_stop(),
                                        info={"protocol": "force-hold", "fdp_force_N": F}, name=tag)
            code = code or c
            if len(data["t_s"]):
                rows.append({"variant": tag, "fdp_force_N": F, "held": hold["joint"] if hold else "",
                             "held_angle_deg": hold["angle"] if hold else float("nan"),
                             "pip_deg": float(data["pip_flexion_deg"][-1]),
                             "dip_deg": float(data["dip_flexion_deg"][-1]), "t_s": float(data["t_s"][-1]),
                             "settled": bool(info.get("stopped"))})
                curves.append((tag, data["t_s"], data["pip_flexion_deg"], data["dip_flexion_deg"]))
                print(f"{tag}: PIP {rows[-1]['pip_deg']:.1f} deg, DIP {rows[-1]['dip_deg']:.1f} deg"
                      f"{'' if rows[-1]['settled'] else ' (not settled by t_end)'}")
            else:       # stopped before its first sample: say so, run the other variants
                failed[tag] = info.get("error", "no samples")
                print(f"{tag}: failed: {failed[tag]}")
    write_rows(ctx.out / "force_hold.csv", rows)
    if curves:      # each variant settling to its equilibrium
        for j, col in (("PIP", 2), ("DIP", 3)):
            line_plot(ctx.out / f"force_hold_{j.lower()}.png", [c[1] for c in curves], [c[col] for c in curves],
                      [c[0] for c in curves], "t (s)", f"{j} flexion (deg)", f"Force hold: {j} settling")
    write_summary(ctx.out, {**{r["variant"]: {"pip_deg": r["pip_deg"], "dip_deg": r["dip_deg"],
                                              "settled": r["settled"]} for r in rows},
                            **{tag: {"failed": err} for tag, err in failed.items()}})
    return code


# --- P7 pcl-dorsal-cut
def pcl_dorsal_cut(ctx: Context) -> int:
    """Dorsal PCL segments of the PIP removed, DP welded to MP. Run 1: 2.5 N FDP force to
    full flexion, then released: does the PIP return? Run 2: displacement-controlled flexion:
    FDP force vs PIP angle, the angle where it falls below 0.1 N, PCL central lengths."""
    opts = ctx.protocol_options("pcl-dorsal-cut")
    F = float(opts.get("force", 2.5))
    drag = float(opts.get("drag", FORCE_DRAG))
    # 2.5 N reaches full flexion (PIP 76 deg) by 0.85 s; after the release the PIP returns at
    # about 40 deg/s (drag-limited)
    t_hold = float(opts.get("hold_s", 1.2))
    t_end = ctx.t_end or float(opts.get("t_end", 2.4))
    p = copy.deepcopy(ctx.params)
    for s in ("ulnar", "radial"):
        p["ligaments"]["pip"]["pcl_dorsal"][s]["enabled"] = False
    p.setdefault("welds", {})["dip"] = {"angle": float(opts.get("dip_angle", 0.0))}
    table = [[0.0, 0.0], [0.1, F], [t_hold, F], [t_hold + 0.02, 0.0], [max(t_end, t_hold + 0.05), 0.0]]
    code, d1, _, _ = simulate(ctx, force_params(p, table, drag=drag),
                              ctx.out / "force_release", t_end,
                              info={"protocol": "pcl-dorsal-cut", "run": "force_release"}, name="force_release")
    s = {}
    if len(d1["t_s"]):
        pip = d1["pip_flexion_deg"]
        k = int(np.argmin(np.abs(d1["t_s"] - t_hold)))
        s.update({"pip_at_release_deg": float(pip[k]), "pip_end_deg": float(pip[-1]),
                  "pip_returned": bool(pip[-1] < 0.5 * pip[k])})
        line_plot(ctx.out / "cut_pip_vs_time.png", [d1["t_s"], d1["t_s"]], [pip, d1["fdp_force_N"]],
                  ["PIP flexion (deg)", "FDP force (N)"], "t (s)", "value", "Dorsal PCL cut: hold then release")
    opts_f = ctx.protocol_options("flexion")
    p2, t2 = flexion_settings(p, opts_f)
    # without its dorsal PCL the joint is barely held: undamped, the pull throws MP and plate
    # about and the plate jams on the head at PIP 28 deg (46 N); with drag the PIP flexes to 78.
    # It also slides off its axis as it flexes: reported, not a stop
    with_drag(p2, drag)
    c2, d2, _, _ = simulate(ctx, p2, ctx.out / "flexion", ctx.t_end or t2, stop=full_flexion_stop(40.0, max_offset=None),
                            info={"protocol": "pcl-dorsal-cut", "run": "flexion"}, name="flexion")
    code = code or c2
    if len(d2["t_s"]):
        pip, f = d2["pip_flexion_deg"], d2["fdp_force_N"]
        k0 = int(np.argmax(pip))
        below = [i for i in range(1, len(f)) if f[i] < 0.1 <= f[i - 1] and pip[i] > 5.0]
        s["angle_force_below_0p1N_deg"] = float(pip[below[0]]) if below else None
        for side in ("ulnar", "radial"):
            # on the loaded part only: the settling before the tendon takes up is no turning point
            k1 = int(np.argmax(f > 0.5)) if np.any(f > 0.5) else 0
            k = turning_point(d2[f"pip_pcl_central_{side}_length_mm"][k1:k0 + 1], TURN_DROP_MM)
            s[f"pcl_central_{side}_turning_point_deg"] = float(pip[k1 + k]) if k is not None else None
        if "pip_axis_offset_mm" in d2:
            s["pip_axis_offset_max_mm"] = float(np.max(d2["pip_axis_offset_mm"]))
        line_plot(ctx.out / "cut_force_vs_pip.png", [pip], [f], ["FDP force"], "PIP flexion (deg)", "FDP force (N)",
                  "Dorsal PCL cut: displacement control")
        line_plot(ctx.out / "cut_pcl_central_lengths.png", [pip, pip],
                  [d2["pip_pcl_central_ulnar_length_mm"], d2["pip_pcl_central_radial_length_mm"]],
                  ["ulnar", "radial"], "PIP flexion (deg)", "length (mm)", "PCL central segment length")
    write_summary(ctx.out, s)
    print(", ".join(f"{k} {v}" for k, v in s.items()))
    return code


# --- P8 orl-sweep
def orl_sweep(ctx: Context) -> int:
    """ORL stiffness K/K0 in {0, 0.25, 0.5, 1, 2, 4}, a flexion each: DIP-PIP curves, the
    slope of the linear region (options slope_range, default PIP 20-60 deg) vs K/K0, FDP
    force vs PIP with and without the ORL, and the DIP angle once the PIP has flexed
    `lead_deg` (5) from its start: how far the DIP runs ahead (MODEL.md section 4: without
    the ORL the DIP flexes before the PIP moves). Where the DIP leads, the DIP-PIP curve
    rises steeply and then flattens, so the linear slope alone says little.
    (`finger-sim sweep examples/orl_sweep.yaml` runs the same variants in parallel.)"""
    from ..analysis.fits import linear_slope_over
    opts = ctx.protocol_options("orl-sweep")
    scales = [float(x) for x in opts.get("scales", [0, 0.25, 0.5, 1, 2, 4])]
    lo, hi = opts.get("slope_range", [20.0, 60.0])
    lead = float(opts.get("lead_deg", 5.0))
    runs, rows, code = {}, [], 0
    for sc in scales:
        p = copy.deepcopy(ctx.params)
        for s in ("ulnar", "radial"):
            p["orl"][s]["scale"] = sc
        c, data, info, _ = run_flexion(ctx, out=ctx.out / f"orl_{sc:g}", params=p, name=f"orl x{sc:g}")
        code = code or c
        runs[sc] = data
        pip, dip = data["pip_flexion_deg"], data["dip_flexion_deg"]
        try:
            slope = float(linear_slope_over(pip, dip, lo, hi)[0])
        except Exception:
            slope = float("nan")
        rows.append({"orl_scale": sc, "dip_pip_slope": slope, "pip_max_deg": float(np.max(pip)),
                     "dip_max_deg": float(np.max(dip)), "dip_at_pip_30_deg": interp_at(pip, dip, 30.0),
                     f"dip_at_pip_start_plus_{lead:g}_deg": interp_at(pip, dip, pip[0] + lead)})
        led = rows[-1][f"dip_at_pip_start_plus_{lead:g}_deg"]
        print(f"ORL x{sc:g}: DIP/PIP slope over PIP {lo}-{hi} deg {slope:.3f}; DIP {led:.1f} deg once"
              f" the PIP has flexed {lead:g} deg (from {dip[0]:.1f})")
    write_rows(ctx.out / "orl_sweep.csv", rows)
    line_plot(ctx.out / "orl_dip_vs_pip.png", [runs[s]["pip_flexion_deg"] for s in scales],
              [runs[s]["dip_flexion_deg"] for s in scales], [f"K/K0 = {s:g}" for s in scales],
              "PIP flexion (deg)", "DIP flexion (deg)", "DIP-PIP with ORL stiffness scaled")
    line_plot(ctx.out / "orl_slope.png", [[r["orl_scale"] for r in rows]], [[r["dip_pip_slope"] for r in rows]],
              [""], "ORL K/K0", "DIP/PIP slope", "Linear-region slope vs ORL stiffness", styles=["o-"])
    both = [s for s in (0.0, 1.0) if s in runs]
    line_plot(ctx.out / "orl_fdp_force.png", [runs[s]["pip_flexion_deg"] for s in both],
              [runs[s]["fdp_force_N"] for s in both], [f"K/K0 = {s:g}" for s in both], "PIP flexion (deg)",
              "FDP force (N)", "FDP force with and without the ORL")
    write_summary(ctx.out, {f"orl_x{r['orl_scale']:g}": {k: v for k, v in r.items() if k != "orl_scale"}
                            for r in rows})
    return code


# --- P10 acl-length
def acl_lengths(ctx: Context, data) -> dict:
    """ACL palmar segment lengths (mm) per sample, per side: proximal-bone ACL origin to the
    plate's lateral margin (landmark acl_palmar_<side>), from the recorded poses (PP frame)."""
    from .analyses import load_landmarks, relative_pose
    from ..analysis.fha import quat_to_matrix
    _, lm = load_landmarks(ctx)
    q, x = relative_pose(data, "pp", "vp_pip")
    R = quat_to_matrix(q)
    return {side: np.linalg.norm(x + R @ lm["vp_pip"][f"acl_palmar_{side}"] - lm["pp"][f"acl_origin_{side}"],
                                 axis=1)
            for side in ("ulnar", "radial")}


def acl_length(ctx: Context) -> int:
    """From a flexion run (--from DIR, else one is simulated): ACL palmar length vs PIP per
    side, elongation relative to the 30 deg length, and the 'continuous ACL' (ulnar + radial
    + 13 mm across the plate) as one length."""
    from .analyses import load_run, pose_columns, write_table
    data, _ = load_run(ctx, ["pip_flexion_deg"] + pose_columns("vp_pip"), "acl-length")
    L = acl_lengths(ctx, data)
    pip = data["pip_flexion_deg"]
    cont = L["ulnar"] + L["radial"] + float(ctx.protocol_options("acl-length").get("across_plate_mm", 13.0))
    s = {"reference_pip_deg": reference_at(pip, pip, 30.0)[1]}     # where the "at 30" lengths are read
    for name, arr in (("ulnar", L["ulnar"]), ("radial", L["radial"]), ("continuous", cont)):
        l30 = reference_at(pip, arr, 30.0)[0]
        s[f"{name}_length_at_30_mm"] = l30
        s[f"{name}_elongation_max_pct"] = float(100 * (np.max(arr) / l30 - 1)) if np.isfinite(l30) else None
        s[f"{name}_elongation_min_pct"] = float(100 * (np.min(arr) / l30 - 1)) if np.isfinite(l30) else None
    write_table(ctx.out / "acl_length.csv", {"pip_flexion_deg": pip, "acl_ulnar_mm": L["ulnar"],
                                            "acl_radial_mm": L["radial"], "acl_continuous_mm": cont})
    line_plot(ctx.out / "acl_length_vs_pip.png", [pip, pip], [L["ulnar"], L["radial"]], ["ulnar", "radial"],
              "PIP flexion (deg)", "ACL palmar length (mm)", "ACL palmar segment length")
    write_summary(ctx.out, s)
    print(", ".join(f"{k} {v:.3g}" for k, v in s.items() if isinstance(v, float)))
    return 0
