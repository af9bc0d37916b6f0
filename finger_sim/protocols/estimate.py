"""P13 estimate-ligaments: the mechanostat iteration of MODEL.md section 3.

Assumption: every ligament's strain is eps*/4 at the joint's resting angle and 5 eps*/4
at its longest over the range of motion. From the lengths l_rest and l_max:
    eps* = 4 (l_max - l_rest) / (5 l_rest - l_max),     l0 = 4 l_rest / (eps* + 4)
Iteration 0 runs the params as they are without an earlier estimate (rest_lengths mode
range by default: the same assumption on rigidly posed bones), or with start=estimates from
the loaded estimates (see below); each further iteration runs the Decraemer law at the new
(eps*, l0), until both change by < tol (1e-3) relative for every ligament or max_iter is
reached (a change of eps* that moves the length l0 eps* by < 0.1 um, what the settles
resolve, counts as below tol: see `eps_change`). K stays as given. MODEL.md starts from linear
springs; here they would be unstrained in extension, and held at PIP 70 deg they crush the
PIP (1 mm penetration).
Each iteration measures the lengths on the simulated (seated) bones, never on rigidly
posed ones (the PIP PCL central seats 0.15 mm shorter than posed), in static poses: the
finger settled for hold_s (0.3 s) with its PIP and DIP flexions held (`holds`, a joint
that holds only the flexion, so the bones still seat on their cartilage and ligaments),
seated by a small FDP force (seat_force, 1 N) with drag 2000 1/s, Newton's residual test
at 0.05 N / N mm (0.05 um at the contact's 1000 N/mm). Such an equilibrium does not depend on the step-size history;
the band of every length over each settle's last 0.05 s is kept in estimation.csv. Read
instead in a flexion (earlier versions), the lengths carried its dynamics and step sizes,
about 1 um, which kept the small-range ligaments (PCL central) from settling better than
1e-2.
  * l_rest: held at the resting angles.
  * l_max: the longest over the range of motion, held at `steps` + 1 (6) poses from full
    extension to `range` (PIP 95 / DIP 70 deg, about where the default flexion stops), both
    joints flexed together; at an interior peak the vertex of the parabola through the
    three poses around it.
Resting angles (documented choice): PIP 30 deg (MODEL.md section 7); DIP 15 deg (the
resting DIP of a relaxed finger is about half the PIP's).
Output: DIR/estimated_ligaments.yaml, an overlay of eps_star and rest_length per
ligament, and DIR/estimation.csv with every iteration. With
`--set protocols.estimate-ligaments.write=true` the overlay is also written to the file
the params' `estimates:` key names (params/estimated_ligaments.yaml for the default
model), which every later run of that model then loads; write=PATH writes it elsewhere.
Settings (protocols.estimate-ligaments): tol (1e-3), max_iter (8), hold_s (0.3), steps (5),
range ({pip, dip} deg), seat_force (N, 1.0), write, start (table | estimates).
start=estimates warm-starts from the values the params already load (their `estimates:`
file) and compares iteration 0 with them: one iteration (max_iter=0) then checks that a
shipped file is still a fixed point of the estimation (after an edit of the geometry, say);
that check exits 1 when it is not. The held settles set their own integrator drag,
residual_tol, dt_min and retry_shrink over the params' (see held_lengths).
"""
from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import yaml

from ..forces.ligament import estimate_parameters
from ..finger.builder import load_params
from ..spec import SpecError
from .common import Context, print_table, simulate, write_rows, write_summary
from .experiments import force_params
from .figures import bar_pairs, line_plot

REST_DEG = {"pip": 30.0, "dip": 15.0}
HOLD_S = 0.3
# the range's end: about where the default flexion stops (PIP 97 / DIP 71 deg). Held at
# PIP 100 / DIP 80 the dorsal PCLs pull 60 N and the settle's step size collapses.
RANGE_DEG = {"pip": 95.0, "dip": 70.0}
BAND_S = 0.05          # s: the end of each held settle over which its lengths' band is taken
RESIDUAL_TOL = 0.05    # N, N mm: Newton's residual test in the held settles (0.05 um at 1000 N/mm)
# mm: what the held settles resolve of a length. Beside the residual test's 0.05 um, the same
# settles on another machine's arithmetic (BLAS, CPU) move every length by 5-130 nm. For a
# near-isometric ligament (the PIP PCL central: eps* 0.15 %, l_max - l_rest 11 um) 1e-3 of
# eps* is ~15 nm, below that: a change of eps* moving l0 eps* by less than this is no change
LENGTH_RESOLUTION_MM = 1e-4
HELD_DRAG = 2000.0     # 1/s: at 40 (force protocols) the axial rotation of the MP rattles +-0.2 deg
HELD_RETRY_SHRINK = 4.0  # a failed settle step is retried at dt / 4 (see held_lengths)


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


