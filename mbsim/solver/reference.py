"""The reference marcher: the minimum-coordinate ODE of an open tree (or, for rigid bodies
with loops or sliders, an index-1 DAE), integrated by scipy.

This is the validation baseline for the HWP engine, as the seed paper compares HWP against
its Eq. (13). The ODE (a generalisation of Eq. 13 to any open tree of hinged point masses, with
gravity in any direction) and the exact multipliers ``λ`` are derived in
:mod:`mbsim.kernels.tree_ode`; this module drives a scipy ``OdeSolver`` step by step and turns
its dense output into the chunks of the :class:`~mbsim.solver.base.Marcher` contract.
A model with free bodies or force elements (``ElementType.reference = "force"``) is integrated
in the extended minimum coordinates of :mod:`mbsim.kernels.tree_forced` instead (NumPy, the
elements' forces as generalised forces Jᵀ F, their dissipated work as one more state); a
hinge-only tree keeps the compiled kernels (its results are unchanged, bit for bit).
A model with rigid bodies (format 2: :class:`~mbsim.model.types.RigidBody` on
:class:`~mbsim.model.types.Revolute` hinges, an open tree from ground) is integrated in its
joint angles by :mod:`mbsim.kernels.tree_rigid` (NumPy; ``docs/derivation.md`` §12); one with
a joint that closes a loop or a :class:`~mbsim.model.types.Prismatic` joint (slider, pin-slot)
as the index-1 DAE of :mod:`mbsim.kernels.dae_rigid` in absolute coordinates (x, y, φ) per
body (NumPy; §14), as is every model with drives (their rheonomic rows, §14a: the chunks
carry each drive's torque or force in HWP's λ slots, its work, integrated with the motion,
and its power, and their sum as the input). Their chunks also carry HWP's unknowns ``z``
and the tracked coordinates.

Design notes

* The scipy solver class is stepped directly (never ``solve_ivp`` with ``t_eval``), so memory
  stays constant for any run length. Each step's dense output is evaluated once, vectorised,
  at every stored sample time inside the step and at a few interior points used to locate
  section crossings.
* Samples lie at ``t_start + (i * every) * dt`` for ``i = 0, 1, …`` (step ``i * every`` of a
  fixed-step marcher with step ``dt``) and exactly at ``t_end`` as the last sample. The number
  of steps is :func:`mbsim.solver.base.step_count`'s (the HWP marcher's): ``ceil((t_end −
  t_start) / dt)`` with a ``1e-9`` relative slack, so a ``t_end``
  that is a multiple of ``dt`` up to rounding does not produce a sliver step.
* The state of the minimum-coordinate ODEs is exact on the constraint manifold by
  construction: ``violation`` and ``mu`` are zero and ``iterations`` is zero (there is no
  Newton solve). The DAE's is not (it is not projected): its ``violation`` is the largest
  |Φ| of its state (m), the drift a user should see; ``mu`` and ``iterations`` are zero.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.integrate

from mbsim.errors import MbsimError, Problem
from mbsim.kernels.crossing import (DIRECTION, level_index, levels_crossed, locate,
                                    section_level, time_first, time_slack)
from mbsim.kernels.dae_rigid import needs_dae, rigid_dae
from mbsim.kernels.tree_ode import tree_rhs, tree_samples
from mbsim.kernels.tree_rigid import is_rigid, rigid_tree
from mbsim.model.tree import joint_parents
from mbsim.model.types import GROUND, Model
from mbsim.solver.base import (FAILED, FINISHED, RUNNING, Chunk, Crossings, Marcher,
                               Status, step_count)

__all__ = ["ReferenceMarcher", "TreeArrays", "check_tree", "tree_arrays"]

INTEGRATORS = ("RK45", "DOP853", "Radau", "LSODA")
ATOL_PER_RTOL = 1e-2  # default atol = 1e-2 * rtol: angles and rates are O(1) rad, rad/s
SECTION_SUBPOINTS = 3  # interior points per step where section crossings are also looked for
ROOT_RTOL = 1e-13  # relative time tolerance of a located crossing (its bisection's bracket)
ROOT_XTOL = 1e-15  # absolute time tolerance (s), for crossings near t = 0
# The work bound: a run may take at most the larger of MAX_WORK integrator steps and
# WORK_PER_STEP per step of dt. From WORK_WARMUP integrator steps on, the steps the whole
# run would need at the pace so far are projected; a run projected over the bound fails at
# once ("stiff") instead of crawling for hours (an explicit integrator on a stiff mechanism
# takes steps of 1e-10 s). At ~15,000 integrator steps/s MAX_WORK is about a minute.
MAX_WORK = 1_000_000
WORK_PER_STEP = 1_000
WORK_WARMUP = 2_000


@dataclass(frozen=True)
class TreeArrays:
    """The model's tree as plain arrays for :mod:`mbsim.kernels.tree_ode` (see there)."""

    parent: np.ndarray  # (n,) int64, parent joint or -1
    ancestor: np.ndarray  # (n, n) int64
    child_body: np.ndarray  # (n,) int64
    child_mass: np.ndarray  # (n,) kg
    subtree_mass: np.ndarray  # (n,) kg
    length: np.ndarray  # (n,) m
    pivot: np.ndarray  # (n, 2) m, ground pivots (zeros elsewhere)
    gravity: np.ndarray  # (2,) m/s^2
    # (n_f,) int64: bodies no joint holds (held by forces only; two Cartesian coordinates)
    free: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    def rhs_args(self) -> tuple:
        """Arguments after ``y`` of :func:`~mbsim.kernels.tree_ode.tree_rhs`."""
        return (self.ancestor, self.subtree_mass, self.length, self.gravity)

    def sample_args(self) -> tuple:
        """Arguments after ``ys`` of :func:`~mbsim.kernels.tree_ode.tree_samples`."""
        return (self.parent, self.ancestor, self.child_body, self.child_mass,
                self.subtree_mass, self.length, self.pivot, self.gravity)


