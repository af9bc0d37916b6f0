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
from numba import njit

from .contact.law import damping_ramp, static_pair_loads
from .contact.volume import MAX_PIECES, PIECE_COLS
from .forces.ligament import ligament_tension
from .forces.spring import spring_tension
from .quat import quat_from_rotvec, quat_mul, quat_normalize, quat_to_mat, skew

FD_STEP = 2e-4   # mm, finite-difference step of the contact stiffness at the farthest point


def body_radius(model, b):
    """mm, about the farthest point of body b from its COM (twice its radius of gyration)."""
    return 2.0 * np.sqrt(np.trace(model.body_inertia[b]) / (2.0 * model.body_mass[b]))


def _second_body_columns(K, w0, c1, c2, r):
    """K's columns for body 2 of a pair of two free bodies from body 1's (already in K).
    The loads depend on the relative pose only, so moving body 2 by (a, theta about its COM)
    is moving body 1 by (-a - theta x r, -theta), r = c1 - c2, followed by a rigid motion of
    both that turns every force and torque by theta:
        dW/da = -dW/dd1_trans,   dW/dtheta_k = e_k x W0 - dW/dd1_trans (e_k x r) - dW/dd1_rot_k
    (K = -dW/dd, so the signs flip with it)."""
    D1t = K[:, c1:c1 + 3].copy()   # -dW/dd1_trans
    D1r = K[:, c1 + 3:c1 + 6]      # -dW/dd1_rot
    K[:, c2:c2 + 3] = -D1t
    # e_k x a is column k of -[a]x (np.cross on 3-vectors in this loop cost ~0.5 ms a call)
    turn = np.zeros((K.shape[0], 3))          # column k: e_k x (each force and torque of W0)
    for c in (c1, c2):
        turn[c:c + 3] = -skew(w0[c:c + 3])
        turn[c + 3:c + 6] = -skew(w0[c + 3:c + 6])
    er = -skew(r)                             # column k: e_k x r
    for k in range(3):
        K[:, c2 + 3 + k] = -turn[:, k] - D1t @ er[:, k] - D1r[:, k]


def _add_pair_block(K, jac, f, tau, col, i1, i2, x):
    """K += -dW/dd of one pair from jac = dW/d(body 2's twist) (law.pair_stiffness, rows f1,
    tau1, f2, tau2): body 2's columns are -jac, body 1's follow from the loads' dependence on
    the relative pose alone (_second_body_columns with the bodies' roles swapped)."""
    K12 = np.zeros((12, 12))
    K12[:, 6:12] = -jac
    w0 = np.concatenate((f[i1], tau[i1], f[i2], tau[i2]))
    _second_body_columns(K12, w0, 6, 0, x[i2] - x[i1])
    for r, br in ((0, i1), (6, i2)):
        if col[br] < 0:
            continue
        for c, bc in ((0, i1), (6, i2)):
            if col[bc] >= 0:
                K[col[br]:col[br] + 6, col[bc]:col[bc] + 6] += K12[r:r + 6, c:c + 6]


