"""What every finger protocol shares: the edited parameters, the compiled model, one
simulation into a folder with the finger's measurement columns, and summary.json."""
from __future__ import annotations

import copy
import json
import time
from pathlib import Path

import numpy as np

from ..compile import compile_scene
from ..finger.builder import build_scene, joint_axes, load_params
from ..finger.measures import FingerMeasures
from ..io import read_csv, write_json_atomic
from ..runner import run_to_dir
from ..spec import SpecError, validate_scene


class Context:
    """Command-line inputs of a protocol run."""

    def __init__(self, params_path, out, overlays=(), sets=(), from_dir=None, quiet=True, t_end=None):
        self.params_path = Path(params_path)
        self.out = Path(out)
        self.overlays = list(overlays or [])
        self.sets = list(sets or [])
        self.from_dir = Path(from_dir) if from_dir else None
        self.quiet = quiet
        self.t_end = t_end
        self.params = load_params(self.params_path, self.overlays, self.sets)

    def protocol_options(self, name: str) -> dict:
        """params['protocols'][name] (YAML-configurable protocol settings)."""
        return dict((self.params.get("protocols") or {}).get(name) or {})


def compile_params(params: dict, source: str, base_dir: Path):
    scene = build_scene(params, source, base_dir)
    spec = validate_scene(scene, source, base_dir=base_dir)
    return compile_scene(spec, meta={"source": source, "joint_axes": joint_axes(params, source, base_dir)}), spec


def simulate(ctx: Context, params: dict, out: Path, t_end: float, stop=None, info=None, name="run"):
    """Compile `params`, run to t_end into `out` (timeseries.csv + run.json). Returns
    (exit code, data columns, run info, model)."""
    model, spec = compile_params(params, str(ctx.params_path), ctx.params_path.parent)
    meshes = sorted({b["mesh"]["file"] for b in spec["bodies"].values() if "file" in b["mesh"]})
    base = {"scene": str(ctx.params_path), "overlays": [str(p) for p in ctx.overlays], "sets": ctx.sets,
            "protocol_run": name, **(info or {})}
    code, info, sim = run_to_dir(model, out, t_end, base, [str(ctx.params_path)] + ctx.overlays + meshes,
                                 quiet=ctx.quiet, extra=FingerMeasures(model), stop=stop)
    (out / "params_used.yaml").write_text(_yaml_dump(params))
    if code and info.get("samples", 1) == 0:
        # stopped before its first sample (run.json and the message say why): no columns,
        # so a protocol of several variants reports this one as failed and goes on
        return code, NoSamples(), info, model
    data = read_csv(out / "timeseries.csv")
    return code, data, info, model


class NoSamples(dict):
    """The data of a run that kept no sample: every column is empty."""

    def __missing__(self, key):
        return np.array([])


def _yaml_dump(d) -> str:
    import yaml
    return yaml.safe_dump(json.loads(json.dumps(d, default=float)), sort_keys=False)


def flexion_settings(params: dict, opts: dict) -> tuple[dict, float]:
    """Params with the FDP displacement ramp of the flexion protocol, and its end time."""
    p = copy.deepcopy(params)
    drive = dict(p.get("drive") or {})
    ramp = dict(drive.get("ramp") or {})
    ramp.setdefault("rate", 10.0)
    ramp.setdefault("start_time", 0.1)
    if "rate" in opts:
        ramp["rate"] = float(opts["rate"])
    if "end" in opts:
        ramp["end"] = float(opts["end"])
    ramp.setdefault("end", 20.0)
    p["drive"] = {"ramp": ramp}
    t_end = ramp["start_time"] + (ramp["end"] - ramp.get("start", 0.0)) / ramp["rate"]
    return p, t_end


