"""`finger-sim sweep SWEEP.yaml --out DIR`: many variants of one run on Dask, one folder each.

A sweep file names a base (a finger parameter file or a generic scene), the protocol, the
edits common to every variant, and the variants in one of three forms::

    base: ../params/finger.yaml          # relative to the sweep file
    protocol: flexion                    # finger protocol (default flexion; finger bases only)
    set: ["protocols.flexion.end=12"]    # --set edits of every variant (optional)
    overlay: [cut_orl.yaml]              # --overlay files of every variant (optional)
    t_end: 0.15                          # --t-end of every variant, s (optional)

    variants:                            # 1) an explicit list
      intact: {}
      no_orl: {set: ["orl.ulnar.enabled=false", "orl.radial.enabled=false"], t_end: 0.2}
    grid:                                # 2) or a grid (several entries: every combination)
      "orl.ulnar.scale,orl.radial.scale": [0, 0.25, 0.5, 1, 2, 4]   # comma: keys set together
    montecarlo:                          # 3) or N random draws
      n: 8
      seed: 1
      draws:
        ligaments.pip.pcl_dorsal.ulnar.k: {dist: normal, mean: 306, sd: 30}
        ligaments.pip.pcl_dorsal.ulnar.eps_star: {dist: uniform, low: 0.3, high: 0.4}

Distributions: ``normal`` (mean, sd), ``lognormal`` (median, sigma = sd of ln x) and
``uniform`` (low, high); normal and lognormal take optional ``low`` / ``high`` bounds
(draws outside are drawn again). Draw i comes from ``numpy.random.default_rng(
SeedSequence(seed, spawn_key=(i,)))``, so it depends only on the seed and i: the same
seed gives the same draws, and a larger n keeps the first draws (and their finished
folders). The drawn values are recorded in sweep.json.

With a generic scene as base (not a finger parameter file) there are no edits: the
variants may only differ in ``t_end``.

Each variant is ``finger-sim run BASE --protocol P --out DIR/NAME -q --set ... --overlay ...``
in a subprocess of a Dask worker (stdout and stderr in DIR/NAME/log.txt). Dask: a local
cluster (one single-threaded worker process per core, or --workers N) unless --scheduler
tcp://host:port names a running scheduler; its workers must see DIR and the input files at
the same paths (a shared file system) and have finger_sim installed.

DIR/NAME/in_progress.json marks a variant while it runs; a variant is finished when
DIR/NAME/run.json says "status": "finished" and no marker is left. A re-run skips the
finished variants (unless their edits changed: DIR/NAME/variant.json records them) and runs
the others again, so a killed sweep picks up where it stopped. DIR/sweep.json (variant ->
status, exit code, wall time, folder, edits) and DIR/sweep_summary.csv (one row per variant:
its edits and the numbers of its summary.json) are rewritten as each variant finishes.

Exit codes: 0 every variant finished, 1 some did not (see sweep.json), 2 invalid input,
130 interrupted (running variants are stopped; their partial results are kept).
"""
from __future__ import annotations

import argparse
import csv
import io
import json
import math
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

from .argtypes import positive_int
from .io import write_json_atomic
from .spec import SpecError, _is_number, _show

EXIT_OK, EXIT_INCOMPLETE, EXIT_INVALID, EXIT_INTERRUPTED = 0, 1, 2, 130

TOP_KEYS = ("base", "protocol", "set", "overlay", "t_end", "variants", "grid", "montecarlo")
VARIANT_KEYS = ("set", "overlay", "t_end")
MC_KEYS = ("n", "seed", "draws")
DISTRIBUTIONS = {"normal": ("mean", "sd"), "lognormal": ("median", "sigma"), "uniform": ("low", "high")}
BOUND_KEYS = ("low", "high")          # optional truncation of normal / lognormal
NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]*$")

MARKER = "in_progress.json"
VARIANT_JSON = "variant.json"
STOP_FILE = "sweep.stop"
CONNECT_TIMEOUT = "20s"          # to reach a --scheduler

SWEEP_EXAMPLE = """examples:
  finger-sim sweep examples/orl_sweep.yaml --out out/orl --dry-run
  finger-sim sweep examples/orl_sweep.yaml --out out/orl               # local cluster, all cores
  finger-sim sweep examples/lesion_sweep.yaml --out out/lesions --workers 2
  finger-sim sweep examples/montecarlo_sweep.yaml --out out/mc --scheduler tcp://10.0.0.5:8786

writes OUT/NAME/ per variant (run.json, timeseries.csv, summary.json, log.txt), OUT/sweep.json
and OUT/sweep_summary.csv as each variant finishes; a re-run skips the finished variants.
exit codes: 0 all finished, 1 some variants did not finish, 2 invalid input, 130 interrupted
"""


# ----------------------------------------------------------------------------- the sweep file

