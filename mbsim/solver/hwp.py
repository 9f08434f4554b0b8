"""The HWP marcher: Hamilton's weak principle time elements, Newton–Raphson per step.

Python prepares the arrays and asks the compiled loop (:func:`mbsim.kernels.hwp.march`)
for a chunk of stored samples at a time; see :mod:`mbsim.solver.base` for the contract.
"""
from __future__ import annotations

import math

import numpy as np

from mbsim.assembly.elimination import plan
from mbsim.assembly.graph import Graph, build, dependent_joints
from mbsim.elements.registry import TYPES
from mbsim.kernels import hwp as K
from mbsim.kernels.crossing import DIRECTION
from mbsim.model.types import Model
from mbsim.solver.base import (FAILED, FINISHED, RUNNING, Chunk, Crossings, Marcher,
                               Status, step_count)

# Crossings are buffered per call of the compiled loop; when the buffer fills, the loop
# returns early and is called again, so this only bounds memory, never the count.
CROSSING_BUFFER = 4096
# A time section shorter than dt puts several points in a step (each from the step's interpolant);
# more than this many in one step is refused (the buffer must hold one step's points).
MAX_POINTS_PER_STEP = 100_000
# The sub-steps of a composition (order 4, 6) are solved to this relative tolerance, or the
# model's when tighter: their steps are long, their predictor poorer, and what simplified
# Newton leaves at the model's 1e-10 walks the energy (the chaotic seed case over 1,000 s at
# order 6, dt 0.05: 9.3e-10 at 1e-10, 6.5e-12 at 1e-12, 4.6e-13 at 1e-13, 7.3e-14 at 1e-14,
# in the same CPU time). Some sub-steps stop at the round-off floor just above it
# (counted, not warned about: the tolerance is the scheme's, not the user's).
COMPOSED_TOL = 1e-14


def section_arrays(model: Model, g: Graph) -> tuple:
    """The sections as the compiled loop takes them (:func:`mbsim.kernels.hwp.
    find_crossings`): an angle section by its joint's tracked slot, level and direction
    code, period 0; a time section by joint −1, its phase as the level, its period."""
    secs = model.sections
    return (np.array([-1 if s.is_time else g.tracked_slot(s.joint) for s in secs],
                     dtype=np.int64),
            np.array([s.phase if s.is_time else s.angle for s in secs], dtype=np.float64),
            np.array([0 if s.is_time else DIRECTION[s.direction] for s in secs],
                     dtype=np.int64),
            np.array([s.every for s in secs], dtype=np.float64))


