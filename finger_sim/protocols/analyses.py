"""Protocols that analyse a recorded flexion run (P2 fha, P3 moment-arms, P4 coordination,
P5 force-angle, P9 palmar-plate) and the planar critical-angle model (P11 critical-angle-2d).

Each ``*_protocol(ctx) -> int`` reads DIR/timeseries.csv of a flexion run given by
``--from DIR`` (ctx.from_dir); without it a flexion (P1) is run first into OUT/flexion.
It writes CSV data, PNG figures and summary.json (names carry units) into ctx.out and
prints its headline numbers.  Settings come from params ``protocols.<name>`` (e.g.
``--set protocols.moment-arms.pip_ranges=[[0,60]]``).

Monotone part: at the very start of a flexion run the PIP may extend a little before it
flexes, so every curve "vs joint angle" uses the monotone part of that angle: from the
last sample where it is at its minimum onward, keeping only the samples that exceed every
earlier one (strictly increasing, as the interpolations and fha.sample_at_flexion_steps
need).  Rows with a NaN in a needed column are dropped first.

Angles in degrees unless the name says rad; lengths mm; forces N.
"""
from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from ..analysis import excursion as exm
from ..analysis import fha
from ..analysis import fits
from ..io import read_csv
from ..spec import SpecError
from .common import Context, interp_at, reference_at, write_summary
from .figures import _plt, _save, line_plot

# MODEL.md section 7: joint thickness of the reference model (Armstrong & Chaffin X4)
JOINT_THICKNESS_MM = {"pip": 15.8, "dip": 11.3}
JOINTS = {"pip": ("pp", "mp"), "dip": ("mp", "dp")}


# ------------------------------------------------------------------ shared helpers
def load_run(ctx: Context, columns, protocol: str):
    """(data, folder) of the flexion run: ctx.from_dir, else a flexion run made into
    ctx.out/flexion.  SpecError if timeseries.csv or one of ``columns`` is missing."""
    out = Path(ctx.out)
    out.mkdir(parents=True, exist_ok=True)
    if ctx.from_dir is None:
        from .flexion import run_flexion
        folder = out / "flexion"
        run_flexion(ctx, out=folder)
    else:
        folder = Path(ctx.from_dir)
    path = folder / "timeseries.csv"
    if not path.is_file():
        raise SpecError([f"--from {folder}: no timeseries.csv in this folder (protocol {protocol} needs a "
                         f"flexion run: finger-sim run params/finger.yaml --protocol flexion --out DIR)"])
    try:
        data = read_csv(path)
    except ValueError as e:
        raise SpecError([f"--from {folder}: {e}"])
    require_columns(data, columns, folder, protocol)
    return data, folder


def require_columns(data: dict, columns, folder, protocol: str):
    """SpecError naming every one of ``columns`` that the run's timeseries.csv lacks."""
    missing = [c for c in columns if c not in data]
    if missing:
        raise SpecError([f"--from {folder}: timeseries.csv has no column {c!r} (needed by protocol {protocol})"
                         for c in missing])


def finite_rows(data: dict, columns) -> dict:
    """The columns of ``data`` restricted to the rows where all ``columns`` are finite."""
    cols = [c for c in columns if c in data]
    n = len(data[cols[0]]) if cols else 0
    ok = np.ones(n, dtype=bool)
    for c in cols:
        ok &= np.isfinite(data[c])
    return {k: np.asarray(v)[ok] for k, v in data.items() if len(v) == n}


def monotone_start(x) -> int:
    """Index of the last sample where x is at its minimum (the start of the flexion proper)."""
    x = np.asarray(x, dtype=float)
    return int(len(x) - 1 - np.argmin(x[::-1]))


def monotone_part(x) -> np.ndarray:
    """Indices of the strictly increasing part of x: from its last minimum onward, the
    samples that exceed every earlier one."""
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return np.zeros(0, dtype=int)
    k = monotone_start(x)
    keep, top = [k], x[k]
    for i in range(k + 1, len(x)):
        if x[i] > top:
            keep.append(i)
            top = x[i]
    return np.asarray(keep, dtype=int)


def _need(n, k, folder, what):
    if n < k:
        raise SpecError([f"--from {folder}: only {n} usable samples of {what} (need at least {k})"])


def write_table(path, columns: dict):
    """CSV with a header of column names (units in the names) and one row per sample."""
    names = list(columns)
    arrs = [np.asarray(columns[c], dtype=float).ravel() for c in names]
    n = max((len(a) for a in arrs), default=0)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for i in range(n):
            w.writerow([repr(float(a[i])) if i < len(a) else "" for a in arrs])
    return Path(path)


def _f(v):
    """float or None (NaN / None -> None, for the summary)."""
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def _fmt(v, spec=".2f"):
    return "n/a" if v is None or not np.isfinite(v) else format(v, spec)


def relative_pose(data: dict, prox: str, dist: str):
    """(quats (n, 4) wxyz, positions (n, 3) mm) of body ``dist`` relative to ``prox`` from
    the CSV poses (body frame origin and body->world quaternion).  A body without columns
    (the ground) is at the identity."""
    def pose(b):
        n = len(data["t_s"])
        if f"{b}_qw" not in data:
            return np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)), np.zeros((n, 3))
        q = np.stack([data[f"{b}_q{c}"] for c in "wxyz"], axis=1)
        p = np.stack([data[f"{b}_{c}_mm"] for c in "xyz"], axis=1)
        return q / np.linalg.norm(q, axis=1, keepdims=True), p
    qp, pp = pose(prox)
    qd, pd = pose(dist)
    q = fha.quat_multiply(fha.quat_conjugate(qp), qd)
    Rp = fha.quat_to_matrix(qp)
    p = np.einsum("nji,nj->ni", Rp, pd - pp)          # R_p^T (x_d - x_p)
    return fha.make_continuous(q), p


def pose_columns(body):
    return [f"{body}_{c}_mm" for c in "xyz"] + [f"{body}_q{c}" for c in "wxyz"]


def mesh_dir(ctx: Context) -> Path:
    return (ctx.params_path.parent / ctx.params.get("meshes", "../meshes")).resolve()


def load_landmarks(ctx: Context):
    """(assembly dict, {body: {landmark: np.array(3)}}) from the model's mesh folder."""
    import yaml

    from ..finger.builder import Landmarks
    d = mesh_dir(ctx)
    path = d / "assembly.yaml"
    if not path.is_file():
        raise SpecError([f"{ctx.params_path}: meshes: {d} has no assembly.yaml"])
    assembly = yaml.safe_load(path.read_text())
    lms = Landmarks(d, assembly).points
    return assembly, {b: {k: np.asarray(v, dtype=float) for k, v in pts.items()} for b, pts in lms.items()}


