"""Shared timing helper for the benchmark scripts."""
import time

import numpy as np


def median_seconds(fn, n):
    """Median wall time of fn() over n calls, after one warm-up call (numba compile)."""
    fn()
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts))


def warm_finger(root, sets=()):
    """Compile the default finger (with --set edits) and call every kernel once, so numba's
    load or compile is paid before a timed run. Returns the Simulation."""
    from finger_sim.compile import compile_scene
    from finger_sim.finger.builder import load_finger
    from finger_sim.simulate import Simulation
    from finger_sim.spec import validate_scene
    m = compile_scene(validate_scene(load_finger(root / "params/finger.yaml", sets=list(sets)), "finger"))
    sim = Simulation(m)
    sim.integ.assembler.assemble(sim.state, sim.ev, 1e-3, 1.0)
    sim.advance_to(1e-4)
    return sim


def run_flexion(root, out, sets=()):
    """`finger-sim run params/finger.yaml --protocol flexion --out OUT -q` with --set edits,
    in this process (kernels already loaded). Returns the exit code."""
    from finger_sim.cli import main as cli
    return cli(["run", str(root / "params/finger.yaml"), "--protocol", "flexion", "--out", str(out), "-q",
                *[a for kv in sets for a in ("--set", kv)]])
