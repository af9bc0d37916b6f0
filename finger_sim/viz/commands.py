"""Command-line entry points for post-processing run folders.

    animate DIR [--out FILE.gif] [--views lateral,dorsal,oblique] [--fps 10] [--every N]
                [--mp4 | --no-mp4] [--vtk] [--vtk-binary] [--vtk-dir D] [--no-gif]
    report DIR [DIR ...] [--out report.html]

`add_subcommands(sub)` registers both on the finger_sim CLI's subparsers object; the module
can also be run directly (python -m finger_sim.viz.commands animate out/socket).
Invalid input (no run.json, missing scene file, bad --views) raises spec.SpecError, which
the finger_sim CLI reports with exit code 2 (`main` here is that CLI).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ..argtypes import positive_float, positive_int

ANIMATE_EXAMPLE = """examples:
  finger-sim animate out/socket                       # out/socket/animation.gif (+ .mp4 with ffmpeg)
  finger-sim animate out/finger --views lateral --every 5 --fps 20 --out flex.gif
  finger-sim animate out/finger --vtk --no-gif        # out/finger/vtk/*.vtp + run.pvd for ParaView
"""
REPORT_EXAMPLE = """examples:
  finger-sim report out/socket --out report.html      # report.html + report.md
  finger-sim report out/run_a out/run_b --out compare/report.html
"""


def add_subcommands(sub) -> None:
    """Register animate and report on an argparse subparsers object."""
    raw = argparse.RawDescriptionHelpFormatter
    a = sub.add_parser("animate", help="GIF/MP4 animation (and VTK export) of a run folder",
                       description="Render the bones and element paths (coloured by force) of every "
                                   "sample of a run folder; optionally export VTK files for ParaView.",
                       epilog=ANIMATE_EXAMPLE, formatter_class=raw)
    a.add_argument("run_dir", metavar="DIR", help="run folder (timeseries.csv + run.json)")
    a.add_argument("--out", default=None, help="GIF file (default DIR/animation.gif); the MP4 gets the same stem")
    a.add_argument("--views", default="lateral,dorsal,oblique",
                   help="comma-separated views: lateral, dorsal, palmar, oblique or ELEV:AZIM "
                        "(default lateral,dorsal,oblique)")
    a.add_argument("--fps", type=positive_float, default=10.0, help="frames per second (default 10)")
    a.add_argument("--every", type=positive_int, default=1, help="use every N-th sample (default 1; the last "
                                                                  "sample is always included)")
    a.add_argument("--mp4", action=argparse.BooleanOptionalAction, default=None,
                   help="also write an MP4 (needs ffmpeg on PATH; default: when ffmpeg is found)")
    a.add_argument("--max-faces", type=int, default=4000, help="decimate meshes above this many triangles "
                                                               "for drawing (default 4000; 0 = never)")
    a.add_argument("--dpi", type=positive_int, default=80, help="frame resolution (default 80)")
    a.add_argument("--vtk", action="store_true", help="also write DIR/vtk/<body>_<k>.vtp, elements_<k>.vtp "
                                                     "and run.pvd (ParaView time series)")
    a.add_argument("--vtk-binary", action="store_true", help="VTK arrays as inline base64 instead of ASCII")
    a.add_argument("--vtk-dir", default=None, help="VTK output folder (default DIR/vtk); implies --vtk")
    a.add_argument("--no-gif", action="store_true", help="skip the animation (with --vtk: export only)")
    a.set_defaults(func=_animate)
    r = sub.add_parser("report", help="self-contained HTML (+ Markdown) report of run folders",
                       description="One HTML page (figures embedded) and a Markdown version with the run "
                                   "metadata, summary.json numbers, PNG figures and scene parameters "
                                   "of each run folder.",
                       epilog=REPORT_EXAMPLE, formatter_class=raw)
    r.add_argument("run_dirs", nargs="+", metavar="DIR", help="run folder(s)")
    r.add_argument("--out", default="report.html", help="HTML file (default report.html); the Markdown "
                                                        "version is written next to it (.md)")
    r.add_argument("--title", default=None, help="page title")
    r.set_defaults(func=_report)


def _invalid(msg: str):
    from ..spec import SpecError
    return SpecError([msg])


def _animate(args) -> int:
    from . import load_run_data, load_run_model
    run_dir = Path(args.run_dir)
    if not (run_dir / "run.json").is_file():
        raise _invalid(f"{run_dir}: no run.json; expected a folder written by 'finger-sim run'")
    from .animate import parse_views
    try:
        parse_views(args.views)
    except ValueError as e:
        raise _invalid(f"--views: {e}")
    t0 = time.perf_counter()
    model = load_run_model(run_dir)
    if load_run_data(run_dir, model).n == 0:
        raise _invalid(f"{run_dir / 'timeseries.csv'}: no complete samples")
    if args.vtk or args.vtk_dir or args.vtk_binary:
        from .vtk_export import export_vtk
        res = export_vtk(run_dir, args.vtk_dir, every=args.every, binary=args.vtk_binary, model=model)
        print(f"vtk: {len(res['files'])} files -> {res['pvd']}")
    if not args.no_gif:
        from .animate import render_animation
        try:
            paths = render_animation(run_dir, args.out, views=args.views, fps=args.fps, every=args.every,
                                     mp4=args.mp4, max_faces=args.max_faces, dpi=args.dpi, model=model)
        except RuntimeError as e:      # --mp4 without ffmpeg
            if "ffmpeg" not in str(e):
                raise
            raise _invalid(str(e))
        for p in paths:
            print(p)
    print(f"done in {time.perf_counter() - t0:.1f} s")
    return 0


def _report(args) -> int:
    from ..report import make_report
    missing = [d for d in args.run_dirs if not Path(d).is_dir()]
    if missing:
        raise _invalid("report: not a folder: " + ", ".join(missing))
    html_path, md_path = make_report(args.run_dirs, args.out, title=args.title)
    print(html_path)
    print(md_path)
    return 0


def main(argv=None) -> int:
    """`python -m finger_sim.viz.commands animate|report ...`: the finger-sim command line."""
    from ..cli import main as cli_main
    return cli_main(argv)


if __name__ == "__main__":
    sys.exit(main())
