"""finger-sim command line: run, validate, make-geometry, show-geometry."""
from __future__ import annotations

import argparse
import logging
import signal
import sys
import time
from pathlib import Path

from . import __version__

log = logging.getLogger("finger_sim")

EXAMPLES = """examples:
  finger-sim run examples/socket.yaml --out out/socket
  finger-sim validate examples/socket.yaml
  finger-sim make-geometry --out meshes
"""


def _progress_bar(quiet: bool, t_end: float):
    if quiet or not sys.stderr.isatty():
        return None, lambda: None
    from tqdm import tqdm
    bar = tqdm(total=t_end, unit="s(sim)", bar_format="{l_bar}{bar}| {n:.3f}/{total:.3f} s [{elapsed}<{remaining}]")

    def update(t, _t_end):
        bar.n = t
        bar.refresh()
    return update, bar.close


def cmd_run(args) -> int:
    from .compile import compile_scene
    from .io import Recorder, file_digest, versions, write_json_atomic
    from .simulate import Simulation, SimulationDiverged
    from .spec import load_scene
    spec = load_scene(args.scene)
    model = compile_scene(spec, meta={"source": str(args.scene)})
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t_end = args.t_end or model.integrator["t_end"]
    sim = Simulation(model)
    rec = Recorder(model, out / "timeseries.csv")
    info = {"scene": str(args.scene), "inputs_sha256": file_digest([args.scene]), "versions": versions(),
            "t_end_s": t_end, "status": "running"}
    progress, close = _progress_bar(args.quiet, t_end)
    wall = time.perf_counter()
    code = 0
    try:
        sim.run(t_end, rec, progress=progress)
        info["status"] = "finished"
    except SimulationDiverged as exc:
        info["status"] = "diverged"
        info["error"] = str(exc)
        print(f"finger-sim: run stopped: {exc}", file=sys.stderr)
        code = 3
    except KeyboardInterrupt:
        info["status"] = "interrupted"
        print(f"finger-sim: interrupted at t = {sim.t:.6g} s; partial results kept", file=sys.stderr)
        code = 130
    finally:
        close()
        rec.close()
        info.update({"wall_time_s": time.perf_counter() - wall, "t_reached_s": sim.t, "steps": sim.steps,
                     "rejected_steps": sim.rejected, "force_evaluations": sim.integ.n_eval,
                     "jacobians": sim.integ.n_jac, "samples": rec.rows, "warnings": sim.warnings})
        write_json_atomic(out / "run.json", info)
    if not args.quiet:
        print(f"{info['status']}: t = {sim.t:.4g} s, {sim.steps} steps, {rec.rows} samples, "
              f"{info['wall_time_s']:.2f} s wall -> {out}")
    return code


def cmd_validate(args) -> int:
    from .spec import load_scene
    load_scene(args.file)
    print(f"{args.file}: valid")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="finger-sim", description="Free-body finger joint simulator.",
                                epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action="version", version=f"finger-sim {__version__}")
    p.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv for debug)")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="simulate a scene and write timeseries.csv + run.json",
                       epilog="example: finger-sim run examples/socket.yaml --out out/socket",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    r.add_argument("scene", help="scene YAML file")
    r.add_argument("--out", required=True, help="output folder")
    r.add_argument("--t-end", type=float, default=None, help="simulated time, s (default: from the YAML)")
    r.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    r.set_defaults(func=cmd_run)
    v = sub.add_parser("validate", help="check a YAML file and list every problem",
                       epilog="example: finger-sim validate examples/socket.yaml")
    v.add_argument("file")
    v.set_defaults(func=cmd_validate)
    for name, helptext in (("make-geometry", "generate the bone meshes and landmarks"),
                           ("show-geometry", "PNG views of the meshes with landmarks")):
        g = sub.add_parser(name, help=helptext, add_help=False)
        g.add_argument("rest", nargs=argparse.REMAINDER)
        g.set_defaults(func=lambda a, _n=name: _geometry(_n, a.rest))
    return p


def _geometry(name, rest) -> int:
    from .geometry.commands import main as geometry_main
    return geometry_main([name] + list(rest)) or 0


def main(argv=None) -> int:
    from .spec import SpecError
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=[logging.WARNING, logging.INFO, logging.DEBUG][min(args.verbose, 2)],
                        format="%(levelname)s %(name)s: %(message)s")
    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
    try:
        return args.func(args)
    except SpecError as exc:
        print(f"finger-sim: invalid input ({len(exc.problems)} problem(s)):", file=sys.stderr)
        for pr in exc.problems:
            print(f"  {pr}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
