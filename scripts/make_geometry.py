#!/usr/bin/env python
"""Generate the parametric bone geometry (meshes/*.stl, landmarks, assembly.yaml).

    python scripts/make_geometry.py [--params params/geometry.yaml] --out DIR [--resolution 48]
"""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from finger_sim.geometry.commands import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main(["make-geometry"] + sys.argv[1:]))