# ------------------------------------------------------------------ P2 fha
def _axes_table(grid, q, p, prefix=""):
    ax = fha.helical_axes(q, p)
    ang = fha.axis_angle_to_reference(ax)
    n, pt = ax["n"], ax["point"]
    # intersection of the axis with the proximal bone's mid-sagittal plane z = 0
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(np.abs(n[:, 2]) > 0.1, -pt[:, 2] / n[:, 2], np.nan)
    pz = pt + s[:, None] * n
    mid = 0.5 * (grid[1:] + grid[:-1])
    t = {"flexion_deg": mid, "flexion_from_deg": grid[:-1], "flexion_to_deg": grid[1:],
         "n_x": n[:, 0], "n_y": n[:, 1], "n_z": n[:, 2], "angle_to_initial_axis_deg": ang,
         "point_x_mm": pt[:, 0], "point_y_mm": pt[:, 1], "point_z_mm": pt[:, 2],
         "sagittal_point_x_mm": pz[:, 0], "sagittal_point_y_mm": pz[:, 1],
         "rotation_deg": np.degrees(ax["phi"]), "translation_mm": ax["translation"]}
    return t


def _axes_summary(t):
    def mean3(a, b, c):
        return [_f(np.nanmean(t[a])), _f(np.nanmean(t[b])), _f(np.nanmean(t[c]))]
    nm = np.nanmean(np.stack([t["n_x"], t["n_y"], t["n_z"]], axis=1), axis=0)
    nm = nm / np.linalg.norm(nm)
    return {"steps": int(len(t["flexion_deg"])),
            "max_angle_to_initial_axis_deg": _f(np.nanmax(t["angle_to_initial_axis_deg"])),
            "final_angle_to_initial_axis_deg": _f(t["angle_to_initial_axis_deg"][-1]),
            "mean_axis_direction": [float(v) for v in nm],
            "mean_axis_point_mm": mean3("point_x_mm", "point_y_mm", "point_z_mm"),
            "mean_sagittal_axis_point_mm": [_f(np.nanmean(t["sagittal_point_x_mm"])),
                                            _f(np.nanmean(t["sagittal_point_y_mm"])), 0.0],
            "axis_point_range_mm": [_f(np.nanmax(t[k]) - np.nanmin(t[k]))
                                    for k in ("point_x_mm", "point_y_mm", "point_z_mm")],
            "mean_rotation_per_step_deg": _f(np.nanmean(t["rotation_deg"])),
            "total_translation_along_axis_mm": _f(np.nansum(t["translation_mm"]))}


def _axis_3d_plot(path, tables, labels, title, half=6.0):
    plt = _plt()
    fig = plt.figure(figsize=(6.0, 5.0), dpi=110)
    ax = fig.add_subplot(projection="3d")
    cmap = plt.get_cmap("viridis")
    for t, lab, style in zip(tables, labels, ("-", "--")):
        f = t["flexion_deg"]
        fr = (f - f.min()) / max(np.ptp(f), 1e-9)
        c = np.stack([t["sagittal_point_x_mm"], t["sagittal_point_y_mm"], np.zeros_like(f)], axis=1)
        bad = ~np.all(np.isfinite(c), axis=1)
        c[bad] = np.stack([t["point_x_mm"], t["point_y_mm"], t["point_z_mm"]], axis=1)[bad]
        n = np.stack([t["n_x"], t["n_y"], t["n_z"]], axis=1)
        for i in range(len(f)):
            if not (np.all(np.isfinite(c[i])) and np.all(np.isfinite(n[i]))):
                continue
            a, b = c[i] - half * n[i], c[i] + half * n[i]
            ax.plot([a[0], b[0]], [a[2], b[2]], [a[1], b[1]], style, color=cmap(fr[i]), lw=0.8,
                    alpha=1.0 if style == "-" else 0.35)
        ax.plot(c[:, 0], c[:, 2], c[:, 1], "k" + style, lw=1.2, label=f"{lab}: axis point at z = 0")
    ax.set_xlabel("x distal (mm)")
    ax.set_ylabel("z radial (mm)")
    ax.set_zlabel("y dorsal (mm)")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7)
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(tables[0]["flexion_deg"].min(),
                                                               tables[0]["flexion_deg"].max()))
    fig.colorbar(sm, ax=ax, shrink=0.6, label="flexion (deg)")
    return _save(plt, fig, path)


def fha_analysis(data, joint, step_deg=1.0, order=3, folder="?"):
    """Raw and smoothed FHA tables of one joint (distal bone relative to the proximal one,
    at ``step_deg`` steps of that joint's flexion) and the smoothing's R^2."""
    prox, dist = JOINTS[joint]
    col = f"{joint}_flexion_deg"
    d = finite_rows(data, [col] + pose_columns(dist) + (pose_columns(prox) if f"{prox}_qw" in data else []))
    q, p = relative_pose(d, prox, dist)
    idx = monotone_part(d[col])
    f, q, p = d[col][idx], q[idx], p[idx]
    _need(len(f), max(order + 2, 3), folder, f"monotone {col}")
    grid, qg, pg = fha.sample_at_flexion_steps(f, q, p, step_deg)
    _need(len(grid), 3, folder, f"{step_deg:g} deg steps of {col}")
    raw = _axes_table(grid, qg, pg)
    sm = fha.smooth_poses(f, q, p, order=order, at=grid)
    smooth = _axes_table(grid, sm["quats"], sm["positions"])
    return raw, smooth, {"r2_quat_wxyz": [float(v) for v in sm["r2_quat"]],
                         "r2_position_xyz": [float(v) for v in sm["r2_pos"]],
                         "flexion_range_deg": [float(f[0]), float(f[-1])], "samples_used": int(len(f))}


