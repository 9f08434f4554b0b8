"""Many members of one model marched together: a parameter sweep's runs in one compiled call.

A sweep (issue 15) runs one mechanism many times from different initial states, or with
different dt, t_end or tolerance. Its members share the model's structure: the same
:class:`mbsim.assembly.graph.Graph` layout and element arrays ``E``, so the same elimination
plan, sections and composition. What differs is per member: the initial unknowns z0, the
tracked angles and rates, the natural scales (``zscale``, ``rscale``: the momenta's depend
on the initial velocities) and the time settings. :class:`MemberBatch` stacks those and
advances all the members in one call of :func:`mbsim.kernels.hwp.march_members` per chunk,
spread over the cores with numba's ``prange`` (or on one thread), with no Python per step
and none per member inside a call.

Each member is bit for bit the run :class:`mbsim.solver.hwp.HWPMarcher` (``mbsim run``)
makes of its model: the kernel calls the same compiled :func:`mbsim.kernels.hwp.march` on
the member's rows, with the same predictor history, counters and energy budget, and a
chunk boundary changes no arithmetic (tests/test_batch.py compares every sample). The one
exception is a count, not a number: a step that finds a member's crossing buffer full is
taken again after the drain, and its Jacobians (a pivoting retry, a split) are counted
again (C_JAC; C_PIVOTED, C_SUBSTEPPED, C_SUBSTEPS), as in a single run whose buffer fills:
those counters match the single run only where their buffers fill at the same steps (never, for the single run's 4096 rows and a batch's as many).

Measured on the 2-core machine (2,000 double pendulums from random angles, 1,000 steps
each, dt 0.01, every step stored, ``advance(100)``): 0.78–0.80 million member-steps per
second of CPU on one thread, 1.45–1.50 million a second of wall time with ``parallel`` on
two (1.9×), beside 0.84 million steps a second for one ``HWPMarcher`` run of the seed
model: a member step costs 5–7 % more than a single run's (likely the chunk's output
arrays, 27 MB a call here, allocated and first touched per call: the first batch in a
process, on fresh pages, ran at 0.72 million). ``march_members`` compiles cold in 20–27 s:
the parallel loop's body (compiled as a function of its own) and ``march_members`` each
optimize again the :func:`~mbsim.kernels.hwp.march` they call, linked in; the kernels it
calls are the single run's, cached with it.

This is the solver layer: it imports the kernels and the assembly, never the results or the
command line.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mbsim.assembly.elimination import plan as elimination_plan
from mbsim.assembly.graph import Graph, build
from mbsim.elements.registry import TYPES
from mbsim.kernels import hwp as K
from mbsim.model.types import Model
from mbsim.schemes import composition as compositions
from mbsim.solver.base import FINISHED, RUNNING, Crossings, Status, step_count
from mbsim.solver.hwp import COMPOSED_TOL, MAX_POINTS_PER_STEP, HWPMarcher, section_arrays

# Crossing-buffer rows per member (a single run keeps 4096): a member whose buffer fills
# stops for that call and is called again once it is drained, so this bounds memory only
# (2,000 members of a model with two tracked joints: 25 MB at 256 rows, 390 MB at 4096).
CROSSING_ROWS = 256


def member_init(graph: Graph) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                       np.ndarray]:
    """A member's initial data from a Graph built for its model: ``(z0, zscale, rscale,
    theta0, omega0)``, the arrays :class:`HWPMarcher` would start from."""
    theta, omega = graph.tracked0()
    return (graph.z0.astype(np.float64).copy(), graph.zscale.astype(np.float64).copy(),
            graph.rscale.astype(np.float64).copy(), theta, omega)


def structure_key(graph: Graph, model: Model) -> bytes:
    """Equal for members that can share one batch (:func:`same_structure`'s rule as a key,
    to group many members at once): the unknowns, every element array bit for bit, and the
    one ``max_iterations`` a batch takes."""
    parts = [repr((graph.unknowns, graph.rows, model.simulation.max_iterations)).encode()]
    for s in graph.elements:
        for a in s:
            a = np.ascontiguousarray(a)
            parts.append(repr((a.dtype.str, a.shape)).encode())
            parts.append(a.tobytes())
    return b"\0".join(parts)


def same_structure(a: Graph, b: Graph) -> str:
    """Why the members of ``a`` and ``b`` cannot share one batch ("" when they can): the
    layout's unknowns and every element array must be the same, bit for bit (the plan, the
    residual and the Jacobian depend on nothing else)."""
    if a.unknowns != b.unknowns or a.rows != b.rows:
        return "the unknowns differ (another mechanism)"
    if len(a.elements) != len(b.elements):  # pragma: no cover - one registry
        return "the element types differ"
    for t, sa, sb in zip(TYPES, a.elements, b.elements):
        for i, (x, y) in enumerate(zip(sa, sb)):
            if x is not y and (x.shape != y.shape or x.dtype != y.dtype
                               or not np.array_equal(x, y)):
                return f"the {t.name} elements' array {i} differs"
    return ""


def _per_member(value, default, m: int, dtype, name: str) -> np.ndarray:
    """``value`` (a scalar, a sequence of ``m``, or None for ``default``) as an (m,) array."""
    v = np.asarray(default if value is None else value, dtype=dtype)
    if v.ndim == 0:
        return np.full(m, v, dtype=dtype)
    if v.shape != (m,):
        raise ValueError(f"{name}: {v.shape[0] if v.ndim == 1 else v.shape} values for "
                         f"{m} members")
    return v.copy()


@dataclass
class MemberChunk:
    """One :meth:`MemberBatch.advance`: member m's samples are rows ``[:n[m]]`` of its
    arrays (the rows after them are NaN or undefined). Angles are by tracked slot
    (:class:`mbsim.assembly.graph.Layout`; a format-1 model's joints in model order), as
    :attr:`mbsim.solver.base.Chunk.tracked` holds them."""

    n: np.ndarray  # (M,) int64, samples per member
    t: np.ndarray  # (M, K) s
    z: np.ndarray  # (M, K, nz), the unknowns
    theta: np.ndarray  # (M, K, nt) tracked coordinates (rad, m)
    omega: np.ndarray  # (M, K, nt) their rates
    iterations: np.ndarray  # (M, K) int64, Newton iterations of the sample's step
    violation: np.ndarray  # (M, K) m, the step's largest constraint violation
    budget: np.ndarray  # (M, K, nb) J: dissipated, input, per drive or load (work, power)
    crossings: list  # (M,) Crossings, in tracked slots, for the steps taken
    code: np.ndarray  # (M,) int64, the kernel's result code (mbsim.kernels.hwp.OK, ...)
    finished: np.ndarray  # (M,) bool, the member's t_end reached
    failed: np.ndarray  # (M,) bool, a step failed (MemberBatch.status says why)


class MemberBatch:
    """M members of one model, marched together by :func:`mbsim.kernels.hwp.march_members`.

    ``model`` and ``graph`` are the template (``graph`` built for ``model`` if None): its
    element arrays, plan, sections, output stride and composition are shared. ``members``
    is a sequence of M :func:`member_init` tuples, one per member (from a Graph built for
    that member's model: same structure, other initial state). Per member (a scalar for
    all, or M values; None: the template's): ``t_start``, ``t_end``, ``dt``, ``tolerance``,
    ``every``. Shared: ``max_iterations`` (None: the template's), ``order`` /
    ``composition`` / ``summation`` (as :class:`HWPMarcher` takes them: one composition,
    so one history depth, for all). ``parallel`` spreads the members over numba's threads;
    False takes them in order on one thread (the same results, bit for bit).
    ``crossing_rows`` bounds each member's crossing buffer (see :data:`CROSSING_ROWS`).

    :meth:`from_models` builds one from the members' own models.
    """

    def __init__(self, model: Model, graph: Graph | None, members, *, t_start=None,
                 t_end=None, dt=None, tolerance=None, every=None, max_iterations=None,
                 order=None, composition: str | None = None, summation: str | None = None,
                 parallel: bool = True, crossing_rows: int = CROSSING_ROWS):
        g = graph if graph is not None else build(model)
        self.model, self.graph = model, g
        self.parallel = bool(parallel)
        self._scheme = dict(order=order, composition=composition, summation=summation)
        members = list(members)
        M = len(members)
        if M == 0:
            raise ValueError("a batch needs at least one member")
        self.M = M
        sim = model.simulation
        self.t_start = _per_member(t_start, sim.t_start, M, np.float64, "t_start")
        self.t_end = _per_member(t_end, sim.t_end, M, np.float64, "t_end")
        self.dt = _per_member(dt, sim.dt, M, np.float64, "dt")
        self.tolerance = _per_member(tolerance, sim.tolerance, M, np.float64, "tolerance")
        self.every = _per_member(every, model.output.every, M, np.int64, "every")
        self.max_iterations = int(sim.max_iterations if max_iterations is None
                                  else max_iterations)
        # the scheme, as HWPMarcher sets it up
        self.composition = compositions.get(order, composition)
        self.gamma = np.array(self.composition.gamma, dtype=np.float64)
        ng = self.gamma.size
        self.newton_tol = (self.tolerance if ng == 1
                           else np.minimum(self.tolerance, COMPOSED_TOL))
        self.plan = elimination_plan(g).arrays()
        # E as the kernel takes it: the types' int tables, their float tables
        self._EI = tuple(s[0] for s in g.elements)
        self._EF = tuple(s[1] for s in g.elements)
        steps = [step_count(a, b, c) for a, b, c in zip(self.t_start, self.t_end, self.dt)]
        self.n_total = np.array([n for n, _ in steps], dtype=np.int64)
        self.dt_last = np.array([last for _, last in steps], dtype=np.float64)
        # the members' state: what one HWPMarcher keeps, stacked member first
        nz, nt = g.nz, g.n_tracked
        z0, zscale, rscale, theta, omega = (np.array(a, dtype=np.float64)
                                            for a in zip(*members))
        for name, a, n in (("z0", z0, nz), ("zscale", zscale, nz), ("rscale", rscale, nz),
                           ("theta0", theta, nt), ("omega0", omega, nt)):
            if a.shape != (M, n):
                raise ValueError(f"{name}: members give {a.shape[1:]}, the model has ({n},)")
        self.zscale, self.rscale, self.theta, self.omega = zscale, rscale, theta, omega
        self.hist = np.zeros((M, ng * K.history(g.elements, ng), nz))
        self.hist[:, 0] = z0
        self.n_hist = np.ones(M, dtype=np.int64)
        self.step = np.zeros(M, dtype=np.int64)
        self.thm = np.zeros((M, nt))  # a composition's step before the last: its start's
        self.wm = np.zeros((M, nt))  # angles and rates, its length (0: none yet)
        self.hm = np.zeros((M, 1))
        compensated = ng > 1 and summation != "plain"
        self.comp = np.zeros((M, 2 * g.layout.n_xi if compensated else 0))
        self.counters = np.zeros((M, K.N_COUNTERS))
        n_work = sum(len(s[0]) for t, s in zip(TYPES, g.elements) if t.work is not None)
        self.budget = np.zeros((M, 2 + 2 * n_work))
        # the sections, as HWPMarcher encodes them
        secs = model.sections
        self.sec_joint, self.sec_angle, self.sec_dir, self.sec_period = section_arrays(
            model, g)
        per_step = max(sum(math.ceil(d / s.every) + 1 for s in secs if s.is_time)
                       for d in self.dt)
        if per_step > MAX_POINTS_PER_STEP:
            raise ValueError(f"a time section would put about {per_step:,} points in one "
                             f"step, more than {MAX_POINTS_PER_STEP:,} (see HWPMarcher)")
        # (no sections: no rows; else at least one step's points and room to spare)
        self.crossing_rows = max(int(crossing_rows), per_step + 16) if secs else 0
        self.active = np.ones(M, dtype=bool)
        self.code = np.full(M, K.OK, dtype=np.int64)  # each member's last result code

    @classmethod
    def from_models(cls, models, *, graph: Graph | None = None, graphs=None,
                    **options) -> "MemberBatch":
        """A batch of ``models`` (one per member, the first the template; ``graph`` its
        Graph if built already, or ``graphs`` every member's), each member's initial data
        from a Graph built for its model and its time settings and output stride from its
        model. They must share the structure (:func:`same_structure`), the sections and
        ``max_iterations``; ``options`` go to the constructor (``order``, ``parallel``,
        ...)."""
        models = list(models)
        template = models[0]
        g0 = graphs[0] if graphs is not None else graph if graph is not None else build(template)
        members = []
        for i, m in enumerate(models):
            g = graphs[i] if graphs is not None else g0 if i == 0 else build(m)
            why = same_structure(g0, g)
            if not why and m.sections != template.sections:
                why = "the sections differ"
            if not why and m.simulation.max_iterations != template.simulation.max_iterations:
                why = "max_iterations differs (one for the batch)"
            if why:
                raise ValueError(f"member {i} ({m.name}) cannot join the batch of "
                                 f"{template.name}: {why}")
            members.append(member_init(g))
        sims = [m.simulation for m in models]
        kw = dict(t_start=[s.t_start for s in sims], t_end=[s.t_end for s in sims],
                  dt=[s.dt for s in sims], tolerance=[s.tolerance for s in sims],
                  every=[m.output.every for m in models])
        kw.update(options)
        return cls(template, g0, members, **kw)

    # -- marching -------------------------------------------------------------------------
    @property
    def finished(self) -> np.ndarray:
        """(M,) bool: members that reached their t_end."""
        return self.step >= self.n_total

    @property
    def failed(self) -> np.ndarray:
        """(M,) bool: members whose last call failed (they take no further steps)."""
        return (self.code != K.OK) & (self.code != K.INTERRUPT_BUFFER)

    def deactivate(self, mask) -> None:
        """Skip the members where ``mask`` (M,) is True from now on (settled early, say);
        their state stays as it is."""
        self.active &= ~np.asarray(mask, dtype=bool)

    def advance(self, k: int) -> MemberChunk:
        """Up to ``k`` more samples of every active member that has not finished or failed.

        One kernel call takes each member as far as ``k`` samples, its t_end or a failure;
        a member whose crossing buffer fills is called again (it alone, in the next call)
        after its crossings are kept, as :meth:`HWPMarcher._chunk` does for one run.
        """
        g = self.graph
        M, nz, nt, nb, rows = self.M, g.nz, g.n_tracked, self.budget.shape[1], self.crossing_rows
        out_t = np.full((M, k), np.nan)
        out_z = np.empty((M, k, nz))
        out_th = np.empty((M, k, nt))
        out_w = np.empty((M, k, nt))
        out_it = np.zeros((M, k), dtype=np.int64)
        out_viol = np.empty((M, k))
        out_e = np.empty((M, k, nb))
        out_e[:] = self.budget[:, None, :]  # the kernel writes it only when something dissipates
        c_sec = np.empty((M, rows), dtype=np.int64)
        c_t = np.empty((M, rows))
        c_th = np.empty((M, rows, nt))
        c_w = np.empty((M, rows, nt))
        parts: dict[int, list] = {}
        row = np.zeros(M, dtype=np.int64)
        pending = self.active & ~self.finished & ~self.failed
        while pending.any():
            codes, got, nc = K.march_members(
                pending, self.parallel, self.hist, self.n_hist, self.theta, self.omega,
                self.step, self.n_total, self.dt, self.dt_last, self.t_start, self.t_end,
                self.every, self._EI, self._EF, self.zscale, self.rscale, self.newton_tol,
                self.max_iterations, self.plan, self.sec_joint, self.sec_angle, self.sec_dir,
                self.sec_period, row, out_t, out_z, out_th, out_w, out_it, out_viol, out_e,
                c_sec, c_t, c_th, c_w, self.counters, self.budget, self.gamma, self.thm,
                self.wm, self.hm, self.comp)
            row += got
            for m in np.flatnonzero(nc):
                n = nc[m]
                parts.setdefault(m, []).append((c_sec[m, :n].copy(), c_t[m, :n].copy(),
                                                c_th[m, :n].copy(), c_w[m, :n].copy()))
            self.code[pending] = codes[pending]
            interrupted = pending & (codes == K.INTERRUPT_BUFFER)
            if (interrupted & (nc == 0)).any():  # pragma: no cover - see crossing_rows
                raise RuntimeError("crossing buffer too small for a single step")
            pending = interrupted
        crossings = []
        for m in range(M):
            if m in parts:
                crossings.append(Crossings(*(np.concatenate(p) for p in zip(*parts[m]))))
            else:
                crossings.append(Crossings.empty(nt))
        return MemberChunk(row, out_t, out_z, out_th, out_w, out_it, out_viol, out_e,
                           crossings, self.code.copy(), self.finished.copy(),
                           self.failed.copy())

    # -- status ---------------------------------------------------------------------------
    def member_model(self, m: int) -> Model:
        """The template model with member ``m``'s time settings (its own initial state is
        not in it: that is in the batch's arrays)."""
        return self.model.with_simulation(
            t_start=float(self.t_start[m]), t_end=float(self.t_end[m]), dt=float(self.dt[m]),
            tolerance=float(self.tolerance[m]), max_iterations=self.max_iterations)

    def status(self, m: int) -> Status:
        """Member ``m``'s :class:`Status`, as its own run would report it: on a failure
        :meth:`HWPMarcher._status`'s message and remedy, from a marcher made for member m
        and given its state (the step, the state it failed from, its counters)."""
        code = int(self.code[m])
        if code in (K.OK, K.INTERRUPT_BUFFER):
            return Status(FINISHED if self.step[m] >= self.n_total[m] else RUNNING)
        marcher = HWPMarcher(self.member_model(m), graph=self.graph, **self._scheme)
        marcher.step = int(self.step[m])
        marcher.n_hist = int(self.n_hist[m])
        marcher.hist[:] = self.hist[m]
        marcher.theta[:], marcher.omega[:] = self.theta[m], self.omega[m]
        marcher._counters[:] = self.counters[m]
        marcher._budget[:] = self.budget[m]
        return marcher._status(code)