class Variant:
    """One run of the sweep: its name, --set edits, --overlay files, --t-end and, for grid and
    Monte-Carlo variants, the values it sets (key -> value)."""

    def __init__(self, name, sets=(), overlays=(), t_end=None, values=None):
        self.name = name
        self.sets = list(sets)
        self.overlays = [str(p) for p in overlays]
        self.t_end = t_end
        self.values = dict(values or {})

    def edits(self) -> dict:
        d = {"set": self.sets, "overlay": self.overlays, "t_end": self.t_end}
        if self.values:
            d["values"] = self.values
        return d


class Sweep:
    def __init__(self, path, base, protocol, finger, variants, kind, montecarlo=None):
        self.path = Path(path)
        self.base = Path(base)
        self.protocol = protocol
        self.finger = finger            # base is a finger parameter file
        self.variants = variants
        self.kind = kind                # variants | grid | montecarlo
        self.montecarlo = montecarlo

    def argv(self, v: Variant) -> list:
        """The `finger-sim` arguments of variant v, without --out."""
        a = ["run", str(self.base)]
        if self.protocol:
            a += ["--protocol", self.protocol]
        a.append("-q")
        if v.t_end is not None:
            a += ["--t-end", repr(float(v.t_end))]
        for f in v.overlays:
            a += ["--overlay", f]
        for s in v.sets:
            a += ["--set", s]
        return a


class _Problems:
    """Problems of a sweep file, each `FILE:LINE: FIELD: found ...; expected ...`."""

    def __init__(self, source, lines):
        self.source = str(source)
        self.lines = lines
        self.items: list[str] = []

    @staticmethod
    def _key(parts) -> str:          # the line-map key (spec._compose spelling)
        s = ""
        for p in parts:
            s = f"{s}[{p}]" if isinstance(p, int) else (f"{s}.{p}" if s else str(p))
        return s

    @staticmethod
    def _field(parts) -> str:        # the field as shown: keys with dots in brackets
        s = ""
        for p in parts:
            if isinstance(p, int) or "." in str(p) or "," in str(p):
                s += f"[{p}]"
            else:
                s = f"{s}.{p}" if s else str(p)
        return s or "top level"

    def fail(self, parts, msg):
        parts = list(parts)
        line = None
        for k in range(len(parts), 0, -1):
            line = self.lines.get(self._key(parts[:k]))
            if line:
                break
        where = f"{self.source}:{line}" if line else self.source
        self.items.append(f"{where}: {self._field(parts)}: {msg}")

    def raise_if_any(self):
        if self.items:
            raise SpecError(self.items)


def _str_list(P, d, key, parts) -> list:
    """A list of strings (a single string is a list of one)."""
    v = d.get(key)
    if v is None:
        return []
    if isinstance(v, str):
        v = [v]
    if not isinstance(v, list):
        P.fail(parts + [key], f"found {_show(v)}; expected a list of text items")
        return []
    out = []
    for i, x in enumerate(v):
        if not isinstance(x, str) or not x.strip():
            P.fail(parts + [key, i], f"found {_show(x)}; expected a text item")
        else:
            out.append(x.strip())
    return out


def _sets(P, d, key, parts) -> list:
    from .finger.overlay import parse_set
    out = []
    for i, s in enumerate(_str_list(P, d, key, parts)):
        try:
            parse_set(s)
        except SpecError as e:
            msg = e.problems[0].split(": ", 1)[-1] if e.problems else str(e)
            P.fail(parts + [key, i], f"found {_show(s)}: {msg}")
            continue
        out.append(s)
    return out


def _overlays(P, d, key, parts, sweep_dir) -> list:
    out = []
    for i, f in enumerate(_str_list(P, d, key, parts)):
        p = (sweep_dir / f).resolve()
        if not p.is_file():
            P.fail(parts + [key, i], f"found {f!r}: no such file ({p}); expected a YAML overlay file "
                                     "(relative to the sweep file)")
        out.append(p)
    return out


def _t_end(P, d, parts):
    if d.get("t_end") is None:
        return None
    v = d["t_end"]
    if not _is_number(v) or v <= 0:
        P.fail(parts + ["t_end"], f"found {_show(v)}; expected a positive number of seconds")
        return None
    return float(v)


def _value_text(v) -> str:
    """A YAML value as --set text (JSON is YAML; floats keep every digit)."""
    return repr(v) if isinstance(v, float) else json.dumps(v)


def _label(v) -> str:
    if isinstance(v, bool):
        t = "true" if v else "false"
    elif _is_number(v):
        t = f"{v:g}".replace("-", "m")        # -1 -> m1 (a leading '-' is no folder name)
    else:
        t = str(v)
    return re.sub(r"[^A-Za-z0-9.-]+", "-", t).strip("-") or "x"


