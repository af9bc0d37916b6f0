"""finger-sim command line: run, validate, make-geometry, show-geometry.

Exit codes: 0 success, 2 invalid input (every problem listed, no traceback), 3 the
simulation diverged (partial results and run.json kept), 130 interrupted by Ctrl-C,
143 terminated by SIGTERM (129 SIGHUP); partial results kept, run.json status "interrupted".
"""
from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import time
import warnings
from contextlib import contextmanager
from pathlib import Path

from . import __version__

log = logging.getLogger("finger_sim")

EXIT_OK, EXIT_FAILED, EXIT_INVALID, EXIT_DIVERGED, EXIT_INTERRUPTED, EXIT_TERMINATED = 0, 1, 2, 3, 130, 143

EXAMPLES = """examples:
  finger-sim run examples/socket.yaml --out out/socket
  finger-sim validate examples/socket.yaml
  finger-sim make-geometry --out meshes
  finger-sim show-geometry --meshes meshes --out geometry_views

exit codes: 0 ok, 2 invalid input, 3 simulation diverged, 130/143 interrupted
"""
RUN_EXAMPLE = """example:
  finger-sim run examples/socket.yaml --out out/socket
  finger-sim run examples/socket.yaml --out out/short --t-end 0.1 --quiet

writes OUT/timeseries.csv (one row per output sample, flushed as it is made) and
OUT/run.json (status running -> finished | diverged | interrupted | failed).
exit codes: 0 finished, 2 invalid input, 3 diverged, 130 Ctrl-C, 143 SIGTERM
"""
VALIDATE_EXAMPLE = """example:
  finger-sim validate examples/socket.yaml

lists every problem as FILE:LINE: FIELD: found ...; expected ... and exits with 2
"""
GEOMETRY_EXAMPLES = {
    "make-geometry": "example:\n  finger-sim make-geometry --out meshes --resolution 24\n",
    "show-geometry": "example:\n  finger-sim show-geometry --meshes meshes --out geometry_views\n",
}

GEOMETRY_HELP = {"make-geometry": "generate the parametric bone meshes, landmarks and assembly",
                 "show-geometry": "PNG views of a mesh folder with labelled landmarks"}


class Terminated(KeyboardInterrupt):
    """SIGTERM (or SIGHUP), turned into an exception so partial results are written like
    for Ctrl-C. Exit code 128 + the signal number."""

    def __init__(self, signum: int = signal.SIGTERM):
        self.signum = int(signum)
        super().__init__(signal.Signals(self.signum).name)

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


def _on_sigterm(signum, frame):
    raise Terminated(signum)


@contextmanager
def _signals_blocked():
    """Hold SIGINT/SIGTERM while results are written (they are delivered afterwards)."""
    sigs = {signal.SIGINT, signal.SIGTERM} | ({signal.SIGHUP} if hasattr(signal, "SIGHUP") else set())
    mask = getattr(signal, "pthread_sigmask", None)
    old = mask(signal.SIG_BLOCK, sigs) if mask else None
    try:
        yield
    finally:
        if mask:
            mask(signal.SIG_SETMASK, old)


def _progress_bar(quiet: bool, t_end: float):
    """(update(t, t_end), close()) for a tqdm bar on stderr; no bar with --quiet or
    when stderr is not a terminal (a file, a pipe, CI)."""
    if quiet or not sys.stderr.isatty():
        return None, lambda: None
    from tqdm import tqdm
    try:
        cols, rows = os.get_terminal_size(sys.stderr.fileno())
    except (OSError, ValueError, AttributeError):
        cols, rows = 0, 0
    # a terminal that reports a 0 x 0 size (fresh pty, some CI runners) would hide the bar
    bar = tqdm(total=t_end, unit="s(sim)", file=sys.stderr, leave=False,
               ncols=None if cols > 0 else 80, nrows=None if rows > 0 else 24,
               bar_format="{l_bar}{bar}| {n:.3f}/{total:.3f} s [{elapsed}<{remaining}]")

    def update(t, _t_end):
        bar.n = min(t, t_end)
        bar.refresh()
    return update, bar.close


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"found {text!r}; expected a number of seconds")
    if not v > 0 or v == float("inf"):
        raise argparse.ArgumentTypeError(f"found {text!r}; expected a positive number of seconds")
    return v


def _mesh_files(spec) -> list:
    return [b["mesh"]["file"] for b in spec["bodies"].values() if "file" in b["mesh"]]


def _logged(progress, rec):
    def update(t, t_end):
        log.debug("t = %.6g s, %d samples", t, rec.rows)
        if progress is not None:
            progress(t, t_end)
    return update


