"""The 10 N ball-in-socket scene (examples/socket.yaml): wall time, steps and the depth
error against the analytic rest depth x = F / K, for a given simulated time.

    python benchmarks/settle.py [t_end_s]
"""
import sys
import time
from pathlib import Path

import numpy as np

from finger_sim.compile import load_model
from finger_sim.simulate import Simulation, SimulationDiverged


def main(t_end=1.0):
    m = load_model(Path(__file__).resolve().parents[1] / "examples" / "socket.yaml")
    sim = Simulation(m)
    wall = time.perf_counter()
    status = "finished"
    try:
        sim.advance_to(t_end)
    except SimulationDiverged as exc:
        status = f"stopped: {exc}"
    wall = time.perf_counter() - wall
    x_ref = 10.0 / m.pair_k[0]
    b = m.body_index("ball")
    print(f"status: {status}")
    print(f"simulated {sim.t:.4g} s in {wall:.2f} s wall, {sim.steps} steps ({sim.rejected} rejected), "
          f"{sim.integ.n_eval} force evaluations, {sim.integ.n_jac} Jacobians, "
          f"{sim.integ.n_contact_fd} contact-stiffness refreshes (jacobian: {m.integrator['jacobian']}, "
          f"contact_stiffness: {m.integrator['contact_stiffness']})")
    from finger_sim.contact.layout import CACHE_BASE
    meta = sim.integ.caches[0][1]
    print(f"descent cache margin at the end {meta[1]:.4f} mm (asked {meta[CACHE_BASE]:.4f} mm; each pair "
          f"adapts it to how fast it moves)")
    print(f"depth {sim.ev.pair_depth[0]:.5f} mm vs K x = 10 N -> {x_ref:.5f} mm "
          f"(error {sim.ev.pair_depth[0] - x_ref:+.5f} mm); contact force {sim.ev.pair_force[0]:.3f} N; "
          f"lateral offset {np.hypot(sim.x[b, 0], sim.x[b, 1]):.4f} mm")


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 1.0)