def fha_protocol(ctx: Context) -> int:
    """P2: finite helical axes of MP relative to PP at 1 deg PIP flexion steps (and DP
    relative to MP at DIP steps), raw and after polynomial smoothing of the poses.
    Settings (protocols.fha): step_deg (1), smooth_order (3), joints ([pip, dip])."""
    opts = ctx.protocol_options("fha")
    step = float(opts.get("step_deg", 1.0))
    order = int(opts.get("smooth_order", 3))
    joints = list(opts.get("joints", ["pip", "dip"]))
    needed = ["t_s"] + [f"{j}_flexion_deg" for j in joints] + sum((pose_columns(JOINTS[j][1]) for j in joints), [])
    data, folder = load_run(ctx, needed, "fha")
    out = Path(ctx.out)
    summary = {"from": str(folder), "step_deg": step, "smooth_order": order,
               "frames": "PIP: MP relative to PP, PP frame; DIP: DP relative to MP, MP frame "
                         "(x distal, y dorsal, z radial); axis point = point of the axis nearest the "
                         "frame origin; sagittal point = axis crossing the plane z = 0"}
    for j in joints:
        raw, smooth, info = fha_analysis(data, j, step, order, folder)
        prox, dist = JOINTS[j]
        write_table(out / f"fha_{j}_raw.csv", raw)
        write_table(out / f"fha_{j}_smoothed.csv", smooth)
        summary[j] = {"raw": _axes_summary(raw), "smoothed": _axes_summary(smooth), "smoothing": info}
        f = raw["flexion_deg"]
        line_plot(out / f"fha_{j}_angle_to_initial.png", [f, f],
                  [raw["angle_to_initial_axis_deg"], smooth["angle_to_initial_axis_deg"]],
                  ["raw poses", f"smoothed poses (order {order})"], f"{j.upper()} flexion (deg)",
                  "FHA angle to the initial axis (deg)", f"{dist.upper()} relative to {prox.upper()}")
        line_plot(out / f"fha_{j}_axis_point.png", [f] * 4,
                  [raw["sagittal_point_x_mm"], raw["sagittal_point_y_mm"],
                   smooth["sagittal_point_x_mm"], smooth["sagittal_point_y_mm"]],
                  ["x raw", "y raw", "x smoothed", "y smoothed"], f"{j.upper()} flexion (deg)",
                  f"axis point at z = 0, {prox.upper()} frame (mm)", "FHA position",
                  styles=["C0.", "C1.", "C0-", "C1-"])
        _axis_3d_plot(out / f"fha_{j}_axis_3d.png", [smooth, raw], ["smoothed", "raw"],
                      f"FHA of {dist.upper()} relative to {prox.upper()} ({prox.upper()} frame)")
        s = summary[j]
        summary.setdefault("headline", {})[j] = {
            "max_angle_to_initial_axis_raw_deg": s["raw"]["max_angle_to_initial_axis_deg"],
            "max_angle_to_initial_axis_smoothed_deg": s["smoothed"]["max_angle_to_initial_axis_deg"],
            "mean_axis_point_raw_mm": s["raw"]["mean_axis_point_mm"],
            "mean_sagittal_axis_point_smoothed_mm": s["smoothed"]["mean_sagittal_axis_point_mm"]}
        print(f"fha {j.upper()}: {s['smoothing']['flexion_range_deg'][0]:.1f}-"
              f"{s['smoothing']['flexion_range_deg'][1]:.1f} deg, max angle to initial axis "
              f"{_fmt(s['raw']['max_angle_to_initial_axis_deg'])} deg raw / "
              f"{_fmt(s['smoothed']['max_angle_to_initial_axis_deg'])} deg smoothed; mean axis point "
              f"(z = 0) [{', '.join(_fmt(v) for v in s['smoothed']['mean_sagittal_axis_point_mm'])}] mm smoothed, "
              f"nearest origin [{', '.join(_fmt(v) for v in s['raw']['mean_axis_point_mm'])}] mm raw; smoothing R^2 "
              f"position xyz [{', '.join(_fmt(v, '.4f') for v in s['smoothing']['r2_position_xyz'])}]")
    write_summary(out, summary)
    return 0


# ------------------------------------------------------------------ P3 moment-arms
MOMENT_ARM_RANGES = {"pip": [[0.0, 90.0], [0.0, 50.0]], "dip": [[0.0, 60.0], [0.0, 50.0]]}


def moment_arm_analysis(theta_deg, exc, ranges, thickness_mm, joint, radius_mm=None, orders=(1, 2, 3)):
    """Fits and moment arms of one joint's excursion (mm) vs its flexion (deg, strictly
    increasing).  Returns (summary dict, table dict)."""
    th = np.radians(theta_deg)
    lo_d, hi_d = float(theta_deg[0]), float(theta_deg[-1])
    table = {"flexion_deg": theta_deg, "flexion_rad": th, "excursion_mm": exc,
             "moment_arm_numeric_mm_per_rad": exm.moment_arm(th, exc)}
    s = {"flexion_range_deg": [lo_d, hi_d], "samples": int(len(th)), "polyfits": {}, "linear_ranges": []}
    polys = {}
    for o in orders:
        if len(th) <= o:
            continue
        fit = fits.polyfit_r2(th, exc, o)
        polys[o] = fit
        table[f"excursion_fit{o}_mm"] = fit.predict(th)
        table[f"moment_arm_fit{o}_mm_per_rad"] = fits.instantaneous_slope(fit.coefs, th)
        s["polyfits"][f"order_{o}"] = {"coefs_highest_first_mm_per_rad_power": [float(c) for c in fit.coefs],
                                       "r2": float(fit.r2)}
    for lo, hi in ranges:
        a, b = max(float(lo), lo_d), min(float(hi), hi_d)
        r = {"requested_deg": [float(lo), float(hi)], "used_deg": [a, b] if b > a else None,
             "moment_arm_mm_per_rad": None, "intercept_mm": None, "r2": None}
        if b > a:
            try:
                slope, icpt, r2 = fits.linear_slope_over(th, exc, math.radians(a), math.radians(b))
                r.update({"moment_arm_mm_per_rad": slope, "intercept_mm": icpt, "r2": r2})
            except ValueError:
                pass
        s["linear_ranges"].append(r)
    # instantaneous moment arm (cubic fit, else the highest order) at round angles
    best = polys.get(3) or (polys[max(polys)] if polys else None)
    if best is not None:
        s["moment_arm_at_deg_mm_per_rad"] = {
            f"{a:.0f}": (float(fits.instantaneous_slope(best.coefs, math.radians(a)))
                         if lo_d <= a <= hi_d else None) for a in (0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 90.0)}
    # analytic models, shifted to pass through the fitted excursion at 0 deg (the
    # excursion is measured from the run's first sample, not from 0 deg flexion)
    R = radius_mm
    src = "option radius_mm"
    if R is None:
        R = s["linear_ranges"][0]["moment_arm_mm_per_rad"] if s["linear_ranges"] else None
        src = "linear-fit moment arm over the first range"
    if R is None and 1 in polys:
        R, src = float(polys[1].coefs[0]), "linear fit over the whole range"
    off = float(best.predict(0.0)) if best is not None else 0.0
    theta_full = hi_d
    ac = exm.armstrong_chaffin(theta_full - theta_deg, thickness_mm, joint.upper(), "FDP")
    ac_exc = exm.armstrong_chaffin(theta_full, thickness_mm, joint.upper(), "FDP") - ac
    ac_arm = float(exm.armstrong_chaffin(1.0, thickness_mm, joint.upper(), "FDP")) * 180.0 / math.pi
    table["excursion_armstrong_chaffin_mm"] = off + ac_exc
    models = {"offset_mm": off, "offset_note": "analytic curves are shifted by the fitted excursion at 0 deg",
              "armstrong_chaffin": {"joint_thickness_mm": thickness_mm, "moment_arm_mm_per_rad": ac_arm,
                                    "note": "X5 = full flexion (the run's largest angle) - angle; excursion "
                                            "from extension = AC(full) - AC(X5)"}}
    if R is not None:
        table["excursion_l1_mm"] = off + exm.l1(th, R)
        table["excursion_l2_mm"] = off + exm.l2(th, R)
        table["moment_arm_l2_mm_per_rad"] = R * np.cos(0.5 * th)
        models["l1_l2_radius_mm"] = float(R)
        models["l1_l2_radius_source"] = src
    s["analytic_models"] = models
    return s, table