def _axis_label(keys) -> str:
    """'orl.ulnar.scale,orl.radial.scale' -> 'orl_scale' (the parts all keys share, last two)."""
    split = [k.split(".") for k in keys]
    if len({len(s) for s in split}) == 1:
        common = [a[0] for a in zip(*split) if len(set(a)) == 1]
    else:
        common = [split[0][-1]]
    common = common or [split[0][-1]]
    return "_".join(common[-2:])


def _grid(P, grid, parts) -> list:
    if not isinstance(grid, dict) or not grid:
        P.fail(parts, f"found {_show(grid)}; expected a mapping 'KEY[,KEY...]': [values]")
        return []
    axes = []
    for spec, values in grid.items():
        here = parts + [spec]
        keys = [k.strip() for k in str(spec).split(",")]
        if any(not k or any(not p for p in k.split(".")) for k in keys):
            P.fail(here, f"found key {str(spec)!r}; expected dotted parameter keys separated by commas "
                         "(e.g. orl.ulnar.scale,orl.radial.scale)")
            continue
        if not isinstance(values, list) or not values:
            P.fail(here, f"found {_show(values)}; expected a non-empty list of values")
            continue
        ok = True
        for i, v in enumerate(values):
            if isinstance(v, (dict, list)) or v is None or (isinstance(v, float) and not math.isfinite(v)):
                P.fail(here + [i], f"found {_show(v)}; expected a number, true/false or text")
                ok = False
        if ok:
            axes.append((keys, values))
    if not axes:
        return []
    combos = [[]]
    for keys, values in axes:
        combos = [c + [(keys, v)] for c in combos for v in values]
    out = []
    for c in combos:
        name = "__".join(f"{_axis_label(keys)}_{_label(v)}" for keys, v in c)
        sets = [f"{k}={_value_text(v)}" for keys, v in c for k in keys]
        values = {k: v for keys, v in c for k in keys}
        out.append(Variant(name, sets=sets, values=values))
    return out


def _draw_specs(P, draws, parts) -> dict:
    if not isinstance(draws, dict) or not draws:
        P.fail(parts, f"found {_show(draws)}; expected a mapping KEY: {{dist: normal, mean: M, sd: S}}")
        return {}
    out = {}
    for key, d in draws.items():
        here = parts + [key]
        k = str(key)
        if not k or any(not p for p in k.split(".")):
            P.fail(here, f"found key {k!r}; expected a dotted parameter key")
            continue
        if not isinstance(d, dict):
            P.fail(here, f"found {_show(d)}; expected a mapping {{dist: ..., ...}}")
            continue
        dist = d.get("dist")
        if dist not in DISTRIBUTIONS:
            P.fail(here + ["dist"], f"{'missing' if dist is None else 'found ' + _show(dist)}; "
                                    f"expected one of {sorted(DISTRIBUTIONS)}")
            continue
        need = DISTRIBUTIONS[dist]
        allowed = set(("dist",) + need + (BOUND_KEYS if dist != "uniform" else ()))
        for extra in sorted(set(d) - allowed, key=str):
            P.fail(here + [extra], f"unknown key for dist {dist}; expected {sorted(allowed - {'dist'})}")
        vals = {}
        for n in need + (BOUND_KEYS if dist != "uniform" else ()):
            if d.get(n) is None:
                if n in need:
                    P.fail(here + [n], f"missing; expected a number (dist {dist} takes {', '.join(need)})")
                continue
            if not _is_number(d[n]):
                P.fail(here + [n], f"found {_show(d[n])}; expected a finite number")
                continue
            vals[n] = float(d[n])
        if any(n not in vals for n in need):
            continue
        bad = False
        if dist == "normal" and vals["sd"] < 0:
            P.fail(here + ["sd"], f"found {vals['sd']!r}; expected >= 0"); bad = True
        if dist == "lognormal":
            if vals["median"] <= 0:
                P.fail(here + ["median"], f"found {vals['median']!r}; expected a positive number"); bad = True
            if vals["sigma"] < 0:
                P.fail(here + ["sigma"], f"found {vals['sigma']!r}; expected >= 0"); bad = True
        lo, hi = vals.get("low"), vals.get("high")
        if lo is not None and hi is not None and not lo < hi:
            P.fail(here + ["high"], f"found {hi!r}; expected > low ({lo!r})"); bad = True
        if not bad:
            out[k] = {"dist": dist, **vals}
    return out


def _draw_one(rng, d):
    dist = d["dist"]
    lo, hi = d.get("low", -math.inf), d.get("high", math.inf)
    for _ in range(10000):
        if dist == "uniform":
            return float(rng.uniform(d["low"], d["high"]))
        x = float(rng.normal(d["mean"], d["sd"]) if dist == "normal"
                  else rng.lognormal(math.log(d["median"]), d["sigma"]))
        if lo <= x <= hi:
            return x
    raise SpecError([f"dist {dist} {d}: no draw inside [low, high] in 10000 tries; expected wider bounds"])


