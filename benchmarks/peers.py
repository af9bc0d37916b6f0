"""finger_sim against MuJoCo on the condyle-in-socket scene (examples/socket.yaml).

A ball (r = 5 mm) is pressed with 10 N (-z) into a fixed block with a spherical cavity
(r = 5.3 mm, opening upwards, centre at the origin). With K = 1000 N/mm the analytic rest
is a depth x = F / K = 0.01 mm with the ball centred on the socket axis.

finger_sim collides the concave socket mesh directly. MuJoCo collides convex shapes only,
so the socket is split into convex pieces by CoACD; the ball is a MuJoCo sphere of the
same mass. Both engines simulate the same time from the same start; for each the script
prints wall time per step (total / steps, after an untimed warm-up), steps, simulated
time, wall seconds per simulated second (the fair speed figure: the steps differ in
length), the rest-depth error against 0.01 mm and the lateral offset from the socket axis.
The depth is measured geometrically from the ball centre c against the true spherical
cavity, |c| + 5 - 5.3 mm, for both engines (finger_sim's own pair depth is also shown).

    python benchmarks/peers.py [--t-end 0.3] [--dt-mujoco 1e-4] [--coacd-threshold 0.05]

The MuJoCo side needs the optional extra: pip install -e '.[peers]'
"""
from __future__ import annotations

import argparse
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from finger_sim.compile import load_model, primitive_mesh
from finger_sim.simulate import Simulation, SimulationDiverged

SCENE = Path(__file__).resolve().parents[1] / "examples" / "socket.yaml"
MM = 1e-3          # mm -> m (MuJoCo runs in SI)
IMPEDANCE = 0.99   # MuJoCo solimp dmin = dmax: a flat impedance keeps the contact linear
CCD_TOLERANCE = 1e-12  # m
REPEATS = 5        # timed MuJoCo runs (median); finger_sim is timed once


@dataclass
class Row:
    engine: str
    steps: int
    t: float             # simulated s
    wall: float          # s, stepping only
    setup: float         # s, model build / warm-up / decomposition (not per step)
    centre: np.ndarray   # ball centre, mm
    speed: float         # ball speed at the end, mm/s
    own_depth: float     # the engine's own penetration measure, mm
    note: str = ""


def scene_params():
    """Radii, load, contact law and start of the ball, read from the YAML (mm, N, s)."""
    spec = yaml.safe_load(SCENE.read_text())
    (contact,) = spec["contacts"]
    (load,) = spec["loads"]
    return dict(socket=spec["bodies"]["socket"]["mesh"], r_ball=spec["bodies"]["ball"]["mesh"]["radius"],
                r_cav=spec["bodies"]["socket"]["mesh"]["inner_radius"], force=load["value"],
                k=contact["stiffness"], c=contact["damping"],
                start=np.array(spec["bodies"]["ball"]["position"], float))


def geometric_depth(centre, p):
    """How far the ball's lowest point sits beyond the true (spherical) cavity surface, mm."""
    return float(np.linalg.norm(centre)) + p["r_ball"] - p["r_cav"]


# --- finger_sim --------------------------------------------------------------------------

def run_finger_sim(t_end):
    t0 = time.perf_counter()
    m = load_model(SCENE)
    Simulation(m).advance_to(min(2e-3, t_end))  # warm the numba cache so the timed run is steady
    setup = time.perf_counter() - t0
    sim = Simulation(m)
    status = ""
    t0 = time.perf_counter()
    try:
        sim.advance_to(t_end)
    except SimulationDiverged as exc:
        status = f"; stopped: {exc}"
    wall = time.perf_counter() - t0
    b = m.body_index("ball")
    note = (f"adaptive implicit dt, {sim.rejected} rejected steps, {sim.integ.n_eval} force evaluations, "
            f"one penetration-volume contact on the concave mesh{status}")
    return Row("finger_sim", sim.steps, sim.t, wall, setup, sim.x[b].copy(),
               float(np.linalg.norm(sim.v[b])), float(sim.ev.pair_depth[0]), note), m


# --- MuJoCo ------------------------------------------------------------------------------

def ball_inertia(fs_model):
    """Mass (kg) and principal inertia (kg m^2) of finger_sim's ball mesh, so both balls match."""
    b = fs_model.body_index("ball")
    return fs_model.body_mass[b] * 1e3, float(np.mean(np.diag(fs_model.body_inertia[b]))) * 1e-3


def solver_params(p, mass_kg):
    """MuJoCo solref in its direct form (-k, -b) for a point contact of K N/mm, C N s/mm.

    Direct solref is an acceleration reference (per unit mass), and the impedance d softens
    it: with dmin = dmax = d, MuJoCo uses K' = k / d^2, B' = b / d, R = (1 - d) / (d m)
    (engine_core_constraint.c), so one contact at rest pushes m k / (1 - d) per metre of
    penetration and damps m b / (1 - d) per m/s. Hence k = (1 - d) K / m, b = (1 - d) C / m."""
    k_si, c_si = p["k"] / MM, p["c"] / MM        # N/m, N s/m
    d = IMPEDANCE
    return f"{-(1 - d) * k_si / mass_kg:.9g} {-(1 - d) * c_si / mass_kg:.9g}", f"{d} {d} 0.001 0.5 2"


