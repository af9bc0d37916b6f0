"""P1 flexion: the FDP slider pulled by a displacement ramp from extension to full flexion.

Writes DIR/timeseries.csv (every body pose, element length/strain/force, contact pair
force/depth, plus excursion_mm, excursion_pip_mm, excursion_dip_mm, fdp_force_N, PIP/DIP
flexion/abduction/rotation, vp_pip_angle_deg, vp_pip_gap_mm), figures and summary.json.
Settings (params `protocols.flexion`, or --set protocols.flexion.rate=5): rate (mm/s),
end (mm); full flexion (`full_flexion_stop`): the run stops when the last stall_mm of
excursion flexed PIP + DIP by less than stall_deg, or a joint slid max_offset (mm) off its
axis, or (safety caps) the FDP force passes max_force (N) or a contact's depth max_depth (mm).
"""
from __future__ import annotations

import numpy as np

from .common import Context, flexion_settings, full_flexion_stop, interp_at, simulate, write_summary
from .figures import finger_views, line_plot

DEFAULTS = {"max_force": 150.0, "max_depth": 0.2, "stall_mm": 1.0, "stall_deg": 2.0, "max_offset": 0.5}


def run_flexion(ctx: Context, out=None, params=None, name="flexion"):
    """Simulate the flexion; returns (exit code, data, info, model)."""
    out = out or ctx.out
    opts = {**DEFAULTS, **ctx.protocol_options("flexion")}
    p, t_end = flexion_settings(params if params is not None else ctx.params, opts)
    stop = full_flexion_stop(opts["max_force"], opts["max_depth"], opts["stall_mm"], opts["stall_deg"],
                             opts["max_offset"])
    code, data, info, model = simulate(ctx, p, out, ctx.t_end or t_end, stop=stop, info={"protocol": name}, name=name)
    return code, data, info, model


def summarize(data, info=None) -> dict:
    """Headline numbers of a flexion run (names carry units)."""
    pip, dip = data["pip_flexion_deg"], data["dip_flexion_deg"]
    depth_cols = [c for c in data if c.endswith("_depth_mm")]
    s = {"samples": int(len(pip)),
         "excursion_max_mm": float(np.max(data["excursion_mm"])),
         "pip_flexion_max_deg": float(np.max(pip)), "dip_flexion_max_deg": float(np.max(dip)),
         "pip_abduction_range_deg": float(np.ptp(data["pip_abduction_deg"])),
         "pip_rotation_range_deg": float(np.ptp(data["pip_rotation_deg"])),
         "dip_abduction_range_deg": float(np.ptp(data["dip_abduction_deg"])),
         "dip_rotation_range_deg": float(np.ptp(data["dip_rotation_deg"])),
         "max_penetration_mm": float(max(np.max(data[c]) for c in depth_cols)) if depth_cols else 0.0,
         "fdp_force_max_N": float(np.max(data["fdp_force_N"])),
         "reached_pip_90_deg": bool(np.max(pip) >= 90.0), "reached_dip_60_deg": bool(np.max(dip) >= 60.0)}
    for j in ("pip", "dip"):
        if f"{j}_axis_offset_mm" in data:
            s[f"{j}_axis_offset_max_mm"] = float(np.max(data[f"{j}_axis_offset_mm"]))
    for a in (30.0, 60.0, 90.0):
        s[f"dip_at_pip_{a:.0f}_deg"] = interp_at(pip, dip, a)
        s[f"fdp_force_at_pip_{a:.0f}_N"] = interp_at(pip, data["fdp_force_N"], a)
    if info:
        s.update({k: info.get(k) for k in ("wall_time_s", "steps", "force_evaluations", "status", "stopped")
                  if k in info})
    return s


def figures(out, data, model):
    pip, dip, exc = data["pip_flexion_deg"], data["dip_flexion_deg"], data["excursion_mm"]
    files = [line_plot(out / "angles_vs_excursion.png", [exc, exc], [pip, dip], ["PIP", "DIP"],
                       "FDP excursion (mm)", "flexion (deg)", "Joint flexion vs FDP excursion"),
             line_plot(out / "dip_vs_pip.png", [pip], [dip], [""], "PIP flexion (deg)", "DIP flexion (deg)",
                       "DIP-PIP coordination"),
             line_plot(out / "fdp_force_vs_angles.png", [pip, dip], [data["fdp_force_N"]] * 2, ["PIP", "DIP"],
                       "flexion (deg)", "FDP force (N)", "FDP force vs joint angle"),
             line_plot(out / "off_axis_angles.png", [pip] * 4,
                       [data["pip_abduction_deg"], data["pip_rotation_deg"], data["dip_abduction_deg"],
                        data["dip_rotation_deg"]], ["PIP ab/adduction", "PIP rotation", "DIP ab/adduction",
                                                    "DIP rotation"],
                       "PIP flexion (deg)", "angle (deg)", "Off-axis motion (no hinge)")]
    rows, titles = [], []
    for a in (0.0, 30.0, 60.0, 90.0):
        if np.max(pip) >= a - 2.0:
            k = int(np.argmin(np.abs(pip - a)))
            rows.append(k)
            titles.append(f"PIP {pip[k]:.0f} deg, DIP {dip[k]:.0f} deg")
    k = int(np.argmax(pip))
    if np.max(pip) < 88.0 and k not in rows:     # 90 not reached: show the fullest flexion
        rows.append(k)
        titles.append(f"PIP {pip[k]:.0f} deg (max), DIP {dip[k]:.0f} deg")
    if rows:
        files.append(finger_views(out / "finger_poses.png", model, data, rows, titles))
    return files


def protocol(ctx: Context) -> int:
    code, data, info, model = run_flexion(ctx)
    if len(data["t_s"]) >= 2:
        s = summarize(data, info)
        write_summary(ctx.out, s)
        figures(ctx.out, data, model)
        if not ctx.quiet:
            print(f"PIP max {s['pip_flexion_max_deg']:.1f} deg, DIP max {s['dip_flexion_max_deg']:.1f} deg, "
                  f"FDP max {s['fdp_force_max_N']:.2f} N, max penetration {s['max_penetration_mm']:.4f} mm, "
                  f"PIP ab/adduction range {s['pip_abduction_range_deg']:.2f} deg, "
                  f"rotation range {s['pip_rotation_range_deg']:.2f} deg")
    return code
