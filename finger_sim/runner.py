"""One simulation written to a folder: timeseries.csv (flushed per sample) and run.json.

Shared by `finger-sim run` on a scene and by every protocol. Divergence, Ctrl-C and
SIGTERM keep what was written (run.json status diverged | interrupted); an optional
`stop(sim)` ends the run early once its goal is reached (full flexion).
"""
from __future__ import annotations

import logging
import os
import signal
import sys
import time
from contextlib import contextmanager
from pathlib import Path

from .io import Recorder, file_digest, versions, write_json_atomic

log = logging.getLogger("finger_sim")

EXIT_OK, EXIT_FAILED, EXIT_INVALID, EXIT_DIVERGED, EXIT_INTERRUPTED, EXIT_TERMINATED = 0, 1, 2, 3, 130, 143


# defined here, not in cli.py: under `python -m finger_sim.cli` that module is __main__ and a
# second import of it would make a different Terminated class
class Terminated(KeyboardInterrupt):
    """SIGTERM (or SIGHUP), turned into an exception so partial results are written like
    for Ctrl-C. Exit code 128 + the signal number."""

    def __init__(self, signum: int = signal.SIGTERM):
        self.signum = int(signum)
        super().__init__(signal.Signals(self.signum).name)

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


_held = [0]        # depth of _signals_blocked sections
_pending: list = []  # signals that arrived inside one, raised when the outermost ends


def _raise_for(signum):
    if signum == signal.SIGINT:
        raise KeyboardInterrupt
    raise Terminated(signum)


def on_signal(signum, frame):
    """SIGINT -> KeyboardInterrupt, SIGTERM / SIGHUP -> Terminated; held while results are
    written. Blocking at the OS level is not enough: a signal caught just before the block
    runs its Python handler at the next bytecode, which may be between a CSV row and the
    row count."""
    if _held[0] > 0:
        _pending.append(signum)
        return
    _raise_for(signum)


@contextmanager
def _signals_blocked():
    """Hold SIGINT/SIGTERM while results are written (they are delivered afterwards)."""
    sigs = {signal.SIGINT, signal.SIGTERM} | ({signal.SIGHUP} if hasattr(signal, "SIGHUP") else set())
    mask = getattr(signal, "pthread_sigmask", None)
    old = mask(signal.SIG_BLOCK, sigs) if mask else None
    _held[0] += 1
    try:
        yield
    finally:
        if mask:
            mask(signal.SIG_SETMASK, old)   # a blocked signal's handler runs here: deferred
        _held[0] -= 1
        if _held[0] == 0 and _pending:
            signum = _pending[0]
            _pending.clear()
            _raise_for(signum)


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


class _SignalSafe:
    """A recorder whose row and row count are written together (signals held meanwhile)."""

    def __init__(self, rec):
        self.rec = rec

    def sample(self, sim):
        with _signals_blocked():
            self.rec.sample(sim)


def run_to_dir(model, out: Path, t_end, info: dict, inputs, quiet=True, extra=None, stop=None,
               csv_name="timeseries.csv", json_name="run.json"):
    """Simulate `model` to t_end (s; None = the YAML's) into `out`. Returns (exit code, info, sim)."""
    from .simulate import SimulationDiverged
    from .spec import SpecError
    t_end = t_end or model.integrator["t_end"]
    info = dict(info)
    info.update({"inputs": [str(p) for p in inputs], "inputs_sha256": file_digest(inputs),
                 "versions": versions(), "t_end_s": t_end, "status": "running",
                 "started": time.strftime("%Y-%m-%dT%H:%M:%S%z")})
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        write_json_atomic(out / json_name, info)      # a killed run still says what it was
        rec = Recorder(model, out / csv_name, extra=extra)
    except OSError as e:
        raise SpecError([f"--out {out}: cannot write results there ({e.strerror or e})"])
    log.info("writing %s and %s", rec.path, out / json_name)
    progress, close = None, (lambda: None)
    wall = time.perf_counter()
    code = EXIT_OK
    sim = None
    try:
        progress, close = _progress_bar(quiet, t_end)
        if log.isEnabledFor(logging.DEBUG):
            progress = _logged(progress, rec)
        sim = make_simulation(model)
        sim.run(t_end, _SignalSafe(rec), progress=progress, stop=stop)
        if sim.stopped:
            info["stopped"] = sim.stopped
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
            integ = getattr(sim, "integ", None)
            info.update({"wall_time_s": time.perf_counter() - wall, "t_reached_s": t_reached,
                         "steps": getattr(sim, "steps", 0), "rejected_steps": getattr(sim, "rejected", 0),
                         "forced_steps": getattr(sim, "forced", 0),
                         "force_evaluations": integ.n_eval if integ is not None else 0,
                         "jacobians": integ.n_jac if integ is not None else 0,
                         "contact_stiffnesses": getattr(integ, "n_contact_fd", 0),
                         "samples": rec.rows, "warnings": list(getattr(sim, "warnings", []))})
            write_json_atomic(out / json_name, info)
            if code == EXIT_DIVERGED:
                print(f"finger-sim: run stopped: {info['error']}; {rec.rows} samples kept in {rec.path}",
                      file=sys.stderr)
            elif info["status"] == "interrupted":
                print(f"finger-sim: {info['error']} at t = {t_reached:.6g} s; {rec.rows} samples kept "
                      f"in {rec.path}", file=sys.stderr)
            elif code == EXIT_FAILED:
                print(f"finger-sim: internal error at t = {t_reached:.6g} s ({info['error']}); "
                      f"partial results in {out}", file=sys.stderr)
    if not quiet:
        print(f"{info['status']}: t = {info['t_reached_s']:.4g} s, {info['steps']} steps, {rec.rows} samples, "
              f"{info['wall_time_s']:.2f} s wall -> {out}")
    return code, info, sim
