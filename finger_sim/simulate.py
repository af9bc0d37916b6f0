"""The run loop: adaptive implicit steps, output samples, divergence checks.

`Simulation(model).run(t_end, recorder)` advances from the model's initial state,
lands exactly on every output time, hands each sample to the recorder as it is
made, and stops with `SimulationDiverged` (time, body, contact pair or element)
when the state becomes non-finite, a penetration passes the limit, a body leaves
the bounding box or the step size collapses.
"""
from __future__ import annotations

import math
import time

import numpy as np
from numba import njit

from .contact.volume import STATUS_DEEP, STATUS_OVERFLOW
from .integrator import Integrator, StepFailed
from .quat import quat_to_mat


@njit(cache=True)
def _all_within(free, x, q, v, w, f, tau, box, max_speed, depth, max_depth, status, tension):
    """Whether every free body's state and loads are finite, inside the box and below the
    speed limit, every contact pair is within the depth limit and complete (status), and
    every element's tension is finite: Simulation.check's conditions, in one pass."""
    for b in free:
        for i in range(3):
            if not (math.isfinite(x[b, i]) and math.isfinite(v[b, i]) and math.isfinite(w[b, i])
                    and math.isfinite(f[b, i]) and math.isfinite(tau[b, i])):
                return False
            if abs(x[b, i]) > box:
                return False
        for i in range(4):
            if not math.isfinite(q[b, i]):
                return False
        if math.sqrt(v[b, 0] * v[b, 0] + v[b, 1] * v[b, 1] + v[b, 2] * v[b, 2]) > max_speed:
            return False
    for p in range(depth.shape[0]):
        if depth[p] > max_depth or status[p] == STATUS_DEEP or status[p] == STATUS_OVERFLOW:
            return False
    for e in range(tension.shape[0]):
        if not math.isfinite(tension[e]):
            return False
    return True


class SimulationDiverged(RuntimeError):
    def __init__(self, msg, t=None, body=None, pair=None):
        super().__init__(msg)
        self.t, self.body, self.pair = t, body, pair