def moment_arms_protocol(ctx: Context) -> int:
    """P3: excursion over each joint vs that joint's angle: polynomial fits (order 1-3) with
    R^2, instantaneous moment arms (mm/rad), linear-fit moment arms over angle ranges,
    L1 / L2 / Armstrong & Chaffin models on the same plot.  Settings (protocols.moment-arms):
    pip_ranges ([[0, 90], [0, 50]] deg), dip_ranges ([[0, 60], [0, 50]] deg), pip_radius_mm,
    dip_radius_mm (L1/L2 radius; default the linear-fit moment arm over the first range),
    pip_thickness_mm (15.8), dip_thickness_mm (11.3)."""
    opts = ctx.protocol_options("moment-arms")
    cols = ["excursion_pip_mm", "pip_flexion_deg", "excursion_dip_mm", "dip_flexion_deg"]
    data, folder = load_run(ctx, cols, "moment-arms")
    out = Path(ctx.out)
    summary = {"from": str(folder)}
    for j in ("pip", "dip"):
        col, ecol = f"{j}_flexion_deg", f"excursion_{j}_mm"
        d = finite_rows(data, [col, ecol])
        idx = monotone_part(d[col])
        _need(len(idx), 5, folder, f"monotone {col}")
        ranges = opts.get(f"{j}_ranges", MOMENT_ARM_RANGES[j])
        rad = opts.get(f"{j}_radius_mm")
        s, t = moment_arm_analysis(d[col][idx], d[ecol][idx], ranges,
                                   float(opts.get(f"{j}_thickness_mm", JOINT_THICKNESS_MM[j])), j,
                                   None if rad is None else float(rad))
        summary[j] = s
        write_table(out / f"moment_arm_{j}.csv", t)
        x = t["flexion_deg"]
        names = [("excursion_mm", "simulation", "k."), ("excursion_fit1_mm", "fit order 1", "C0-"),
                 ("excursion_fit2_mm", "fit order 2", "C1-"), ("excursion_fit3_mm", "fit order 3", "C2-"),
                 ("excursion_l1_mm", "L1 R theta", "C3--"), ("excursion_l2_mm", "L2 2R sin(theta/2)", "C4--"),
                 ("excursion_armstrong_chaffin_mm", "Armstrong & Chaffin", "C5:")]
        names = [n for n in names if n[0] in t]
        line_plot(out / f"moment_arm_{j}_excursion.png", [x] * len(names), [t[n[0]] for n in names],
                  [n[1] for n in names], f"{j.upper()} flexion (deg)", f"FDP excursion over the {j.upper()} (mm)",
                  f"{j.upper()} excursion", styles=[n[2] for n in names])
        ma = [("moment_arm_numeric_mm_per_rad", "d exc/d theta (samples)", "k."),
              ("moment_arm_fit2_mm_per_rad", "fit order 2", "C1-"), ("moment_arm_fit3_mm_per_rad", "fit order 3", "C2-"),
              ("moment_arm_l2_mm_per_rad", "L2", "C4--")]
        ma = [n for n in ma if n[0] in t]
        ys = [t[n[0]] for n in ma]
        labels, styles = [n[1] for n in ma], [n[2] for n in ma]
        m = s["analytic_models"]
        if "l1_l2_radius_mm" in m:
            ys.append(np.full_like(x, m["l1_l2_radius_mm"]))
            labels.append("L1 (linear fit)")
            styles.append("C3--")
        ys.append(np.full_like(x, m["armstrong_chaffin"]["moment_arm_mm_per_rad"]))
        labels.append("Armstrong & Chaffin")
        styles.append("C5:")
        line_plot(out / f"moment_arm_{j}.png", [x] * len(ys), ys, labels, f"{j.upper()} flexion (deg)",
                  "moment arm (mm/rad)", f"{j.upper()} FDP moment arm", styles=styles)
        lr = ", ".join(f"[{r['used_deg'][0]:.0f}, {r['used_deg'][1]:.0f}] deg: {_fmt(r['moment_arm_mm_per_rad'])} "
                       f"mm/rad (R^2 {_fmt(r['r2'], '.4f')})" if r["used_deg"] else
                       f"{r['requested_deg']} deg: not in the data" for r in s["linear_ranges"])
        r2 = ", ".join(f"{k[-1]}: {v['r2']:.4f}" for k, v in s["polyfits"].items())
        print(f"moment-arms {j.upper()} ({s['flexion_range_deg'][0]:.1f}-{s['flexion_range_deg'][1]:.1f} deg): "
              f"linear-fit moment arm {lr}; polyfit R^2 {r2}; Armstrong & Chaffin "
              f"{m['armstrong_chaffin']['moment_arm_mm_per_rad']:.2f} mm/rad")
    write_summary(out, summary)
    return 0


# ------------------------------------------------------------------ P4 coordination
def coordination_analysis(pip, dip, lo=None, hi=None):
    """Linear fit of DIP vs PIP over [lo, hi] (default all) and the sigmoid fit over all
    (pip strictly increasing).  Returns (summary, table)."""
    lo = float(pip[0]) if lo is None else max(float(lo), float(pip[0]))
    hi = float(pip[-1]) if hi is None else min(float(hi), float(pip[-1]))
    s = {"pip_range_deg": [float(pip[0]), float(pip[-1])], "samples": int(len(pip))}
    table = {"pip_flexion_deg": pip, "dip_flexion_deg": dip,
             "slope_numeric_deg_per_deg": np.gradient(dip, pip) if len(pip) >= 2 else np.full(len(pip), np.nan)}
    lin = {"range_deg": [lo, hi], "slope_deg_per_deg": None, "intercept_deg": None, "r2": None}
    try:
        slope, icpt, r2 = fits.linear_slope_over(pip, dip, lo, hi)
        lin.update({"slope_deg_per_deg": slope, "intercept_deg": icpt, "r2": r2})
        table["dip_linear_fit_deg"] = np.where((pip >= lo) & (pip <= hi), slope * pip + icpt, np.nan)
    except ValueError as e:
        lin["error"] = str(e)
    s["linear"] = lin
    sig = {"a_deg": None, "b_deg": None, "c_deg": None, "d_deg": None, "r2": None,
           "peak_slope_deg_per_deg": None, "pip_at_peak_slope_deg": None, "peak_inside_data": None,
           "formula": "dip = a + b / (1 + exp(-(pip - c) / d))"}
    try:
        sf = fits.sigmoid_fit(pip, dip)
        a, b, c, d = sf.params
        sig.update({"a_deg": a, "b_deg": b, "c_deg": c, "d_deg": d, "r2": sf.r2,
                    "peak_slope_deg_per_deg": sf.peak_slope, "pip_at_peak_slope_deg": sf.x_peak,
                    "peak_inside_data": bool(pip[0] <= c <= pip[-1]),
                    "max_dip_rise_deg": b})
        table["dip_sigmoid_fit_deg"] = fits.sigmoid(pip, a, b, c, d)
        table["slope_sigmoid_deg_per_deg"] = sf.derivative(pip)
    except (RuntimeError, ValueError) as e:
        sig["error"] = str(e)
    s["sigmoid"] = sig
    return s, table