def draw_montecarlo(n: int, seed: int, specs: dict) -> list[dict]:
    """n dicts key -> value; draw i uses default_rng(SeedSequence(seed, spawn_key=(i,)))."""
    import numpy as np
    out = []
    for i in range(n):
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(i,)))
        out.append({k: _draw_one(rng, d) for k, d in specs.items()})
    return out


def _montecarlo(P, mc, parts) -> tuple[list, dict | None]:
    if not isinstance(mc, dict):
        P.fail(parts, f"found {_show(mc)}; expected a mapping {{n: N, seed: S, draws: {{...}}}}")
        return [], None
    for extra in sorted(set(mc) - set(MC_KEYS), key=str):
        P.fail(parts + [extra], f"unknown key; expected one of {list(MC_KEYS)}")
    n, seed = mc.get("n"), mc.get("seed", 0)
    if not _is_number(n) or n != int(n) or n < 1:
        P.fail(parts + ["n"], f"{'missing' if n is None else 'found ' + _show(n)}; expected a positive integer")
        n = None
    if not _is_number(seed) or seed != int(seed) or seed < 0:
        P.fail(parts + ["seed"], f"found {_show(seed)}; expected a non-negative integer")
        seed = None
    specs = _draw_specs(P, mc.get("draws"), parts + ["draws"])
    if n is None or seed is None or not specs or P.items:
        return [], None
    n, seed = int(n), int(seed)
    width = max(3, len(str(n - 1)))
    variants = []
    for i, values in enumerate(draw_montecarlo(n, seed, specs)):
        variants.append(Variant(f"mc_{i:0{width}d}", sets=[f"{k}={v!r}" for k, v in values.items()],
                                values=values))
    return variants, {"n": n, "seed": seed, "draws": specs}


def load_sweep(path, check_variants: bool = True) -> Sweep:
    """Read and validate a sweep file (SpecError lists every problem as FILE:LINE: FIELD: ...).

    check_variants: also build every finger variant's scene (catches unknown keys and bad
    values of the edits before any cluster starts; ~30 ms a variant)."""
    from .spec import read_yaml
    path = Path(path)
    data, lines = read_yaml(path)
    P = _Problems(path, lines)
    sdir = path.resolve().parent
    for k in sorted(set(data) - set(TOP_KEYS), key=str):
        P.fail([k], f"unknown key; expected one of {list(TOP_KEYS)}")
    base = data.get("base")
    finger = False
    bpath = None
    if not isinstance(base, str) or not base.strip():
        P.fail(["base"], f"{'missing' if base is None else 'found ' + _show(base)}; expected the path of a "
                         "finger parameter file or scene (relative to the sweep file)")
    else:
        bpath = (sdir / base).resolve()
        if not bpath.is_file():
            P.fail(["base"], f"found {base!r}: no such file ({bpath}); expected a YAML file relative to the "
                             "sweep file")
            bpath = None
        else:
            from .finger.builder import is_finger_params
            try:
                finger = is_finger_params(read_yaml(bpath)[0])
            except SpecError as e:
                P.fail(["base"], f"{base!r} is not readable YAML ({'; '.join(e.problems)})")
                bpath = None
    protocol = data.get("protocol")
    if protocol is not None:
        from .protocols import _registry
        names = sorted(_registry())
        if not isinstance(protocol, str) or protocol not in names:
            P.fail(["protocol"], f"found {_show(protocol)}; expected one of {names}")
            protocol = None
    common_sets = _sets(P, data, "set", [])
    common_overlays = _overlays(P, data, "overlay", [], sdir)
    t_end = _t_end(P, data, [])
    forms = [k for k in ("variants", "grid", "montecarlo") if data.get(k) is not None]
    if len(forms) != 1:
        P.fail([forms[1]] if len(forms) > 1 else [],
               f"{'found ' + ' and '.join(forms) if forms else 'no variants'}; expected exactly one of "
               "variants (a list), grid or montecarlo")
    kind = forms[0] if forms else None
    variants, mc = [], None
    if kind == "variants":
        vs = data["variants"]
        if not isinstance(vs, dict) or not vs:
            P.fail(["variants"], f"found {_show(vs)}; expected a mapping NAME: {{set: [...], overlay: [...], "
                                 "t_end: T}}")
        else:
            for name, d in vs.items():
                here = ["variants", name]
                if d is None:
                    d = {}
                if not isinstance(d, dict):
                    P.fail(here, f"found {_show(d)}; expected a mapping {{set: [...], overlay: [...], t_end: T}}")
                    continue
                for extra in sorted(set(d) - set(VARIANT_KEYS), key=str):
                    P.fail(here + [extra], f"unknown key; expected one of {list(VARIANT_KEYS)}")
                variants.append(Variant(str(name), sets=_sets(P, d, "set", here),
                                        overlays=_overlays(P, d, "overlay", here, sdir),
                                        t_end=_t_end(P, d, here)))
    elif kind == "grid":
        variants = _grid(P, data["grid"], ["grid"])
    elif kind == "montecarlo":
        variants, mc = _montecarlo(P, data["montecarlo"], ["montecarlo"])
    seen = set()
    for v in variants:
        if not NAME_RE.match(v.name) or v.name in (STOP_FILE,):
            P.fail([kind, v.name] if kind == "variants" else [kind],
                   f"variant name {v.name!r}; expected a folder name of letters, digits, '.', '_', '-'")
        elif v.name in seen:
            P.fail([kind], f"variant name {v.name!r} twice; expected unique names")
        seen.add(v.name)
        v.sets = common_sets + v.sets
        v.overlays = [str(p) for p in common_overlays] + v.overlays
        if v.t_end is None:
            v.t_end = t_end
    if bpath is not None and not finger:
        # a generic scene: `finger-sim run SCENE` takes no edits and no protocol
        if protocol is not None:
            P.fail(["protocol"], f"found {protocol!r} with the scene {base!r}; expected no protocol (protocols "
                                 "run finger parameter files)")
        if kind in ("grid", "montecarlo"):
            P.fail([kind], f"the base {base!r} is a scene, not a finger parameter file; expected explicit "
                           "variants that differ in t_end only")
        for key in ("set", "overlay"):
            if data.get(key):
                P.fail([key], f"found edits of the scene {base!r}; expected none (--set/--overlay edit finger "
                              "parameter files)")
        if kind == "variants":
            for name, d in (data["variants"] or {}).items():
                for key in ("set", "overlay"):
                    if isinstance(d, dict) and d.get(key):
                        P.fail(["variants", name, key], f"found edits of the scene {base!r}; expected only t_end "
                                                        "(--set/--overlay edit finger parameter files)")
    elif bpath is not None and protocol is None:
        protocol = "flexion"
    P.raise_if_any()
    sweep = Sweep(path, bpath, protocol, finger, variants, kind, mc)
    if check_variants and finger:
        check_edits(sweep)
    return sweep