def contact_stiffness(model, mesh_packs, col, ndof, x, q, depth, step=FD_STEP, caches=None, full=False,
                      pieces=None, npieces=None, analytic=False, jacs=None):
    """K = -dW/dd (N/mm, N/rad, N mm/mm, N mm/rad) of the contact loads at rest, by one-sided
    finite differences of each pair alone (6 per free body of the pair), d = (COM
    translation mm, world rotation vector rad) per free body. Unlike the normal-only analytic
    term it has the geometric stiffness of the contact normals turning as surfaces slide (a
    ball centring in its socket: F / gap sideways; a condyle in its facet); the step, `step`
    mm at the body's farthest point, spans the facet-scale kinks of the force: a secant.
    `depth` (per pair, mm) skips pairs that are apart. A pair of two free bodies is
    differenced on its first body only and the second's columns follow from the loads'
    dependence on the relative pose alone (_second_body_columns); full=True differences both.
    pieces, npieces: the pairs' pieces as an evaluation at exactly (x, q) reported them
    (Evaluation.pair_pieces, pair_npieces); the loads at the pose itself then come from
    them (law.static_pair_loads, the same numbers) instead of one more overlap per pair.
    analytic=True: each pair's stiffness is the exact derivative of its faceted loads instead
    (law.pair_stiffness: one overlap per pair, not 6; it agrees with these differences to
    ~1e-3 as the step goes to 0), with the differences only for a pair it cannot take.
    jacs (npair, 12, 6), with pieces: those derivatives as an evaluation at exactly (x, q)
    reported them (Evaluation.pair_jac); then no overlap is computed again."""
    from .dynamics import pair_loads
    m = model
    K = np.zeros((ndof, ndof))
    rot = np.array([quat_to_mat(qq) for qq in q])
    zero = np.zeros_like(x)
    scratch = np.zeros((MAX_PIECES, PIECE_COLS + 2))
    # buffers of the ~18 perturbed pair calls of a refresh, and each body's turned
    # rotations (the same for all its pairs): Python's share of a refresh was ~0.5 ms
    f = np.zeros_like(x)
    tau = np.zeros_like(x)
    x1 = x.copy()
    r1 = rot.copy()
    wp = np.zeros(ndof)
    turned = {}

    def packed(f, tau, i1, i2, w):
        w[:] = 0.0
        for b in (i1, i2):
            if col[b] >= 0:
                w[col[b]:col[b] + 3] = f[b]
                w[col[b] + 3:col[b] + 6] = tau[b]
        return w

    jac = np.zeros((12, 6))
    for p in range(len(m.pair_names)):
        i1, i2 = m.pair_b1[p], m.pair_b2[p]
        cache = caches[p] if caches is not None else None
        if analytic and (col[i1] >= 0 or col[i2] >= 0):
            f[:] = 0.0
            tau[:] = 0.0
            if jacs is not None and pieces is not None:
                jac[:] = jacs[p]
                static_pair_loads(pieces[p], int(npieces[p]), i1, i2, m.pair_k[p], m.pair_e[p], x, f, tau)
            else:
                pair_loads(m, p, mesh_packs, x, rot, zero, zero, f, tau, scratch, cache, jac)
            if np.all(np.isfinite(jac)):      # NaN: a piece without derivative, or a degenerate facet
                if np.any(jac):
                    _add_pair_block(K, jac, f, tau, col, i1, i2, x)
                continue

        def wrench(xx, rr, w):
            f[:] = 0.0
            tau[:] = 0.0
            # at rest: no damping or friction force whatever the pair's C and mu
            pair_loads(m, p, mesh_packs, xx, rr, zero, zero, f, tau, scratch, cache)
            return packed(f, tau, i1, i2, w)

        if pieces is not None:
            f[:] = 0.0
            tau[:] = 0.0
            static_pair_loads(pieces[p], int(npieces[p]), i1, i2, m.pair_k[p], m.pair_e[p], x, f, tau)
            w0 = packed(f, tau, i1, i2, np.zeros(ndof))
        else:
            w0 = wrench(x, rot, np.zeros(ndof))
        if not np.any(w0) and depth[p] <= 0.0:
            continue      # apart: no stiffness (a first touch is found by the residual)
        both = col[i1] >= 0 and col[i2] >= 0
        Kp = np.zeros((ndof, ndof))     # this pair's alone (its body-2 columns come from it)
        for b in ((i1,) if both and not full else (i1, i2)):
            c0 = col[b]
            if c0 < 0:
                continue
            if b not in turned:
                h_rot = step / body_radius(m, b)
                turned[b] = h_rot, []
                for a in range(3):
                    e = np.zeros(3)
                    e[a] = h_rot
                    turned[b][1].append(quat_to_mat(quat_normalize(quat_mul(quat_from_rotvec(e), q[b]))))
            h_rot, turns = turned[b]
            for a in range(6):
                if a < 3:
                    x1[b, a] += step
                    h = step
                else:
                    r1[b] = turns[a - 3]
                    h = h_rot
                Kp[:, c0 + a] -= (wrench(x1, r1, wp) - w0) / h
                x1[b] = x[b]
                r1[b] = rot[b]
        if both and not full:
            _second_body_columns(Kp, w0, col[i1], col[i2], x[i1] - x[i2])
        K += Kp
    return K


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

    def assemble(self, state, ev, dt, theta, static=False, contacts=True):
        """Step Jacobian dr/du (N s/mm, N mm s/rad per velocity unknown), or with
        static=True the stiffness -dF/dd of the loads with respect to a displacement d
        (translation mm, world rotation vector rad) at rest: sum k G^T G, no mass, no damping.
        The sums run in one numba kernel (`_assemble`)."""
        m = self.m
        x, q, v, w = state
        J = np.zeros((self.ndof, self.ndof))
        npair = len(m.pair_names) if contacts else 0
        _assemble(J, self.col, x, ev.rot, m.body_mass, m.body_inertia, dt, theta, static,
                  npair, m.pair_b1, m.pair_b2, m.pair_k, m.pair_e, m.pair_c, m.pair_dmax,
                  ev.pair_npieces, ev.pair_pieces,
                  m.elem_law, m.elem_k, m.elem_scale, m.elem_l0, m.elem_eps_star, m.elem_damping,
                  m.elem_tension_only, m.elem_adr, m.elem_num, m.path_body, m.path_pos,
                  ev.elem_tension, ev.elem_len, ev.elem_rate,
                  m.joint_type, m.joint_b1, m.joint_b2, m.joint_a2, m.joint_axis1, m.joint_k, m.joint_c,
                  m.joint_kr, m.joint_cr, m.joint_drive)
        drag = m.integrator.get("drag", 0.0)
        if drag > 0.0 and not static:   # F = -drag M u: dF/du = -drag M
            for b in m.free_bodies:
                c = self.col[b]
                J[c:c + 3, c:c + 3] += theta * drag * m.body_mass[b] * np.eye(3)
                J[c + 3:c + 6, c + 3:c + 6] += theta * drag * (ev.rot[b] @ m.body_inertia[b] @ ev.rot[b].T)
        return J