def coordination_protocol(ctx: Context) -> int:
    """P4: DIP vs PIP angle: linear fit (slope, R^2) over a range, sigmoid fit with R^2,
    its slope d(DIP)/d(PIP) vs PIP and the slope's peak.  Settings
    (protocols.coordination): range ([lo, hi] PIP deg; default the whole monotone range)."""
    opts = ctx.protocol_options("coordination")
    data, folder = load_run(ctx, ["pip_flexion_deg", "dip_flexion_deg"], "coordination")
    d = finite_rows(data, ["pip_flexion_deg", "dip_flexion_deg"])
    idx = monotone_part(d["pip_flexion_deg"])
    _need(len(idx), 5, folder, "monotone pip_flexion_deg")
    rng = opts.get("range") or [None, None]
    s, t = coordination_analysis(d["pip_flexion_deg"][idx], d["dip_flexion_deg"][idx], rng[0], rng[1])
    s = {"from": str(folder), **s}
    out = Path(ctx.out)
    write_table(out / "coordination.csv", t)
    x = t["pip_flexion_deg"]
    cur = [("dip_flexion_deg", "simulation", "k."), ("dip_linear_fit_deg", "linear fit", "C0-"),
           ("dip_sigmoid_fit_deg", "sigmoid fit", "C1-")]
    cur = [c for c in cur if c[0] in t]
    line_plot(out / "coordination_dip_vs_pip.png", [x] * len(cur), [t[c[0]] for c in cur], [c[1] for c in cur],
              "PIP flexion (deg)", "DIP flexion (deg)", "DIP-PIP coordination", styles=[c[2] for c in cur])
    sl = [("slope_numeric_deg_per_deg", "samples", "k."), ("slope_sigmoid_deg_per_deg", "sigmoid fit", "C1-")]
    sl = [c for c in sl if c[0] in t]
    line_plot(out / "coordination_slope.png", [x] * len(sl), [t[c[0]] for c in sl], [c[1] for c in sl],
              "PIP flexion (deg)", "d(DIP)/d(PIP)", "Coordination slope", styles=[c[2] for c in sl])
    write_summary(out, s)
    L, S = s["linear"], s["sigmoid"]
    print(f"coordination: linear slope {_fmt(L['slope_deg_per_deg'], '.3f')} deg/deg (R^2 {_fmt(L['r2'], '.4f')}) "
          f"over PIP {L['range_deg'][0]:.1f}-{L['range_deg'][1]:.1f} deg; sigmoid R^2 {_fmt(S['r2'], '.4f')}, "
          f"peak slope {_fmt(S['peak_slope_deg_per_deg'], '.3f')} at PIP {_fmt(S['pip_at_peak_slope_deg'], '.1f')} deg"
          + ("" if S["peak_inside_data"] in (None, True) else " (centre c outside the data: slope at the data end)"))
    return 0


# ------------------------------------------------------------------ P5 force-angle
FORCES_N = [2.0, 5.0, 10.0, 13.2]


def angles_at_force(force, angles: dict, F):
    """Angles (dict name -> value) where ``force`` (time-ordered, loading part) first
    reaches F, linearly interpolated between the bracketing samples; NaN if never."""
    f = np.asarray(force, dtype=float)
    hit = np.flatnonzero(f >= F)
    if hit.size == 0:
        return {k: float("nan") for k in angles}
    k = int(hit[0])
    if k == 0:
        return {k_: float(v[0]) for k_, v in angles.items()}
    a = (F - f[k - 1]) / (f[k] - f[k - 1]) if f[k] != f[k - 1] else 1.0
    return {n: float(v[k - 1] + a * (v[k] - v[k - 1])) for n, v in angles.items()}


def force_angle_protocol(ctx: Context) -> int:
    """P5: FDP force needed to hold each PIP / DIP angle, and the inverse: the PIP and DIP
    angles at given FDP forces (first time the force reaches F after the flexion proper
    starts; null if not reached).  Settings (protocols.force-angle): forces ([2, 5, 10,
    13.2] N), step_deg (1)."""
    opts = ctx.protocol_options("force-angle")
    forces = [float(v) for v in opts.get("forces", FORCES_N)]
    step = float(opts.get("step_deg", 1.0))
    cols = ["pip_flexion_deg", "dip_flexion_deg", "fdp_force_N"]
    data, folder = load_run(ctx, cols, "force-angle")
    d = finite_rows(data, cols)
    out = Path(ctx.out)
    s = {"from": str(folder), "force_to_hold": {}, "angles_at_force": []}
    curves = {}
    for j in ("pip", "dip"):
        col = f"{j}_flexion_deg"
        idx = monotone_part(d[col])
        _need(len(idx), 2, folder, f"monotone {col}")
        x, F = d[col][idx], d["fdp_force_N"][idx]
        grid = np.arange(math.ceil(x[0] / step), math.floor(x[-1] / step) + 1) * step
        Fg = np.interp(grid, x, F)
        curves[j] = (grid, Fg)
        write_table(out / f"force_to_hold_{j}.csv", {f"{j}_flexion_deg": grid, "fdp_force_N": Fg})
        s["force_to_hold"][j] = {f"at_{a:.0f}_deg_N": _f(interp_at(x, F, a)) for a in (15.0, 30.0, 45.0, 60.0, 90.0)}
        s["force_to_hold"][j]["flexion_range_deg"] = [float(x[0]), float(x[-1])]
    # inverse: loading part = time order from the start of the PIP flexion proper
    k0 = monotone_start(d["pip_flexion_deg"])
    load = {c: d[c][k0:] for c in cols}
    rows = []
    for F in forces:
        a = angles_at_force(load["fdp_force_N"], {"pip": load["pip_flexion_deg"], "dip": load["dip_flexion_deg"]}, F)
        r = {"fdp_force_N": F, "pip_flexion_deg": _f(a["pip"]), "dip_flexion_deg": _f(a["dip"]),
             "reached": bool(np.isfinite(a["pip"]))}
        rows.append(r)
    s["angles_at_force"] = rows
    s["fdp_force_max_N"] = _f(np.max(load["fdp_force_N"]))
    write_table(out / "angles_at_force.csv",
                {"fdp_force_N": forces, "pip_flexion_deg": [np.nan if r["pip_flexion_deg"] is None else r["pip_flexion_deg"] for r in rows],
                 "dip_flexion_deg": [np.nan if r["dip_flexion_deg"] is None else r["dip_flexion_deg"] for r in rows]})
    line_plot(out / "force_to_hold.png", [curves["pip"][0], curves["dip"][0]], [curves["pip"][1], curves["dip"][1]],
              ["PIP", "DIP"], "flexion (deg)", "FDP force (N)", "FDP force needed to hold the angle")
    fl = load["fdp_force_N"]
    line_plot(out / "angles_vs_force.png", [fl, fl], [load["pip_flexion_deg"], load["dip_flexion_deg"]],
              ["PIP", "DIP"], "FDP force (N)", "flexion (deg)", "Joint angles vs FDP force")
    write_summary(out, s)
    print("force-angle: " + "; ".join(
        f"{r['fdp_force_N']:g} N -> PIP {_fmt(r['pip_flexion_deg'], '.1f')}, DIP {_fmt(r['dip_flexion_deg'], '.1f')} deg"
        for r in rows) + "; hold PIP 30 / 60 / 90 deg: " + " / ".join(
        _fmt(s["force_to_hold"]["pip"][f"at_{a}_deg_N"]) for a in (30, 60, 90)) + " N")
    return 0


