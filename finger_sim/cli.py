"""finger-sim command line: run, validate, make-geometry, show-geometry.

Exit codes: 0 success, 1 failed (an internal error, shown with its traceback, partial results
kept; or a check: estimate-ligaments' fixed-point check, a sweep's unfinished variants),
2 invalid input (every problem listed, no traceback), 3 the simulation diverged (partial
results and run.json kept), 130 interrupted by Ctrl-C, 143 terminated by SIGTERM (129
SIGHUP); partial results kept, run.json status "interrupted".
"""
from __future__ import annotations

import argparse
import logging
import signal
import sys
import time
import warnings
from pathlib import Path

from . import __version__

log = logging.getLogger("finger_sim")

from .argtypes import positive_seconds
from .runner import (EXIT_DIVERGED, EXIT_FAILED, EXIT_INTERRUPTED, EXIT_INVALID, EXIT_OK,  # noqa: F401
                     EXIT_TERMINATED, Terminated, on_signal)

EXAMPLES = """examples:
  finger-sim run examples/socket.yaml --out out/socket
  finger-sim validate examples/socket.yaml
  finger-sim make-geometry --out my_meshes
  finger-sim show-geometry --meshes meshes --out geometry_views

exit codes: 0 ok, 1 failed (internal error; estimates not a fixed point; sweep variants
  unfinished), 2 invalid input, 3 simulation diverged, 130/143 interrupted
"""
RUN_EXAMPLE = """example:
  finger-sim run examples/socket.yaml --out out/socket
  finger-sim run examples/socket.yaml --out out/short --t-end 0.01 --quiet

writes OUT/timeseries.csv (one row per output sample, flushed as it is made) and
OUT/run.json (status running -> finished | diverged | interrupted | failed); a finger
protocol also writes summary.json, params_used.yaml and its figures (PNG).
exit codes: 0 finished, 1 failed (internal error, or a protocol's check), 2 invalid input,
  3 diverged, 130 Ctrl-C, 143 SIGTERM
"""
VALIDATE_EXAMPLE = """example:
  finger-sim validate examples/socket.yaml

lists every problem as FILE:LINE: FIELD: found ...; expected ... and exits with 2
"""
GEOMETRY_EXAMPLES = {
    "make-geometry": "example:\n  finger-sim make-geometry --out my_meshes --resolution 24\n",
    "show-geometry": "example:\n  finger-sim show-geometry --meshes meshes --out geometry_views\n",
}

GEOMETRY_HELP = {"make-geometry": "generate the parametric bone meshes, landmarks and assembly",
                 "show-geometry": "PNG views of a mesh folder with labelled landmarks"}


def _mesh_files(spec) -> list:
    return [b["mesh"]["file"] for b in spec["bodies"].values() if "file" in b["mesh"]]


def cmd_run(args) -> int:
    from .spec import read_yaml
    data, _ = read_yaml(args.scene)
    from .finger.builder import is_finger_params
    if is_finger_params(data) or args.protocol:
        from .protocols import run_protocol
        return run_protocol(args)
    if args.overlay or args.set:
        from .spec import SpecError
        raise SpecError([f"{args.scene}: --overlay/--set edit finger parameter files (params/finger.yaml); "
                         "expected a finger file or no edits"])
    from .compile import compile_scene
    from .runner import run_to_dir
    from .spec import load_scene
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
    inputs = [str(args.scene)] + _mesh_files(spec)
    code, _, _ = run_to_dir(model, Path(args.out), args.t_end, {"scene": str(args.scene)}, inputs,
                            quiet=args.quiet)
    return code


def cmd_validate(args) -> int:
    from .finger.builder import is_finger_params, load_finger
    from .spec import SpecError, load_scene, read_yaml, validate_scene
    bad = []
    for f in args.files:
        try:
            data = read_yaml(f)[0]
            if isinstance(data, dict) and "base" in data and "bodies" not in data:
                # a sweep file: its base and every variant's edits are checked
                from .sweep import load_sweep
                sw = load_sweep(f)
                if not sw.finger:
                    load_scene(sw.base)     # a scene base: checked as a scene (finger ones are, per variant)
                print(f"{f}: valid sweep ({len(sw.variants)} variants of {sw.base})")
                continue
            # a finger parameter file (params/finger.yaml) is checked as the scene it builds
            spec = validate_scene(load_finger(f), str(f)) if is_finger_params(data) else load_scene(f)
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
    r.add_argument("--t-end", type=positive_seconds, default=None,
                   help="simulated time, s (default: the scene YAML's integrator.t_end; a finger "
                        "protocol's own, e.g. the flexion's drive ramp)")
    r.add_argument("-q", "--quiet", action="store_true", help="no progress bar or summary")
    r.add_argument("--protocol", default=None,
                   help="finger protocol: flexion (the default for a finger parameter file), rest, "
                        "estimate-ligaments, force-hold, pcl-dorsal-cut, orl-sweep; analyses of a flexion "
                        "(--from DIR, else one is simulated): acl-length, fha, moment-arms, coordination, "
                        "force-angle, palmar-plate, critical-angle-2d, joint-moments")
    r.add_argument("--overlay", action="append", default=[], metavar="FILE",
                   help="YAML overlay merged over the finger parameters (repeatable)")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="one parameter edit, e.g. ligaments.pip.pcl_dorsal.ulnar.enabled=false (repeatable)")
    r.add_argument("--from", dest="from_dir", default=None, metavar="DIR",
                   help="analyse the flexion run saved in DIR instead of simulating again")
    _add_verbose(r, top=False)
    r.set_defaults(func=cmd_run)
    v = sub.add_parser("validate", help="check scene, finger parameter or sweep YAML files; list every problem",
                       description="Check scene files (keys, types, ranges, references, mesh files), finger "
                                   "parameter files (and the scene they build) or sweep files (their base and "
                                   "every variant's edits) and list every problem at once.",
                       epilog=VALIDATE_EXAMPLE, formatter_class=raw)
    v.add_argument("files", nargs="+", metavar="FILE", help="scene, finger parameter or sweep YAML file(s)")
    _add_verbose(v, top=False)
    v.set_defaults(func=cmd_validate)
    from .viz.commands import add_subcommands as add_viz_subcommands
    add_viz_subcommands(sub)      # animate, report
    from .sweep import add_subcommands as add_sweep_subcommands
    add_sweep_subcommands(sub)    # sweep (dask is imported only when a sweep runs)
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
    for sig, handler in ((signal.SIGTERM, on_signal), (getattr(signal, "SIGHUP", None), on_signal),
                         (signal.SIGINT, on_signal)):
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