def full_flexion_stop(max_force, max_depth=0.2, stall_mm=1.0, stall_deg=2.0, max_offset=0.5):
    """Full flexion (PROTOCOLS.md: where the bones' contact and ligaments stop the motion):
    stop once the last stall_mm (mm) of FDP excursion flexed PIP + DIP together by less
    than stall_deg (deg) while the tendon was loaded, i.e. pulling on no longer flexes
    the finger. A transient (a joint snapping through) does not end the run, as a single
    force sample above a threshold would. It also ends when a joint comes off its seat:
    its axis centre, carried by the two bones, more than max_offset (mm) apart (pulling on
    then subluxes the joint rather than flexing it). Safety caps: the FDP force passes
    max_force (N) or a contact sinks deeper than max_depth (mm)."""
    from ..finger.measures import axis_offsets, joint_axis_points, joint_flexions
    hist = []          # (excursion mm, PIP + DIP flexion deg) per sample while loaded
    axes = None

    def stop(sim):
        nonlocal axes
        m = sim.m
        T = sim.ev.elem_tension[m.elem_names.index("fdp")]
        if max_offset is not None:
            if axes is None:
                axes = joint_axis_points(m)
            for j, off in axis_offsets(axes, sim.x, sim.q).items():
                if off > max_offset:
                    return (f"full flexion: the {j.upper()} slid {off:.2f} mm off its axis (> {max_offset:g} mm) "
                            f"at FDP force {T:.3g} N")
        if T > max_force:
            return f"full flexion: FDP force {T:.3g} N > {max_force:g} N"
        k = int(np.argmax(sim.ev.pair_depth)) if len(m.pair_names) else -1
        if k >= 0 and sim.ev.pair_depth[k] > max_depth:
            return (f"full flexion: contact {m.pair_names[k]} depth {sim.ev.pair_depth[k]:.3g} mm > "
                    f"{max_depth:g} mm")
        if stall_mm is None or T <= 1.0:        # slack or barely loaded: not a stall
            hist.clear()
            return None
        hist.append((float(sim.ev.joint_pos[m.joint_names.index("fdp_slide")]), sum(joint_flexions(m, sim.q))))
        x_now = hist[-1][0]
        old = [h for h in hist if h[0] <= x_now - stall_mm]
        if old:
            base = old[-1]
            gain = max(f for x, f in hist if x >= base[0]) - base[1]
            if gain < stall_deg:
                return (f"full flexion: the last {x_now - base[0]:.2f} mm of excursion flexed PIP + DIP "
                        f"by {gain:.2f} deg (< {stall_deg:g}) at FDP force {T:.3g} N")
        return None
    return stop


def settled_stop(window_s=0.1, tol_deg=0.05, after=0.15):
    """Stop once PIP and DIP each stay within a tol_deg band over the last window_s (after
    `after` s). A band, not the end-to-end change: a swing's turning point must not pass."""
    from ..finger.measures import joint_flexions
    hist = []

    def stop(sim):
        hist.append((sim.t, *joint_flexions(sim.m, sim.q)))
        while len(hist) > 1 and hist[1][0] <= sim.t - window_s:
            hist.pop(0)     # keep one sample older than the window
        if sim.t >= after and hist[0][0] <= sim.t - window_s:
            recent = np.array([h[1:] for h in hist[1:]])
            if np.all(recent.max(axis=0) - recent.min(axis=0) < tol_deg):
                return f"settled: PIP and DIP within {tol_deg} deg over {window_s} s"
        return None
    return stop


def _clean(v):
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    if isinstance(v, (float, np.floating)) and not np.isfinite(v):
        return None                 # JSON has no NaN: "not reached" is null
    return v


def write_summary(out: Path, summary: dict):
    write_json_atomic(Path(out) / "summary.json", _clean(summary))


def write_rows(path, rows, fields=None):
    """CSV of a list of dicts (one row each); header `fields` or the first row's keys."""
    import csv
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fields = fields or (list(rows[0]) if rows else None)
    if fields is None:
        path.write_text("")
        return
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)


def print_table(rows, cols, fmt=None):
    fmt = fmt or {}
    w = [max(len(c), 10) for c in cols]
    print("  ".join(c.rjust(x) for c, x in zip(cols, w)))
    for r in rows:
        print("  ".join((fmt.get(c, "{:.4g}").format(r[c]) if isinstance(r[c], (float, np.floating))
                         else str(r[c])).rjust(x) for c, x in zip(cols, w)))


def interp_at(x, y, x0):
    """y at x = x0 on a monotone stretch of x (nan outside)."""
    x = np.asarray(x)
    y = np.asarray(y)
    if len(x) < 2 or x0 < np.nanmin(x) or x0 > np.nanmax(x):
        return float("nan")
    k = int(np.argmax(x >= x0))
    if k == 0:
        return float(y[0])
    a = (x0 - x[k - 1]) / (x[k] - x[k - 1]) if x[k] != x[k - 1] else 0.0
    return float(y[k - 1] + a * (y[k] - y[k - 1]))


def reference_at(x, y, x0, reach=2.0):
    """(y at x = x0, the x it was read at) for a reference angle: interpolated where the run
    passes x0; a run whose lowest x is above x0 by less than `reach` (a flexion from a rest
    just past the reference angle: the estimated default rests at PIP 30.9) gives y at that
    lowest sample and its x; otherwise (nan, nan)."""
    v = interp_at(x, y, x0)
    if np.isfinite(v):
        return v, float(x0)
    x = np.asarray(x)
    k = int(np.nanargmin(x)) if len(x) else 0
    if len(x) and x0 < x[k] <= x0 + reach:
        return float(np.asarray(y)[k]), float(x[k])
    return float("nan"), float("nan")


def now() -> float:
    return time.perf_counter()