def check_edits(sweep: Sweep):
    """Build every variant's finger scene: an unknown key or a bad value names the variant."""
    from .finger.builder import build_scene, load_params
    from .spec import validate_scene
    problems = []
    for v in sweep.variants:
        try:
            params = load_params(sweep.base, v.overlays, v.sets)
            scene = build_scene(params, str(sweep.base), sweep.base.parent)
            validate_scene(scene, str(sweep.base), base_dir=sweep.base.parent, check_meshes=False)
        except SpecError as e:
            problems += [f"{sweep.path}: variant {v.name} ({' '.join(v.sets) or 'no --set'}): {p}"
                         for p in e.problems[:5]]
        if len(problems) > 40:
            break
    if problems:
        raise SpecError(problems)


# ----------------------------------------------------------------------------- variant folders

def _read_json(path):
    try:
        with open(path) as fh:
            d = json.load(fh)
        return d if isinstance(d, dict) else None
    except (OSError, ValueError):
        return None


def variant_state(folder: Path, argv: list) -> str:
    """finished | in-progress (marker left: running or killed) | changed (other edits) |
    incomplete (run.json missing or not finished) | new (no folder)."""
    folder = Path(folder)
    if not folder.exists():
        return "new"
    if (folder / MARKER).exists():
        return "in-progress"
    rec = _read_json(folder / VARIANT_JSON)
    if rec is not None and rec.get("argv") != argv:
        return "changed"
    run = _read_json(folder / "run.json")
    if run is None:
        # protocols with several runs (estimate-ligaments) write run.json per iteration only:
        # then the exit code the sweep recorded in variant.json decides
        return "finished" if rec is not None and rec.get("exit_code") == 0 else "incomplete"
    return "finished" if run.get("status") == "finished" else "incomplete"