@njit(cache=True, inline="always")
def _perp(n, e1, e2):
    """e1, e2 <- unit vectors with (e1, e2, n) orthogonal (n unit)."""
    if abs(n[0]) < 0.9:
        a0, a1, a2 = 1.0, 0.0, 0.0
    else:
        a0, a1, a2 = 0.0, 1.0, 0.0
    e1[0] = n[1] * a2 - n[2] * a1
    e1[1] = n[2] * a0 - n[0] * a2
    e1[2] = n[0] * a1 - n[1] * a0
    e1 /= np.sqrt(e1 @ e1)
    e2[0] = n[1] * e1[2] - n[2] * e1[1]
    e2[1] = n[2] * e1[0] - n[0] * e1[2]
    e2[2] = n[0] * e1[1] - n[1] * e1[0]


@njit(cache=True, inline="always")
def _add_outer(J, idx, g, cnt, s):
    """J[idx, idx] += s g g^T over the first cnt entries (the rows' nonzero dofs)."""
    for u in range(cnt):
        for w_ in range(cnt):
            J[idx[u], idx[w_]] += s * g[u] * g[w_]


@njit(cache=True, inline="always")
def _add_row(J, col, i, ri, j, rj, n, s, idx, g):
    """J += s G^T G for the relative velocity along n of point rj (on j) w.r.t. ri (on i).
    idx, g: scratch of 12."""
    if s == 0.0:
        return
    cnt = 0
    ci = col[i]
    cj = col[j]
    if ci >= 0:
        for a in range(3):
            idx[cnt] = ci + a
            g[cnt] = -n[a]
            cnt += 1
        idx[cnt] = ci + 3
        g[cnt] = -(ri[1] * n[2] - ri[2] * n[1])
        idx[cnt + 1] = ci + 4
        g[cnt + 1] = -(ri[2] * n[0] - ri[0] * n[2])
        idx[cnt + 2] = ci + 5
        g[cnt + 2] = -(ri[0] * n[1] - ri[1] * n[0])
        cnt += 3
    if cj >= 0:
        for a in range(3):
            idx[cnt] = cj + a
            g[cnt] = n[a]
            cnt += 1
        idx[cnt] = cj + 3
        g[cnt] = rj[1] * n[2] - rj[2] * n[1]
        idx[cnt + 1] = cj + 4
        g[cnt + 1] = rj[2] * n[0] - rj[0] * n[2]
        idx[cnt + 2] = cj + 5
        g[cnt + 2] = rj[0] * n[1] - rj[1] * n[0]
        cnt += 3
    _add_outer(J, idx, g, cnt, s)