def estimate_from_lengths(along, names, rest):
    """{name: (l_rest, l_max, eps*, l0)}, warnings: l_rest = rest[name] (mm, the settle held
    at the resting angles), l_max the longest of along[name] (mm, the settles along the
    range). A ligament never longer than at rest keeps its eps* (None here)."""
    warn, est = [], {}
    for name, _, _ in names:
        l_rest = float(rest[name])
        l_max = longest(along[name])
        if l_max <= l_rest * (1 + 1e-9):
            warn.append(f"{name}: never longer than at rest (l_max {l_max:.4f} <= l_rest {l_rest:.4f} mm); "
                        "kept its eps*")
            est[name] = (l_rest, l_max, None, None)
            continue
        eps, l0 = estimate_parameters(l_rest, l_max)
        est[name] = (l_rest, l_max, float(eps), float(l0))
    return est, warn


def held_lengths(ctx: Context, params: dict, names, pip: float, dip: float, out: Path, t_end: float,
                 seat_force: float = 1.0, residual_tol: float = RESIDUAL_TOL):
    """({name: length mm}, {name: band mm}) of the finger settled for t_end with its PIP and
    DIP flexions held at (pip, dip) deg: the lengths at the end and their spread over the
    last BAND_S. Drag HELD_DRAG, Newton's residual test at residual_tol."""
    # a small tendon force seats the bones (with none, slack ligaments let them drift: 43 um
    # over the last 0.1 s at PIP 40); drag speeds the settling and vanishes at rest
    p = force_params(params, [[0.0, 0.0], [0.05, seat_force], [1e3, seat_force]])
    p.pop("welds", None)
    p["holds"] = {"pip": {"angle": float(pip)}, "dip": {"angle": float(dip)}}
    # dt_min: a settle whose steps collapse stops (with its time, body and pair) instead of
    # crawling for minutes. The params' mass_scale stays: with real masses (1) the start from
    # the rigidly posed bones is violent (a PIP held at 76 deg went 1.1 mm deep).
    # stall_tol 0: the flexion's 4 N would end these settles 80 x looser than their residual_tol.
    # retry_shrink 4: the flexion's 2 moves these settles' ends by ~10 nm, and the PIP PCL
    # centrals (l_max - l_rest 10 um) then hover at 1.2-2.6e-3 instead of converging (4.7e-4)
    # contact stiffness by finite differences every 10 steps, dt_max 5e-3 (the flexion's
    # analytic one every step, dt_max 1e-2, needs 1.6x the evaluations per iteration here:
    # 114.6k in 6 iterations against 63.3k in 5, measured; analytic every 10 steps: 161k in 8;
    # fd every 10 with dt_max 1e-2: 9 iterations)
    p["integrator"] = {**(p.get("integrator") or {}), "residual_tol": float(residual_tol), "drag": HELD_DRAG,
                       "dt_min": 1e-5, "retry_shrink": HELD_RETRY_SHRINK, "stall_tol": 0.0,
                       "contact_stiffness": "fd", "stiffness_every": 10, "dt_max": 5e-3}
    code, data, info, _ = simulate(ctx, p, out, t_end, info={"protocol": "estimate-ligaments held"},
                                   name=f"estimate-ligaments held at PIP {pip:g} / DIP {dip:g} deg")
    t = data["t_s"]
    if code != 0 or len(t) < 2:
        raise RuntimeError(f"held settle at PIP {pip:g} / DIP {dip:g} deg ended with {info.get('status')} "
                           f"({info.get('error', '')}); see {out}")
    tail = t >= t[-1] - BAND_S - 1e-9
    lengths = {n: float(data[f"{n}_length_mm"][-1]) for n, _, _ in names}
    band = {n: float(np.ptp(data[f"{n}_length_mm"][tail])) for n, _, _ in names}
    return lengths, band