class HWPMarcher(Marcher):
    """March a model with the HWP scheme (constant states, linear variations per element)."""

    method = "hwp"

    def __init__(self, model: Model, *, graph: Graph | None = None, order=None,
                 composition: str | None = None, summation: str | None = None):
        super().__init__(counters={})
        from mbsim.schemes import composition as compositions

        # a step is the composition's sub-steps (one for the paper's step, order 2)
        self.composition = compositions.get(order, composition)
        self.gamma = np.array(self.composition.gamma, dtype=np.float64)
        tol = model.simulation.tolerance
        self.newton_tol = tol if self.gamma.size == 1 else min(tol, COMPOSED_TOL)
        self.model = model
        self.graph = graph if graph is not None else build(model)
        g = self.graph
        self.plan = plan(g).arrays()
        sim = model.simulation
        self.n_total, self.dt_last = step_count(sim.t_start, sim.t_end, sim.dt)
        self.step = 0
        self.hist = np.zeros((self.gamma.size * K.history(g.elements, self.gamma.size), g.nz))
        self.hist[0] = g.z0
        self.n_hist = 1
        # the tracked coordinates (joint angles, bodies' orientations) and their rates
        self.theta, self.omega = g.tracked0()
        # the step before the last (its start's angles and rates, its length; 0: none yet):
        # a composition's sections are located on the quintic through both steps
        self._prev = np.zeros(2 * self.theta.size + 1)
        # a composition's compensated summation: what the states (positions and momenta,
        # leading z) lack of the exact solution below their last bit (derivation §18.7)
        self.summation = ("compensated" if self.gamma.size > 1 and summation != "plain"
                          else "plain")
        self.nst = 2 * g.layout.n_xi  # positions and momenta lead z; multipliers follow
        self._comp = np.zeros(self.nst if self.summation == "compensated" else 0)
        self.joint_tracked = g.joint_tracked()  # a joint's tracked slot
        self._joint_cols = (None if np.array_equal(self.joint_tracked, np.arange(g.nj))
                            else self.joint_tracked)  # None: the joints' slots are 0 … nj−1
        self._tracked_names = [""] * g.n_tracked  # slot -> the joint or body it tracks
        for name in [jt.name for jt in model.joints] + [b.name for b in model.bodies]:
            for slot in g.layout.tracked(name):
                self._tracked_names[slot] = name
        # the sections (mbsim.kernels.hwp.find_crossings): an angle section by its joint's
        # tracked slot, level and direction code, period 0; a time section by joint −1, its
        # phase in sec_angle, its period in sec_period
        secs = model.sections
        self.sec_joint, self.sec_angle, self.sec_dir, self.sec_period = section_arrays(
            model, g)
        # a time section shorter than dt puts several points in one step: the buffer holds
        # at least one step's worth (and room to spare), so a chunk always advances
        per_step = sum(math.ceil(sim.dt / s.every) + 1 for s in secs if s.is_time)
        if per_step > MAX_POINTS_PER_STEP:
            from mbsim.errors import MbsimError, Problem

            short = min((s for s in secs if s.is_time), key=lambda s: s.every)
            raise MbsimError(Problem(
                f"section '{short.name}' (every {short.every:g} s) would put about "
                f"{per_step:,} points in each step of dt = {sim.dt:g} s, more than "
                f"{MAX_POINTS_PER_STEP:,}", "give a longer period (the points inside a step "
                "all come from the step's interpolant), or a smaller dt",
                file=model.source_path or None, path=f"sections.{short.name}.every"))
        self.crossing_buffer = max(CROSSING_BUFFER, per_step + 16)
        self._counters = np.zeros(K.N_COUNTERS)
        # J: dissipated, input, then per drive or load its work and mean power (K.march)
        self.n_work = sum(len(s[0]) for t, s in zip(TYPES, g.elements) if t.work is not None)
        self._budget = np.zeros(2 + 2 * self.n_work)

    # -- checkpoints (resume) -------------------------------------------------------------
    def checkpoint(self) -> tuple[np.ndarray, np.ndarray]:
        """The whole marching state as (float64 vector, int64 vector), fixed sizes per model.

        Restoring it with :meth:`restore` continues bit for bit as if never stopped: the
        predictor history, joint angles and rates, counters, the energy budget (dissipated
        and input work so far) and the step index.
        """
        parts = [self.hist.ravel(), self.theta, self.omega, self._counters, self._budget]
        if self.gamma.size > 1:  # a composition: the step before, for its quintic, and the
            parts += [self._prev, self._comp]  # states' compensation
        return np.concatenate(parts), np.array([self.step, self.n_hist], dtype=np.int64)

    def restore(self, floats: np.ndarray, ints: np.ndarray) -> None:
        nh, nj = self.hist.size, self.theta.size
        floats = np.asarray(floats, dtype=np.float64)
        short = nh - self.hist.shape[1]  # a history of one row fewer: written before
        if self.hist.shape[0] > 4 and floats.size - short in (  # the quartic predictor
                2 * nj + K.C_MAXTURN, 2 * nj + K.N_COUNTERS, 2 * nj + K.N_COUNTERS + 2):
            floats = np.concatenate([floats[:short], np.zeros(nh - short), floats[short:]])
        if floats.size == nh + 2 * nj + K.C_MAXTURN:  # written before C_MAXTURN existed
            floats = np.concatenate([floats, np.zeros(K.N_COUNTERS - K.C_MAXTURN)])
        nb = self._budget.size
        if floats.size == nh + 2 * nj + K.N_COUNTERS:  # written before the energy budget
            floats = np.concatenate([floats, np.zeros(2)])
        npv = self._prev.size if self.gamma.size > 1 else 0
        nc = self._comp.size
        if nc and floats.size == nh + 2 * nj + K.N_COUNTERS + nb + npv:
            floats = np.concatenate([floats, np.zeros(nc)])  # written before compensation
        if floats.size != nh + 2 * nj + K.N_COUNTERS + nb + npv + nc or len(ints) != 2:
            raise ValueError("checkpoint does not match this model")
        if nc:
            self._comp[:] = floats[floats.size - nc:]
            floats = floats[:floats.size - nc]
        if npv:
            self._prev[:] = floats[floats.size - npv:]
            floats = floats[:floats.size - npv]
        self.hist[:] = floats[:nh].reshape(self.hist.shape)
        self.theta[:] = floats[nh:nh + nj]
        self.omega[:] = floats[nh + nj:nh + 2 * nj]
        self._counters[:] = floats[nh + 2 * nj:nh + 2 * nj + K.N_COUNTERS]
        self._budget[:] = floats[nh + 2 * nj + K.N_COUNTERS:]
        self.step, self.n_hist = int(ints[0]), int(ints[1])
        if self.step > self.n_total:
            raise ValueError(f"checkpoint at step {self.step} is past the run's "
                             f"{self.n_total} steps")
        self._publish_counters()

    def prepare(self) -> None:
        """Load (or, the first time ever, compile) the kernels for this model's array types.

        Calls the marching loop with nothing to do; numba compiles on the first call and
        caches to disk, so this separates that one-off cost from the run's own timing.
        """
        self.advance(1, _n_total=0)

    # -- contract ------------------------------------------------------------------------
    def initial_sample(self) -> Chunk:
        g = self.graph
        z = g.z0[None, :].copy()
        pos, vel = g.state(z)
        viol = g.violation(g.z0)
        nan = np.full((1, g.nj), np.nan)  # multipliers live on steps; none has been taken
        z[:, 2 * g.layout.n_xi:] = np.nan  # so what derives from them (a hinge's reaction) too
        th, w = self.theta[None, :].copy(), self.omega[None, :].copy()
        cols = self._joint_cols
        return Chunk(np.array([self.model.simulation.t_start]), pos, vel,
                     th if cols is None else th[:, cols], w if cols is None else w[:, cols],
                     nan, nan.copy(), np.zeros(1, np.int64),
                     np.array([viol]), self._budget[:1].copy(), self._budget[1:2].copy(),
                     z=z, tracked=th, tracked_rate=w, work=self._work(self._budget[None, :]))

    def advance(self, n_samples: int, _n_total: int | None = None
                ) -> tuple[Chunk, Crossings, Status]:
        n_total = self.n_total if _n_total is None else _n_total
        return self._chunk(n_samples, lambda out, cr: self._march(out, cr, n_total),
                           lambda: self.step >= n_total)

    def _march(self, out, cr, n_total):
        """One call of the compiled loop into the buffers ``out``, ``cr`` (from their first
        free row): ``(code, samples, crossings)``."""
        g, sim = self.graph, self.model.simulation
        nt = g.n_tracked
        code, self.step, got, nc, self.n_hist = K.march(
            self.hist, self.n_hist, self.theta, self.omega, self.step, n_total,
            sim.dt, self.dt_last, sim.t_start, sim.t_end, self.model.output.every,
            g.elements, g.zscale, g.rscale, self.newton_tol, sim.max_iterations, self.plan,
            self.sec_joint, self.sec_angle, self.sec_dir, self.sec_period, *out, *cr,
            self._counters, self._budget, self.gamma,
            self._prev[:nt], self._prev[nt:2 * nt], self._prev[2 * nt:], self._comp)
        return code, got, nc

    def _chunk(self, n_samples, march, done) -> tuple[Chunk, Crossings, Status]:
        """Up to ``n_samples`` samples by calling ``march(out, crossings)`` (the compiled
        loop, into the buffers from their first free row) until they are full, ``done()`` or
        a failure; the chunk, its crossings and the status."""
        g = self.graph
        nj = g.nj
        nt = g.n_tracked
        out_t = np.empty(n_samples)
        out_z = np.empty((n_samples, g.nz))
        out_th = np.empty((n_samples, nt))
        out_w = np.empty((n_samples, nt))
        out_it = np.empty(n_samples, dtype=np.int64)
        out_viol = np.empty(n_samples)
        out_e = np.empty((n_samples, self._budget.size))
        out_e[:] = self._budget  # the kernel writes it only when something dissipates
        rows = self.crossing_buffer
        c_sec = np.empty(rows, dtype=np.int64)
        c_t = np.empty(rows)
        c_th = np.empty((rows, nt))
        c_w = np.empty((rows, nt))
        crossings = []
        ns = 0
        code = K.OK
        while True:
            code, got, nc = march((out_t[ns:], out_z[ns:], out_th[ns:], out_w[ns:],
                                   out_it[ns:], out_viol[ns:], out_e[ns:]),
                                  (c_sec, c_t, c_th, c_w))
            ns += got
            if nc:
                crossings.append((c_sec[:nc].copy(), c_t[:nc].copy(), c_th[:nc].copy(),
                                  c_w[:nc].copy()))
            if code == K.INTERRUPT_BUFFER:
                if nc == 0:  # pragma: no cover - one step cannot fill the buffer
                    raise RuntimeError("crossing buffer too small for a single step")
                continue
            if code != K.OK or ns == n_samples or done():
                break
        self._publish_counters()
        pos, vel = g.state(out_z[:ns])
        lam, mu = g.multipliers(out_z[:ns])
        cols = self._joint_cols
        th, w = out_th[:ns], out_w[:ns]
        chunk = Chunk(out_t[:ns], pos, vel, th if cols is None else th[:, cols],
                      w if cols is None else w[:, cols],
                      lam, mu, out_it[:ns], out_viol[:ns], out_e[:ns, 0].copy(),
                      out_e[:ns, 1].copy(), z=out_z[:ns], tracked=th, tracked_rate=w,
                      work=self._work(out_e[:ns]))
        if crossings:
            cr = Crossings(*(np.concatenate(parts) for parts in zip(*crossings)))
            if cols is not None:
                cr = Crossings(cr.section, cr.time, cr.angle[:, cols], cr.rate[:, cols])
        else:
            cr = Crossings.empty(nj)
        return chunk, cr, self._status(code)

    # -- helpers ---------------------------------------------------------------------------
    def _work(self, budget: np.ndarray) -> np.ndarray:
        """Per drive or load (registry order): its cumulative work and mean power over the
        last step (n, n_w, 2), from budget rows (n, 2 + 2 n_w)."""
        return budget[:, 2:].reshape(len(budget), self.n_work, 2).copy()

    def _publish_counters(self) -> None:
        c = self._counters
        self.counters.update(order=self.composition.order, stages=self.composition.stages,
                             composition=self.composition.name, summation=self.summation)
        self.counters.update(steps=int(c[K.C_STEPS]), iterations=int(c[K.C_ITER]),
                             max_iterations=int(c[K.C_MAXITER]), max_violation=float(c[K.C_MAXVIOL]),
                             roundoff_steps=int(c[K.C_ROUNDOFF]),
                             substepped_steps=int(c[K.C_SUBSTEPPED]),
                             substeps=int(c[K.C_SUBSTEPS]),
                             pivoted_steps=int(c[K.C_PIVOTED]),
                             jacobians=int(c[K.C_JAC]), max_turn=float(c[K.C_MAXTURN]),
                             max_turn_joint=int(c[K.C_MAXTURN_JOINT]),
                             max_turn_of=(self._tracked_names[int(c[K.C_MAXTURN_JOINT])]
                                          if self._tracked_names else ""))

    def _failed_at(self):
        """Where a failed step started: its time, the words that say so, its state z."""
        sim = self.model.simulation
        t = sim.t_start + self.step * sim.dt
        return t, f"in the step from t = {t:.6g} s (step {self.step + 1} of " \
                  f"{self.n_total})", self.hist[0]

    def _status(self, code: int) -> Status:
        if code == K.OK:
            return Status(FINISHED if self.step >= self.n_total else RUNNING)
        sim = self.model.simulation
        t, at, state = self._failed_at()
        res, upd = self._counters[K.C_LAST_RES], self._counters[K.C_LAST_UPD]
        where = f"{at}, even split into {2 ** K.MAX_HALVINGS} sub-steps"
        joints = dependent_joints(self.graph, state, time=t)
        if joints:  # whatever the code: the constraints themselves lost rank
            return Status(FAILED, "singular-position",
                          f"the constraints of joints {', '.join(joints)} are dependent "
                          f"{at}: the mechanism is at a singular "
                          "position (a change point or dead point of a linkage, guides "
                          "that line up), where the joints do not determine its motion",
                          "start it with another pose or less energy so that it does not "
                          "reach this position, or change the lengths so that the linkage "
                          "has none (check Grashof's condition); a smaller dt does not "
                          "remove a singular position")
        if code == K.NEWTON_MAXITER:
            return Status(FAILED, "newton-maxiter",
                          f"Newton–Raphson did not converge {where}: after "
                          f"{sim.max_iterations} iterations the scaled residual is {res:.3g} "
                          f"and the last update {upd:.3g} (tolerance {sim.tolerance:.3g})",
                          "reduce simulation.dt (or --dt), raise simulation.max_iterations, "
                          "or loosen simulation.tolerance")
        if code == K.NEWTON_NONFINITE:
            return Status(FAILED, "newton-nonfinite",
                          f"Newton–Raphson produced NaN or infinity {where}",
                          "reduce simulation.dt (or --dt); check masses and lengths are "
                          "within a few orders of magnitude of each other")
        return Status(FAILED, "singular-jacobian",
                      f"the step's Jacobian is singular to working precision {where}",
                      "reduce simulation.dt (or --dt); check that no rod has collapsed")