def make_simulation(model):
    """Simulation for the scene's integrator.solver: dynamic (default) or static."""
    if model.integrator.get("solver") == "static":
        from .quasistatic import QuasiStaticSimulation
        return QuasiStaticSimulation(model)
    from .simulate import Simulation
    return Simulation(model)


def cmd_run(args) -> int:
    from .compile import compile_scene
    from .io import Recorder, file_digest, versions, write_json_atomic
    from .simulate import Simulation, SimulationDiverged
    from .spec import SpecError, load_scene
    spec = load_scene(args.scene)            # validates: SpecError -> exit 2
    log.info("scene %s: %d bodies, %d joints, %d contacts, %d elements, %d loads", args.scene,
             len(spec["bodies"]), len(spec["joints"]), len(spec["contacts"]), len(spec["elements"]),
             len(spec["loads"]))
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:   # mesh notices were logged by the validator
        warnings.simplefilter("always")
        model = compile_scene(spec, meta={"source": str(args.scene)})
    for w in caught:
        log.debug("compile: %s", w.message)
    log.info("compiled in %.2f s", time.perf_counter() - t0)
    t_end = args.t_end or model.integrator["t_end"]
    inputs = [str(args.scene)] + _mesh_files(spec)
    info = {"scene": str(args.scene), "inputs": inputs, "inputs_sha256": file_digest(inputs),
            "versions": versions(), "t_end_s": t_end, "status": "running",
            "started": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        write_json_atomic(out / "run.json", info)      # a killed run still says what it was
        rec = Recorder(model, out / "timeseries.csv")
    except OSError as e:
        raise SpecError([f"--out {out}: cannot write results there ({e.strerror or e})"])
    log.info("writing %s and %s", rec.path, out / "run.json")
    progress, close = None, (lambda: None)
    wall = time.perf_counter()
    code = EXIT_OK
    sim = None
    try:
        progress, close = _progress_bar(args.quiet, t_end)
        if log.isEnabledFor(logging.DEBUG):
            progress = _logged(progress, rec)
        sim = make_simulation(model)
        sim.run(t_end, rec, progress=progress)
        if sim.t < t_end - 1e-12 * max(1.0, t_end):
            # Simulation.run makes round(t_end / output_dt) samples, so it can stop up to
            # half an output interval short of t_end: finish the last piece here
            sim.advance_to(t_end)
            rec.sample(sim)
            if progress is not None:
                progress(sim.t, t_end)
        info["status"] = "finished"
    except SimulationDiverged as exc:
        info["status"] = "diverged"
        info["error"] = str(exc)
        code = EXIT_DIVERGED
    except KeyboardInterrupt as exc:
        info["status"] = "interrupted"
        info["error"] = f"terminated ({exc.args[0]})" if isinstance(exc, Terminated) else "interrupted (SIGINT)"
        code = exc.exit_code if isinstance(exc, Terminated) else EXIT_INTERRUPTED
    except BaseException as exc:     # an engine bug: keep what we have, then show the traceback
        info["status"] = "failed"
        info["error"] = f"{type(exc).__name__}: {exc}"
        code = EXIT_FAILED
        raise
    finally:
        with _signals_blocked():
            close()
            rec.close()
            t_reached = sim.t if sim is not None else 0.0
            info.update({"wall_time_s": time.perf_counter() - wall, "t_reached_s": t_reached,
                         "steps": getattr(sim, "steps", 0), "rejected_steps": getattr(sim, "rejected", 0),
                         "forced_steps": getattr(sim, "forced", 0),
                         "force_evaluations": sim.integ.n_eval if sim is not None else 0,
                         "jacobians": sim.integ.n_jac if sim is not None else 0,
                         "samples": rec.rows, "warnings": list(getattr(sim, "warnings", []))})
            write_json_atomic(out / "run.json", info)
            if code == EXIT_DIVERGED:
                print(f"finger-sim: run stopped: {info['error']}; {rec.rows} samples kept in {rec.path}",
                      file=sys.stderr)
            elif info["status"] == "interrupted":
                print(f"finger-sim: {info['error']} at t = {t_reached:.6g} s; {rec.rows} samples kept "
                      f"in {rec.path}", file=sys.stderr)
            elif code == EXIT_FAILED:
                print(f"finger-sim: internal error at t = {t_reached:.6g} s ({info['error']}); "
                      f"partial results in {out}", file=sys.stderr)
    if not args.quiet:
        print(f"{info['status']}: t = {info['t_reached_s']:.4g} s, {info['steps']} steps, {rec.rows} samples, "
              f"{info['wall_time_s']:.2f} s wall -> {out}")
    return code


def cmd_validate(args) -> int:
    from .spec import SpecError, load_scene
    bad = []
    for f in args.files:
        try:
            spec = load_scene(f)
        except SpecError as exc:
            bad.append(exc)
            continue
        print(f"{f}: valid ({len(spec['bodies'])} bodies, {len(spec['joints'])} joints, "
              f"{len(spec['contacts'])} contacts, {len(spec['elements'])} elements, {len(spec['loads'])} loads)")
    if bad:
        raise SpecError([p for exc in bad for p in exc.problems])
    return EXIT_OK


def _add_verbose(p: argparse.ArgumentParser, top: bool):
    p.add_argument("-v", "--verbose", action="count", default=0 if top else argparse.SUPPRESS,
                   help="more log output (-vv debug, -vvv also libraries)")


def build_parser(geometry: bool = True) -> argparse.ArgumentParser:
    """The argument parser; geometry=False registers make-/show-geometry as cheap
    placeholders (for runs that do not use them)."""
    raw = argparse.RawDescriptionHelpFormatter
    p = argparse.ArgumentParser(prog="finger-sim", description="Free-body finger joint simulator.",
                                epilog=EXAMPLES, formatter_class=raw)
    p.add_argument("--version", action="version", version=f"finger-sim {__version__}")
    _add_verbose(p, top=True)
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    r = sub.add_parser("run", help="simulate a scene and write timeseries.csv + run.json",
                       description="Validate a scene, simulate it and write the results.",
                       epilog=RUN_EXAMPLE, formatter_class=raw)
    r.add_argument("scene", help="scene YAML file")
    r.add_argument("--out", required=True, help="output folder (created if needed)")
    r.add_argument("--t-end", type=_positive_float, default=None, help="simulated time, s (default: from the YAML)")
    r.add_argument("-q", "--quiet", action="store_true", help="no progress bar or summary")
    _add_verbose(r, top=False)
    r.set_defaults(func=cmd_run)
    v = sub.add_parser("validate", help="check YAML scene files and list every problem",
                       description="Check scene files (keys, types, ranges, references, mesh files) "
                                   "and list every problem at once.",
                       epilog=VALIDATE_EXAMPLE, formatter_class=raw)
    v.add_argument("files", nargs="+", metavar="FILE", help="scene YAML file(s)")
    _add_verbose(v, top=False)
    v.set_defaults(func=cmd_validate)
    if not geometry:
        # placeholders for the command list (importing the geometry tools takes ~0.5 s)
        for name, helptext in GEOMETRY_HELP.items():
            sub.add_parser(name, help=helptext)
        return p
    from .geometry.commands import add_subcommands
    add_subcommands(sub)
    for name, example in GEOMETRY_EXAMPLES.items():
        g = sub.choices.get(name)
        if g is not None:
            g.epilog = example
            g.formatter_class = raw
            _add_verbose(g, top=False)
    return p


def main(argv=None) -> int:
    from .spec import SpecError
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(geometry=any(a in GEOMETRY_EXAMPLES for a in argv))
    args = parser.parse_args(argv)
    verbose = getattr(args, "verbose", 0)
    level = [logging.WARNING, logging.INFO, logging.DEBUG][min(verbose, 2)]
    # -v / -vv: finger_sim's own messages; -vvv: the libraries' too
    logging.basicConfig(level=logging.DEBUG if verbose >= 3 else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr)
    logging.getLogger("finger_sim").setLevel(level)
    logging.captureWarnings(True)
    # SIGTERM / SIGHUP end a run like Ctrl-C does (partial results and run.json kept);
    # SIGINT gets Python's KeyboardInterrupt even if the parent started us with it ignored
    old = {}
    for sig, handler in ((signal.SIGTERM, _on_sigterm), (getattr(signal, "SIGHUP", None), _on_sigterm),
                         (signal.SIGINT, signal.default_int_handler)):
        if sig is None:
            continue
        try:
            old[sig] = signal.signal(sig, handler)
        except (ValueError, OSError):   # not in the main thread: keep the defaults
            pass
    try:
        return int(args.func(args) or 0)
    except SpecError as exc:
        print(f"finger-sim: invalid input ({len(exc.problems)} problem(s)):", file=sys.stderr)
        for pr in exc.problems:
            print(f"  {pr}", file=sys.stderr)
        return EXIT_INVALID
    except KeyboardInterrupt as exc:
        print("finger-sim: terminated" if isinstance(exc, Terminated) else "finger-sim: interrupted",
              file=sys.stderr)
        return exc.exit_code if isinstance(exc, Terminated) else EXIT_INTERRUPTED
    finally:
        logging.captureWarnings(False)
        for sig, handler in old.items():
            signal.signal(sig, handler if handler is not None else signal.SIG_DFL)


if __name__ == "__main__":
    sys.exit(main())
