"""Force evaluation: every force element adds its loads into per-body accumulators.

`evaluate(model, t, state_arrays, ev)` fills the `Evaluation` buffers: net force f
(N) and torque about the COM tau (N mm) on each body (world axes), plus each
element's, joint's and contact pair's reported quantities.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from .contact.law import pair_contact
from .contact.volume import MAX_PIECES, PIECE_COLS, new_leaf_cache
from .forces.body_force import drag_forces, gravity_forces, point_forces
from .forces.path import path_forces
from .joints import joint_forces
from .packing import pack_arrays
from .quat import quat_to_mat


@njit(cache=True)
def rotations(q, out):
    for i in range(q.shape[0]):
        out[i] = quat_to_mat(q[i])


class Evaluation:
    """Buffers of one force evaluation (shapes by object count)."""

    def __init__(self, model):
        nb = model.nbody
        ne, nj, npr = len(model.elem_names), len(model.joint_names), len(model.pair_names)
        self.rot = np.zeros((nb, 3, 3))           # body rotation matrices
        self.f = np.zeros((nb, 3))                # N, world
        self.tau = np.zeros((nb, 3))              # N mm about the COM, world
        self.elem_len = np.zeros(ne)              # mm
        self.elem_rate = np.zeros(ne)             # mm/s
        self.elem_tension = np.zeros(ne)          # N
        self.elem_energy = np.zeros(ne)           # N mm
        self.joint_pos = np.zeros(nj)             # mm (prismatic) or rad (revolute)
        self.joint_force = np.zeros(nj)           # N along a prismatic axis (drive)
        self.joint_err_lin = np.zeros(nj)         # mm
        self.joint_err_rot = np.zeros(nj)         # rad
        self.pair_force = np.zeros(npr)           # N, sum over pieces
        self.pair_depth = np.zeros(npr)           # mm, largest x
        self.pair_volume = np.zeros(npr)          # mm^3
        self.pair_energy = np.zeros(npr)          # N mm
        self.pair_npieces = np.zeros(npr, np.int64)
        self.pair_status = np.zeros(npr, np.int64)
        self.pair_pieces = np.zeros((npr, MAX_PIECES, PIECE_COLS + 2))  # world pieces + F + x_dot
        self.pair_jac = np.zeros((npr, 12, 6))    # d(static loads)/d(body 2 twist), when asked
        self.drive_value = np.zeros(nj)           # target mm or force N per joint
        self.pf_mag = np.zeros(len(model.pf_body))  # N per point force
        self.time_t = np.full(1, np.nan)          # s, the t drive_value and pf_mag were read at (the
                                                  # model's tables are fixed once compiled)
        # the fields as views of one buffer per dtype, so copying an evaluation (the
        # integrator keeps its best Newton iterate's) is one copy per buffer, not one per field
        names = list(vars(self))
        views, self.buffers, _ = pack_arrays([getattr(self, n) for n in names])
        for n, v in zip(names, views):
            setattr(self, n, v)

    def copy_from(self, other):
        """This evaluation's numbers <- other's (same model)."""
        for a, b in zip(self.buffers, other.buffers):
            np.copyto(a, b)


def time_functions(model, t, ev):
    """ev.drive_value, ev.pf_mag <- the model's tables at t (s). A step's Newton iterates all
    evaluate at one t, so a repeat of the last t keeps them."""
    if ev.time_t[0] == t:
        return
    ev.time_t[0] = t
    for j, ti in enumerate(model.joint_table):
        if ti >= 0:
            tab = model.tables[ti]
            ev.drive_value[j] = np.interp(t, tab[:, 0], tab[:, 1])
    for i, ti in enumerate(model.pf_table):
        tab = model.tables[ti]
        ev.pf_mag[i] = np.interp(t, tab[:, 0], tab[:, 1])


def evaluate(model, t, x, q, v, w, ev, mesh_packs=None, caches=None, jac=False):
    """All loads at time t for the state (x, q, v, w) -> ev (f, tau and reports). caches: one
    descent cache per contact pair (contact_caches), or None. jac: also each pair's static
    stiffness into ev.pair_jac (law.pair_stiffness)."""
    m = model
    rotations(q, ev.rot)
    ev.f[:] = 0.0
    ev.tau[:] = 0.0
    time_functions(m, t, ev)
    gravity_forces(m.body_mass, m.body_free, m.gravity, ev.f)
    drag = m.integrator.get("drag", 0.0)
    if drag > 0.0:
        drag_forces(m.body_mass, m.body_inertia, m.body_free, drag, ev.rot, v, w, ev.f, ev.tau)
    if len(m.pf_body):
        point_forces(m.pf_body, m.pf_point, m.pf_dir, m.pf_frame, ev.pf_mag, x, ev.rot, ev.f, ev.tau)
    if len(m.elem_names):
        path_forces(m.elem_law, m.elem_k, m.elem_l0, m.elem_eps_star, m.elem_damping,
                    m.elem_tension_only, m.elem_scale, m.elem_adr, m.elem_num,
                    m.path_body, m.path_pos, x, ev.rot, v, w, ev.f, ev.tau,
                    ev.elem_len, ev.elem_rate, ev.elem_tension, ev.elem_energy)
    if len(m.joint_names):
        joint_forces(m.joint_type, m.joint_b1, m.joint_b2, m.joint_a1, m.joint_a2,
                     m.joint_axis1, m.joint_axis2, m.joint_qrel, m.joint_k, m.joint_kr,
                     m.joint_c, m.joint_cr, m.joint_drive, ev.drive_value,
                     x, q, ev.rot, v, w, ev.f, ev.tau,
                     ev.joint_pos, ev.joint_force, ev.joint_err_lin, ev.joint_err_rot)
    if mesh_packs is None:
        mesh_packs = [mm.packed for mm in m.meshes]
    for p in range(len(m.pair_names)):
        res = pair_loads(m, p, mesh_packs, x, ev.rot, v, w, ev.f, ev.tau, ev.pair_pieces[p],
                         caches[p] if caches is not None else None, ev.pair_jac[p] if jac else None)
        (ev.pair_npieces[p], ev.pair_status[p], ev.pair_force[p], ev.pair_depth[p],
         ev.pair_volume[p], ev.pair_energy[p]) = res
    return ev


_NO_CACHE = new_leaf_cache()
_NO_JAC = np.zeros((0, 6))


def contact_caches(model):
    """One descent cache (candidate triangle pairs) per contact pair (mutable state, kept
    beside the model), with the margin integrator.cache_margin."""
    return [new_leaf_cache(model.integrator["cache_margin"]) for _ in model.pair_names]


def pair_loads(model, p, mesh_packs, x, rot, v, w, f, tau, pieces_out, cache=None, jac=None):
    """Contact pair p's loads added into f, tau with the model's law parameters;
    returns pair_contact's (npieces, status, force N, depth mm, volume mm^3, energy N mm).
    jac (12, 6): also their static derivative against body 2's motion (law.pair_stiffness)."""
    m = model
    i1, i2 = m.pair_b1[p], m.pair_b2[p]
    return pair_contact(mesh_packs[m.body_mesh[i1]], mesh_packs[m.body_mesh[i2]], i1, i2,
                        m.pair_k[p], m.pair_e[p], m.pair_c[p], m.pair_mu[p], m.pair_vt[p],
                        m.pair_grid[p], m.pair_normal[p], m.pair_dmax[p], x, rot, v, w, f, tau, pieces_out,
                        *(cache if cache is not None else _NO_CACHE), _NO_JAC if jac is None else jac)
