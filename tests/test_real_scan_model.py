"""A user's scans (the real MyoHand third-digit set, metres, right hand) load into a valid
model with the landmarks of params/scans/myo_third_digit.yaml, and simulate: the middle
phalanx pressed onto the proximal one meets it and is pushed back distally. (Without the
ligaments of the finger model the scan bones do not seat stably, so only the first
milliseconds of contact are checked.) Skipped when the shared folder is absent (the
project ships no copy of those files)."""
from pathlib import Path

import numpy as np
import pytest

from finger_sim.compile import compile_scene
from finger_sim.geometry.scan import load_scan_set
from finger_sim.simulate import Simulation
from finger_sim.spec import validate_scene

REPO = Path(__file__).resolve().parents[1]
REAL = REPO.parent / "shared" / "real_meshes" / "myo_third_digit"


def test_real_scans_build_a_model_and_simulate(tmp_path):
    if not REAL.is_dir():
        pytest.skip(f"real mesh set not found at {REAL}")
    S = load_scan_set(REPO / "params" / "scans" / "myo_third_digit.yaml", REAL)
    lm = S["landmarks"]
    bodies = {}
    for b, mesh in S["meshes"].items():
        f = tmp_path / f"{b}.stl"
        mesh.export(f)
        pos, quat = S["poses"][b]
        bodies[b] = {"mesh": {"file": str(f), "units": "mm"}, "position": pos.tolist(),
                     "quaternion": quat.tolist()}
        if b == "pp":
            bodies[b]["fixed"] = True
        else:
            bodies[b]["density"] = 1.9
    # MP pushed proximally along its long axis through the PIP axis; two collateral-like
    # springs from the lateral concavities of PP to the MP base keep it from sliding off
    mp_base = lm["mp"]["origin"]
    scene = {
        "integrator": {"dt": 1e-4, "dt_max": 2e-3, "theta": 1.0, "position_tol": 2e-5},
        "bodies": {k: bodies[k] for k in ("pp", "mp")},
        "contacts": [{"name": "pip", "bodies": ["mp", "pp"], "normal": "smooth"}],
        "elements": {f"cl_{s}": {"type": "spring", "stiffness": 20.0, "rest_length": "initial", "damping": 0.05,
                                 "points": [{"body": "pp", "point": lm["pp"][f"lateral_concavity_{s}"].tolist()},
                                            {"body": "mp", "point": (mp_base + [2.0, 0.0, z]).tolist()}]}
                     for s, z in (("radial", 3.0), ("ulnar", -3.0))},
        "loads": [{"type": "point_force", "body": "mp", "point": (mp_base + [3.0, 0, 0]).tolist(),
                   "direction": [-1.0, 0.0, 0.0], "frame": "world", "table": [[0.0, 0.0], [0.005, 5.0]]}],
    }
    model = compile_scene(validate_scene(scene, "real-scan scene"))
    assert model.meshes[model.body_mesh[model.body_index("mp")]].n_faces == 2234
    sim = Simulation(model)
    assert sim.ev.pair_force[0] == 0.0          # 0.6 mm gap at the source pose
    sim.advance_to(0.005)
    assert sim.ev.pair_force[0] > 1.0           # the bones met across the 0.6 mm gap
    assert sim.ev.pair_depth[0] < 0.1           # without dislocating into each other
    # the contact pushes MP distally (+x of PP), against the 5 N compression
    mp = model.body_index("mp")
    push = sum(row[15] * row[10:13] for row in sim.ev.pair_pieces[0][: sim.ev.pair_npieces[0]])
    assert push[0] > 0.5 * np.linalg.norm(push)
    assert model.body_free[mp] == 1