def run_variant(task: dict) -> dict:
    """Run one variant (on a Dask worker): `finger-sim` in a subprocess, its output in
    log.txt, in_progress.json while it runs. Returns the variant's record."""
    folder = Path(task["folder"])
    stop = Path(task["stop_file"])
    if stop.exists():           # the sweep was interrupted before this variant started
        return {"name": task["name"], "exit_code": None, "wall_time_s": 0.0, "run_status": None,
                "error": "not started: the sweep was interrupted", "not_started": True}
    folder.mkdir(parents=True, exist_ok=True)
    argv = list(task["argv"]) + ["--out", str(folder)]
    host = socket.gethostname()
    worker = None
    try:
        from distributed import get_worker
        worker = get_worker().address
    except Exception:           # not on a worker (called directly)
        pass
    started = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    write_json_atomic(folder / MARKER, {"variant": task["name"], "host": host, "pid": os.getpid(),
                                        "worker": worker, "started": started})
    for stale in ("run.json", "summary.json"):      # results of an earlier attempt
        try:
            (folder / stale).unlink()
        except FileNotFoundError:
            pass
    vrec = {"variant": task["name"], "argv": task["argv"], "edits": task["edits"], "sweep": task["sweep"],
            "started": started, "exit_code": None}
    write_json_atomic(folder / VARIANT_JSON, vrec)
    cmd = [sys.executable, "-m", "finger_sim.sweep", "--child", str(os.getpid()), *argv]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    t0 = time.perf_counter()
    code, error = None, None
    with open(folder / "log.txt", "w") as log:
        log.write(f"# finger-sim {' '.join(argv)}\n# host {host}, worker {worker}, started {started}\n")
        log.flush()
        try:
            proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                                    env=env, cwd=str(folder))
        except OSError as e:
            proc, error = None, f"cannot start {sys.executable}: {e}"
        if proc is not None:
            stopping, last = None, 0.0
            while True:
                try:
                    code = proc.wait(timeout=0.5)
                    break
                except subprocess.TimeoutExpired:
                    pass
                now = time.perf_counter()
                if stopping is None and stop.exists():      # the sweep was interrupted
                    stopping = now
                if stopping is not None:
                    if now - stopping > 30:
                        proc.kill()
                    elif now - last > 3:
                        # partial results, run.json "interrupted"; sent again because a SIGTERM
                        # that lands in a library's `except BaseException` (trimesh's optional
                        # imports) during start-up is swallowed
                        proc.send_signal(signal.SIGTERM)
                        last = now
    wall = time.perf_counter() - t0
    run = _read_json(folder / "run.json") or {}
    write_json_atomic(folder / VARIANT_JSON, {**vrec, "exit_code": code, "wall_time_s": wall})
    try:
        (folder / MARKER).unlink()
    except FileNotFoundError:
        pass
    return {"name": task["name"], "exit_code": code, "wall_time_s": wall, "run_status": run.get("status"),
            "sim_wall_time_s": run.get("wall_time_s"), "host": host, "worker": worker, "started": started,
            "error": error or run.get("error")}


def _status_of(rec: dict) -> str:
    code, rs = rec.get("exit_code"), rec.get("run_status")
    if code == 0 and rs in ("finished", None):
        return "finished"
    if rs in ("diverged", "interrupted", "failed"):
        return rs
    if code == EXIT_INVALID:
        return "invalid"
    if code in (130, 143, 129, -signal.SIGTERM, -signal.SIGKILL):
        return "interrupted"
    return "failed"


# ----------------------------------------------------------------------------- sweep.json / csv

def _flat_numbers(d: dict) -> dict:
    out = {}
    for k, v in (d or {}).items():
        if isinstance(v, bool):
            out[k] = int(v)
        elif isinstance(v, (int, float)) or v is None:
            out[k] = v
    return out


def write_summary_csv(out: Path, sweep: Sweep, records: dict):
    """OUT/sweep_summary.csv: variant, status, exit code, wall time, the edited values and the
    numbers of each variant's summary.json (atomically replaced)."""
    rows, cols = [], ["variant", "status", "exit_code", "wall_time_s"]
    for v in sweep.variants:
        rec = records[v.name]
        row = {"variant": v.name, "status": rec.get("status"), "exit_code": rec.get("exit_code"),
               "wall_time_s": rec.get("wall_time_s")}
        from .finger.overlay import parse_set
        for s in v.sets:
            key, val = parse_set(s)
            if not isinstance(val, (dict, list)):
                row[".".join(key)] = val
        summary = _read_json(Path(rec["folder"]) / "summary.json") if rec.get("status") in (
            "finished", "skipped") else None
        row.update(_flat_numbers(summary))
        for k in row:
            if k not in cols:
                cols.append(k)
        rows.append(row)
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(cols)
    for r in rows:
        w.writerow(["" if r.get(c) is None else (repr(r[c]) if isinstance(r[c], float) else r[c]) for c in cols])
    path = out / "sweep_summary.csv"
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(buf.getvalue())
    os.replace(tmp, path)


