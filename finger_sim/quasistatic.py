"""Quasi-static equilibrium path: the free bodies at rest under the loads of each instant.

A quasi-static protocol (a slow tendon pull, a force hold) is a sequence of equilibria.
At pseudo-time t (which only schedules the drives and tables) every free body satisfies
    f_b(t, x, q) - c D (x - x_pred) = 0 (N),   tau_b(t, x, q) - ... = 0 (N mm, about the COM)
with all velocities zero, so inertia and damping vanish and nothing depends on masses or
on the ramp rate. c (`stabilization`, N/mm, default 0.5) is a weak spring to the pose
predicted from the previous increments (secant): like Abaqus's contact stabilisation it
keeps a body with no stiffness yet well posed; its largest force is kept in stab_force.
Unknowns per free body: d = (COM translation mm, world rotation vector rad), applied as
the SE(3) exponential so a hinge anchor on the screw axis stays put. Each solve is
Levenberg-Marquardt: (K + c D + lam D) d = r with K the element stiffness (jacobian.py,
static=True) plus the contact stiffness by finite differences of each pair (it carries
the geometric stiffness of the turning normals, which centres a ball in its socket),
D = diag(1, 1, 1, r^2, r^2, r^2) per body (r its radius), lam raised until no point
moves more than max_move mm, an update kept only if r^T D^-1 r falls (after one
second-order correction). Converged: every |f| <= force_tol and |tau| <= torque_tol.
Measured: the ball in its socket (10 N) rests at 0.009997 mm, centred to 4e-5 mm, in
0.5 s (the dynamic run takes 9 s). Limits: on the finger, bones float until the tendon
seats them and the faceted contact force has kinks; the solves stall there, so the
finger protocols use the dynamic integrator.
"""
from __future__ import annotations

import numpy as np

from .jacobian import body_radius, contact_stiffness
from .quat import quat_from_rotvec, quat_mul, quat_normalize, quat_to_mat, skew
from .simulate import Simulation, SimulationDiverged


LAM_MIN = 1e-6
STALL = 10.0    # a stalled solve is accepted within STALL x the tolerances


def _se3_v(th):
    """V(theta) of the SE(3) exponential: translation of the origin = V v."""
    phi2 = float(th @ th)
    Kx = skew(th)
    if phi2 < 1e-8:
        a, b = 0.5 - phi2 / 24.0, 1.0 / 6.0 - phi2 / 120.0
    else:
        phi = np.sqrt(phi2)
        a, b = (1.0 - np.cos(phi)) / phi2, (phi - np.sin(phi)) / (phi2 * phi)
    return np.eye(3) + a * Kx + b * (Kx @ Kx)


class EquilibriumFailed(RuntimeError):
    pass