class Simulation:
    def __init__(self, model, **integrator_options):
        self.m = model
        self.integ = Integrator(model, **integrator_options)
        self.t = 0.0
        self.x = model.body_x0.copy()
        self.q = model.body_q0.copy()
        self.v = model.body_v0.copy()
        self.w = model.body_w0.copy()
        self.steps = 0
        self.rejected = 0
        self.forced = 0      # steps accepted across a force discontinuity
        self.warnings: list[str] = []
        self.integ.evaluate(self.t, self.x, self.q, self.v, self.w)
        self._F = (self.integ.ev.f.copy(), self.integ.ev.tau.copy())
        self._depth = self.integ.ev.pair_depth.copy()
        self.check()

    @property
    def ev(self):
        return self.integ.ev

    @property
    def state(self):
        return self.x, self.q, self.v, self.w

    # --- derived quantities
    def frame_pose(self, b):
        """Pose of the user's body frame: (origin mm, quaternion wxyz)."""
        R = quat_to_mat(self.q[b])
        return self.x[b] - R @ self.m.body_com[b], self.q[b]

    def kinetic_energy(self):
        e = 0.0
        for b in self.m.free_bodies:
            R = quat_to_mat(self.q[b])
            Iw = R @ self.m.body_inertia[b] @ R.T
            e += 0.5 * self.m.body_mass[b] * self.v[b] @ self.v[b] + 0.5 * self.w[b] @ Iw @ self.w[b]
        return e

    def angular_momentum(self, about=np.zeros(3)):
        L = np.zeros(3)
        for b in self.m.free_bodies:
            R = quat_to_mat(self.q[b])
            Iw = R @ self.m.body_inertia[b] @ R.T
            L += Iw @ self.w[b] + self.m.body_mass[b] * np.cross(self.x[b] - about, self.v[b])
        return L

    def _all_well(self):
        """Whether check() passes (it runs every step; its per-body walk, which names what
        failed, cost ~100 us): the same conditions in one kernel."""
        lim, ev = self.m.limits, self.ev
        return bool(_all_within(self.integ.free_arr, self.x, self.q, self.v, self.w, ev.f, ev.tau, float(lim["box"]),
                                float(lim["max_speed"]), ev.pair_depth, float(lim["max_penetration"]),
                                ev.pair_status, ev.elem_tension))

    def check(self):
        if self._all_well():
            return
        m, lim = self.m, self.m.limits
        names = m.body_names
        for b in m.free_bodies:
            if not (np.all(np.isfinite(self.x[b])) and np.all(np.isfinite(self.q[b]))
                    and np.all(np.isfinite(self.v[b])) and np.all(np.isfinite(self.w[b]))):
                raise SimulationDiverged(f"t = {self.t:.6g} s: state of body {names[b]!r} is not finite",
                                         self.t, names[b])
            if np.max(np.abs(self.x[b])) > lim["box"]:
                raise SimulationDiverged(
                    f"t = {self.t:.6g} s: body {names[b]!r} left the bounding box "
                    f"(|x| > {lim['box']} mm) at {np.round(self.x[b], 3).tolist()}", self.t, names[b])
            sp = float(np.linalg.norm(self.v[b]))
            if sp > lim["max_speed"]:
                raise SimulationDiverged(f"t = {self.t:.6g} s: body {names[b]!r} speed {sp:.3g} mm/s "
                                         f"exceeds {lim['max_speed']} mm/s", self.t, names[b])
        for b in m.free_bodies:
            if not (np.all(np.isfinite(self.ev.f[b])) and np.all(np.isfinite(self.ev.tau[b]))):
                raise SimulationDiverged(f"t = {self.t:.6g} s: load on body {names[b]!r} is not finite",
                                         self.t, names[b])
        for p, name in enumerate(m.pair_names):
            d = self.ev.pair_depth[p]
            if d > lim["max_penetration"]:
                raise SimulationDiverged(
                    f"t = {self.t:.6g} s: contact pair {name!r} ({names[m.pair_b1[p]]} - "
                    f"{names[m.pair_b2[p]]}) penetration {d:.4g} mm exceeds {lim['max_penetration']} mm",
                    self.t, names[m.pair_b1[p]], name)
            if self.ev.pair_status[p] == STATUS_DEEP:
                raise SimulationDiverged(f"t = {self.t:.6g} s: contact pair {name!r}: overlap region "
                                         "floods the mesh (deep penetration)", self.t, None, name)
            if self.ev.pair_status[p] == STATUS_OVERFLOW:
                raise SimulationDiverged(f"t = {self.t:.6g} s: contact pair {name!r}: incomplete overlap "
                                         "(more crossings or pieces than the kernel holds: deep penetration)",
                                         self.t, None, name)
        for e, name in enumerate(m.elem_names):
            if not math.isfinite(self.ev.elem_tension[e]):
                raise SimulationDiverged(f"t = {self.t:.6g} s: element {name!r} tension is not finite", self.t)

    def advance_to(self, t_target):
        cfg = self.m.integrator
        dt = getattr(self, "_dt", cfg["dt"])
        while self.t < t_target - 1e-12:
            h = min(dt, t_target - self.t)
            try:
                new, iters = self.integ.step(self.t, self.state, h, self._F)
            except StepFailed as exc:
                if (exc.best is not None and np.isfinite(exc.best[1])
                        and (h <= cfg["dt_force"] or exc.best[1] <= cfg["stall_tol"])
                        and all(np.all(np.isfinite(a)) for a in exc.best[0])):
                    # a force discontinuity (a contact piece appearing, a closest point
                    # switching facet) has no implicit solution: step across it with the
                    # best iterate, with its own loads (kept by the integrator).
                    # So is a Newton that stalled within stall_tol: the faceted force's
                    # kinks set a floor under the residual that a smaller dt does not lower
                    new, iters = exc.best[0], self.integ.max_newton
                    self.integ.take_best()
                    self.forced += 1
                else:
                    self.rejected += 1
                    dt = h / cfg["retry_shrink"]
                    if dt < cfg["dt_min"]:
                        worst = int(np.argmax(self.ev.pair_depth)) if len(self.m.pair_names) else -1
                        pair = self.m.pair_names[worst] if worst >= 0 else None
                        bad = [self.m.body_names[b] for b in self.m.free_bodies
                               if not (np.all(np.isfinite(self.ev.f[b])) and np.all(np.isfinite(self.ev.tau[b])))]
                        body = bad[0] if bad else None
                        what = f"non-finite load on body {body!r}" if bad else f"deepest contact pair: {pair}"
                        raise SimulationDiverged(
                            f"t = {self.t:.6g} s: step size collapsed below {cfg['dt_min']:.3g} s ({exc}); "
                            f"{what}", self.t, body, pair)
                    continue
            grow = np.max(self.ev.pair_depth - self._depth, initial=0.0)
            if grow > cfg["max_depth_step"] and h > cfg["dt_min"]:
                # a contact closed faster than the step can resolve: retry smaller
                self.rejected += 1
                dt = max(h * min(0.5, 0.8 * cfg["max_depth_step"] / grow), cfg["dt_min"])
                continue
            self.x, self.q, self.v, self.w = new
            self._depth = self.ev.pair_depth.copy()
            self.t += h
            self.steps += 1
            self._F = (self.ev.f.copy(), self.ev.tau.copy())
            self.check()
            if iters <= cfg["grow_newton"] and h == dt:
                dt = min(dt * 1.5, cfg["dt_max"])
        self._dt = dt

    def run(self, t_end=None, recorder=None, output_dt=None, progress=None, stop=None):
        """Advance to t_end, sampling every output_dt (and at t_end). `stop(sim)` is asked
        after each sample; a non-empty answer ends the run early and is kept in `stopped`."""
        cfg = self.m.integrator
        t_end = cfg["t_end"] if t_end is None else t_end
        odt = output_dt or cfg["output_dt"]
        wall = time.perf_counter()
        self.stopped = None
        if recorder is not None:
            recorder.sample(self)
        i = 0
        while self.t < t_end - 1e-12 * max(1.0, t_end):
            i += 1
            self.advance_to(min(i * odt, t_end))
            if recorder is not None:
                recorder.sample(self)
            if progress is not None:
                progress(self.t, t_end)
            if stop is not None:
                self.stopped = stop(self) or None
                if self.stopped:
                    break
        self.wall_time = time.perf_counter() - wall
        return self
