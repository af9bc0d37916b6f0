"""Contact cost and accuracy vs mesh resolution at one pose (issue: cost follows the patch).

    python benchmarks/scaling.py [--resolutions 12,28,64,140] [--flexion]

For each resolution the parametric bones are regenerated (finger-sim make-geometry
--resolution N; 12, 28, 64, 140 give about 2k, 4k, 16k and 64k triangles per bone, 12 being
the generator's smallest), the finger is posed at PIP 45 deg, DIP 30 deg, and MP / DP are
pushed 0.2 mm along the distal bone's long axis, past the joint clearance, into the heads.
Printed per resolution: triangles per bone, median microseconds per evaluation of the PIP
and DIP pairs with a full tree descent and with the descent cache recorded 1 um away (a
Newton iterate's call), overlap volume and force of each (they should converge as the
mesh is refined); then each cost at the largest resolution over the one nearest 4k
triangles. --flexion also runs the default flexion on each mesh set (wall time, force
evaluations, PIP / DIP reached; the ligaments keep the default mesh's estimates).
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))


def pushed_model(mesh_dir, push=0.12):
    from finger_sim.compile import compile_scene
    from finger_sim.finger.builder import load_finger
    from finger_sim.quat import quat_to_mat
    from finger_sim.spec import validate_scene
    scene = load_finger(ROOT / "params/finger.yaml", sets=[f"meshes={mesh_dir}", "pose.pip=45", "pose.dip=30"])
    # joint clearance of the assembly (MP base to PP head, DP base to MP head), then push;
    # every body distal to the joint, and the hinge anchors on them, move with it
    moved = {"mp": ("mp", "dp", "vp_pip", "vp_dip"), "dp": ("dp", "vp_dip")}
    shift = {b: np.zeros(3) for b in scene["bodies"]}
    for b, clear in (("mp", 0.08), ("dp", 0.08)):
        R = quat_to_mat(np.array(scene["bodies"][b]["quaternion"], float))
        d = -(clear + push) * (R @ np.array([1.0, 0.0, 0.0]))
        for o in moved[b]:
            shift[o] += d
    for b, d in shift.items():
        scene["bodies"][b]["position"] = (np.array(scene["bodies"][b]["position"]) + d).tolist()
    for j in scene["joints"].values():
        j["anchor"] = (np.array(j["anchor"]) + shift[j["parent"]]).tolist()
    scene["limits"] = {"max_penetration": 5.0}
    return compile_scene(validate_scene(scene, "scaling"))


def main():
    from _timing import median_seconds
    from finger_sim.dynamics import Evaluation, pair_loads, rotations
    from finger_sim.contact.volume import new_leaf_cache
    from finger_sim.geometry.parametric import make_geometry
    ap = argparse.ArgumentParser()
    ap.add_argument("--resolutions", default="12,28,64,140")
    ap.add_argument("--flexion", action="store_true", help="also time the default flexion on each mesh set")
    args = ap.parse_args()
    print(f"{'res':>4} {'tris PP':>8} {'tris MP':>8} | {'pip us':>8} {'cached':>7} {'V mm3':>10} {'F N':>8} | "
          f"{'dip us':>8} {'cached':>7} {'V mm3':>10} {'F N':>8}")
    rows = []
    for res in [int(r) for r in args.resolutions.split(",")]:
        d = Path(tempfile.mkdtemp(prefix=f"scaling_{res}_"))
        make_geometry(ROOT / "params/geometry.yaml", d, res)
        m = pushed_model(d)
        ev = Evaluation(m)
        rotations(m.body_q0, ev.rot)
        arrays = [mm.packed for mm in m.meshes]
        x, v, w = m.body_x0, np.zeros_like(m.body_x0), np.zeros_like(m.body_x0)
        out = []
        for pn in ("pip", "dip"):
            p = m.pair_names.index(pn)
            f = np.zeros_like(x)
            tau = np.zeros_like(x)

            def call():
                return pair_loads(m, p, arrays, x, ev.rot, v, w, f, tau, ev.pair_pieces[p])
            r = call()
            t = median_seconds(call, 15)
            # the cache recorded with B 1 um away along x (A's frame), then used here
            cache = new_leaf_cache(m.integrator["cache_margin"])
            i2 = m.pair_b2[p]
            x_near = x.copy()
            x_near[i2] = x[i2] + 1e-3 * ev.rot[m.pair_b1[p]][:, 0]
            pair_loads(m, p, arrays, x_near, ev.rot, v, w, f, tau, ev.pair_pieces[p], cache)
            rc = pair_loads(m, p, arrays, x, ev.rot, v, w, f, tau, ev.pair_pieces[p], cache)
            assert rc[4] == r[4], "cached and plain overlap volumes differ"
            tc = median_seconds(lambda: pair_loads(m, p, arrays, x, ev.rot, v, w, f, tau, ev.pair_pieces[p], cache),
                                50)
            out.append((1e6 * t, 1e6 * tc, r[4], r[2]))
        ntri = [len(m.meshes[m.body_mesh[m.body_names.index(b)]].face) for b in ("pp", "mp")]
        rows.append((res, ntri, out))
        print(f"{res:4d} {ntri[0]:8d} {ntri[1]:8d} | {out[0][0]:8.0f} {out[0][1]:7.0f} {out[0][2]:10.5f} "
              f"{out[0][3]:8.3f} | {out[1][0]:8.0f} {out[1][1]:7.0f} {out[1][2]:10.5f} {out[1][3]:8.3f}", flush=True)
        if args.flexion:
            flexion_row(d)
    if len(rows) > 1:
        ref = min(rows, key=lambda r: abs(r[1][0] - 4000))
        top = max(rows, key=lambda r: r[1][0])
        ratios = [top[2][k][j] / ref[2][k][j] for k in range(2) for j in range(2)]
        print(f"cost at {top[1][0]} over {ref[1][0]} triangles (PP): pip {ratios[0]:.2f}x full, "
              f"{ratios[1]:.2f}x cached; "
              f"dip {ratios[2]:.2f}x full, {ratios[3]:.2f}x cached (target < 3x)")


def flexion_row(mesh_dir):
    """The default flexion on these meshes: wall time (kernels already compiled), steps, result."""
    import json
    from _timing import run_flexion
    out = Path(tempfile.mkdtemp(prefix="scaling_flexion_"))
    t0 = time.perf_counter()
    code = run_flexion(ROOT, out, [f"meshes={mesh_dir}"])
    wall = time.perf_counter() - t0
    if not (out / "summary.json").exists():
        print(f"      flexion: exit {code} after {wall:.1f} s, no summary (see {out})", flush=True)
        return
    info = json.loads((out / "run.json").read_text())
    summ = json.loads((out / "summary.json").read_text())
    print(f"      flexion: exit {code}, {wall:.1f} s wall ({info['wall_time_s']:.1f} s simulating), "
          f"{info['steps']} steps, {info['force_evaluations']} force evaluations, "
          f"PIP {summ['pip_flexion_max_deg']:.1f} / "
          f"DIP {summ['dip_flexion_max_deg']:.1f} deg, FDP max {summ['fdp_force_max_N']:.1f} N; "
          f"{info.get('stopped', '')}", flush=True)


if __name__ == "__main__":
    main()
