"""P13 estimate-ligaments: the mechanostat iteration of MODEL.md section 3.

Assumption: every ligament's strain is eps*/4 at the joint's resting angle and 5 eps*/4
at its longest over the range of motion. From the lengths l_rest and l_max of a flexion
run:
    eps* = 4 (l_max - l_rest) / (5 l_rest - l_max),     l0 = 4 l_rest / (eps* + 4)
Iteration 0 runs the flexion from the assembled extended pose with every ligament a
tension-only linear spring unstrained there (k = K / l0, the law's slope beyond its toe);
each further iteration runs it (from start_pose, default PIP 26.2 / DIP 13.5 deg, below
the resting angles) with the
Decraemer law at the new (eps*, l0), until both change by < tol (1e-3) relative for
every ligament or max_iter is reached. K stays as given.
The range of motion is full extension to full flexion: l_max is the longest of the run
(between samples at an interior peak, the parabola through the three around it) and of
the lengths at the extended pose (iteration 0's first sample; the later runs start near
rest and would otherwise miss the ligaments that are longest in extension).
Resting angles (documented choice): PIP 30 deg (MODEL.md section 7); DIP 15 deg (the
resting DIP of a relaxed finger is about half the PIP's). PIP ligaments and the ORL are
measured where the flexion passes PIP = 30 deg, DIP ligaments where it passes DIP = 15
deg, interpolated between the two samples around the crossing; when the run does not
reach that angle, its nearest sample is used and a warning is printed.
Output: DIR/estimated_ligaments.yaml, an overlay of eps_star and rest_length per
ligament, and DIR/estimation.csv with every iteration. With
`--set protocols.estimate-ligaments.write=true` the overlay is also written to the file
the params' `estimates:` key names (params/estimated_ligaments.yaml for the default
model), which every later run of that model then loads; write=PATH writes it elsewhere.
Settings (protocols.estimate-ligaments): tol (1e-3), max_iter (8), start_pose, write, and
residual_tol (N, N mm; default 0) for its flexion runs in place of the integrator's: the
iteration reads ligament lengths to about a micrometre, which the flexion default's 2 N
(the size of a contact force jump) blurs. Measured on the default model: the largest change
per iteration levels off at 1.2-1.5e-3 with 0, and at 1.7e-2 with 2.
"""
from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import yaml

from ..forces.ligament import estimate_parameters
from ..finger.builder import load_params
from .common import Context, print_table, write_rows, write_summary
from .flexion import run_flexion

REST_DEG = {"pip": 30.0, "dip": 15.0}
START_POSE = {"pip": 26.2, "dip": 13.5}


def ligament_names(params: dict):
    """[(element name, ('ligaments', joint, element, side) or ('orl', side), joint of its rest angle)]."""
    out = []
    for j, els in (params.get("ligaments") or {}).items():
        for el, sides in (els or {}).items():
            for s, par in (sides or {}).items():
                if par is not None and par.get("enabled", True):
                    out.append((f"{j}_{el}_{s}", ("ligaments", j, el, s), j))
    for s, par in (params.get("orl") or {}).items():
        if par is not None and par.get("enabled", True):
            out.append((f"orl_{s}", ("orl", s), "pip"))
    return out


def _entry(params, key):
    d = params
    for k in key:
        d = d[k]
    return d


def rest_lengths(data, joint_deg=REST_DEG):
    """Per joint, where the run passes its resting angle: (row k, weight w) such that a
    quantity there is (1 - w) q[k] + w q[k+1], linear between the samples around the last
    upward crossing before the joint's largest flexion (a nearest sample is up to half an
    output interval, ~1 deg, off: that noise alone kept the iteration from settling)."""
    rows, warn = {}, []
    for j, a in joint_deg.items():
        ang = np.asarray(data[f"{j}_flexion_deg"], dtype=float)
        top = int(np.argmax(ang))
        up = np.nonzero((ang[:top] < a) & (ang[1:top + 1] >= a))[0]
        if len(up):
            k = int(up[-1])
            rows[j] = (k, float((a - ang[k]) / (ang[k + 1] - ang[k])))
            continue
        k = int(np.argmin(np.abs(ang - a)))
        if abs(ang[k] - a) > 2.0:
            warn.append(f"{j.upper()} never reached its resting angle {a:g} deg (closest {ang[k]:.1f} deg)")
        rows[j] = (k, 0.0)
    return rows, warn