class _Book:
    """sweep.json: written atomically by the sweep process only."""

    def __init__(self, out: Path, sweep: Sweep, scheduler: str):
        self.out, self.sweep = out, sweep
        self.t0 = time.perf_counter()
        self.doc = {"sweep": str(sweep.path.resolve()), "base": str(sweep.base), "protocol": sweep.protocol,
                    "kind": sweep.kind, "out": str(out), "scheduler": scheduler,
                    "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "status": "running"}
        if sweep.montecarlo:
            self.doc["montecarlo"] = sweep.montecarlo
        self.records: dict = {}

    def save(self, status=None):
        if status:
            self.doc["status"] = status
        self.doc["updated"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
        self.doc["wall_time_s"] = time.perf_counter() - self.t0
        counts: dict = {}
        for r in self.records.values():
            counts[r["status"]] = counts.get(r["status"], 0) + 1
        self.doc["counts"] = counts
        self.doc["variants"] = self.records
        write_json_atomic(self.out / "sweep.json", self.doc)
        write_summary_csv(self.out, self.sweep, self.records)


# ----------------------------------------------------------------------------- running

def _connect(scheduler, workers):
    """(client, cluster or None, description)."""
    import logging
    from distributed import Client, LocalCluster
    if scheduler:
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError, ValueError) as e:
            raise SpecError([f"--scheduler {scheduler}: cannot connect ({type(e).__name__}: {e}); "
                             "expected a running dask scheduler, e.g. tcp://host:8786"])
        n = len(client.nthreads())
        return client, None, f"{scheduler} ({n} workers at start)"
    n = workers or os.cpu_count() or 1
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                           silence_logs=logging.ERROR)
    return Client(cluster), cluster, f"local cluster ({n} workers x 1 thread)"


def run_sweep(sweep_path, out, scheduler=None, workers=None, dry_run=False, quiet=False) -> int:
    sweep = load_sweep(sweep_path)
    out = Path(out).resolve()
    tasks, states = [], {}
    for v in sweep.variants:
        states[v.name] = variant_state(out / v.name, sweep.argv(v))
    if dry_run:
        print(f"{sweep.path}: {len(sweep.variants)} variants ({sweep.kind}), base {sweep.base}"
              + (f", protocol {sweep.protocol}" if sweep.protocol else "") + f" -> {out}")
        w = max(len(v.name) for v in sweep.variants)
        for v in sweep.variants:
            st = "finished (skip)" if states[v.name] == "finished" else states[v.name]
            edits = " ".join(([f"--t-end {v.t_end:g}"] if v.t_end is not None else [])
                             + [f"--overlay {f}" for f in v.overlays] + [f"--set {s}" for s in v.sets])
            print(f"  {v.name:<{w}}  {st:<15}  {edits or '(no edits)'}")
        return EXIT_OK
    if workers is not None and scheduler:
        raise SpecError(["--workers: sizes the local cluster; expected no --workers with --scheduler "
                         "(the scheduler's own workers run the variants)"])
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise SpecError([f"--out {out}: cannot create the folder ({e.strerror or e})"])
    old = (_read_json(out / "sweep.json") or {}).get("variants") or {}
    book = _Book(out, sweep, scheduler or "local")
    for v in sweep.variants:
        folder = out / v.name
        rec = {"status": "pending", "exit_code": None, "wall_time_s": None, "folder": str(folder),
               "edits": v.edits(), "argv": sweep.argv(v) + ["--out", str(folder)], "state_before": states[v.name]}
        if states[v.name] == "finished":
            prev = old.get(v.name) or {}
            run = _read_json(folder / "run.json") or {}
            rec.update({"status": "skipped", "exit_code": prev.get("exit_code", 0),
                        "wall_time_s": prev.get("wall_time_s", run.get("wall_time_s")),
                        "run_status": "finished"})
        else:
            tasks.append({"name": v.name, "folder": str(folder), "argv": sweep.argv(v), "edits": v.edits(),
                          "sweep": str(sweep.path.resolve()), "stop_file": str(out / STOP_FILE)})
        book.records[v.name] = rec
    try:
        (out / STOP_FILE).unlink()
    except FileNotFoundError:
        pass
    say = (lambda *a: None) if quiet else (lambda msg: print(msg, flush=True))
    skipped = len(sweep.variants) - len(tasks)
    if not tasks:
        book.save("finished")
        say(f"sweep: all {len(sweep.variants)} variants already finished in {out} (nothing to run)")
        return EXIT_OK
    client, cluster, desc = _connect(scheduler, workers)
    book.doc["scheduler"] = desc
    book.save()
    say(f"sweep: {len(tasks)} to run, {skipped} finished already; {desc} -> {out}")
    code = EXIT_OK
    done = 0
    try:
        from distributed import as_completed
        token = f"{os.getpid()}-{time.time_ns()}"
        futures = {client.submit(run_variant, t, key=f"finger-sim-sweep-{t['name']}-{token}", pure=False): t
                   for t in tasks}
        for t in tasks:
            book.records[t["name"]]["status"] = "queued"
        book.save()
        for fut in as_completed(futures):
            done += 1
            _record(book, futures[fut], fut)
            r = book.records[futures[fut]["name"]]
            say(f"[{done + skipped}/{len(sweep.variants)}] {futures[fut]['name']}: {r['status']} (exit "
                f"{r['exit_code']}, {r['wall_time_s'] or 0:.1f} s) -> {r['folder']}")
            book.save()
    except KeyboardInterrupt as exc:          # Ctrl-C, or SIGTERM / SIGHUP (runner.Terminated)
        code = getattr(exc, "exit_code", EXIT_INTERRUPTED)
        print("finger-sim sweep: interrupted; stopping the running variants (partial results kept)",
              file=sys.stderr)
        (out / STOP_FILE).write_text("stop\n")
        try:
            # the running variants stop within a second or two (the tasks poll the stop file);
            # give up after 40 s, or at once when no worker is left (Ctrl-C in a terminal
            # reaches the local cluster's workers too)
            deadline = time.monotonic() + 40
            while not all(f.done() for f in futures) and time.monotonic() < deadline:
                if not client.nthreads():
                    break
                time.sleep(0.5)
            for f in futures:
                if f.done():
                    _record(book, futures[f], f)
            if all(f.done() for f in futures):
                (out / STOP_FILE).unlink()
        except BaseException:
            pass
        for rec in book.records.values():
            if rec["status"] in ("queued", "pending", "running"):
                rec["status"] = "interrupted"
        book.save("interrupted")
    finally:
        try:
            client.close()
            if cluster is not None:
                cluster.close()
        except BaseException:
            pass
    if code == EXIT_OK:
        bad = [n for n, r in book.records.items() if r["status"] not in ("finished", "skipped")]
        book.save("finished" if not bad else "incomplete")
        if bad:
            which = ", ".join(f"{n} ({book.records[n]['status']})" for n in bad)
            print(f"finger-sim sweep: {len(bad)} of {len(sweep.variants)} variants did not finish: {which}; "
                  f"see {out / 'sweep.json'} and each folder's log.txt", file=sys.stderr)
            code = EXIT_INCOMPLETE
        say(f"sweep: done in {book.doc['wall_time_s']:.1f} s -> {out / 'sweep.json'}, "
            f"{out / 'sweep_summary.csv'}")
    return code


