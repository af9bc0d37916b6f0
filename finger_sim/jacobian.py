"""Approximate Newton Jacobian of the implicit step, assembled from the force elements.

Every element is linearised as springs and dampers acting on relative point motion
along known directions (contact normal, path segments, joint axes). For one such
direction with generalised row G (relative velocity = G u), stiffness k and damping c,
    dF/du_{n+1} = -G^T G (theta dt k + c)
so the step's Jacobian is
    J = M / dt + theta * sum G^T G (theta dt k + c)          (M: m I3, I_world per body)
Terms: contact pieces (k = K e x^(e-1) along n, damping C while pressed), path
elements (axial dT/dL on the total length, geometric T / L_s across each segment),
penalty joints (k, c per constrained direction; kr, cr per constrained rotation).
It costs one pass over the elements instead of one force evaluation per degree of
freedom, and Newton on the true residual still converges (to a fixed point of the
exact equations); the finite-difference Jacobian remains available as a check.
"""
from __future__ import annotations

import numpy as np

from .contact.law import damping_ramp
from .forces.ligament import ligament_tension
from .forces.spring import spring_tension
from .quat import quat_to_mat


def _perp_basis(n):
    a = np.array([1.0, 0, 0]) if abs(n[0]) < 0.9 else np.array([0, 1.0, 0])
    e1 = np.cross(n, a)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(n, e1)


class JacobianAssembler:
    def __init__(self, model, free):
        self.m = model
        self.col = -np.ones(model.nbody, np.int64)   # first dof of each free body, -1 fixed
        for k, b in enumerate(free):
            self.col[b] = 6 * k
        self.ndof = 6 * len(free)

    def _row(self, i, ri, j, rj, n):
        """Generalised row of the relative velocity along n of point j (on body j) w.r.t. i."""
        G = np.zeros(self.ndof)
        ci, cj = self.col[i], self.col[j]
        if ci >= 0:
            G[ci:ci + 3] -= n
            G[ci + 3:ci + 6] -= np.cross(ri, n)
        if cj >= 0:
            G[cj:cj + 3] += n
            G[cj + 3:cj + 6] += np.cross(rj, n)
        return G

    def _rot_row(self, i, j, e):
        G = np.zeros(self.ndof)
        if self.col[i] >= 0:
            G[self.col[i] + 3:self.col[i] + 6] -= e
        if self.col[j] >= 0:
            G[self.col[j] + 3:self.col[j] + 6] += e
        return G

    def assemble(self, state, ev, dt, theta):
        m = self.m
        x, q, v, w = state
        J = np.zeros((self.ndof, self.ndof))
        rot = {}
        for b in range(m.nbody):
            rot[b] = quat_to_mat(q[b])
            c = self.col[b]
            if c >= 0:
                J[c:c + 3, c:c + 3] += m.body_mass[b] / dt * np.eye(3)
                R = rot[b]
                J[c + 3:c + 6, c + 3:c + 6] += R @ m.body_inertia[b] @ R.T / dt

        def add(G, k, c):
            s = theta * (theta * dt * k + c)
            if s != 0.0 and np.any(G):
                J[:, :] += s * np.outer(G, G)

        # contact pieces
        for p in range(len(m.pair_names)):
            i, j = m.pair_b1[p], m.pair_b2[p]
            K, e, C = m.pair_k[p], m.pair_e[p], m.pair_c[p]
            for k in range(int(ev.pair_npieces[p])):
                row = ev.pair_pieces[p, k]
                if row[15] <= 0.0:
                    continue
                p1, p2, n, xd = row[4:7], row[7:10], row[10:13], row[13]
                kn = K * e * xd ** (e - 1.0) if xd > 0 else (K if e == 1.0 else 0.0)
                Cn = C * damping_ramp(xd, m.pair_dmax[p])
                # body 1 is pushed along +n: relative motion of 1 w.r.t. 2 along -n closes it
                add(self._row(j, p2 - x[j], i, p1 - x[i], n), kn, Cn)
        # path elements
        for e_ in range(len(m.elem_names)):
            T = ev.elem_tension[e_]
            a, nn = m.elem_adr[e_], m.elem_num[e_]
            L, rate, l0 = ev.elem_len[e_], ev.elem_rate[e_], m.elem_l0[e_]
            kk = m.elem_k[e_] * m.elem_scale[e_]
            if m.elem_law[e_] == 1:
                _, dT, _ = ligament_tension(L, rate, l0, kk, m.elem_eps_star[e_], 0.0)
            else:
                _, dT, _ = spring_tension(L, rate, l0, kk, 0.0, m.elem_tension_only[e_] == 1)
            cdamp = m.elem_damping[e_] if T > 0 else 0.0
            pts = [x[m.path_body[a + s]] + rot[m.path_body[a + s]] @ m.path_pos[a + s] for s in range(nn)]
            Gtot = np.zeros(self.ndof)
            for s in range(nn - 1):
                bi, bj = m.path_body[a + s], m.path_body[a + s + 1]
                d = pts[s + 1] - pts[s]
                Ls = np.linalg.norm(d)
                if Ls < 1e-12:
                    continue
                u = d / Ls
                Gtot += self._row(bi, pts[s] - x[bi], bj, pts[s + 1] - x[bj], u)
                if T > 0:
                    for eperp in _perp_basis(u):
                        add(self._row(bi, pts[s] - x[bi], bj, pts[s + 1] - x[bj], eperp), T / Ls, 0.0)
            add(Gtot, dT, cdamp)
        # penalty joints
        for jn in range(len(m.joint_names)):
            i, j = m.joint_b1[jn], m.joint_b2[jn]
            R1 = rot[i]
            p2 = x[j] + rot[j] @ m.joint_a2[jn]
            n = R1 @ m.joint_axis1[jn]
            k, c, kr, cr = m.joint_k[jn], m.joint_c[jn], m.joint_kr[jn], m.joint_cr[jn]
            jt = m.joint_type[jn]
            if jt == 1:
                dirs = list(_perp_basis(n))
                if m.joint_drive[jn] == 1:
                    dirs.append(n)
            else:
                dirs = [np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), np.array([0, 0, 1.0])]
            for d in dirs:
                add(self._row(i, p2 - x[i], j, p2 - x[j], d), k, c)
            rdirs = list(_perp_basis(n)) if jt == 0 else [np.array([1.0, 0, 0]), np.array([0, 1.0, 0]),
                                                           np.array([0, 0, 1.0])]
            for d in rdirs:
                add(self._rot_row(i, j, d), kr, cr)
        return J