def _at(q, row):
    k, w = row
    return float(q[k]) if w == 0.0 else float((1.0 - w) * q[k] + w * q[k + 1])


def longest(q):
    """Largest value of a sampled length: at an interior peak, the vertex of the parabola
    through the three samples around it (the samples straddle the true peak)."""
    q = np.asarray(q, dtype=float)
    k = int(np.argmax(q))
    if 0 < k < len(q) - 1:
        a, b, c = q[k - 1], q[k], q[k + 1]
        den = a - 2.0 * b + c
        if den < 0.0:
            return float(b - 0.125 * (c - a) ** 2 / den)
    return float(q[k])


def estimate_from_run(data, names, extended=None):
    """{name: (l_rest, l_max, eps*, l0)}, warnings. `extended` ({name: mm}) adds the lengths
    at full extension to the range when the run starts flexed."""
    rows, warn = rest_lengths(data)
    est = {}
    for name, _, j in names:
        L = data[f"{name}_length_mm"]
        l_rest, l_max = _at(L, rows[j]), longest(L)
        if extended is not None:
            l_max = max(l_max, float(extended[name]))
        if l_max <= l_rest * (1 + 1e-9):
            warn.append(f"{name}: never longer than at rest (l_max {l_max:.4f} <= l_rest {l_rest:.4f} mm); "
                        "kept its eps*")
            est[name] = (l_rest, l_max, None, None)
            continue
        eps, l0 = estimate_parameters(l_rest, l_max)
        est[name] = (l_rest, l_max, float(eps), float(l0))
    return est, warn


def apply_estimates(params, names, est, linear=False):
    p = copy.deepcopy(params)
    for name, key, _ in names:
        e = _entry(p, key)
        l_rest, l_max, eps, l0 = est.get(name, (None, None, None, None))
        if eps is not None:
            e["eps_star"], e["rest_length"] = eps, l0
        elif l_rest is not None:
            e["rest_length"] = 4.0 * l_rest / (float(e["eps_star"]) + 4.0)
        if linear:
            # the Decraemer law beyond its toe has slope K / l0 (N/mm): the linear start
            e["type"] = "spring"
        else:
            e.pop("type", None)
    return p


def estimates_target(ctx: Context, write):
    """Where `write` puts the estimates: true -> the file the params' `estimates:` key names
    (default estimated_ligaments.yaml beside the params file), which the model then loads;
    a path -> that file; false/None -> nowhere."""
    if write is None or write is False:
        return None
    if write is True:
        return ctx.params_path.parent / str(ctx.params.get("estimates") or "estimated_ligaments.yaml")
    return Path(write)


