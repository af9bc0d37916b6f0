"""P12 rest: no tendon load; the finger settles under its ligaments and plate forces.

Settings (`protocols.rest`): t_end (s, default 2.0), the longest it runs; it stops once PIP
and DIP each stay within 0.01 deg over 0.1 s (`settled_stop`). Prints and writes the resting
PIP and DIP angles (summary.json: pip_rest_deg, dip_rest_deg) and the settling curve.
"""
from __future__ import annotations

import copy

import numpy as np

from .common import Context, settled_stop, simulate, write_summary
from .figures import line_plot


def rest_params(params: dict) -> dict:
    p = copy.deepcopy(params)
    p.pop("drive", None)          # the slider is left free: the tendon carries no load
    return p


def run_rest(ctx: Context, out=None, params=None, t_end=None):
    out = out or ctx.out
    opts = ctx.protocol_options("rest")
    t_end = t_end or ctx.t_end or float(opts.get("t_end", 2.0))
    return simulate(ctx, rest_params(params if params is not None else ctx.params), out, t_end,
                    stop=settled_stop(tol_deg=float(opts.get("tol_deg", 0.01))), info={"protocol": "rest"},
                    name="rest")


def protocol(ctx: Context) -> int:
    code, data, info, model = run_rest(ctx)
    t = data["t_s"]
    if len(t) >= 2:
        pip, dip = data["pip_flexion_deg"], data["dip_flexion_deg"]
        # settled: the angles' change over the last 10 % of the run
        k = max(0, int(0.9 * len(t)) - 1)
        s = {"pip_rest_deg": float(pip[-1]), "dip_rest_deg": float(dip[-1]),
             "pip_drift_last_10pct_deg": float(abs(pip[-1] - pip[k])),
             "dip_drift_last_10pct_deg": float(abs(dip[-1] - dip[k])),
             "t_end_s": float(t[-1]), "wall_time_s": info.get("wall_time_s")}
        write_summary(ctx.out, s)
        line_plot(ctx.out / "rest_settling.png", [t, t], [pip, dip], ["PIP", "DIP"], "t (s)", "flexion (deg)",
                  "Settling with no tendon load")
        print(f"rest: PIP {s['pip_rest_deg']:.2f} deg, DIP {s['dip_rest_deg']:.2f} deg "
              f"(drift over the last 10 %: {s['pip_drift_last_10pct_deg']:.3f} / {s['dip_drift_last_10pct_deg']:.3f} deg)")
    return code