# ------------------------------------------------------------------ P9 palmar-plate
def contact_lost(pip, force, gap, gap_tol=0.0, force_tol=1e-9):
    """(PIP angle at the first sample where the plate is off the PP head -- force <= tol
    and gap > gap_tol -- after having been in contact, PIP at the last contact sample
    before it, sample index); NaNs and -1 if it never happens."""
    in_contact = False
    for i in range(len(pip)):
        if force[i] > force_tol:
            in_contact = True
        elif in_contact and gap[i] > gap_tol:
            return float(pip[i]), float(pip[i - 1]), i
    return float("nan"), float("nan"), -1


def _plate_force(folder: Path, ctx: Context):
    import yaml
    f = folder / "params_used.yaml"
    if f.is_file():
        try:
            p = yaml.safe_load(f.read_text()) or {}
            if "plate_force" in p:
                return float(p["plate_force"]), str(f)
        except (yaml.YAMLError, TypeError, ValueError):
            pass
    if "plate_force" in ctx.params:
        return float(ctx.params["plate_force"]), str(ctx.params_path)
    return 0.1, "default (MODEL.md section 4: 0.1 N per side)"


def _tendon_on_plate(ctx, d):
    """Resultant force (N) of the FDP tension on VP_PIP (its A3 control points CP8-9):
    T (u(CP8->CP7) + u(CP9->CP10)), from the body poses and the landmarks; None if the
    poses or landmarks are not available."""
    need = pose_columns("mp") + pose_columns("vp_pip")
    if any(c not in d for c in need):
        return None
    try:
        _, lm = load_landmarks(ctx)
        pts = [("mp", lm["mp"]["a4_pulley_4"]), ("vp_pip", lm["vp_pip"]["a3_pulley_1"]),
               ("vp_pip", lm["vp_pip"]["a3_pulley_2"]), ("pp", lm["pp"]["a2_pulley"])]
    except (SpecError, KeyError, OSError):
        return None
    W = []
    for body, p in pts:
        q, x = relative_pose(d, "pp", body) if body != "pp" else (None, None)
        if body == "pp":
            W.append(np.tile(p, (len(d["t_s"]), 1)))
        else:
            W.append(x + np.einsum("nij,j->ni", fha.quat_to_matrix(q), p))
    u = lambda a, b: (b - a) / np.linalg.norm(b - a, axis=1, keepdims=True)  # noqa: E731
    return d["fdp_force_N"][:, None] * (u(W[1], W[0]) + u(W[2], W[3]))