def tree_arrays(model: Model) -> TreeArrays:
    """Describe ``model`` as an open tree; raise :class:`MbsimError` if it is not one.

    Every body is the child of at most one joint (a body of none is *free*: the loader has
    checked a force holds it), and every joint's parent body the child of an earlier joint
    (the order of ``Model.joints``); no joint hangs from a free body.
    """
    n = len(model.joints)
    held = {jt.child for jt in model.joints}  # a body no joint holds is free (forces hold it)
    parent, child_body, problems, orphans = joint_parents(model)
    pivot = np.zeros((n, 2))
    for j, joint in enumerate(model.joints):
        where = f"joints.{joint.name}"
        if joint.parent == GROUND:
            if joint.at is None:
                problems.append(Problem("a joint on ground needs a pivot", "set 'at'",
                                        path=where))
            else:
                pivot[j] = joint.at
        elif j in orphans and joint.parent not in held:
            problems.append(Problem(
                f"joint hangs from body {joint.parent!r}, which no joint holds (a free body)",
                "the reference solver models a free body as two Cartesian coordinates with "
                "nothing hinged to it: run this model with --method hwp", path=where))
        elif j in orphans:
            problems.append(Problem(
                f"parent body {joint.parent!r} is not the child of an earlier joint",
                "order joints from ground outwards", path=where))
    acted = _bodies_forces_act_on(model)
    for body in model.bodies:
        if body.name not in held and body.name not in acted:
            problems.append(Problem(
                f"body {body.name!r} hangs from no joint and no force holds it",
                "the reference solver needs every body attached by a hinge or a force",
                path=f"bodies.{body.name}"))
    if problems:
        raise MbsimError(problems)
    ancestor = np.zeros((n, n), dtype=np.int64)
    for j in range(n):
        ancestor[j, j] = 1
        if parent[j] >= 0:
            ancestor[j] |= ancestor[parent[j]]
    child_mass = np.array([model.bodies[b].mass for b in child_body], dtype=float)
    free = np.array([i for i, b in enumerate(model.bodies) if b.name not in held],
                    dtype=np.int64)
    return TreeArrays(parent=parent, ancestor=ancestor, child_body=child_body,
                      child_mass=child_mass, subtree_mass=ancestor.T @ child_mass,
                      length=np.array([jt.length for jt in model.joints], dtype=float),
                      pivot=pivot, gravity=np.asarray(model.gravity, dtype=float), free=free)