def mujoco_xml(static_geoms, assets, p, mass_kg, inertia_kgm2, dt):
    solref, solimp = solver_params(p, mass_kg)
    start = " ".join(f"{v * MM:.9g}" for v in p["start"])
    return f"""<mujoco model="socket">
  <option timestep="{dt}" gravity="0 0 0"/>
  <default><geom condim="1" solref="{solref}" solimp="{solimp}"/></default>
  <asset>{assets}</asset>
  <worldbody>{static_geoms}
    <body name="ball" pos="{start}">
      <freejoint/>
      <inertial pos="0 0 0" mass="{mass_kg:.9g}" diaginertia="{' '.join([f'{inertia_kgm2:.9g}'] * 3)}"/>
      <geom name="ball" type="sphere" size="{p['r_ball'] * MM:.9g}"/>
    </body>
  </worldbody>
</mujoco>"""


def socket_pieces(p, threshold):
    """Convex pieces of the socket mesh (mm) from CoACD, and the time it took."""
    import coacd
    coacd.set_log_level("error")
    mesh = primitive_mesh(p["socket"])
    t0 = time.perf_counter()
    parts = coacd.run_coacd(coacd.Mesh(mesh.vertices, mesh.faces), threshold=threshold)
    return parts, time.perf_counter() - t0


def _numbers(a):
    return " ".join(f"{x:.9g}" for x in np.ravel(a))


def pieces_xml(parts):
    """Each convex piece as an inline mesh asset (m) and a geom of the world body (static)."""
    assets = "".join(f'\n    <mesh name="piece{i}" vertex="{_numbers(v * MM)}" face="{_numbers(f)}"/>'
                     for i, (v, f) in enumerate(parts))
    geoms = "".join(f'\n    <geom type="mesh" mesh="piece{i}"/>' for i in range(len(parts)))
    return geoms, assets


def compile_mujoco(xml):
    """MjModel with the convex-collision tolerance tightened: its 1e-6 m default is a tenth
    of the 0.01 mm being measured. (Set here, not in the XML: older MuJoCo calls it mpr_*.)"""
    import mujoco
    model = mujoco.MjModel.from_xml_string(xml)
    for prefix in ("ccd", "mpr"):
        if hasattr(model.opt, f"{prefix}_tolerance"):
            setattr(model.opt, f"{prefix}_tolerance", CCD_TOLERANCE)
            setattr(model.opt, f"{prefix}_iterations", 200)
    return model


def pushed_data(model, force):
    """Fresh state with the ball pushed by `force` N along -z (xfrc_applied persists across steps)."""
    import mujoco
    data = mujoco.MjData(model)
    data.xfrc_applied[model.body("ball").id, :3] = [0.0, 0.0, -force]
    return data


def step_mujoco(model, data, t_end):
    """Step to t_end; (steps, wall s)."""
    import mujoco
    n = int(round(t_end / model.opt.timestep))
    t0 = time.perf_counter()
    mujoco.mj_step(model, data, nstep=n)
    return n, time.perf_counter() - t0


def contact_summary(model, data):
    """Penetration (mm) and normal force (N) of each active contact."""
    import mujoco
    f = np.zeros(6)
    out = []
    for i in range(data.ncon):
        mujoco.mj_contactForce(model, data, i, f)
        out.append((-data.contact[i].dist / MM, f[0]))
    return out


def calibrate_mujoco(p, mass_kg, inertia_kgm2, dt):
    """Rest depth of the same ball on a plane: a single point contact, should be F / K."""
    plane = '\n    <geom type="plane" size="0.02 0.02 0.001"/>'
    q = dict(p, start=np.array([0.0, 0.0, p["r_ball"] + 0.01]))
    model = compile_mujoco(mujoco_xml(plane, "", q, mass_kg, inertia_kgm2, dt))
    data = pushed_data(model, p["force"])
    step_mujoco(model, data, 0.05)
    return p["r_ball"] - data.qpos[2] / MM


def cavity_intrusion(parts, p):
    """Deepest point of the convex pieces inside the true spherical cavity, mm: the hulls
    bridge the concave surface, and the ball can sink no lower than they allow."""
    import trimesh
    dist = [trimesh.proximity.closest_point(trimesh.convex.convex_hull(v), [[0.0, 0.0, 0.0]])[1][0]
            for v, _ in parts]
    return p["r_cav"] - min(dist)


