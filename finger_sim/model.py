"""Model: the frozen, compiled scene as flat arrays (internal units, see units.py).

Body 0 is always `world` (fixed, identity pose). Every body is described in a
centre-of-mass frame: axes of the user's body (mesh) frame, origin at the centre of
mass. `body_com` maps between the two. Counts are `n<object>`; ragged lists are
`*_adr` / `*_num` into a flat array.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Model:
    body_names: list            # (nbody,) str, body 0 = "world"
    body_mass: np.ndarray       # (nbody,) t; 0 for fixed bodies
    body_inertia: np.ndarray    # (nbody, 3, 3) t mm^2, about the COM, body axes
    body_com: np.ndarray        # (nbody, 3) mm, COM in the user's body frame
    body_free: np.ndarray       # (nbody,) int64, 1 = integrated, 0 = fixed
    body_mesh: np.ndarray       # (nbody,) int64, index into `meshes`, -1 none
    body_x0: np.ndarray         # (nbody, 3) mm, initial COM position, world
    body_q0: np.ndarray         # (nbody, 4) initial orientation wxyz
    body_v0: np.ndarray         # (nbody, 3) mm/s initial COM velocity
    body_w0: np.ndarray         # (nbody, 3) rad/s initial angular velocity, world
    meshes: list                # (nmesh,) ContactMesh, vertices in the COM frame
    mesh_user: list             # (nmesh,) trimesh.Trimesh in the user's body frame (for output)

    # via-point path elements (ligaments, springs, tendon)
    elem_names: list            # (nelem,) str
    elem_law: np.ndarray        # (nelem,) int64: 0 linear spring, 1 Decraemer ligament
    elem_k: np.ndarray          # (nelem,) N/mm (spring) or N (ligament K = E*w*t)
    elem_l0: np.ndarray         # (nelem,) mm rest (zero-force) length
    elem_eps_star: np.ndarray   # (nelem,) linearity strain (fraction)
    elem_damping: np.ndarray    # (nelem,) N s/mm
    elem_tension_only: np.ndarray  # (nelem,) int64, 1 = never pushes
    elem_scale: np.ndarray      # (nelem,) stiffness multiplier; 0 = removed
    elem_adr: np.ndarray        # (nelem,) int64 first point in path_*
    elem_num: np.ndarray        # (nelem,) int64 number of points (>= 2)
    path_body: np.ndarray       # (npoint,) int64 body of each path point
    path_pos: np.ndarray        # (npoint, 3) mm point in the body's COM frame

    # joints: penalty constraints (see joints.py)
    joint_names: list           # (njoint,) str
    joint_type: np.ndarray      # (njoint,) int64: 0 revolute, 1 prismatic, 2 weld, 3 hold
    joint_b1: np.ndarray        # (njoint,) int64 parent body
    joint_b2: np.ndarray        # (njoint,) int64 child body
    joint_a1: np.ndarray        # (njoint, 3) anchor in b1 COM frame, mm
    joint_a2: np.ndarray        # (njoint, 3) anchor in b2 COM frame, mm
    joint_axis1: np.ndarray     # (njoint, 3) unit axis in b1 frame
    joint_axis2: np.ndarray     # (njoint, 3) unit axis in b2 frame
    joint_qrel: np.ndarray      # (njoint, 4) target rotation of b2 relative to b1 (weld, prismatic, hold)
    joint_k: np.ndarray         # (njoint,) N/mm linear penalty stiffness
    joint_kr: np.ndarray        # (njoint,) N mm/rad rotational penalty stiffness
    joint_c: np.ndarray         # (njoint,) N s/mm linear penalty damping
    joint_cr: np.ndarray        # (njoint,) N mm s/rad rotational penalty damping
    joint_drive: np.ndarray     # (njoint,) int64: 0 none, 1 displacement, 2 force (prismatic)
    joint_table: np.ndarray     # (njoint,) int64 index into `tables`, -1 none

    # contact pairs
    pair_names: list            # (npair,) str
    pair_b1: np.ndarray         # (npair,) int64
    pair_b2: np.ndarray         # (npair,) int64
    pair_k: np.ndarray          # (npair,) N/mm^e
    pair_e: np.ndarray          # (npair,) exponent
    pair_c: np.ndarray          # (npair,) N s/mm
    pair_mu: np.ndarray         # (npair,) friction coefficient (0 = frictionless)
    pair_vt: np.ndarray         # (npair,) mm/s friction regularisation velocity
    pair_grid: np.ndarray       # (npair,) int64 0: exact overlap; N > 0: N x N column grid per piece
    pair_normal: np.ndarray     # (npair,) int64 0 = P1->P2 direction, 1 = smooth (vertex normals)
    pair_dmax: np.ndarray       # (npair,) mm depth at which the damping reaches C (ADAMS STEP)

    # point forces
    pf_body: np.ndarray         # (npf,) int64
    pf_point: np.ndarray        # (npf, 3) mm in the body's COM frame
    pf_dir: np.ndarray          # (npf, 3) unit direction (body or world axes)
    pf_frame: np.ndarray        # (npf,) int64 0 world, 1 body
    pf_table: np.ndarray        # (npf,) int64 index into `tables`

    tables: list                # time functions: (n, 2) arrays [t_s, value], linear, held at ends
    gravity: np.ndarray         # (3,) mm/s^2
    integrator: dict            # dt, dt_min, dt_max, theta, t_end, output_dt, newton_tol, max_newton
    limits: dict                # max_penetration mm, box mm, max_speed mm/s
    name: str = "scene"
    meta: dict = field(default_factory=dict)

    @property
    def nbody(self) -> int:
        return len(self.body_names)

    @property
    def free_bodies(self) -> np.ndarray:
        return np.nonzero(self.body_free)[0]

    def body_index(self, name: str) -> int:
        return self.body_names.index(name)