def check_tree(model: Model) -> None:
    """Raise :class:`MbsimError` unless ``model``'s topology is one the reference integrates:
    an open tree of rigid bodies on hinges (:func:`mbsim.kernels.tree_rigid.rigid_tree`),
    rigid bodies on hinges and prismatic joints with loops (the DAE,
    :func:`mbsim.kernels.dae_rigid.rigid_dae`), or a tree of point masses on rods, with free
    bodies (:func:`tree_arrays`)."""
    if is_rigid(model) and needs_dae(model):
        rigid_dae(model)
    elif is_rigid(model):
        rigid_tree(model)
    else:
        tree_arrays(model)


class ReferenceMarcher(Marcher):
    """March a model by integrating its minimum-coordinate ODE with a scipy ``OdeSolver``.

    Parameters
    ----------
    model : Model
        An open tree (every body the child of at most one hinge; one of none is free, held by
        force elements, with nothing hinged to it); or rigid bodies on hinges and prismatic
        joints, loops allowed (the DAE of :mod:`mbsim.kernels.dae_rigid`).
    rtol : float
        Relative tolerance of the integrator.
    atol : float, optional
        Absolute tolerance (rad, rad/s); default ``1e-2 * rtol``.
    integrator : {"RK45", "DOP853", "Radau", "LSODA"}
        The scipy ``OdeSolver`` class that is stepped.
    dae : bool
        Integrate a format-2 open tree of hinges as the DAE too (a cross-check of the two
        formulations); loops and prismatic joints always are.

    Notes
    -----
    ``counters``: ``steps`` (integrator steps), ``nfev``, ``njev``, ``nlu`` (scipy's counts),
    ``crossings``, and ``iterations = max_iterations = 0``, ``max_violation = 0.0`` (exact;
    the DAE's: its largest drift |Φ| over the stored samples, m).
    """

    method = "reference"

    def __init__(self, model: Model, *, rtol: float = 1e-12, atol: float | None = None,
                 integrator: str = "DOP853", dae: bool = False):
        if integrator not in INTEGRATORS:
            raise ValueError(f"integrator: {integrator!r} is not one of {', '.join(INTEGRATORS)}")
        if not 0 < rtol < 1:  # also refuses nan and inf (an infinite rtol never steps on)
            raise MbsimError(Problem(f"rtol = {rtol!r} is not a relative tolerance",
                                     "give a number between 0 and 1, e.g. 1e-10", path="rtol"))
        atol = ATOL_PER_RTOL * rtol if atol is None else atol
        if not 0 < atol < math.inf:
            raise MbsimError(Problem(f"atol = {atol!r} is not an absolute tolerance",
                                     "give a positive finite number, e.g. 1e-12", path="atol"))
        self.model = model
        refuse_unsupported(model)
        self.rtol, self.atol, self.integrator = float(rtol), float(atol), integrator
        self.n = len(model.joints)
        # format 2 with loops or prismatic joints: the DAE of mbsim.kernels.dae_rigid
        self.dae = rigid_dae(model) if is_rigid(model) and (dae or needs_dae(model)) else None
        # rigid bodies on hinges at points (format 2): the ODE of mbsim.kernels.tree_rigid
        self.rigid = rigid_tree(model) if is_rigid(model) and self.dae is None else None
        fmt2 = self.rigid is not None or self.dae is not None
        self._layout = rigid_layout(model) if fmt2 else None
        self.tree = None if fmt2 else tree_arrays(model)
        # with free bodies or force elements: the extended ODE of mbsim.kernels.tree_forced
        # (NumPy); a hinge-only tree keeps the compiled tree_ode kernels, bit for bit
        self.forced = None if fmt2 else forced_tree(model, self.tree)
        self.nq = (self.dae.nq if self.dae is not None  # the DAE's absolute coordinates
                   else self.n if self.forced is None else self.forced.nq)  # minimum ones
        sim = model.simulation
        self.t_start, self.t_end, self.dt = float(sim.t_start), float(sim.t_end), float(sim.dt)
        self.every = int(model.output.every)
        n_steps, _ = step_count(self.t_start, self.t_end, self.dt)
        self.last_index = -(-n_steps // self.every)  # index of the sample at t_end
        self.max_work = max(MAX_WORK, WORK_PER_STEP * n_steps)  # integrator steps
        # angle sections by their joint, level and direction (None: a time section, which
        # is in _times by its index, phase and period)
        self._sections = [None if s.is_time else
                          (model.joint_index(s.joint), float(s.angle), DIRECTION[s.direction])
                          for s in model.sections]
        self._times = [(i, float(s.phase), float(s.every)) for i, s in enumerate(model.sections)
                       if s.is_time]
        ini = model.initial
        if self.dae is not None:
            self.y0 = self.dae.y0.copy()
        elif self.forced is None:
            self.y0 = np.concatenate([np.asarray(ini.angle, dtype=float),
                                      np.asarray(ini.rate, dtype=float)]
                                     + ([np.zeros(1)] if self.rigid is not None
                                        and self.rigid.applied is not None else []))
        else:
            self.y0 = self.forced.initial(ini.angle, ini.rate, ini.position, ini.velocity)
        self._scipy = None  # the scipy solver, made by prepare() (its setup calls tree_rhs)
        # interior points of a step where crossings are looked for too (none without sections)
        self._fractions = np.arange(1, SECTION_SUBPOINTS + 1) / (SECTION_SUBPOINTS + 1) \
            if any(self._sections) else np.zeros(0)
        self._dense = None  # dense output of the last step
        self._y_old = self.y0.copy()  # state at the start of the last step
        self._next = 1  # index of the next sample to return
        self._pending: list[tuple[int, float, np.ndarray]] = []  # crossings not yet returned
        self._status = Status(RUNNING)
        self.counters = {"steps": 0, "nfev": 0, "njev": 0, "nlu": 0, "crossings": 0,
                         "iterations": 0, "max_iterations": 0, "max_violation": 0.0}

    # -- public contract -------------------------------------------------------------------
    def prepare(self) -> None:
        """Load (or, the first time ever, compile) the kernels, so the run's timing excludes
        it: the scipy solver is made here (its setup calls ``tree_rhs``), and
        ``tree_samples`` is called once on the initial state."""
        self._solver  # noqa: B018 - made on first use
        if self.tree is not None and self.forced is None:
            tree_samples(self.y0[None, :].copy(), *self.tree.sample_args())

    @property
    def _solver(self):
        if self._scipy is None:
            if self.dae is not None:  # drives make it depend on t
                rhs = (lambda t, y, f=self.dae.rhs: f(y, t))
            elif self.rigid is not None:
                rhs = (lambda t, y, f=self.rigid.rhs: f(y))
            elif self.forced is None:
                args = self.tree.rhs_args()
                rhs = (lambda t, y: tree_rhs(y, *args))
            else:
                rhs = (lambda t, y, f=self.forced.rhs: f(y))
            self._scipy = getattr(scipy.integrate, self.integrator)(
                rhs, self.t_start, self.y0, self.t_end, rtol=self.rtol, atol=self.atol)
        return self._scipy

    def initial_sample(self) -> Chunk:
        """The state at ``t_start`` as a one-row chunk."""
        return self._chunk(np.array([self.t_start]), self.y0[None, :])

    def advance(self, n_samples: int) -> tuple[Chunk, Crossings, Status]:
        """Step until ``n_samples`` samples are stored, ``t_end`` is reached or a failure."""
        if n_samples < 1:
            raise ValueError(f"n_samples: must be >= 1, got {n_samples!r}")
        times: list[np.ndarray] = []
        states: list[np.ndarray] = []
        count = 0
        while count < n_samples and not self._status.done:
            if self._dense is not None:  # samples left inside the last step
                hi = min(self._last_index_before(self._solver.t), self._next + n_samples - count)
                if hi > self._next:
                    t = self._sample_times(self._next, hi)
                    times.append(t)
                    states.append(self._dense(t).T)
                    count += hi - self._next
                    self._next = hi
                    continue
            if self._next > self.last_index:
                self._status = Status(FINISHED)
                break
            count += self._step(n_samples - count, times, states)
        if self._next > self.last_index and not self._status.done:
            self._status = Status(FINISHED)
        t = np.concatenate(times) if times else np.zeros(0)
        y = np.concatenate(states) if states else np.zeros((0, len(self.y0)))
        until = t[-1] if (len(t) and not self._status.done) else np.inf
        return self._chunk(t, y), self._take_crossings(until), self._status

    # -- stepping --------------------------------------------------------------------------
    def _step(self, wanted: int, times: list, states: list) -> int:
        """Take one integrator step; store up to ``wanted`` samples, find crossings.

        Returns the number of samples stored (appended to ``times`` and ``states``).
        """
        solver = self._solver
        try:
            message = solver.step()
        except np.linalg.LinAlgError:  # the DAE's saddle system (a dead point of a linkage)
            self._dense = None
            self._status = Status(
                FAILED, "singular",
                f"the DAE's saddle system became singular near t = {solver.t:.9g} s: the "
                "joints' constraints are dependent there (a linkage at a dead point)",
                "run this model with --method hwp, or start it away from the dead point")
            return 0
        self.counters["steps"] += 1
        for key in ("nfev", "njev", "nlu"):
            self.counters[key] = int(getattr(solver, key, 0))
        if solver.status == "failed" or not np.all(np.isfinite(solver.y)):
            self._dense = None
            self._status = Status(
                FAILED, "integrator-failed",
                f"the {self.integrator} integrator failed at t = {solver.t:.9g} s "
                f"(t_end = {self.t_end:.9g} s): {message or 'non-finite state'}",
                "loosen rtol/atol, or try integrator='Radau' or 'LSODA' for a stiff mechanism")
            return 0
        t_old, t_new = solver.t_old, solver.t
        if self._too_much_work(t_new):
            self._dense = None
            return 0
        self._dense = dense = solver.dense_output()
        hi = min(self._last_index_before(t_new), self._next + wanted)
        t_samples = self._sample_times(self._next, hi)
        t_grid = t_old + (t_new - t_old) * self._fractions
        t_eval = np.concatenate([t_grid, t_samples])
        values = dense(t_eval).T if len(t_eval) else t_eval  # one vectorised evaluation
        if len(t_samples):
            times.append(t_samples)
            states.append(values[len(t_grid):])
            self._next = hi
        if self._times:
            self._find_times(dense, t_old, t_new)
        if any(self._sections):
            grid_t = np.concatenate([[t_old], t_grid, [t_new]])
            grid_y = np.concatenate([self._y_old[None], values[:len(t_grid)], solver.y[None]])
            self._find_crossings(dense, grid_t, grid_y,
                                 None if self.dae is None else self._joint_states)
        self._y_old = solver.y.copy()
        return len(t_samples)

    def _too_much_work(self, t: float) -> bool:
        """Fail (status ``stiff``) when the run would take more than ``max_work`` steps."""
        steps = self.counters["steps"]
        if steps < WORK_WARMUP:
            return False
        done = t - self.t_start
        projected = steps * (self.t_end - self.t_start) / done if done > 0 else math.inf
        if projected <= self.max_work:
            return False
        masses = [b.mass for b in self.model.bodies]
        fmt2 = self.dae or self.rigid
        lengths = (list(fmt2.lengths()) if fmt2 is not None
                   else [j.length for j in self.model.joints]) or [1.0]
        self._status = Status(
            FAILED, "stiff",
            f"too much work for the {self.integrator} integrator: {steps:,} steps reached only "
            f"t = {t:.6g} s, so the run to t_end = {self.t_end:g} s would take about "
            f"{_e(projected)} steps, more than the limit of {_e(self.max_work)} (the larger of "
            f"{_e(MAX_WORK)} and {WORK_PER_STEP:,} per step of dt); the mechanism is probably "
            f"stiff (mass ratio {_e(max(masses) / min(masses))}, length ratio "
            f"{_e(max(lengths) / min(lengths))})",
            "use --method hwp, a looser --rtol, or --integrator Radau or LSODA (implicit, "
            "made for stiff problems)")
        return True

    def _find_crossings(self, dense, grid_t: np.ndarray, grid_y: np.ndarray,
                        joint_states=None) -> None:
        """Locate every section level crossed between consecutive grid points of a step.

        The levels are :func:`mbsim.kernels.crossing.levels_crossed`'s (the marcher's rule);
        each is located by :func:`mbsim.kernels.crossing.locate` (the marcher's bisection) on
        the dense output, to ``ROOT_XTOL + ROOT_RTOL * |t|``. A joint's coordinate is read
        from the state, or (the DAE) computed from it by ``joint_states``
        (:meth:`_joint_states`).
        """
        coordinate = (lambda t, q: dense(t)[q]) if joint_states is None else \
            (lambda t, q: joint_states(dense(t)[None])[0][0, q])
        angles = grid_y if joint_states is None else joint_states(grid_y)[0]
        for s, section in enumerate(self._sections):
            if section is None:  # a time section: _find_times
                continue
            j, angle, direction = section
            k = level_index(angles[:, j], angle)
            first, count = levels_crossed(k[:-1], k[1:], direction)
            for i in np.flatnonzero(count):
                a, b = grid_t[i], grid_t[i + 1]
                tol = ROOT_XTOL + ROOT_RTOL * max(abs(a), abs(b))
                for nth in range(int(count[i])):
                    tc = locate(coordinate, j, a, b, section_level(angle, first[i] + nth), tol)
                    self._pending.append((s, tc, dense(tc)))

    def _find_times(self, dense, t_old: float, t_new: float) -> None:
        """The time sections' points of the step (t_old, t_new]: the dense output at each
        t_k = phase + k·every the step holds, by the marcher's rule
        (:func:`mbsim.kernels.crossing.time_first`; t_start itself is the driver's, from the
        initial state)."""
        slack = time_slack(t_new)
        for s, phase, every in self._times:
            k = time_first(t_old, phase, every)
            tk = phase + k * every
            while tk <= t_new + slack:
                self._pending.append((s, tk, dense(min(tk, t_new))))
                k += 1.0
                tk = phase + k * every

    def _take_crossings(self, until: float) -> Crossings:
        """Pop the pending crossings at or before ``until``, sorted by time."""
        now = sorted((c for c in self._pending if c[1] <= until), key=lambda c: c[1])
        self._pending = [c for c in self._pending if c[1] > until]
        self.counters["crossings"] += len(now)
        if not now:
            return Crossings.empty(self.n)
        y = np.array([c[2] for c in now])
        angle, rate = self._joint_states(y)
        return Crossings(np.array([c[0] for c in now], dtype=np.int64),
                         np.array([c[1] for c in now]), angle, rate)

    def _joint_states(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Every joint's (first) coordinate and rate (m, n) at states y (m, n_y): read from
        y for the minimum-coordinate ODEs; the DAE's from its bodies (a hinge's relative
        angle, a prismatic joint's displacement, as HWP's first tracked slot)."""
        if self.dae is None:
            return y[:, :self.n], y[:, self.nq:self.nq + self.n]
        coord, rate = self.dae.coordinates(y)
        return coord[..., 0], rate[..., 0]

    # -- samples ---------------------------------------------------------------------------
    def _sample_times(self, lo: int, hi: int) -> np.ndarray:
        """Times of samples ``lo ≤ i < hi``; the sample ``last_index`` is at ``t_end``."""
        i = np.arange(lo, hi)
        return np.where(i == self.last_index, self.t_end, self.t_start + (i * self.every) * self.dt)

    def _sample_time(self, i: int) -> float:
        """Scalar :meth:`_sample_times` (the same floating-point operations)."""
        return self.t_end if i >= self.last_index else self.t_start + (i * self.every) * self.dt

    def _last_index_before(self, t: float) -> int:
        """One past the largest sample index whose time is ≤ ``t``."""
        if t >= self.t_end:
            return self.last_index + 1
        i = int((t - self.t_start) / (self.every * self.dt)) + 1
        while i > 0 and self._sample_time(i - 1) > t:
            i -= 1
        while self._sample_time(i) <= t:
            i += 1
        return i

    def _chunk(self, t: np.ndarray, y: np.ndarray) -> Chunk:
        """Assemble a chunk from times (m,) and states (m, n_y)."""
        m, n, nq = len(t), self.n, self.nq
        if self.rigid is not None:
            return self._rigid_chunk(t, y)
        if self.dae is not None:
            return self._dae_chunk(t, y)
        if self.forced is None:
            position, velocity, lam = tree_samples(np.ascontiguousarray(y),
                                                   *self.tree.sample_args())
            dissipated = np.zeros(m)  # nothing a hinged tree under gravity dissipates
        else:
            position, velocity, lam, dissipated = self.forced.samples(y)
        return Chunk(time=t, position=position, velocity=velocity, angle=y[:, :n].copy(),
                     rate=y[:, nq:nq + n].copy(), lam=lam, mu=np.zeros((m, n)),
                     iterations=np.zeros(m, dtype=np.int64), violation=np.zeros(m),
                     dissipated=dissipated, input=np.zeros(m))  # no drives or loads yet


    def _rigid_chunk(self, t: np.ndarray, y: np.ndarray) -> Chunk:
        """A chunk of a rigid tree: centres of mass, joint angles, HWP's z and the tracked
        coordinates (when the layout knows the rigid types, :func:`rigid_layout`); the
        multipliers are not computed here (λ NaN, μ zero)."""
        m, n = len(t), self.n
        position, velocity, _phi, _spin = self.rigid.bodies(y)
        z = tracked = rate = None
        if self._layout is not None:
            z, tracked, rate = self.rigid.unknowns(y, self.model, self._layout)
        return Chunk(time=t, position=position, velocity=velocity, angle=y[:, :n].copy(),
                     rate=y[:, n:2 * n].copy(), lam=np.full((m, n), np.nan),
                     mu=np.zeros((m, n)), iterations=np.zeros(m, dtype=np.int64),
                     violation=np.zeros(m), input=np.zeros(m),
                     dissipated=(y[:, 2 * n].copy() if self.rigid.applied is not None
                                 else np.zeros(m)),  # the force elements' work, integrated
                     z=z, tracked=tracked, tracked_rate=rate)


    def _dae_chunk(self, t: np.ndarray, y: np.ndarray) -> Chunk:
        """A chunk of the DAE: centres of mass, the joints' (first) coordinates, the first λ
        of each joint (as HWP's chunks; μ zero), the drift max |Φ| (m) as the violation, and
        HWP's z and the tracked coordinates when the layout knows the types
        (:func:`rigid_layout`)."""
        m = len(t)
        dae = self.dae
        position, velocity, _phi, _spin = dae.bodies(y)
        angle, rate = self._joint_states(y)
        if m:
            _qddot, lam, G = dae._solve(y, t)
        else:
            lam, G = np.zeros((0, dae.n_rows)), np.zeros((0, dae.n_rows, dae.nq))
        first = [rows[0] for rows in dae.joint_rows()]
        violation = dae.violation(y, t)
        self.counters["max_violation"] = max(self.counters["max_violation"],
                                             float(violation.max(initial=0.0)))
        z = tracked = tracked_rate = None
        if self._layout is not None:
            z, tracked, tracked_rate = dae.unknowns(y, lam, self.model, self._layout)
            self._unwrap_rods(tracked)
        work, total = self._drive_work(y, lam, G)
        return Chunk(time=t, position=position, velocity=velocity, angle=angle.copy(),
                     rate=rate.copy(), lam=lam[:, first], mu=np.zeros((m, self.n)),
                     iterations=np.zeros(m, dtype=np.int64), violation=violation,
                     dissipated=(y[:, dae.dissipated_state].copy() if dae.applied is not None
                                 else np.zeros(m)), input=total, z=z, tracked=tracked,
                     tracked_rate=tracked_rate, work=work)

    def _drive_work(self, y: np.ndarray, lam: np.ndarray, G: np.ndarray):
        """Per drive (the types with a ``work`` hook, registry order, as HWP's Chunk.work:
        (m, n_w, 2)) its work since t_start, integrated by the solver with the motion (the
        DAE's extra states), and its power at the sample (instantaneous: HWP's is the mean
        over the step ending there); and their sum, the input (m,). None and zeros without
        drives."""
        dae = self.dae
        m = len(y)
        if not len(dae.drives) or self._layout is None:
            return None, (y[:, dae.input_state].copy() if dae.has_loads
                          else np.zeros(m))
        from mbsim.elements.registry import TYPES

        working = [n for tp in TYPES if tp.work is not None
                   for n in self._layout.instances.get(tp.name, ())]
        work = np.full((m, len(working), 2), np.nan)
        nq = dae.nq
        power = dae.power(y, lam, G) if m else np.zeros((0, len(dae.drives)))
        for k, d in enumerate(self.model.drives):
            work[:, working.index(d.name), 0] = y[:, 2 * nq + k]
            work[:, working.index(d.name), 1] = power[:, k]
        loads = y[:, dae.input_state] if dae.has_loads else np.zeros(m)
        return work, y[:, 2 * nq:2 * nq + len(dae.drives)].sum(axis=1) + loads


    def _unwrap_rods(self, tracked: np.ndarray) -> None:
        """A rod's direction (its second tracked slot) from the DAE is an atan2, in (−π, π]
        plus the initial turns: make it continuous from sample to sample, across chunks
        (they come in time order, the first at t_start), as HWP's is. Needs samples less than
        half a turn of the rod apart."""
        rods = [j for j in self.model.joints if getattr(j, "rod_length", 0.0) > 0.0]
        if not rods or not len(tracked):
            return
        last = self.__dict__.setdefault("_rod_last", {})
        for jt in rods:
            slot = self._layout.tracked(jt.name)[1]
            before = last.get(jt.name, tracked[0, slot])
            seq = np.unwrap(np.concatenate([[before], tracked[:, slot]]))
            tracked[:, slot] = seq[1:]
            last[jt.name] = float(seq[-1])


# tracked slots a format-2 joint has in HWP's layout (the prismatic element's contract:
# [displacement s, relative angle])
TRACKED = {"revolute": 1, "prismatic": 2}


def rigid_layout(model: Model, layout=None):
    """HWP's :class:`~mbsim.assembly.graph.Layout` of a format-2 model when the registered
    element types give its rigid bodies their four ξ slots and a tracked slot (φ), and its
    joints their tracked slots (:data:`TRACKED`), its point masses two ξ slots and none
    tracked; None otherwise (z and the tracked
    coordinates are then not produced)."""
    from mbsim.assembly.graph import Layout

    try:
        layout = Layout(model) if layout is None else layout
        ok = (all((len(layout.coordinates(b.name)[0]), len(layout.tracked(b.name)))
                  == ((4, 1) if hasattr(b, "inertia") else (2, 0))  # a point mass: (2, 0)
                  for b in model.bodies)
              and all(len(layout.tracked(jt.name)) == TRACKED.get(jt.type, 1)
                      for jt in model.joints))
    except (KeyError, AttributeError, TypeError):
        return None
    return layout if ok else None


def _e(x: float) -> str:
    """``1e7`` rather than ``1e+07``."""
    return f"{x:.2g}".replace("e+0", "e").replace("e+", "e")


def _bodies_forces_act_on(model: Model) -> set:
    """Names of the bodies the model's force elements act on (each type says which)."""
    from mbsim.elements.registry import BY_NAME

    out: set = set()
    for entry in model.forces:
        t = BY_NAME[entry.element]
        if t.bodies is not None:
            out.update(t.bodies(entry.params))
    return out


def forced_tree(model: Model, tree: TreeArrays):
    """The extended ODE (:class:`mbsim.kernels.tree_forced.ForcedTree`) when ``model`` has free
    bodies or instances of element types with a ``reference_force``; None otherwise."""
    from mbsim.assembly.graph import Layout, elements
    from mbsim.elements.registry import TYPES
    from mbsim.kernels.tree_forced import ForcedTree

    if not model.forces and not len(tree.free):
        return None
    layout = Layout(model)
    forces = [(t.reference_force, s) for t, s in zip(TYPES, elements(model, layout))
              if t.reference_force is not None and len(s[0])]
    if not forces and not len(tree.free):
        return None
    free = tree.free
    return ForcedTree(tree=tree, n_bodies=len(model.bodies), free=free,
                      free_mass=np.array([model.bodies[b].mass for b in free], dtype=float),
                      xi=np.array([layout.xi(b) for b in range(len(model.bodies))],
                                  dtype=np.int64).reshape(-1, 2), forces=forces)


def refuse_unsupported(model: Model) -> None:
    """Raise MbsimError when ``model`` uses an element type the reference does not model
    (each type declares it, with the reason: :attr:`mbsim.elements.base.ElementType.reference`:
    ``"native"``, ``"force"`` with a ``reference_force``, or the refusal)."""
    from mbsim.elements.registry import BY_NAME

    for entry in model.forces:
        t = BY_NAME[entry.element]
        if t.reference != "native" and not (t.reference == "force"
                                             and t.reference_force is not None):
            raise MbsimError(Problem(f"--method reference cannot run this model ("
                                     f"{entry.name}): {t.reference}", "run it with --method hwp"))

