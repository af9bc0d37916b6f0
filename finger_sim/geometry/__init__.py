"""Bone geometry: parametric phalanges and palmar plates, landmarks, user scans.

make_geometry(params_path, out_dir, resolution) -> paths   (parametric.py)
load_bone_mesh(path, units, transform), align_by_landmarks, MeshError   (scan.py)
show_geometry(mesh_dir, out_dir)   (show.py)
"""
from .parametric import make_geometry, build_geometry, load_params  # noqa: F401
from .scan import MeshError, align_by_landmarks, load_bone_mesh  # noqa: F401