def run_mujoco(p, mass_kg, inertia, t_end, dt, threshold):
    import mujoco
    parts, t_dec = socket_pieces(p, threshold)
    t0 = time.perf_counter()
    model = compile_mujoco(mujoco_xml(*pieces_xml(parts), p, mass_kg, inertia, dt))
    t_compile = time.perf_counter() - t0
    step_mujoco(model, pushed_data(model, p["force"]), t_end)  # warm-up, as for finger_sim
    walls = []
    for _ in range(REPEATS):  # a run takes milliseconds: the median of a few is steadier
        data = pushed_data(model, p["force"])
        steps, w = step_mujoco(model, data, t_end)
        walls.append(w)
    wall = float(np.median(walls))
    contacts = contact_summary(model, data)
    row = Row(f"MuJoCo {mujoco.__version__}", steps, data.time, wall, t_dec + t_compile, data.qpos[:3] / MM,
              float(np.linalg.norm(data.qvel[:3]) / MM), max((c[0] for c in contacts), default=0.0),
              f"fixed dt {dt:g} s, {len(parts)} CoACD pieces (threshold {threshold:g}, decomposition "
              f"{t_dec:.1f} s, compile {t_compile:.2f} s), {len(contacts)} point contacts at the end; "
              f"the pieces reach {cavity_intrusion(parts, p):.4f} mm into the true cavity")
    return row, contacts, calibrate_mujoco(p, mass_kg, inertia, dt)


# --- report ------------------------------------------------------------------------------

def print_rows(rows, p):
    x_ref = p["force"] / p["k"]
    print(f"{'engine':<14}{'us/step':>10}{'steps':>8}{'sim s':>8}{'wall s':>9}{'wall/sim':>9}{'setup s':>9}"
          f"{'depth mm':>11}{'error mm':>11}{'own depth':>11}{'lateral mm':>12}{'|v| mm/s':>10}")
    for r in rows:
        depth = geometric_depth(r.centre, p)
        print(f"{r.engine:<14}{1e6 * r.wall / max(r.steps, 1):>10.1f}{r.steps:>8d}{r.t:>8.3g}{r.wall:>9.3f}"
              f"{r.wall / max(r.t, 1e-300):>9.3g}{r.setup:>9.2f}{depth:>11.5f}{depth - x_ref:>+11.5f}"
              f"{r.own_depth:>11.5f}"
              f"{np.hypot(*r.centre[:2]):>12.5f}{r.speed:>10.2g}")
    for r in rows:
        print(f"  {r.engine}: {r.note}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=0.3,
                    help="simulated time, s (default 0.3: finger_sim's large steps settle the ball by ~0.2 s)")
    ap.add_argument("--dt-mujoco", type=float, default=1e-4, help="MuJoCo fixed timestep, s (default 1e-4)")
    ap.add_argument("--coacd-threshold", type=float, default=0.05,
                    help="CoACD concavity threshold (default 0.05, CoACD's own default)")
    a = ap.parse_args(argv)
    p = scene_params()
    x_ref = p["force"] / p["k"]
    print(f"socket scene: ball r {p['r_ball']} mm in cavity r {p['r_cav']} mm, {p['force']} N along -z, "
          f"K {p['k']} N/mm, C {p['c']} N s/mm -> analytic rest depth {x_ref:.5f} mm, lateral 0")
    print("depth = |ball centre| + r_ball - r_cavity (geometric, same for both); own depth = finger_sim "
          "pair depth / deepest MuJoCo contact")
    print(f"us/step = stepping wall time / steps after a warm-up run (MuJoCo: median of {REPEATS} runs); "
          "setup (load + warm-up, or decomposition + compile) is not in it")
    fs_row, fs_model = run_finger_sim(a.t_end)
    try:
        import coacd  # noqa: F401
        import mujoco  # noqa: F401
    except ImportError:
        print_rows([fs_row], p)
        print("MuJoCo row skipped: install the peers extra: pip install -e '.[peers]'")
        return 0
    mass_kg, inertia = ball_inertia(fs_model)
    solref, solimp = solver_params(p, mass_kg)
    print(f"MuJoCo: frictionless (condim 1), gravity off, {p['force']} N via xfrc_applied, sphere geom "
          f"{mass_kg * 1e3:.4f} g, Euler dt {a.dt_mujoco:g} s, solref {solref} (direct), solimp {solimp}"
          f" -> one point contact rests at (1-d) F / (m k) = {x_ref:.5f} mm")
    mj_row, contacts, calib = run_mujoco(p, mass_kg, inertia, a.t_end, a.dt_mujoco, a.coacd_threshold)
    print_rows([fs_row, mj_row], p)
    print(f"  MuJoCo calibration, same ball on a plane (one point contact): rest depth {calib:.5f} mm")
    print("  MuJoCo contacts at the end (penetration mm, normal force N): "
          + ", ".join(f"({d:.5f}, {f:.3f})" for d, f in contacts))
    print("  each MuJoCo contact is its own K spring: with several pieces touching, the load is shared and "
          "the rest depth also depends on how many touch")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
