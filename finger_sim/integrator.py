"""Implicit theta-method for free rigid bodies, Newton with an assembled Jacobian.

Why implicit: contact K = 1000 N/mm on bones of a few grams has a period of ~0.4 ms
and penalty joints are stiffer still, so an explicit scheme needs ~1e-5 s steps. The
reference tool used an implicit stiff integrator; so do we. Unknowns are the new
velocities u = (v, w) of every free body (COM velocity mm/s, world angular velocity
rad/s). With u_bar = (1 - theta) u_n + theta u_{n+1}:
    x_{n+1} = x_n + dt v_bar,      q_{n+1} = exp(dt w_bar) (x) q_n
    m (v_{n+1} - v_n)             = dt [(1 - theta) F_n + theta F_{n+1}]
    I_w(q_{n+1}) w_{n+1} - I_w(q_n) w_n = dt [(1 - theta) tau_n + theta tau_{n+1}]
The rotational balance is written for the world angular momentum, so a torque-free
body keeps it exactly (to the Newton tolerance). theta = 1 (implicit Euler, L-stable)
is the default for the stiff finger; theta = 0.5 (trapezoidal) conserves the energy
of linear oscillators, for dynamic checks. The Jacobian dr/du is assembled from the
elements (jacobian.py, one numba kernel, rebuilt every iteration) or, with
jacobian: fd, from one residual per degree of freedom, or with jacobian: hybrid the
elements' analytic terms plus the contact stiffness by finite differences of each pair
once per stiffness_every steps and after each failed step (jacobian.contact_stiffness:
the geometric stiffness of contact normals that turn as conforming surfaces slide, F / gap
sideways, which the analytic term lacks and without which Newton overshoots sideways once dt
is large); with contact_stiffness: analytic that stiffness is the exact derivative of each
pair's faceted loads (law.pair_stiffness, one overlap per pair instead of 6). A step whose
Newton has not converged in max_newton iterations (or, with no_descent: fail, whose
backtracking finds no descent) is retried at dt / retry_shrink (default 4); one that took
at most grow_newton iterations (default 6) lets dt grow by 1.5 up to dt_max (simulate.py).
A converged step keeps its current iterate: the update left is below the tolerance, so
applying it would cost one more force evaluation for nothing the tolerance can see. The
integrator scales nothing; the finger builder scales its masses (mass_scale,
params/finger.yaml) for quasi-static pulls.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from .dynamics import Evaluation, contact_caches, evaluate
from .jacobian import JacobianAssembler, body_radius, contact_stiffness
from .quat import quat_from_rotvec, quat_mul, quat_normalize, quat_to_mat


MAX_MOVE = 0.01  # mm (and rad, or mm at a body's radius) per Newton update: a fraction of contact depths


@njit(cache=True)
def trial_state(free, theta, dt, u_new, x, q, v, w, x1, q1, v1, w1):
    """x1, q1, v1, w1 (copies of the start state) <- the end of a step with new velocities
    u_new (6 per free body: v mm/s, w rad/s); u_bar = (1 - theta) u_n + theta u_new."""
    for k in range(free.shape[0]):
        b = free[k]
        vn = u_new[6 * k:6 * k + 3]
        wn = u_new[6 * k + 3:6 * k + 6]
        x1[b] = x[b] + dt * ((1 - theta) * v[b] + theta * vn)
        q1[b] = quat_normalize(quat_mul(quat_from_rotvec(dt * ((1 - theta) * w[b] + theta * wn)), q[b]))
        v1[b] = vn
        w1[b] = wn


@njit(cache=True)
def momentum_residual(free, mass, inertia, theta, dt, q, v, w, q1, v1, w1, f0, tau0, f1, tau1, r):
    """r (6 per free body) <- the step's momentum balance / dt: N, and N mm for the world
    angular momentum I_w(q) w, which a torque-free body keeps exactly."""
    for k in range(free.shape[0]):
        b = free[k]
        R0 = quat_to_mat(q[b])
        R1 = quat_to_mat(q1[b])
        L0 = R0 @ (inertia[b] @ (R0.T @ w[b]))
        L1 = R1 @ (inertia[b] @ (R1.T @ w1[b]))
        for i in range(3):
            r[6 * k + i] = mass[b] * (v1[b, i] - v[b, i]) / dt - ((1 - theta) * f0[b, i] + theta * f1[b, i])
            r[6 * k + 3 + i] = (L1[i] - L0[i]) / dt - ((1 - theta) * tau0[b, i] + theta * tau1[b, i])


class StepFailed(Exception):
    def __init__(self, msg, best=None):
        super().__init__(msg)
        self.best = best      # (state, |r|) of the best Newton iterate


class Integrator:
    def __init__(self, model, theta=None, newton_tol=None, max_newton=None):
        self.m = model
        cfg = model.integrator
        self.theta = float(theta if theta is not None else cfg["theta"])
        self.tol = float(newton_tol if newton_tol is not None else cfg["newton_tol"])
        self.max_newton = int(max_newton if max_newton is not None else cfg["max_newton"])
        self.pos_tol = float(cfg.get("position_tol", 0.0))
        self.res_tol = float(cfg.get("residual_tol", 0.0))
        self.jacobian_kind = cfg.get("jacobian", "analytic")
        self.free = model.free_bodies
        self.free_arr = np.asarray(self.free, np.int64)
        self.ndof = 6 * len(self.free)
        # per-dof residual tolerance: residual_tol (N) on forces, residual_tol_moment (N mm,
        # default the same number) on torques
        res_tol_m = cfg.get("residual_tol_moment")
        self.res_tol_dof = np.tile(np.repeat([self.res_tol, self.res_tol if res_tol_m is None
                                              else float(res_tol_m)], 3), len(self.free))
        self.assembler = JacobianAssembler(model, self.free)
        # per-dof limits of one Newton update: MAX_MOVE mm of translation and MAX_MOVE rad of
        # rotation, or with trust_rotation: radius MAX_MOVE mm at the body's radius. On the
        # finger a torque at the noise floor (~5 N mm) about a soft joint axis asked for
        # 0.01 rad, 0.1-0.2 mm at a phalanx's end, across many facets. (A ball in a socket,
        # free to spin, settles more slowly with it: the default stays rad.)
        self._move_lim = np.full(self.ndof, MAX_MOVE)
        if cfg.get("trust_rotation", "rad") == "radius":
            for k, b in enumerate(self.free):
                rad = body_radius(model, b)
                self._move_lim[6 * k + 3:6 * k + 6] = MAX_MOVE / rad if rad > 0.0 else np.inf
        self.mesh_packs = [mm.packed for mm in model.meshes]
        self.caches = contact_caches(model)
        self.ev = Evaluation(model)
        self._ev_trial = Evaluation(model)
        self._ev_best = Evaluation(model)      # loads of the best Newton iterate of the step
        self.J = None
        self.J_dt = None
        self.n_eval = 0
        self.n_jac = 0
        self.n_newton = 0
        self.n_contact_fd = 0   # contact-stiffness refreshes (jacobian: hybrid)
        self._Jc = 0.0
        self._Kc = None         # K_c - K_normal of the last contact-stiffness refresh
        self._Kc_age = 0        # steps since that refresh
        self.stiffness_every = int(cfg.get("stiffness_every", 1))
        self.analytic_contact = cfg.get("contact_stiffness", "analytic") == "analytic"
        self.no_descent = cfg.get("no_descent", "continue")

    # --- state <-> vector
    def pack(self, v, w):
        u = np.empty(self.ndof)
        for k, b in enumerate(self.free):
            u[6 * k:6 * k + 3] = v[b]
            u[6 * k + 3:6 * k + 6] = w[b]
        return u

    def evaluate(self, t, x, q, v, w, ev=None, jac=False):
        self.n_eval += 1
        return evaluate(self.m, t, x, q, v, w, ev or self.ev, self.mesh_packs, self.caches, jac)

    def _trial(self, state, dt, u_new):
        """Positions and velocities at the end of the step for new velocities u_new."""
        x, q, v, w = state
        x1, q1, v1, w1 = x.copy(), q.copy(), v.copy(), w.copy()
        trial_state(self.free_arr, self.theta, dt, u_new, x, q, v, w, x1, q1, v1, w1)
        return x1, q1, v1, w1

    def residual(self, t, state, dt, u_new, F_old, ev, jac=False):
        """r(u_new) / dt in N and N mm (momentum balance of the step); jac: with the pairs'
        static stiffness in ev.pair_jac."""
        x, q, v, w = state
        x1, q1, v1, w1 = self._trial(state, dt, u_new)
        self.evaluate(t + dt, x1, q1, v1, w1, ev, jac)
        r = np.empty(self.ndof)
        momentum_residual(self.free_arr, self.m.body_mass, self.m.body_inertia, self.theta, dt,
                          q, v, w, q1, v1, w1, F_old[0], F_old[1], ev.f, ev.tau, r)
        return r, (x1, q1, v1, w1)

    def jacobian(self, t, state, dt, u, F_old, r0):
        J = np.empty((self.ndof, self.ndof))
        ev = self._ev_trial
        # a small velocity perturbation keeps both the damping (velocity) and the
        # stiffness (position, theta dt eps) parts of the step well inside one smooth branch
        base = min(1e-6, 1e-8 / (self.theta * dt))
        for i in range(self.ndof):
            eps = base + 1e-8 * abs(u[i])
            up = u.copy()
            up[i] += eps
            rp, _ = self.residual(t, state, dt, up, F_old, ev)
            J[:, i] = (rp - r0) / eps
        self.n_jac += 1
        return J

    def _refresh_due(self):
        return self._Kc is None or self._Kc_age >= self.stiffness_every

    def _contact_correction(self, state, dt, jacs=None):
        """theta^2 dt (K_c - K_normal): the contact stiffness of each pair, exact (contact_stiffness:
        analytic) or by finite differences (fd), with the geometric stiffness of turning normals
        that the assembler's normal-only term lacks, in place of that term; kept for the Newton iterations of a step,
        and for the next stiffness_every - 1 steps unless one fails (it changes with the
        pose far more slowly than the force, and costs ~6 pair evaluations per body, or none
        with contact_stiffness: analytic when the evaluation at state brought them: jacs)."""
        if self._refresh_due():
            x, q = state[0], state[1]
            a = self.assembler
            K_normal = (a.assemble(state, self.ev, 1.0, 1.0, static=True, contacts=True)
                        - a.assemble(state, self.ev, 1.0, 1.0, static=True, contacts=False))
            K_fd = contact_stiffness(self.m, self.mesh_packs, a.col, self.ndof, x, q, self.ev.pair_depth,
                                     caches=self.caches, pieces=self.ev.pair_pieces,
                                     npieces=self.ev.pair_npieces, analytic=self.analytic_contact, jacs=jacs)
            self.n_contact_fd += 1
            self._Kc, self._Kc_age = K_fd - K_normal, 0
        self._Kc_age += 1
        return self.theta ** 2 * dt * self._Kc

    def _keep_best(self):
        """Copy the loads of the current iterate (self.ev) as the best one's."""
        self._ev_best.copy_from(self.ev)

    def take_best(self):
        """Make the loads of the failed step's best iterate (StepFailed.best) the current ones,
        for a step accepted with that iterate: the same numbers as evaluating it again."""
        self.ev, self._ev_best = self._ev_best, self.ev

    def _update(self, r, u_scale, dt):
        """Newton update du of the current iterate (residual r), the body motion
        it makes, and whether the iterate counts as converged: the update is negligible in
        velocity, or in position (the contact force is only piecewise smooth -- quadrature,
        facets -- so the last digits of velocity can keep flipping while the pose is fixed),
        or the residual is within residual_tol (forces) and residual_tol_moment (torques)."""
        try:
            du = np.linalg.solve(self.J, -r)
        except np.linalg.LinAlgError:
            du = np.linalg.lstsq(self.J, -r, rcond=None)[0]
        move = self.theta * dt * np.abs(du)
        done = bool(np.all(np.abs(du) <= self.tol * u_scale) or np.all(move <= self.pos_tol)
                    or (self.res_tol > 0.0 and bool(np.all(np.abs(r) <= self.res_tol_dof))))
        return du, move, done

    def step(self, t, state, dt, F_old):
        """One step from the accepted state. Returns (new state, Evaluation at it, iterations)."""
        x, q, v, w = state
        u = self.pack(v, w)
        if self.ndof == 0:
            self.evaluate(t + dt, x, q, v, w)
            return (x, q, v, w), 0
        u_scale = np.abs(u) + 1.0
        fresh = False
        # the first iterate's evaluation brings the pairs' stiffness when a refresh is due
        with_jac = self.jacobian_kind == "hybrid" and self.analytic_contact and self._refresh_due()
        r, new = self.residual(t, state, dt, u, F_old, self.ev, jac=with_jac)
        if self.jacobian_kind in ("analytic", "hybrid"):
            self._Jc = (self._contact_correction(new, dt, self.ev.pair_jac if with_jac else None)
                        if self.jacobian_kind == "hybrid" else 0.0)
            self.J = self.assembler.assemble(new, self.ev, dt, self.theta) + self._Jc
            self.n_jac += 1
            fresh = True
        elif self.J is None or self.J_dt != dt:
            self.J = self.jacobian(t, state, dt, u, F_old, r)
            self.J_dt = dt
            fresh = True
        rn = float(np.abs(r).max())
        best = (new, rn)
        self._keep_best()
        for it in range(1, self.max_newton + 1):
            self.n_newton += 1
            du, move, done = self._update(r, u_scale, dt)
            if done:
                # the update left is below the tolerance (or the force is at its noise
                # floor): keep the current iterate, whose loads self.ev holds, rather than
                # pay one more evaluation for a change the tolerance calls negligible
                return new, it
            # trust region: one Newton update moves no body more than _move_lim
            worst = max((move / self._move_lim).max(), 1e-300)
            if worst > 1.0:
                du = du / worst
                move = move / worst
            # backtracking: a kink in the force (facets, quadrature) can make full
            # Newton updates cycle; halve the update until the residual decreases
            for _ in range(4):
                r_try, new_try = self.residual(t, state, dt, u + du, F_old, self.ev)
                rn_try = float(np.abs(r_try).max()) if np.all(np.isfinite(r_try)) else np.inf
                if rn_try < rn:
                    break
                du = 0.5 * du
                move = 0.5 * move
            else:
                # no descent even at 1/8 of the update. no_descent: fail -- the residual
                # sits on a jump of the force (an overlap piece splitting in two, the
                # finger's plates) that this dt cannot cross, and more iterations only
                # cycle; continue -- go on from the last update tried (a facet-scale kink,
                # which the next iterations usually get past: the socket scene)
                if self.no_descent == "fail":
                    break
                du = 2.0 * du       # the last update tried, whose residual is r_try
            u = u + du
            r, new, rn = r_try, new_try, rn_try
            if not np.isfinite(rn):
                break
            if rn < best[1]:
                best = (new, rn)
                self._keep_best()
            if it == 4 and not fresh:
                # slow convergence with an old Jacobian: refresh once
                self.J = self.jacobian(t, state, dt, u, F_old, r)
                fresh = True
            elif self.jacobian_kind in ("analytic", "hybrid"):
                # cheap to rebuild: follow contacts that open or close between iterates
                self.J = self.assembler.assemble(new, self.ev, dt, self.theta) + self._Jc
                self.n_jac += 1
        else:
            # the last update's iterate gets the same test (a solve, no force evaluation):
            # 40 of the default flexion's 280 failed steps had converged there
            if np.isfinite(rn) and self._update(r, u_scale, dt)[2]:
                return new, self.max_newton
        self.J = None
        self._Kc = None     # a failed step refreshes the contact stiffness for its retry (even
                            # one just refreshed: skipping that gave 472 failures, not 438)
        raise StepFailed(f"Newton did not converge at t = {t:.6g} s, dt = {dt:.3g} s", best)