class HWPAdaptiveMarcher(HWPMarcher):
    """HWP with step-size control: each step taken whole and as two halves (step doubling),
    the halves kept, the difference the error estimate (:func:`mbsim.kernels.hwp.
    march_adaptive`). Samples every ``dt · every`` (the model's output grid), each the end
    of a step; steps are never longer than that spacing."""

    method = "hwp-adaptive"

    def __init__(self, model: Model, *, graph: Graph | None = None, order=None,
                 composition: str | None = None, summation: str | None = None,
                 rtol: float = 1e-8, atol: float | None = None):
        super().__init__(model, graph=graph, order=order, composition=composition,
                         summation=summation)
        sim = model.simulation
        g = self.graph
        self.rtol = float(rtol)
        self.atol = float(self.rtol if atol is None else atol)
        self.out_dt = sim.dt * model.output.every
        self.n_out, _ = step_count(sim.t_start, sim.t_end, self.out_dt)
        self.n_done = 0  # samples stored after the initial one
        self.state = g.z0.astype(np.float64).copy()
        ng = self.gamma.size
        self._pz = np.zeros((3, ng, g.nz))  # the last half step's sub-steps: starts, ends, rates
        # t, the step to try (the output spacing), the last half step, the one before, t0,
        # span: the time over which the tolerance's error may accumulate
        # (the span stays the first run's when a resumed one goes further: the same
        # tolerance per second, so the resumed steps are the ones it would have taken)
        self.clock = np.array([sim.t_start, min(sim.dt, self.out_dt), 0.0, 0.0,
                               sim.t_start, max(sim.t_end - sim.t_start, 1e-300)])
        self._counters = np.zeros(K.N_COUNTERS_ADAPTIVE)
        # Newton converges well below the step's error: at most 1e-2 of rtol
        self.newton_tol = min(sim.tolerance, 1e-2 * self.rtol, COMPOSED_TOL)

    def checkpoint(self):
        floats = np.concatenate([self.state, self.clock, self._pz.ravel(), self.theta,
                                 self.omega, self._counters, self._budget, self._prev,
                                 self._comp])
        return floats, np.array([self.n_done, 0], dtype=np.int64)

    def restore(self, floats, ints) -> None:
        parts = [self.state, self.clock, self._pz.reshape(-1), self.theta, self.omega,
                 self._counters, self._budget, self._prev, self._comp]
        floats = np.asarray(floats, dtype=np.float64)
        n = sum(p.size for p in parts)
        if floats.size == n - self._comp.size:  # written before compensation
            floats = np.concatenate([floats, np.zeros(self._comp.size)])
        if floats.size != n or len(ints) != 2:
            raise ValueError("checkpoint does not match this model")
        at = 0
        for p in parts:
            p[:] = floats[at:at + p.size]
            at += p.size
        self.n_done = int(ints[0])
        self._publish_counters()

    def prepare(self) -> None:
        clock, state, n_done = self.clock.copy(), self.state.copy(), self.n_done
        self.n_done = self.n_out  # nothing to do: compiles (or loads) the loop
        self.advance(1)
        self.clock[:], self.state[:], self.n_done = clock, state, n_done

    def advance(self, n_samples: int, _n_total: int | None = None):
        return self._chunk(n_samples, self._march_adaptive, lambda: self.n_done >= self.n_out)

    def _march_adaptive(self, out, cr):
        g, sim = self.graph, self.model.simulation
        nt = g.n_tracked
        code, got, nc = K.march_adaptive(
            self.state, self.theta, self.omega, self.clock, self.n_done, self.n_out,
            sim.t_end, self.out_dt, g.elements, g.zscale, g.rscale, self.newton_tol,
            sim.max_iterations, self.plan, self.sec_joint, self.sec_angle, self.sec_dir,
            self.sec_period, *out, *cr, self._counters, self._budget, self.gamma,
            float(self.composition.order), self.nst, self.rtol, self.atol, self._pz[0],
            self._pz[1], self._pz[2], self._prev[:nt], self._prev[nt:2 * nt], self._comp)
        self.n_done += got
        return code, got, nc

    def _publish_counters(self) -> None:
        super()._publish_counters()
        c = self._counters
        self.counters.update(rejected_steps=int(c[K.C_REJECTED]), min_step=float(c[K.C_MIN_H]),
                             max_step=float(c[K.C_MAX_H]), max_error_ratio=float(c[K.C_ERR]))

    def _status(self, code: int) -> Status:
        if code == K.OK:
            return Status(FINISHED if self.n_done >= self.n_out else RUNNING)
        t = float(self.clock[0])
        if code == K.STEP_STALLED:
            return Status(FAILED, "step-stalled",
                          f"the step-size control rejected {K.MAX_REJECTS} steps in a row "
                          f"from t = {t:.6g} s (the last tried {self.clock[1]:.3g} s): the "
                          f"error estimate stays above rtol {self.rtol:g}",
                          "loosen --rtol or --atol, or use the fixed steps (--method hwp "
                          "--dt)")
        return super()._status(code)

    def _failed_at(self):
        t = float(self.clock[0])
        return t, f"in a step of {self.clock[1]:.3g} s from t = {t:.6g} s", self.state