class QuasiStaticSimulation(Simulation):
    """Drop-in for Simulation (same t, x, q, ev, run, advance_to) that follows equilibria."""

    def __init__(self, model, **options):
        super().__init__(model)
        cfg = model.integrator
        self.force_tol = float(options.get("force_tol", cfg.get("force_tol", 1e-3)))
        self.torque_tol = float(options.get("torque_tol", cfg.get("torque_tol", 1e-2)))
        self.max_move = float(options.get("max_move", cfg.get("max_move", 0.01)))
        self.dt0 = float(options.get("static_dt", cfg.get("static_dt", 0.02)))
        self.max_iter = int(options.get("max_iter", 100))
        self.v[:] = 0.0
        self.w[:] = 0.0
        self.free = model.free_bodies
        self.ndof = 6 * len(self.free)
        self.iterations = 0
        self.stab_force = 0.0
        self.stab_force_max = 0.0
        self._radius = np.array([body_radius(model, b) for b in self.free])
        self.stalled = 0
        self._lam = LAM_MIN
        self.stab = float(options.get("stabilization", cfg.get("stabilization", 0.5)))
        self._last = None       # (displacement of the last increment, its length)
        self._h = self.dt0

    # --- generalised displacement of the free bodies
    def _apply(self, x, q, d):
        """Move each body by the rigid motion exp(twist) of its update (rotation vector, COM
        translation): points on the twist's screw axis (a hinge anchor) stay on it exactly,
        where a straight-line COM update would pull a stiff penalty joint apart by r phi^2 / 2."""
        x1, q1 = x.copy(), q.copy()
        for k, b in enumerate(self.free):
            x1[b] = x[b] + _se3_v(d[6 * k + 3:6 * k + 6]) @ d[6 * k:6 * k + 3]
            q1[b] = quat_normalize(quat_mul(quat_from_rotvec(d[6 * k + 3:6 * k + 6]), q[b]))
        return x1, q1

    def _loads(self, t, x, q, ev=None):
        ev = ev or self.integ.ev
        self.integ.evaluate(t, x, q, self.v, self.w, ev)
        r = np.empty(self.ndof)
        for k, b in enumerate(self.free):
            r[6 * k:6 * k + 3] = ev.f[b]
            r[6 * k + 3:6 * k + 6] = ev.tau[b]
        return r

    def _move(self, d):
        """Largest point displacement (mm) of an update: rotations weighted by twice the
        radius of gyration (a 0.01 rad turn moves a plate's tip ~0.1 mm)."""
        dd = d.reshape(-1, 6)
        return max(float(np.abs(dd[:, :3]).max()), float((np.linalg.norm(dd[:, 3:], axis=1) * self._radius).max()))

    def _step(self, K, D, lam, r):
        """Update d = (K + lam D)^-1 r inside the trust region (no point moves more than
        max_move mm). The region is enforced by raising lam, not by scaling d: a stiff
        direction (a penalty joint 1e-5 mm off) keeps its full correction while the soft
        ones are held back. Returns (d, lam used)."""
        for _ in range(60):
            A = K + lam * D
            try:
                d = np.linalg.solve(A, r)
            except np.linalg.LinAlgError:
                d = np.linalg.lstsq(A, r, rcond=None)[0]
            big = self._move(d) / self.max_move
            if big <= 1.0:
                return d, lam
            lam = max(lam, 1e-6) * max(2.0, big)
        return d / big, lam

    def _note_stab(self, c, D, xr, qr, x, q):
        """Largest stabilisation force (N) on any body at the accepted equilibrium."""
        s = (c * (D @ self._displacement(xr, qr, x, q))).reshape(-1, 6)
        self.stab_force = float(np.linalg.norm(s[:, :3], axis=1).max(initial=0.0))
        self.stab_force_max = max(self.stab_force_max, self.stab_force)

    def _contact_stiffness(self, x, q):
        return contact_stiffness(self.m, self.integ.mesh_packs, self.integ.assembler.col, self.ndof,
                                 x, q, self.ev.pair_depth, caches=self.integ.caches,
                                 analytic=self.integ.analytic_contact)

    def _metric(self, q):
        """Levenberg-Marquardt / stabilisation metric: per body diag(1, 1, 1, r^2, r^2, r^2)
        with r the body's radius (mm), so lam and the stabilisation are stiffnesses (N/mm) at
        the body's points, the same for a light plate as for a bone (statics has no use for
        masses, and a mass metric would hold the heavy bones still while a plate moves)."""
        D = np.zeros((self.ndof, self.ndof))
        for k in range(len(self.free)):
            D[6 * k:6 * k + 3, 6 * k:6 * k + 3] = np.eye(3)
            D[6 * k + 3:6 * k + 6, 6 * k + 3:6 * k + 6] = np.eye(3) * self._radius[k] ** 2
        return D

    def _converged(self, r):
        f = r.reshape(-1, 6)
        return bool(np.all(np.abs(f[:, :3]) <= self.force_tol) and np.all(np.abs(f[:, 3:]) <= self.torque_tol))

    def solve(self, t, x, q, ref=None):
        """Equilibrium at pseudo-time t starting from (x, q). Returns (x, q, iterations).

        Solved: F(x) - c D (x - x_ref) = 0, the loads plus a weak stabilisation spring
        (c = `stabilization`, N/mm per unit of the metric D) tying each body to its pose
        at the previous increment x_ref. Like Abaqus's contact stabilisation it makes the
        problem well posed where a body has no stiffness yet (slack ligaments, a plate
        short of its condyle, a bone pushed off before its collaterals tighten); its force
        is reported (`stabilization_N`) and must stay small against the loads. Levenberg-
        Marquardt on (K + c D + lam D) d = r, each update accepted only if the residual
        falls, after a second-order correction when a rotation's second-order error
        loads a stiff penalty joint or contact."""
        xr, qr = (x, q) if ref is None else ref
        c = self.stab
        D = self._metric(q)

        def resid(x, q):
            r = self._loads(t, x, q)
            if c > 0.0:
                r = r - c * (D @ self._displacement(xr, qr, x, q))
            return r

        Dinv = np.linalg.inv(D)

        def norm(r):
            # merit r^T D^-1 r: for a large lam the update is D^-1 r / lam and this merit
            # falls for any symmetric K >= 0 (a tolerance-scaled norm need not)
            return float(r @ Dinv @ r) if np.all(np.isfinite(r)) else np.inf

        r = resid(x, q)
        rn = norm(r)
        lam = self._lam
        self.stab_force = 0.0
        for it in range(1, self.max_iter + 1):
            if self._converged(r):
                self._lam = lam
                self._note_stab(c, D, xr, qr, x, q)
                return x, q, it - 1
            K = self.integ.assembler.assemble((x, q, self.v, self.w), self.integ.ev, 1.0, 1.0, static=True,
                                              contacts=False)
            K = K + self._contact_stiffness(x, q) + c * D
            self.integ.n_jac += 1
            accepted = False
            while lam < 1e10:
                d, lam = self._step(K, D, lam, r)
                A = K + lam * D
                x1, q1 = self._apply(x, q, d)
                r1 = resid(x1, q1)
                rn1 = norm(r1)
                if not rn1 < rn and np.isfinite(rn1):
                    x2, q2 = self._apply(x1, q1, self._step(K, D, lam, r1)[0])
                    r2 = resid(x2, q2)
                    rn2 = norm(r2)
                    if rn2 < rn:
                        x1, q1, r1, rn1 = x2, q2, r2, rn2
                if rn1 < rn:
                    x, q, r, rn = x1, q1, r1, rn1
                    lam = max(lam / 4.0, LAM_MIN)
                    accepted = True
                    break
                if float(np.abs(d).max()) < 1e-12:
                    break      # no smaller update helps: a kink of the faceted contact force
                lam = max(lam, 1e-3) * 8.0
            if not accepted:
                break
        r = resid(x, q)         # loads reported at the returned state
        self._lam = LAM_MIN
        f = r.reshape(-1, 6)
        if (np.abs(f[:, :3]).max() <= STALL * self.force_tol
                and np.abs(f[:, 3:]).max() <= STALL * self.torque_tol):
            # a kink of the faceted contact force can leave a small residual no update
            # removes; accept it within STALL x the tolerances, and count it
            self.stalled += 1
            self._note_stab(c, D, xr, qr, x, q)
            return x, q, self.max_iter
        raise EquilibriumFailed(
            f"no equilibrium at t = {t:.6g}: residual |f| {np.abs(f[:, :3]).max():.3g} N, "
            f"|tau| {np.abs(f[:, 3:]).max():.3g} N mm (tolerances {self.force_tol:g} N, "
            f"{self.torque_tol:g} N mm)")

    def _displacement(self, x0, q0, x1, q1):
        from .quat import quat_conj, quat_to_rotvec
        d = np.empty(self.ndof)
        for k, b in enumerate(self.free):
            d[6 * k:6 * k + 3] = x1[b] - x0[b]
            d[6 * k + 3:6 * k + 6] = quat_to_rotvec(quat_mul(q1[b], quat_conj(q0[b])))
        return d

    def advance_to(self, t_target):
        h = self._h
        cfg = self.m.integrator
        while self.t < t_target - 1e-12:
            h = min(h, t_target - self.t)
            t1 = self.t + h
            x, q = self.x, self.q
            if self._last is not None:
                # secant predictor: the start and the stabilisation's reference, so the
                # stabilisation resists only departures from the path's smooth continuation
                d_prev, h_prev = self._last
                x, q = self._apply(x, q, d_prev * (h / h_prev))
            try:
                x1, q1, its = self.solve(t1, x, q, ref=(x, q))
            except EquilibriumFailed as exc:
                self.rejected += 1
                h = h / 2
                if h < cfg["dt_min"] * 1e3 or h < 1e-9 * max(1.0, t_target):
                    worst = int(np.argmax(self.ev.pair_depth)) if len(self.m.pair_names) else -1
                    pair = self.m.pair_names[worst] if worst >= 0 else None
                    raise SimulationDiverged(f"t = {self.t:.6g} s: quasi-static increment collapsed ({exc}); "
                                             f"deepest contact pair: {pair}", self.t, None, pair)
                continue
            self._last = (self._displacement(self.x, self.q, x1, q1), h)
            self.x, self.q = x1, q1
            self.t = t1
            self.steps += 1
            self.iterations += its
            self.check()
            if its <= 6:
                h = min(h * 1.5, self.dt0)
        self._h = h

    def kinetic_energy(self):
        return 0.0