def protocol(ctx: Context) -> int:
    opts = ctx.protocol_options("estimate-ligaments")
    tol = float(opts.get("tol", 1e-3))
    max_iter = int(opts.get("max_iter", 8))
    # the later runs start below the resting angles (the rest of the range-mode model), so
    # the settling and the pull pass PIP 30 / DIP 15 whatever the current model rests at
    start = {j: float(a) for j, a in (opts.get("start_pose") or START_POSE).items()}
    names = ligament_names(ctx.params)
    # the table's values (with the user's edits), not those of an earlier estimate
    table = load_params(ctx.params_path, ctx.overlays, list(ctx.sets) + ["estimates=null"])
    ref = {n: float(_entry(table, key)["eps_star"]) for n, key, _ in names}
    params = copy.deepcopy(ctx.params)
    params.setdefault("integrator", {})["residual_tol"] = float(opts.get("residual_tol", 0.0))
    for _, key, _ in names:
        _entry(params, key)["type"] = "spring"
        _entry(params, key).pop("rest_length", None)    # iteration 0: lengths at the assembled pose
    # ... so iteration 0 starts there, unstrained, and flexes through the resting angles
    params["pose"] = {"pip": 0.0, "dip": 0.0}
    history, prev, code, warn, last = [], None, 0, [], "one iteration"
    converged = False
    for it in range(max_iter + 1):
        code, data, info, _ = run_flexion(ctx, out=ctx.out / f"iteration_{it}", params=params,
                                          name=f"estimate-ligaments iteration {it}")
        if len(data["t_s"]) < 3:
            print(f"estimate-ligaments: flexion run of iteration {it} ended with {info.get('status')}")
            break
        if code != 0:
            # the samples before a divergence still cover the range reached: use them
            print(f"warning: iteration {it}: flexion {info.get('status')} at t = {info.get('t_reached_s', 0):.3g} s "
                  f"({info.get('error', '')}); using its {len(data['t_s'])} samples")
            code = 0
        if it == 0:
            # its first sample is the assembled extended pose: the range's other end, which
            # the later runs (from start_pose) do not pass
            extended = {n: float(data[f"{n}_length_mm"][0]) for n, _, _ in names}
        est, warn = estimate_from_run(data, names, extended)
        for n, (lr, lm, e, l0) in est.items():
            history.append({"iteration": it, "ligament": n, "l_rest_mm": lr, "l_max_mm": lm,
                            "eps_star": e if e is not None else float("nan"),
                            "l0_mm": l0 if l0 is not None else float("nan")})
        if prev is not None:
            changes = {n: max(abs(e - prev[n][2]) / max(abs(prev[n][2]), 1e-12), abs(l0 - prev[n][3]) / prev[n][3])
                       for n, (_, _, e, l0) in est.items() if e is not None and prev[n][2] is not None}
            worst = max(changes, key=changes.get)
            change = changes[worst]
            above = sum(1 for c in changes.values() if c >= tol)
            last = f"iteration {it}: largest relative change of eps* or l0: {change:.2e} ({worst}); " \
                   f"{above} of {len(changes)} ligaments at or above {tol:g}"
            print(last)
            if change < tol:
                converged = True
        prev = est
        params = apply_estimates(ctx.params, names, est, linear=False)
        params["pose"] = dict(start)
        if converged:
            break
    out = ctx.out
    write_rows(out / "estimation.csv", history,
               ["iteration", "ligament", "l_rest_mm", "l_max_mm", "eps_star", "l0_mm"])
    if prev is None:
        return code or 1
    overlay = {"ligaments": {}, "orl": {}}
    rows = []
    for name, key, _ in names:
        lr, lm, e, l0 = prev[name]
        e = e if e is not None else ref[name]
        l0 = l0 if l0 is not None else 4.0 * lr / (e + 4.0)
        d = overlay
        for k in key[:-1]:
            d = d.setdefault(k, {})
        d[key[-1]] = {"eps_star": round(e, 6), "rest_length": round(l0, 6)}
        its = sum(1 for h in history if h["ligament"] == name)
        rows.append({"ligament": name, "l_rest_mm": lr, "l_max_mm": lm, "eps_star_pct": 100 * e,
                     "reference_pct": 100 * ref[name], "l0_mm": l0, "iterations": its})
    if not overlay["orl"]:
        overlay.pop("orl")
    text = ("# estimated by finger-sim --protocol estimate-ligaments (MODEL.md section 3)\n"
            f"# converged: {converged} (tol {tol:g}); {last}\n" + yaml.safe_dump(overlay, sort_keys=False))
    (out / "estimated_ligaments.yaml").write_text(text)
    target = estimates_target(ctx, opts.get("write"))
    if target is not None:
        target.write_text(text)
        loaded = bool(ctx.params.get("estimates")) and target == estimates_target(ctx, True)
        print(f"wrote {target}" + (f": {ctx.params_path} now uses these values (its `estimates:` key)" if loaded else ""))
    print_table(rows, ["ligament", "l_rest_mm", "l_max_mm", "eps_star_pct", "reference_pct", "l0_mm", "iterations"])
    for w_ in warn:
        print("warning:", w_)
    write_summary(out, {"converged": converged, "iterations": len({h["iteration"] for h in history}),
                        "tolerance": tol, "ligaments": {r["ligament"]: {k: r[k] for k in r if k != "ligament"}
                                                        for r in rows}, "warnings": warn})
    return code if converged else (code or 0)