def palmar_plate_protocol(ctx: Context) -> int:
    """P9: VP_PIP angle and gap to the PP head vs PIP flexion, the PIP angle where the plate
    loses contact with the head, the forces acting on the plate (check reins, FDP tension
    through A3, ACL replacement force).  Settings (protocols.palmar-plate): gap_tol_mm (0)."""
    opts = ctx.protocol_options("palmar-plate")
    cols = ["pip_flexion_deg", "vp_pip_angle_deg", "vp_pip_gap_mm", "vp_pip_force_N", "fdp_force_N",
            "pip_check_rein_ulnar_force_N", "pip_check_rein_radial_force_N"]
    data, folder = load_run(ctx, ["t_s"] + cols, "palmar-plate")
    d = finite_rows(data, cols)
    _need(len(d["pip_flexion_deg"]), 2, folder, "pip_flexion_deg")
    pip = d["pip_flexion_deg"]
    lost, last, k = contact_lost(pip, d["vp_pip_force_N"], d["vp_pip_gap_mm"], float(opts.get("gap_tol_mm", 0.0)))
    regained = bool(k >= 0 and np.any(d["vp_pip_force_N"][k:] > 1e-9))
    # no loss is also reported when the plate never rode on the head at all: say which
    touching = np.nonzero(d["vp_pip_force_N"] > 1e-9)[0]
    first = float(pip[touching[0]]) if len(touching) else None
    pf, pf_src = _plate_force(folder, ctx)
    tendon = _tendon_on_plate(ctx, d)
    idx = monotone_part(pip)
    m = {c: d[c][idx] for c in d}
    cr = m["pip_check_rein_ulnar_force_N"] + m["pip_check_rein_radial_force_N"]
    t = {"pip_flexion_deg": m["pip_flexion_deg"], "vp_pip_angle_deg": m["vp_pip_angle_deg"],
         "vp_pip_gap_mm": m["vp_pip_gap_mm"], "vp_pip_contact_force_N": m["vp_pip_force_N"],
         "check_rein_ulnar_force_N": m["pip_check_rein_ulnar_force_N"],
         "check_rein_radial_force_N": m["pip_check_rein_radial_force_N"], "check_rein_total_force_N": cr,
         "fdp_tension_N": m["fdp_force_N"], "acl_replacement_force_N": np.full(len(idx), 2 * pf)}
    if tendon is not None:
        tm = tendon[idx]
        t.update({"fdp_on_plate_x_N": tm[:, 0], "fdp_on_plate_y_N": tm[:, 1],
                  "fdp_on_plate_magnitude_N": np.linalg.norm(tm, axis=1)})
    if "vp_pip_hinge_force_N" in m:
        t["vp_pip_hinge_force_N"] = m["vp_pip_hinge_force_N"]
    out = Path(ctx.out)
    write_table(out / "palmar_plate.csv", t)
    x = t["pip_flexion_deg"]
    s = {"from": str(folder), "pip_range_deg": [float(x[0]), float(x[-1])],
         "contact_lost_pip_deg": _f(lost), "last_contact_pip_deg": _f(last),
         "contact_lost_t_s": _f(d["t_s"][k]) if k >= 0 else None, "contact_regained_later": regained,
         "in_contact_at_start": bool(d["vp_pip_force_N"][0] > 1e-9), "first_contact_pip_deg": _f(first),
         "first_contact_t_s": _f(d["t_s"][touching[0]]) if len(touching) else None,
         "contact_rule": "first sample with vp_pip_force_N = 0 and vp_pip_gap_mm > gap_tol after contact",
         "plate_force_per_side_N": pf, "acl_replacement_force_total_N": 2 * pf, "plate_force_source": pf_src,
         "check_rein_total_force_max_N": _f(np.max(cr)),
         "check_rein_total_force_max_whole_run_N": _f(np.max(d["pip_check_rein_ulnar_force_N"]
                                                           + d["pip_check_rein_radial_force_N"])), "pip_at_check_rein_max_deg": _f(x[int(np.argmax(cr))]),
         "fdp_tension_max_N": _f(np.max(t["fdp_tension_N"]))}
    try:
        slope, icpt, r2 = fits.linear_slope_over(x, t["vp_pip_angle_deg"], x[0], x[-1])
        s["vp_pip_angle_slope_deg_per_deg"], s["vp_pip_angle_slope_r2"] = slope, r2
    except ValueError:
        pass
    s["reference_pip_deg"] = _f(reference_at(x, x, 30.0)[1])     # where the "at PIP 30" values are read
    for a in (30.0, 60.0, 90.0):
        def at(y):
            return reference_at(x, y, a)[0] if a == 30.0 else interp_at(x, y, a)
        s[f"vp_pip_angle_at_pip_{a:.0f}_deg"] = _f(at(t["vp_pip_angle_deg"]))
        s[f"vp_pip_gap_at_pip_{a:.0f}_mm"] = _f(at(t["vp_pip_gap_mm"]))
        s[f"check_rein_total_at_pip_{a:.0f}_N"] = _f(at(cr))
        if tendon is not None:
            s[f"fdp_on_plate_at_pip_{a:.0f}_N"] = _f(at(t["fdp_on_plate_magnitude_N"]))
    line_plot(out / "palmar_plate_angle.png", [x], [t["vp_pip_angle_deg"]], [""], "PIP flexion (deg)",
              "VP_PIP angle (deg)", "Palmar plate angle")
    line_plot(out / "palmar_plate_gap.png", [x], [t["vp_pip_gap_mm"]], [""], "PIP flexion (deg)",
              "VP_PIP gap to the PP head (mm)", "Palmar plate gap (negative = penetration)")
    fs = [("check_rein_ulnar_force_N", "check rein ulnar"), ("check_rein_radial_force_N", "check rein radial"),
          ("fdp_tension_N", "FDP tension (through A3)"), ("fdp_on_plate_magnitude_N", "FDP resultant on plate"),
          ("acl_replacement_force_N", f"ACL replacement (2 x {pf:g} N)"), ("vp_pip_contact_force_N", "contact with PP head")]
    fs = [f for f in fs if f[0] in t]
    line_plot(out / "palmar_plate_forces.png", [x] * len(fs), [t[f[0]] for f in fs], [f[1] for f in fs],
              "PIP flexion (deg)", "force (N)", "Forces acting on VP_PIP")
    write_summary(out, s)
    print(f"palmar-plate: first contact with the PP head at PIP {_fmt(s['first_contact_pip_deg'], '.1f')} deg"
          f"{' (the start)' if s['in_contact_at_start'] else ''}; contact lost at PIP "
          f"{_fmt(s['contact_lost_pip_deg'], '.1f')} deg (last contact "
          f"{_fmt(s['last_contact_pip_deg'], '.1f')} deg{', regained later' if regained else ''}); VP angle at PIP 30 "
          f"{_fmt(s['vp_pip_angle_at_pip_30_deg'], '.1f')} deg, gap {_fmt(s['vp_pip_gap_at_pip_30_mm'], '.3f')} mm; "
          f"check reins max {_fmt(s['check_rein_total_force_max_N'])} N; FDP max {_fmt(s['fdp_tension_max_N'])} N; "
          f"ACL replacement {2 * pf:.2f} N")
    return 0


# ------------------------------------------------------------------ P11 critical-angle-2d
def _rot2(theta_rad):
    c, s = np.cos(theta_rad), np.sin(theta_rad)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def insertion_at(theta_deg, C, I0):
    """Insertion point(s) (..., 2) after flexion theta (deg) about C.  Flexion turns the
    distal bone palmarwards: in the sagittal (x distal, y dorsal) plane that is a rotation
    by -theta (clockwise)."""
    C = np.asarray(C, dtype=float)[:2]
    I0 = np.asarray(I0, dtype=float)[:2]
    R = _rot2(-np.radians(np.asarray(theta_deg, dtype=float)))
    return C + np.einsum("...ij,j->...i", R, I0 - C)


def fibre_length(theta, C, O, I0):
    """Planar hinge model: length (mm) of the fibre from O (proximal bone, fixed) to the
    insertion I0 (distal bone at theta = 0) after flexion theta (deg, scalar or array)
    about the centre C.  2D points (x distal, y dorsal); a 3rd coordinate is ignored."""
    O = np.asarray(O, dtype=float)[:2]
    L = np.linalg.norm(insertion_at(theta, C, I0) - O, axis=-1)
    return float(L) if np.ndim(L) == 0 else L


def fibre_moment_arm(theta, C, O, I0):
    """dL/dtheta (mm/rad) of the planar model: the signed perpendicular distance from C to
    the fibre line (positive = the fibre lengthens with flexion, i.e. it resists flexion)."""
    C2 = np.asarray(C, dtype=float)[:2]
    O2 = np.asarray(O, dtype=float)[:2]
    I = insertion_at(theta, C2, I0)
    u = (I - O2) / np.linalg.norm(I - O2, axis=-1, keepdims=True)
    r = I - C2
    # dI/dtheta = -J r (clockwise), J = 90 deg counter-clockwise; dL = u . dI
    dI = np.stack([r[..., 1], -r[..., 0]], axis=-1)
    m = np.sum(u * dI, axis=-1)
    return float(m) if np.ndim(m) == 0 else m


def angle_oci(C, O, I0):
    """Unsigned angle O-C-I (deg) at theta = 0."""
    a = np.asarray(O, float)[:2] - np.asarray(C, float)[:2]
    b = np.asarray(I0, float)[:2] - np.asarray(C, float)[:2]
    return math.degrees(math.atan2(abs(a[0] * b[1] - a[1] * b[0]), float(a @ b)))


