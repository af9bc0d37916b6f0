"""Finger measurements of MODEL.md section 5: joint angles, FDP excursions, palmar plate.

Joint coordinate system (ISB-style, for the hand): both bone frames have x along the long
axis (distal), y dorsal, z radial (left hand). The rotation of the distal bone relative
to the proximal one, R = R_p^T R_d, is decomposed as R = Rz(-flexion) Ry(abduction)
Rx(rotation): flexion about the proximal bone's lateral axis (positive = palmar), then
ab/adduction about the floating (dorsal) axis, then axial rotation about the distal
bone's long axis. 0 deg = long axes parallel (the assembled extended pose).
FDP excursions (MODEL.md section 4): total = the slider's translation; over the DIP =
change of l(1-2) + l(3-4), over the PIP = change of l(7-8) + l(9-10), 1-based control
points, both from the first sample.
Seating: <joint>_axis_offset_mm, the distance between the joint's axis centre carried by the
proximal bone and by the distal bone (they coincide at the assembly; a hinge keeps it 0, a
rolling, sliding joint a few tenths, a subluxing one mm).
"""
from __future__ import annotations

import numpy as np

from ..contact.distance import surface_distance
from ..quat import quat_to_mat
from ..units import angle_to_deg


def joint_angles(R_prox, R_dist):
    """(flexion, abduction, rotation) in degrees of the distal bone relative to the proximal."""
    R = R_prox.T @ R_dist
    a = np.arctan2(R[1, 0], R[0, 0])
    b = np.arcsin(np.clip(-R[2, 0], -1.0, 1.0))
    c = np.arctan2(R[2, 1], R[2, 2])
    return angle_to_deg(-a), angle_to_deg(b), angle_to_deg(c)


def joint_flexions(model, q):
    """(PIP, DIP) flexion in degrees from the body quaternions q."""
    R = {b: quat_to_mat(q[model.body_names.index(b)]) for b in ("pp", "mp", "dp")}
    return joint_angles(R["pp"], R["mp"])[0], joint_angles(R["mp"], R["dp"])[0]


def joint_axis_points(model) -> dict:
    """{joint: (proximal index, point rel. its COM, distal index, point rel. its COM)} of the
    axis centres (builder.joint_axes, carried in model.meta)."""
    out = {}
    names = model.body_names
    for j, (pb, pp, db, dp) in (model.meta.get("joint_axes") or {}).items():
        if pb in names and db in names:
            i, k = names.index(pb), names.index(db)
            out[j] = (i, np.asarray(pp, float) - model.body_com[i], k, np.asarray(dp, float) - model.body_com[k])
    return out


def axis_offsets(axes: dict, x, q) -> dict:
    """{joint: distance (mm) between its axis centre carried by the proximal and the distal bone}."""
    out = {}
    for j, (i, pi, k, pk) in axes.items():
        out[j] = float(np.linalg.norm(x[k] + quat_to_mat(q[k]) @ pk - x[i] - quat_to_mat(q[i]) @ pi))
    return out


class FingerMeasures:
    """Extra time-series columns of the finger (a Recorder `extra` callback)."""

    def __init__(self, model):
        self.m = model
        n = model.body_names
        self.b = {k: n.index(k) for k in ("pp", "mp", "dp", "vp_pip", "vp_dip") if k in n}
        self.fdp = model.elem_names.index("fdp") if "fdp" in model.elem_names else -1
        self.slide = model.joint_names.index("fdp_slide") if "fdp_slide" in model.joint_names else -1
        self.hinge = model.joint_names.index("vp_pip_hinge") if "vp_pip_hinge" in model.joint_names else -1
        self.pair_vp = model.pair_names.index("vp_pip") if "vp_pip" in model.pair_names else -1
        self._ref = None
        self._gap_meshes = None        # (plate, PP) mesh arrays, made on the first sample
        self._gap_hint = (-1, -1)      # last sample's nearest triangles (plate, PP)
        self.axes = joint_axis_points(model)

    def _fdp_points(self, sim):
        m, e = self.m, self.fdp
        a, n = m.elem_adr[e], m.elem_num[e]
        return np.array([sim.x[m.path_body[a + s]] + quat_to_mat(sim.q[m.path_body[a + s]]) @ m.path_pos[a + s]
                         for s in range(n)])

    def _plate_gap(self, sim):
        """Gap (mm) of VP_PIP to the PP head: surface distance, or -depth when pressed."""
        if self.pair_vp >= 0 and sim.ev.pair_depth[self.pair_vp] > 0:
            return -float(sim.ev.pair_depth[self.pair_vp])
        if self._gap_meshes is None:
            m = self.m
            self._gap_meshes = [m.meshes[m.body_mesh[self.b[name]]].arrays() for name in ("vp_pip", "pp")]
        a, b = self.b["vp_pip"], self.b["pp"]
        Ra = quat_to_mat(sim.q[a])
        # the PP mesh placed in the plate's frame
        R = Ra.T @ quat_to_mat(sim.q[b])
        t = Ra.T @ (sim.x[b] - sim.x[a])
        d, ta, tb = surface_distance(*self._gap_meshes, R, t, *self._gap_hint)
        self._gap_hint = (ta, tb)
        return float(d)

    def __call__(self, sim) -> dict:
        rot = {k: quat_to_mat(sim.q[b]) for k, b in self.b.items()}
        out = {}
        if self.fdp >= 0:
            P = self._fdp_points(sim)
            seg = np.linalg.norm(np.diff(P, axis=0), axis=1)     # seg[i] = l(i+1 - i+2), 1-based
            dip = seg[0] + seg[2]
            pip = seg[6] + seg[8]
            if self._ref is None:
                self._ref = (sim.ev.joint_pos[self.slide] if self.slide >= 0 else 0.0, dip, pip)
            exc = (sim.ev.joint_pos[self.slide] - self._ref[0]) if self.slide >= 0 else 0.0
            out.update({"excursion_mm": exc, "excursion_pip_mm": self._ref[2] - pip,
                        "excursion_dip_mm": self._ref[1] - dip})
        for j, (p, d) in {"pip": ("pp", "mp"), "dip": ("mp", "dp")}.items():
            f, a, r = joint_angles(rot[p], rot[d])
            out.update({f"{j}_flexion_deg": f, f"{j}_abduction_deg": a, f"{j}_rotation_deg": r})
        for j, off in axis_offsets(self.axes, sim.x, sim.q).items():
            out[f"{j}_axis_offset_mm"] = off
        if self.hinge >= 0:
            # plate flexion relative to PP (plate frame parallel to PP's at the assembly)
            out["vp_pip_angle_deg"] = joint_angles(rot["pp"], rot["vp_pip"])[0]
            out["vp_pip_gap_mm"] = self._plate_gap(sim)
        return out