def apply_estimates(params, names, est):
    """params with each estimated ligament's eps* and l0 (a ligament without an estimate keeps
    its eps* and gets the l0 that puts l_rest at eps*/4), every one on the Decraemer law."""
    p = copy.deepcopy(params)
    for name, key, _ in names:
        e = _entry(p, key)
        l_rest, l_max, eps, l0 = est.get(name, (None, None, None, None))
        if eps is not None:
            e["eps_star"], e["rest_length"] = eps, l0
        elif l_rest is not None:
            e["rest_length"] = 4.0 * l_rest / (float(e["eps_star"]) + 4.0)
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


def eps_change(eps, eps_prev, l0, tol):
    """Change of eps* from eps_prev, relative: |d eps*| / |eps_prev|, but over at least
    LENGTH_RESOLUTION_MM / (tol l0), so that it is below tol when either the relative change
    is or the length it moves, l0 |d eps*|, is below LENGTH_RESOLUTION_MM."""
    return abs(eps - eps_prev) / max(abs(eps_prev), LENGTH_RESOLUTION_MM / (tol * l0), 1e-12)


def protocol(ctx: Context) -> int:
    opts = ctx.protocol_options("estimate-ligaments")
    tol = float(opts.get("tol", 1e-3))
    max_iter = int(opts.get("max_iter", 8))
    if max_iter < 0:
        raise SpecError([f"{ctx.params_path}: protocols.estimate-ligaments.max_iter: expected >= 0, found {max_iter}"])
    hold_s = float(opts.get("hold_s", HOLD_S))
    steps = int(opts.get("steps", 5))
    seat = float(opts.get("seat_force", 1.0))
    for gone in ("start_pose", "residual_tol"):
        if gone in opts:
            print(f"warning: protocols.estimate-ligaments.{gone} is no longer used (the lengths are read "
                  "in held settles, not in a flexion); ignored")
    if ctx.params.get("welds"):
        print("warning: estimate-ligaments holds both joints at each pose; the params' welds are not used")
    start = str(opts.get("start", "table"))
    if start not in ("table", "estimates"):
        raise SpecError([f"{ctx.params_path}: protocols.estimate-ligaments.start: expected 'table' or "
                         f"'estimates', found {start!r}"])
    names = ligament_names(ctx.params)
    # the table's values (with the user's edits), not those of an earlier estimate
    table = load_params(ctx.params_path, ctx.overlays, list(ctx.sets) + ["estimates=null"])
    ref = {n: float(_entry(table, key)["eps_star"]) for n, key, _ in names}
    end = opts.get("range") or RANGE_DEG
    end = (float(end.get("pip", RANGE_DEG["pip"])), float(end.get("dip", RANGE_DEG["dip"])))
    if steps < 2 or min(end) <= 0:
        raise SpecError([f"{ctx.params_path}: protocols.estimate-ligaments: expected steps >= 2 and a positive "
                         f"range, found steps {steps}, range {end}"])
    path = [(k / steps * end[0], k / steps * end[1]) for k in range(steps + 1)]
    history, prev, code, warn, last, change = [], None, 0, [], "one iteration", None
    trend = []       # (iteration, largest relative change of eps* or l0)
    if start == "estimates":
        if not ctx.params.get("estimates"):
            raise SpecError([f"{ctx.params_path}: protocols.estimate-ligaments.start: 'estimates' needs "
                             "estimates to start from, but the params' `estimates:` key is empty"])
        # the builder falls back to the table when the file is missing: no rest lengths then
        missing = [n for n, key, _ in names if "rest_length" not in _entry(ctx.params, key)]
        if missing:
            raise SpecError([f"{ctx.params_path}: protocols.estimate-ligaments.start: 'estimates' needs every "
                             f"ligament's eps_star and rest_length from {ctx.params.get('estimates')} (beside the "
                             f"params); missing for {len(missing)}: {', '.join(missing[:4])}"
                             + (" ..." if len(missing) > 4 else "")])
        params = copy.deepcopy(ctx.params)
        prev = {n: (None, None, float(_entry(params, key)["eps_star"]), float(_entry(params, key)["rest_length"]))
                for n, key, _ in names}
    else:
        # iteration 0: the params without an earlier estimate (see the module docstring)
        params = copy.deepcopy(table)
    converged = False
    for it in range(max_iter + 1):
        it_dir = ctx.out / f"iteration_{it}"
        try:
            rest, band = held_lengths(ctx, params, names, REST_DEG["pip"], REST_DEG["dip"], it_dir / "rest",
                                      hold_s, seat)
            along, bands = [], [band]
            for a_pip, a_dip in path:
                held, b = held_lengths(ctx, params, names, a_pip, a_dip, it_dir / f"pip_{a_pip:g}_dip_{a_dip:g}",
                                       hold_s, seat)
                along.append(held)
                bands.append(b)
        except RuntimeError as exc:
            print(f"estimate-ligaments: iteration {it}: {exc}")
            code = 1
            break
        est, warn = estimate_from_lengths({n: [h[n] for h in along] for n, _, _ in names}, names, rest)
        band = {n: max(b[n] for b in bands) for n, _, _ in names}
        worst_band = max(band, key=band.get)
        print(f"iteration {it}: {len(path) + 1} held settles; largest length band over their last {BAND_S:g} s "
              f"{band[worst_band] * 1e3:.3f} um ({worst_band})")
        for n, (lr, lm, e, l0) in est.items():
            history.append({"iteration": it, "ligament": n, "l_rest_mm": lr, "l_max_mm": lm,
                            "eps_star": e if e is not None else float("nan"),
                            "l0_mm": l0 if l0 is not None else float("nan"), "held_band_mm": band[n]})
        if prev is not None:
            changes = {n: max(eps_change(e, prev[n][2], prev[n][3], tol), abs(l0 - prev[n][3]) / prev[n][3])
                       for n, (_, _, e, l0) in est.items() if e is not None and prev[n][2] is not None}
            worst = max(changes, key=changes.get)
            change = changes[worst]
            above = sum(1 for c in changes.values() if c >= tol)
            last = f"iteration {it}: largest relative change of eps* or l0: {change:.2e} ({worst}); " \
                   f"{above} of {len(changes)} ligaments at or above {tol:g}"
            print(last)
            trend.append((it, change))
            if change < tol:
                converged = True
        prev = est
        # from the params without an earlier estimate: a ligament never longer than at rest
        # keeps the table's eps* (as the written overlay does), not the file's
        params = apply_estimates(table, names, est)
        if converged:
            break
    out = ctx.out
    write_rows(out / "estimation.csv", history,
               ["iteration", "ligament", "l_rest_mm", "l_max_mm", "eps_star", "l0_mm", "held_band_mm"])
    if not history:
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
        # 7 significant digits: eps* of the PIP PCL central is 0.0015, where 6 decimals alone
        # are 3e-4 relative, a third of the convergence tolerance
        d[key[-1]] = {"eps_star": float(f"{e:.7g}"), "rest_length": float(f"{l0:.7g}")}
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
    bar_pairs(out / "estimation_eps_star.png", [r["ligament"] for r in rows], [r["eps_star_pct"] for r in rows],
              [r["reference_pct"] for r in rows], ["estimated", "table (MODEL.md unless edited)"], "eps* (%)",
              "Mechanostat estimate of eps* per ligament")
    if trend:
        its = [t for t, _ in trend]
        # a floor keeps a zero change on the log axis; the tolerance spans a lone point too
        line_plot(out / "estimation_convergence.png", [its, [its[0] - 0.5, its[-1] + 0.5]],
                  [[max(c, 1e-16) for _, c in trend], [tol, tol]],
                  ["largest relative change of eps* or l0", f"tolerance {tol:g}"], "iteration", "relative change",
                  "estimate-ligaments convergence", styles=["o-", "k--"], logy=True)
    for w_ in warn:
        print("warning:", w_)
    write_summary(out, {"converged": converged, "iterations": len({h["iteration"] for h in history}),
                        "tolerance": tol, "largest_last_change": change,
                        "ligaments": {r["ligament"]: {k: r[k] for k in r if k != "ligament"} for r in rows},
                        "warnings": warn})
    if start == "estimates":
        print(f"estimate-ligaments: the loaded estimates are {'' if converged else 'NOT '}a fixed point "
              f"(largest relative change {change:.2e}, tolerance {tol:g})" if change is not None else
              "estimate-ligaments: no iteration finished")
        return code or (0 if converged else 1)
    return code