def critical_angles(C, O, I0) -> dict:
    """Both flexion angles (deg, in (-180, 180]) where O, C, I are collinear, i.e. where the
    fibre's moment arm about C changes sign and its length is extremal: the maximum
    (I opposite O, |OI| = |OC| + |CI|) and the minimum (I on the ray CO).  The maximum is
    the critical angle 180 deg - angle(OCI) when flexion opens the angle OCI (the fibre
    lengthens with flexion); when flexion closes it, the maximum lies in extension at
    -(180 deg - angle(OCI))."""
    a = np.asarray(O, float)[:2] - np.asarray(C, float)[:2]
    b = np.asarray(I0, float)[:2] - np.asarray(C, float)[:2]
    alpha = math.degrees(math.atan2(a[0] * b[1] - a[1] * b[0], float(a @ b)))   # signed O -> I, CCW

    def wrap(x):
        x = (x + 180.0) % 360.0 - 180.0
        return 180.0 if x == -180.0 else x
    oci = abs(alpha)
    return {"angle_OCI_deg": oci, "signed_angle_OCI_deg": alpha,
            "theta_max_length_deg": wrap(alpha + 180.0), "theta_min_length_deg": wrap(alpha),
            "lengthens_in_flexion": bool(alpha < 0.0),
            "length_at_0_mm": float(np.hypot(*(np.asarray(I0, float)[:2] - np.asarray(O, float)[:2]))),
            "length_max_mm": float(np.hypot(*a) + np.hypot(*b)), "length_min_mm": float(abs(np.hypot(*a) - np.hypot(*b)))}


def critical_angle(C, O, I0) -> float:
    """Critical flexion angle theta_crit (deg) of the planar hinge model: where the fibre
    O-I's moment arm about C changes sign from lengthening to shortening (its length is
    maximal).  = 180 deg - angle(OCI) for a fibre that lengthens with flexion; negative
    (the same angle in extension) for a fibre that shortens with flexion."""
    return critical_angles(C, O, I0)["theta_max_length_deg"]


def default_pcl_geometry(ctx: Context, side="ulnar"):
    """{joint: {segment: (C, O, I0)}} in the PP frame at the assembled pose (sagittal x-y
    projection; body frames parallel there: world = body position + landmark)."""
    assembly, lm = load_landmarks(ctx)
    pos = {b: np.asarray(e["position"], dtype=float) for b, e in assembly["bodies"].items()}

    def w(body, name):
        try:
            return (pos[body] + lm[body][name])[:2]
        except KeyError:
            raise SpecError([f"{mesh_dir(ctx)}: body {body!r} has no landmark {name!r}; "
                             f"known: {sorted(lm.get(body, {}))}"])
    geo = {}
    for j, (prox, dist) in JOINTS.items():
        C = w(prox, f"{j}_condyle_center_{side}")
        geo[j] = {seg: (C, w(prox, f"pcl_origin_{seg}_{side}"), w(dist, f"pcl_insertion_{seg}_{side}"))
                  for seg in ("dorsal", "central", "palmar")}
    return geo


def critical_angle_2d_protocol(ctx: Context) -> int:
    """P11: planar hinge model of the PCL segments (independent of the simulation): fibre
    length vs flexion and the critical angle theta_crit = 180 deg - angle(OCI) for each PCL
    segment of the PIP and DIP, from the landmark files.  Settings
    (protocols.critical-angle-2d): sides ([ulnar, radial]; ulnar is the headline),
    theta_range ([-30, 150] deg, plotted/tabulated), step_deg (0.5).  If --from DIR is given
    and has the PCL length columns, the simulated lengths are plotted alongside."""
    opts = ctx.protocol_options("critical-angle-2d")
    sides = list(opts.get("sides", ["ulnar", "radial"]))
    lo, hi = (float(v) for v in opts.get("theta_range", [-30.0, 150.0]))
    step = float(opts.get("step_deg", 0.5))
    out = Path(ctx.out)
    out.mkdir(parents=True, exist_ok=True)
    theta = np.arange(lo, hi + 0.5 * step, step)
    fine = np.arange(-180.0, 180.0, 0.01)
    sim = None
    if ctx.from_dir is not None and (Path(ctx.from_dir) / "timeseries.csv").is_file():
        sim = read_csv(Path(ctx.from_dir) / "timeseries.csv")
    s = {"model": "planar hinge: C = condyle centre (sagittal projection), O = PCL origin (proximal bone), "
                  "I = PCL insertion (distal bone, rotating about C by the flexion angle)",
         "frame": "PP frame at the assembled (extended) pose, x distal, y dorsal", "joints": {}}
    for side in sides:
        geo = default_pcl_geometry(ctx, side)
        for j, segs in geo.items():
            table = {"flexion_deg": theta}
            curves = []                              # (x, y, label, style)
            for k, (seg, (C, O, I0)) in enumerate(segs.items()):
                info = critical_angles(C, O, I0)
                L = fibre_length(theta, C, O, I0)
                Lf = fibre_length(fine, C, O, I0)
                kmax = int(np.argmax(Lf))
                info["theta_crit_deg"] = info["theta_max_length_deg"]
                info["numeric_theta_max_length_deg"] = float(fine[kmax])
                info["numeric_check_error_deg"] = float(abs(((fine[kmax] - info["theta_max_length_deg"]) + 180) % 360
                                                            - 180))
                info["moment_arm_at_0_mm_per_rad"] = fibre_moment_arm(0.0, C, O, I0)
                info["C_mm"], info["O_mm"], info["I0_mm"] = ([float(v) for v in C], [float(v) for v in O],
                                                             [float(v) for v in I0])
                s["joints"].setdefault(j, {}).setdefault(side, {})[seg] = info
                table[f"pcl_{seg}_length_mm"] = L
                table[f"pcl_{seg}_moment_arm_mm_per_rad"] = fibre_moment_arm(theta, C, O, I0)
                curves.append((theta, L, f"{seg} (theta_crit {info['theta_crit_deg']:.1f} deg)", f"C{k}-"))
                col, fcol = f"{j}_pcl_{seg}_{side}_length_mm", f"{j}_flexion_deg"
                if sim is not None and col in sim and fcol in sim:
                    dd = finite_rows(sim, [col, fcol])
                    curves.append((dd[fcol], dd[col], f"{seg}, 3D simulation", f"C{k}."))
            write_table(out / f"critical_angle_{j}_{side}.csv", table)
            line_plot(out / f"critical_angle_{j}_{side}.png", [c[0] for c in curves], [c[1] for c in curves],
                      [c[2] for c in curves], f"{j.upper()} flexion (deg)", "PCL segment length (mm)",
                      f"{j.upper()} {side} PCL, planar hinge model", styles=[c[3] for c in curves])
    write_summary(out, s)
    for j in s["joints"]:
        for side, segs in s["joints"][j].items():
            print(f"critical-angle-2d {j.upper()} {side}: " + ", ".join(
                f"{seg} theta_crit {v['theta_crit_deg']:.1f} deg (angle OCI {v['angle_OCI_deg']:.1f}, "
                f"{'lengthens' if v['lengthens_in_flexion'] else 'shortens'} in flexion)" for seg, v in segs.items()))
    return 0


#: protocol name -> function, for finger_sim/protocols/__init__.py _registry
PROTOCOLS = {"fha": fha_protocol, "moment-arms": moment_arms_protocol, "coordination": coordination_protocol,
             "force-angle": force_angle_protocol, "palmar-plate": palmar_plate_protocol,
             "critical-angle-2d": critical_angle_2d_protocol}