def _record(book, task, fut):
    rec = book.records[task["name"]]
    if rec["status"] not in ("queued", "pending", "running"):
        return
    try:
        res = fut.result()
    except Exception as e:          # the task itself failed (not the simulation): e.g. a lost worker
        rec.update({"status": "failed", "error": f"{type(e).__name__}: {e}"})
        return
    rec.update({k: res[k] for k in ("exit_code", "wall_time_s", "run_status", "sim_wall_time_s", "host",
                                     "worker", "started") if k in res})
    if res.get("error"):
        rec["error"] = res["error"]
    rec["status"] = "interrupted" if res.get("not_started") else _status_of(res)


# ----------------------------------------------------------------------------- command line

def add_subcommands(sub) -> None:
    """Register `sweep` on an argparse subparsers object."""
    p = sub.add_parser("sweep", help="run the variants of a sweep file on Dask, one folder each",
                       description="Run the variants of a sweep file (explicit list, grid or Monte-Carlo "
                                   "draws) on a Dask cluster; each variant's results land in OUT/NAME as it "
                                   "finishes and a re-run skips the finished ones.",
                       epilog=SWEEP_EXAMPLE, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("sweep", help="sweep YAML file")
    p.add_argument("--out", required=True, help="output folder: OUT/NAME per variant, OUT/sweep.json")
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="address of a running dask scheduler (default: a local cluster)")
    p.add_argument("--workers", type=positive_int, default=None, metavar="N",
                   help="local cluster worker processes (default: all cores)")
    p.add_argument("--dry-run", action="store_true", help="list the variants and their edits; run nothing")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=_sweep)


def _sweep(args) -> int:
    return run_sweep(args.sweep, args.out, scheduler=args.scheduler, workers=args.workers,
                     dry_run=args.dry_run, quiet=args.quiet)


def main(argv=None) -> int:
    """`python -m finger_sim.sweep sweep ...`: the finger-sim command line (its signal
    handling, error report and exit codes)."""
    from .cli import main as cli_main
    return cli_main(argv)


def _child_main(argv) -> int:
    """`python -m finger_sim.sweep --child PPID ARGS...`: finger-sim ARGS, ended like SIGTERM
    (partial results, run.json "interrupted") if the worker PPID goes away."""
    ppid = int(argv[0])

    def watch():
        while True:
            time.sleep(1.0)
            if os.getppid() != ppid:
                os.kill(os.getpid(), signal.SIGTERM)
                return
    threading.Thread(target=watch, daemon=True, name="worker-watchdog").start()
    from finger_sim.cli import main as cli_main
    return cli_main(argv[1:])


if __name__ == "__main__":
    if len(sys.argv) > 2 and sys.argv[1] == "--child":
        sys.exit(_child_main(sys.argv[2:]))
    sys.exit(main())