@njit(cache=True, inline="always")
def _add_rot(J, col, i, j, e, s, idx, g):
    if s == 0.0:
        return
    cnt = 0
    if col[i] >= 0:
        for a in range(3):
            idx[cnt] = col[i] + 3 + a
            g[cnt] = -e[a]
            cnt += 1
    if col[j] >= 0:
        for a in range(3):
            idx[cnt] = col[j] + 3 + a
            g[cnt] = e[a]
            cnt += 1
    _add_outer(J, idx, g, cnt, s)


@njit(cache=True)
def _assemble(J, col, x, rot, mass, inertia, dt, theta, static,
              npair, pb1, pb2, pk, pe, pc, pdmax, npieces, pieces,
              law, ek, escale, el0, eeps, edamp, etonly, adr, num, pbody, ppos, etens, elen, erate,
              jtype, jb1, jb2, ja2, jax1, jk, jc, jkr, jcr, jdrive):
    # scratch for the whole assembly: this kernel runs every Newton iteration, and small
    # arrays allocated per row and per path point were most of its time
    ndof = J.shape[0]
    idx = np.empty(max(12, ndof), np.int64)
    g = np.empty(max(12, ndof))
    ri = np.empty(3)
    rj = np.empty(3)
    n = np.empty(3)
    d = np.empty(3)
    u = np.empty(3)
    e1 = np.empty(3)
    e2 = np.empty(3)
    ea = np.empty(3)
    tmp = np.empty(3)
    gtot = np.empty(ndof)
    nmax = 1
    for e_ in range(law.shape[0]):
        nmax = max(nmax, num[e_])
    pts = np.empty((nmax, 3))
    nb = x.shape[0]
    for b in range(nb):
        c = col[b]
        if c >= 0 and not static:
            for a in range(3):
                J[c + a, c + a] += mass[b] / dt
            Iw = rot[b] @ inertia[b] @ rot[b].T
            for a in range(3):
                for bb in range(3):
                    J[c + 3 + a, c + 3 + bb] += Iw[a, bb] / dt

    def scale(k, cc):
        return k if static else theta * (theta * dt * k + cc)

    # contact pieces
    for p in range(npair):
        i = pb1[p]
        j = pb2[p]
        K = pk[p]
        e = pe[p]
        for k in range(npieces[p]):
            row = pieces[p, k]
            if row[15] <= 0.0:
                continue
            xd = row[13]
            if xd > 0:
                kn = K * e * xd ** (e - 1.0)
            else:
                kn = K if e == 1.0 else 0.0
            Cn = pc[p] * damping_ramp(xd, pdmax[p])
            for a in range(3):
                n[a] = row[10 + a]
                rj[a] = row[7 + a] - x[j, a]
                ri[a] = row[4 + a] - x[i, a]
            _add_row(J, col, j, rj, i, ri, n, scale(kn, Cn), idx, g)
    # path elements
    for e_ in range(law.shape[0]):
        T = etens[e_]
        a = adr[e_]
        nn = num[e_]
        kk = ek[e_] * escale[e_]
        if law[e_] == 1:
            _, dT, _ = ligament_tension(elen[e_], erate[e_], el0[e_], kk, eeps[e_], 0.0)
        else:
            _, dT, _ = spring_tension(elen[e_], erate[e_], el0[e_], kk, 0.0, etonly[e_] == 1)
        cd = edamp[e_] if T > 0 else 0.0
        for s_ in range(nn):
            bb = pbody[a + s_]
            np.dot(rot[bb], ppos[a + s_], tmp)
            for q_ in range(3):
                pts[s_, q_] = x[bb, q_] + tmp[q_]
        # axial term: G_tot = sum of segment rows (one tension along the whole path)
        gtot[:] = 0.0
        for s_ in range(nn - 1):
            bi = pbody[a + s_]
            bj = pbody[a + s_ + 1]
            for q_ in range(3):
                d[q_] = pts[s_ + 1, q_] - pts[s_, q_]
            Ls = np.sqrt(d @ d)
            if Ls < 1e-12:
                continue
            for q_ in range(3):
                u[q_] = d[q_] / Ls
                ri[q_] = pts[s_, q_] - x[bi, q_]
                rj[q_] = pts[s_ + 1, q_] - x[bj, q_]
            if col[bi] >= 0:
                c0 = col[bi]
                gtot[c0] -= u[0]
                gtot[c0 + 3] -= ri[1] * u[2] - ri[2] * u[1]
                gtot[c0 + 1] -= u[1]
                gtot[c0 + 4] -= ri[2] * u[0] - ri[0] * u[2]
                gtot[c0 + 2] -= u[2]
                gtot[c0 + 5] -= ri[0] * u[1] - ri[1] * u[0]
            if col[bj] >= 0:
                c0 = col[bj]
                gtot[c0] += u[0]
                gtot[c0 + 3] += rj[1] * u[2] - rj[2] * u[1]
                gtot[c0 + 1] += u[1]
                gtot[c0 + 4] += rj[2] * u[0] - rj[0] * u[2]
                gtot[c0 + 2] += u[2]
                gtot[c0 + 5] += rj[0] * u[1] - rj[1] * u[0]
            if T > 0:
                _perp(u, e1, e2)
                _add_row(J, col, bi, ri, bj, rj, e1, scale(T / Ls, 0.0), idx, g)
                _add_row(J, col, bi, ri, bj, rj, e2, scale(T / Ls, 0.0), idx, g)
        s_tot = scale(dT, cd)
        if s_tot != 0.0:
            cnt = 0
            for q_ in range(ndof):
                if gtot[q_] != 0.0:
                    idx[cnt] = q_
                    g[cnt] = gtot[q_]
                    cnt += 1
            _add_outer(J, idx, g, cnt, s_tot)
    # penalty joints
    for jn in range(jtype.shape[0]):
        i = jb1[jn]
        j = jb2[jn]
        np.dot(rot[j], ja2[jn], tmp)
        np.dot(rot[i], jax1[jn], n)
        _perp(n, e1, e2)
        for q_ in range(3):
            tmp[q_] = x[j, q_] + tmp[q_]       # p2, the joint point on body j
            ri[q_] = tmp[q_] - x[i, q_]
            rj[q_] = tmp[q_] - x[j, q_]
        sl = scale(jk[jn], jc[jn])
        sr = scale(jkr[jn], jcr[jn])
        if jtype[jn] == 3:
            # hold: the twist about n only (n turns with the parent: the kr tw [n]x term is left
            # out, as the weld's approximate block leaves out its own; exact at the held angle)
            _add_rot(J, col, i, j, n, sr, idx, g)
            continue
        if jtype[jn] == 1:
            _add_row(J, col, i, ri, j, rj, e1, sl, idx, g)
            _add_row(J, col, i, ri, j, rj, e2, sl, idx, g)
            if jdrive[jn] == 1:
                _add_row(J, col, i, ri, j, rj, n, sl, idx, g)
        else:
            for a in range(3):
                ea[:] = 0.0
                ea[a] = 1.0
                _add_row(J, col, i, ri, j, rj, ea, sl, idx, g)
        if jtype[jn] == 0:
            _add_rot(J, col, i, j, e1, sr, idx, g)
            _add_rot(J, col, i, j, e2, sr, idx, g)
        else:
            for a in range(3):
                ea[:] = 0.0
                ea[a] = 1.0
                _add_rot(J, col, i, j, ea, sr, idx, g)
