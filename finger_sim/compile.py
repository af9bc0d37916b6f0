"""Validated spec + meshes -> Model: mass properties, COM frames, index tables, units."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import trimesh

from . import units
from .contact.geometry import ContactMesh
from .model import Model
from .quat import quat_from_euler_deg, quat_to_mat, quat_mul, quat_conj, quat_from_rotvec
from .spec import SpecError

JOINT_TYPES = {"revolute": 0, "prismatic": 1, "weld": 2, "hold": 3}
DAMPING_RATIO = 1.0  # penalty joints are critically damped against the lighter body


def primitive_mesh(m: dict) -> trimesh.Trimesh:
    """Generated shapes (mm): sphere, box, cylinder, socket (block with a spherical cavity)."""
    prim = m["primitive"]
    sub = int(m.get("subdivisions", 4))
    if prim == "sphere":
        return trimesh.creation.icosphere(subdivisions=sub, radius=m["radius"])
    if prim == "box":
        return trimesh.creation.box(extents=m["extents"])
    if prim == "cylinder":
        return trimesh.creation.cylinder(radius=m["radius"], height=m["height"], sections=16 * sub)
    if prim == "socket":
        # block whose top face is z = 0, with a spherical cavity of `inner_radius` centred at the origin
        ri = m["inner_radius"]
        outer = m["radius"]
        block = trimesh.creation.box(extents=[2 * outer, 2 * outer, outer])
        block.apply_translation([0, 0, -outer / 2])
        cavity = trimesh.creation.icosphere(subdivisions=sub + 1, radius=ri)
        return trimesh.boolean.difference([block, cavity], engine="manifold")
    raise ValueError(prim)


def body_contact_mesh(tm: trimesh.Trimesh, fixed: bool, name: str):
    """(ContactMesh, c): a body's mesh as the model holds it, in the body frame. A free body's
    frame is at its COM c (the mesh file's frame moved there), a fixed body's is the file's
    (c = 0). The builder's plate seat checks contact on exactly these meshes."""
    c = np.zeros(3) if fixed else np.array(tm.center_mass, float)
    return ContactMesh(tm.vertices - c, tm.faces, name=name), c


def load_mesh(m: dict, where: str) -> trimesh.Trimesh:
    if "file" in m:
        from .geometry.scan import load_bone_mesh
        try:
            T = m.get("transform")
            return load_bone_mesh(m["file"], units=m.get("units", "mm"),
                                  transform=None if T is None else np.asarray(T, float))
        except ValueError as e:
            raise SpecError([f"{where}.mesh.file: {e}"])
    return primitive_mesh(m)


def _orientation(b: dict) -> np.ndarray:
    if b.get("quaternion") is not None:
        q = np.array(b["quaternion"], float)
        return q / np.linalg.norm(q)
    if b.get("orientation") is not None:
        return quat_from_euler_deg(b["orientation"])
    return np.array([1.0, 0, 0, 0])


def _table(points) -> np.ndarray:
    return np.asarray(points, float).reshape(-1, 2)


def compile_scene(spec: dict, meta: dict | None = None) -> Model:
    """Build the Model from a validated scene spec (YAML units) -> internal units."""
    names = ["world"]
    mass = [0.0]
    inertia = [np.zeros((3, 3))]
    com = [np.zeros(3)]
    free = [0]
    mesh_idx = [-1]
    x0 = [np.zeros(3)]
    q0 = [np.array([1.0, 0, 0, 0])]
    v0 = [np.zeros(3)]
    w0 = [np.zeros(3)]
    meshes, mesh_user = [], []
    for name, b in spec["bodies"].items():
        tm = load_mesh(b["mesh"], f"bodies.{name}")
        if not tm.is_watertight:
            raise SpecError([f"bodies.{name}.mesh: mesh is not watertight; contact needs closed meshes"])
        vol = float(tm.volume)
        cmesh, c_local = body_contact_mesh(tm, b["fixed"], name)
        if b["fixed"]:
            m_, I_ = 0.0, np.zeros((3, 3))
        else:
            if b.get("density") is not None:
                rho = units.density_from_g_cm3(b["density"])
            else:
                rho = units.mass_from_g(b["mass"]) / vol
            m_ = rho * vol
            I_ = np.array(tm.moment_inertia, float) * rho * b.get("inertia_scale", 1.0)
        q = _orientation(b)
        R = quat_to_mat(q)
        origin = np.array(b["position"], float)
        names.append(name)
        mass.append(m_)
        inertia.append(I_)
        com.append(c_local)
        free.append(0 if b["fixed"] else 1)
        mesh_idx.append(len(meshes))
        meshes.append(cmesh)
        mesh_user.append(tm)
        x0.append(origin + R @ c_local)
        q0.append(q)
        v0.append(np.array(b["velocity"], float))
        w0.append(np.array(b["angular_velocity"], float) * units.DEGREE)
    x0, q0 = np.array(x0), np.array(q0)
    com = np.array(com)
    bidx = {n: i for i, n in enumerate(names)}

    def to_com_frame(bi: int, p_world) -> np.ndarray:
        return quat_to_mat(q0[bi]).T @ (np.asarray(p_world, float) - x0[bi])

    def body_point(bi: int, p_body) -> np.ndarray:
        """A point given in the user's body frame -> COM frame."""
        return np.asarray(p_body, float) - com[bi]

    tables = []
    # --- elements
    e_names, law, k, l0, es, damp, tonly, scale, adr, num, pb, pp = ([] for _ in range(12))
    from .forces.ligament import DEFAULT_DAMPING as LIG_DAMP
    for name, e in spec["elements"].items():
        if not e["enabled"]:
            continue
        e_names.append(name)
        law.append(1 if e["type"] == "ligament" else 0)
        k.append(e["stiffness"])
        es.append(e["eps_star"] or 0.0)
        damp.append(e["damping"] if e["damping"] is not None else (LIG_DAMP if e["type"] == "ligament" else 0.0))
        tonly.append(1 if e["tension_only"] else 0)
        scale.append(e["scale"])
        adr.append(len(pb))
        num.append(len(e["points"]))
        world_pts = []
        for pt in e["points"]:
            bi = bidx[pt["body"]]
            pb.append(bi)
            loc = body_point(bi, pt["point"])
            pp.append(loc)
            world_pts.append(x0[bi] + quat_to_mat(q0[bi]) @ loc)
        length = sum(np.linalg.norm(b_ - a_) for a_, b_ in zip(world_pts, world_pts[1:]))
        l0.append(length if e["rest_length"] == "initial" else e["rest_length"])
    # --- joints
    j_names, jt, jb1, jb2, ja1, ja2, jx1, jx2, jq, jk, jkr, jc, jcr, jdrv, jtab = ([] for _ in range(15))
    drives = {}
    for i, ld in enumerate(spec["loads"]):
        if ld["type"] in ("joint_displacement", "joint_force"):
            drives[ld["joint"]] = (1 if ld["type"] == "joint_displacement" else 2, ld["table"])
    for name, j in spec["joints"].items():
        b1, b2 = bidx[j["parent"]], bidx[j["child"]]
        anchor = np.array(j["anchor"] if j["anchor"] is not None else x0[b2], float)
        axis = np.array(j["axis"], float)
        axis /= np.linalg.norm(axis)
        R1, R2 = quat_to_mat(q0[b1]), quat_to_mat(q0[b2])
        qrel = quat_mul(quat_conj(q0[b1]), q0[b2])  # R2 = R1 Rrel at the initial pose
        if j["type"] in ("weld", "hold") and j.get("angle") is not None:
            # weld / hold rotated by `angle` about the axis from the initial pose
            qa = quat_from_rotvec(R1.T @ axis * j["angle"] * units.DEGREE)
            qrel = quat_mul(qa, qrel)
        j_names.append(name)
        jt.append(JOINT_TYPES[j["type"]])
        jb1.append(b1)
        jb2.append(b2)
        ja1.append(to_com_frame(b1, anchor))
        ja2.append(to_com_frame(b2, anchor))
        jx1.append(R1.T @ axis)
        jx2.append(R2.T @ axis)
        jq.append(qrel)
        jk.append(j["stiffness"])
        jkr.append(j["rotational_stiffness"])
        ms = [mass[b] for b in (b1, b2) if free[b]]
        m_eff = min(ms) if ms else 1.0
        Is = [np.trace(inertia[b]) / 3 for b in (b1, b2) if free[b]]
        I_eff = min(Is) if Is else 1.0
        jc.append(j["damping"] if j["damping"] is not None else 2 * DAMPING_RATIO * math.sqrt(j["stiffness"] * m_eff))
        jcr.append(j["rotational_damping"] if j["rotational_damping"] is not None
                   else 2 * DAMPING_RATIO * math.sqrt(j["rotational_stiffness"] * I_eff))
        if name in drives:
            kind, tab = drives[name]
            jdrv.append(kind)
            jtab.append(len(tables))
            tables.append(_table(tab))
        else:
            jdrv.append(0)
            jtab.append(-1)
    # --- contacts
    p_names, pb1, pb2, pk, pe, pc, pmu, pvt, pg, pn, pdm = ([] for _ in range(11))
    for ct in spec["contacts"]:
        p_names.append(ct["name"])
        pb1.append(bidx[ct["bodies"][0]])
        pb2.append(bidx[ct["bodies"][1]])
        pk.append(ct["stiffness"])
        pe.append(ct["exponent"])
        pc.append(ct["damping"])
        pmu.append(ct["friction"])
        pvt.append(ct["friction_velocity"])
        pg.append(ct["grid"])
        pn.append(1 if ct["normal"] == "smooth" else 0)
        pdm.append(ct.get("damping_depth", 0.01))
    # --- point forces
    fb, fp, fd, ff, ft = ([] for _ in range(5))
    for ld in spec["loads"]:
        if ld["type"] != "point_force":
            continue
        bi = bidx[ld["body"]]
        fb.append(bi)
        fp.append(body_point(bi, ld["point"]))
        d = np.array(ld["direction"], float)
        fd.append(d / np.linalg.norm(d))
        ff.append(1 if ld["frame"] == "body" else 0)
        ft.append(len(tables))
        tables.append(_table(ld["table"]))

    def arr(x, shape, dtype=float):
        a = np.array(x, dtype=dtype)
        return a.reshape(shape) if a.size == 0 else a

    integ = dict(spec["integrator"])
    return Model(
        body_names=names, body_mass=np.array(mass), body_inertia=np.array(inertia),
        body_com=com, body_free=np.array(free, np.int64), body_mesh=np.array(mesh_idx, np.int64),
        body_x0=x0, body_q0=q0, body_v0=np.array(v0), body_w0=np.array(w0),
        meshes=meshes, mesh_user=mesh_user,
        elem_names=e_names, elem_law=arr(law, (0,), np.int64), elem_k=arr(k, (0,)),
        elem_l0=arr(l0, (0,)), elem_eps_star=arr(es, (0,)), elem_damping=arr(damp, (0,)),
        elem_tension_only=arr(tonly, (0,), np.int64), elem_scale=arr(scale, (0,)),
        elem_adr=arr(adr, (0,), np.int64), elem_num=arr(num, (0,), np.int64),
        path_body=arr(pb, (0,), np.int64), path_pos=arr(pp, (0, 3)),
        joint_names=j_names, joint_type=arr(jt, (0,), np.int64), joint_b1=arr(jb1, (0,), np.int64),
        joint_b2=arr(jb2, (0,), np.int64), joint_a1=arr(ja1, (0, 3)), joint_a2=arr(ja2, (0, 3)),
        joint_axis1=arr(jx1, (0, 3)), joint_axis2=arr(jx2, (0, 3)), joint_qrel=arr(jq, (0, 4)),
        joint_k=arr(jk, (0,)), joint_kr=arr(jkr, (0,)), joint_c=arr(jc, (0,)), joint_cr=arr(jcr, (0,)),
        joint_drive=arr(jdrv, (0,), np.int64), joint_table=arr(jtab, (0,), np.int64),
        pair_names=p_names, pair_b1=arr(pb1, (0,), np.int64), pair_b2=arr(pb2, (0,), np.int64),
        pair_k=arr(pk, (0,)), pair_e=arr(pe, (0,)), pair_c=arr(pc, (0,)), pair_mu=arr(pmu, (0,)),
        pair_vt=arr(pvt, (0,)), pair_grid=arr(pg, (0,), np.int64),
        pair_normal=arr(pn, (0,), np.int64), pair_dmax=arr(pdm, (0,)),
        pf_body=arr(fb, (0,), np.int64), pf_point=arr(fp, (0, 3)), pf_dir=arr(fd, (0, 3)),
        pf_frame=arr(ff, (0,), np.int64), pf_table=arr(ft, (0,), np.int64),
        tables=tables, gravity=np.array(spec["gravity"], float), integrator=integ,
        limits=dict(spec["limits"]), name=spec.get("name", "scene"), meta=dict(meta or {}),
    )


def load_model(path: str | Path) -> Model:
    from .spec import load_scene
    spec = load_scene(path)
    return compile_scene(spec, meta={"source": str(path)})
