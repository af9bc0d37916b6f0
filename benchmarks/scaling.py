"""Contact cost and accuracy vs mesh resolution at one pose (issue: cost follows the patch).

    python benchmarks/scaling.py [--resolutions 12,24,48,96]

For each resolution the parametric bones are regenerated (finger-sim make-geometry
--resolution N), the finger is posed at PIP 45 deg, DIP 30 deg, and MP / DP are pushed
0.2 mm along the distal bone's long axis, past the joint clearance,
into the heads. Printed per resolution: triangles per bone, median microseconds per
evaluation of the PIP and DIP pairs, overlap volume and force of each (they should
converge as the mesh is refined).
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
    from finger_sim.geometry.parametric import make_geometry
    ap = argparse.ArgumentParser()
    ap.add_argument("--resolutions", default="12,24,48,96")
    args = ap.parse_args()
    print(f"{'res':>4} {'tris PP':>8} {'tris MP':>8} | {'pip us':>8} {'V mm3':>10} {'F N':>8} | "
          f"{'dip us':>8} {'V mm3':>10} {'F N':>8}")
    for res in [int(r) for r in args.resolutions.split(",")]:
        d = Path(tempfile.mkdtemp(prefix=f"scaling_{res}_"))
        make_geometry(ROOT / "params/geometry.yaml", d, res)
        m = pushed_model(d)
        ev = Evaluation(m)
        rotations(m.body_q0, ev.rot)
        arrays = [mm.arrays() for mm in m.meshes]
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
            out.append((1e6 * t, r[4], r[2]))
        ntri = [len(m.meshes[m.body_mesh[m.body_names.index(b)]].face) for b in ("pp", "mp")]
        print(f"{res:4d} {ntri[0]:8d} {ntri[1]:8d} | {out[0][0]:8.0f} {out[0][1]:10.5f} {out[0][2]:8.3f} | "
              f"{out[1][0]:8.0f} {out[1][1]:10.5f} {out[1][2]:8.3f}", flush=True)


if __name__ == "__main__":
    main()
