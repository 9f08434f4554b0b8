"""Convergence and work–precision studies: run one model at many settings and measure each.

A *study* runs a model at every setting asked for (each fixed-step scheme, e.g. HWP, at each
combination of its swept options, e.g. ``order`` 2, 4, 6, time step and tolerance; each
adaptive scheme, e.g. the reference ODE, at each rtol), then measures every run against one
reference. A *group* is a scheme with one set of options (``hwp`` with ``order=4``); its runs
differ in dt and tolerance only. What a setting means for a scheme (whether dt is
its step, what its tolerance sets, its order) is asked of the scheme
(:class:`mbsim.schemes.base.Scheme`), never read from its name:

* **The reference.** The minimum-coordinate ODE (:class:`~mbsim.solver.reference.ReferenceMarcher`,
  DOP853 at rtol 1e-13) wherever the model is an open tree (for rigid bodies with loops or
  sliders its index-1 DAE, :mod:`mbsim.kernels.dae_rigid`), sampled on a grid that holds every
  run's sample times (one reference run per grid when the time steps are not all whole
  multiples of one). Where :func:`~mbsim.solver.reference.tree_arrays` refuses the topology,
  the finest two runs at the tightest tolerance of the fixed-step group of the highest
  declared order (the first one of them; plain HWP: the HWP runs) give a Richardson estimate
  ``x_ref ≈ x_h + (x_h − x_2h) / (2^p − 1)`` with the order p its scheme declares for its
  options (HWP: 2, 4 or 6), on the coarser run's sample times; if the two finest steps are
  not in ratio 2, or no group declares a fixed order, the finest run itself is the
  reference, and the report says so.
* **Errors.** At every common sample time, |Δr| of every body; the RMS over time and bodies
  (and per body), and the maximum.
* **Work.** Wall time of :func:`~mbsim.solver.driver.simulate` with an in-memory sink and no
  results file, kernel loading excluded (``RunSummary.wall_time``); best of ``repeats``.
* **Conservation.** ``RunSummary.energy_change`` (max |E − E0| / |E0|, with the potential zero
  with every rod hanging along gravity) and the largest constraint violation.
* **Observed order.** For each fixed-step group, the least-squares slope of log(RMS error)
  against log(dt) over its runs at its tightest tolerance, and the order between each pair
  of neighbouring steps.

Nothing here prints, plots or writes files: :mod:`mbsim.cli.study` and
:mod:`mbsim.post.study_figures` do.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Optional, Sequence

import numpy as np

from mbsim.errors import MbsimError, Problem
from mbsim.model.types import Model
from mbsim.schemes import registry
from mbsim.schemes.base import SIMULATION_TOLERANCE, Scheme
from mbsim.schemes.reference import SCHEME as ODE  # the baseline: chosen as an object
from mbsim.solver.base import FINISHED, time_axis_problems
from mbsim.solver.driver import RunSummary, simulate

__all__ = ["Setting", "RunResult", "Reference", "Order", "StudyResult", "settings_grid",
           "run_study", "observed_order", "group_label", "options_text", "REFERENCE_RTOL",
           "ReferenceFailed"]

REFERENCE_RTOL = 1e-13  # the reference ODE: tight, yet above DOP853's round-off floor
REFERENCE_ATOL = 1e-15  # rad, rad/s: angles and rates are O(1)
REFERENCE_INTEGRATOR = "DOP853"
GRID_SLACK = 1e-9  # two sample times closer than this times the grid's dt are the same time
REPEAT_BELOW = 2.0  # s: only runs faster than this are repeated for the best-of timing

# how the reference was obtained (RunResult.reference and the report)
REF_ODE, REF_RICHARDSON, REF_FINEST = "ode", "richardson", "finest-hwp"
REFERENCE_CHOICES = ("auto", REF_ODE, REF_RICHARDSON)


class ReferenceFailed(MbsimError):
    """The reference run a study measures every run against did not reach t_end."""


Options = tuple[tuple[str, Any], ...]  # a setting's scheme options: (name, value), by name


def _options(given) -> Options:
    """``given`` (a mapping or (name, value) pairs) as :data:`Options`: sorted by name, the
    unset (None) ones left out, so that equal options compare and hash equal."""
    items = given.items() if isinstance(given, Mapping) else given
    return tuple(sorted((str(k), v) for k, v in items if v is not None))


def _value(v) -> str:
    return repr(v) if isinstance(v, float) else str(v)  # a float exactly: 1e-08, 0.1


def options_text(options: Options) -> str:
    """``order=4`` (``""`` for none): how a group's options read in labels and the CSV."""
    return " ".join(f"{k}={_value(v)}" for k, v in options)


@dataclass(frozen=True)
class Setting:
    """One run of a study.

    ``dt`` is the time step of a fixed-step scheme (HWP), or for an adaptive one (the
    reference ODE) the spacing of its samples; ``tolerance`` is what the scheme's
    :attr:`~mbsim.schemes.base.Scheme.tolerance` says (HWP: the Newton tolerance; ODE: rtol).
    ``options`` are the scheme's options it runs with (a mapping or (name, value) pairs;
    kept as :data:`Options`), e.g. ``{"order": "4"}``; none: the scheme's defaults.
    """

    method: str  # a registered scheme's name
    dt: float  # s
    tolerance: float
    options: Options = ()

    def __post_init__(self):
        object.__setattr__(self, "options", _options(self.options))

    @property
    def scheme(self) -> Scheme:
        return registry.get(self.method)

    @property
    def group(self) -> tuple[str, Options]:
        """(method, options): the runs of one group differ in dt and tolerance only."""
        return self.method, self.options

    def declared_order(self) -> Optional[float]:
        """The order its scheme declares with its options (None: no fixed order)."""
        return self.scheme.order(dict(self.options))

    def label(self) -> str:
        """``hwp dt=0.01 tol=1e-10``, ``hwp order=4 dt=0.01 tol=1e-10`` or
        ``reference rtol=1e-08``."""
        sc = self.scheme
        parts = [self.method] + ([options_text(self.options)] if self.options else []) \
            + ([f"dt={self.dt:g}"] if sc.fixed_step else [])
        if sc.tolerance:
            key = "tol" if sc.tolerance == SIMULATION_TOLERANCE else sc.tolerance
            parts.append(f"{key}={self.tolerance:g}")
        return " ".join(parts)


def group_label(method: str, options: Options = ()) -> str:
    """A group in the report: the scheme's label and its options (``HWP``, ``HWP order=4``)."""
    return " ".join([registry.get(method).label] + ([options_text(options)] if options else []))


@dataclass
class RunResult:
    """What one run did and how far it is from the reference.

    Errors are NaN for a run that failed, and for the run that is itself the reference.
    """

    setting: Setting
    status: str  # "complete" or "failed: <message>"
    wall_time: float  # s, best of the repeats, kernel loading excluded
    steps: int  # time steps (HWP) or integrator steps (ODE)
    iterations_per_step: float  # Newton iterations per step (0 for the ODE)
    energy_change: float  # max |E − E0| / |E0|
    max_violation: float  # m
    substepped_steps: int = 0  # HWP steps retried in sub-steps
    roundoff_steps: int = 0  # HWP steps stopped at the round-off floor above tolerance
    stages: int = 1  # sub-steps a step (a composition's solve to their own tolerance)
    rms_error: float = math.nan  # m, over common sample times and bodies
    max_error: float = math.nan  # m
    body_rms_error: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (nb,) m
    compared: int = 0  # sample times compared with the reference

    @property
    def ok(self) -> bool:
        return self.status == "complete"


@dataclass
class Reference:
    """The reference every run is measured against."""

    kind: str  # "ode" | "richardson" | "finest-hwp"
    description: str  # one line for the report
    grids: list[float]  # dt of each reference grid (one ODE run per grid)


@dataclass
class Order:
    """Observed order of convergence of one fixed-step group's runs at one tolerance."""

    method: str  # the scheme's name
    tolerance: float
    slope: float  # least-squares slope of log(RMS error) against log(dt)
    pairwise: list[tuple[float, float, float]]  # (coarser dt, finer dt, order), coarse first
    options: Options = ()  # the group's scheme options
    declared: Optional[float] = None  # the order its scheme declares with them

    @property
    def label(self) -> str:
        return group_label(self.method, self.options)


@dataclass
class StudyResult:
    """Every run, the reference and the observed order of each fixed-step group.

    ``orders`` holds one :class:`Order` per group with errors at two dts at least, in the
    order the groups first appear; ``order_notes`` says, for each other group, why it has
    none. ``order`` and ``order_note`` are those of the first group (None / "" when it has
    one / none).
    """

    model_name: str
    bodies: tuple[str, ...]
    t_start: float
    t_end: float
    runs: list[RunResult]
    reference: Reference
    order: Optional[Order]
    order_note: str = ""  # why there is no order (when ``order`` is None)
    orders: list[Order] = field(default_factory=list)
    order_notes: list[str] = field(default_factory=list)


@dataclass
class _Trajectory:
    time: np.ndarray  # (n,) s
    position: np.ndarray  # (n, nb, 2) m


class _MemorySink:
    """Keeps the times and positions of every chunk (the driver's sink protocol)."""

    def __init__(self):
        self.time: list[np.ndarray] = []
        self.position: list[np.ndarray] = []

    def append(self, chunk, energy, crossings, checkpoint) -> None:
        self.time.append(chunk.time)
        self.position.append(chunk.position)

    def trajectory(self) -> _Trajectory:
        return _Trajectory(np.concatenate(self.time), np.concatenate(self.position))


def settings_grid(model: Model, dts: Optional[Sequence[float]] = None,
                  tolerances: Optional[Sequence[float]] = None,
                  rtols: Sequence[float] = (), methods: Optional[Sequence[str]] = None,
                  options: Optional[Mapping[str, Sequence]] = None) -> list[Setting]:
    """The settings of a study: each fixed-step scheme over its option axes × dts ×
    tolerances, then each adaptive scheme over its option axes × rtols.

    Parameters
    ----------
    dts, tolerances : sequences of float, optional
        Default: the model's ``simulation.dt`` and ``simulation.tolerance``. A fixed-step
        scheme whose ``tolerance`` is ``""`` runs once per dt.
    rtols : sequence of float
        The adaptive schemes' tolerances; their samples are spaced by the finest dt.
    methods : sequence of scheme names, optional
        Default: the default scheme, and the reference ODE when ``rtols`` are given.
    options : mapping of option name to a sequence of values, optional
        Option axes, e.g. ``{"order": ["2", "4", "6"]}``: each scheme runs at every
        combination of the values of the options it takes (one group each, in the order
        given), and once (its defaults) when it takes none of them. An option that a
        scheme's tolerance sets (the reference's ``rtol``) is not an axis of that scheme.

    Raises
    ------
    ValueError
        An option axis no chosen scheme takes, or an empty one;
        :class:`~mbsim.schemes.base.SchemeOptionError` (a ValueError, naming the option) for
        a value its scheme refuses.
    """
    sim = model.simulation
    dts = [float(sim.dt)] if not dts else [float(d) for d in dts]
    tolerances = [float(sim.tolerance)] if not tolerances else [float(t) for t in tolerances]
    if methods is None:
        methods = (registry.DEFAULT,) + ((ODE.name,) if rtols else ())
    chosen = [registry.get(m) for m in dict.fromkeys(methods)]
    axes = {name: list(values) for name, values in (options or {}).items()}
    for name, values in axes.items():
        if not values:
            raise ValueError(f"options: {name!r} lists no value")
        if len(set(values)) != len(values):
            raise ValueError(f"options: {name!r} lists a value twice: {values!r}")
        if not any(name in _axes_of(sc) for sc in chosen):
            raise ValueError(f"options: no scheme of {', '.join(sc.name for sc in chosen)} "
                             f"takes option {name!r}")
    out = []
    for sc in chosen:
        if sc.fixed_step:
            tols = tolerances if sc.tolerance else [float(sim.tolerance)]
            out += [Setting(sc.name, d, t, o) for o in _combinations(sc, axes)
                    for d in dts for t in tols]
    for sc in chosen:
        if not sc.fixed_step:
            out += [Setting(sc.name, min(dts), float(r), o) for o in _combinations(sc, axes)
                    for r in rtols]
    return out


def _axes_of(sc: Scheme) -> tuple[str, ...]:
    """The options of ``sc`` a study can sweep: all but the one its tolerance sets."""
    return tuple(n for n in sc.option_names() if n != sc.tolerance)


def _combinations(sc: Scheme, axes: Mapping[str, list]) -> list[Options]:
    """Every combination of the values of the axes ``sc`` takes, each checked by ``sc``."""
    combos: list[dict] = [{}]
    for name, values in axes.items():
        if name in _axes_of(sc):
            combos = [{**c, name: v} for c in combos for v in values]
    for c in combos:
        sc.check_options(c)  # SchemeOptionError, naming the option, for a refused value
    return [_options(c) for c in combos]


def run_study(model: Model, settings: Sequence[Setting], *, reference: str = "auto",
              repeats: int = 1,
              on_run: Optional[Callable[[int, int, str], None]] = None,
              on_done: Optional[Callable[[RunResult | None, float], None]] = None
              ) -> StudyResult:
    """Run ``model`` at every setting and measure each run against a reference.

    Parameters
    ----------
    model : Model
        Its ``simulation.t_start``/``t_end`` set the span; ``output.every`` is ignored (every
        step is compared).
    settings : sequence of Setting
        See :func:`settings_grid`.
    reference : {"auto", "ode", "richardson"}
        ``auto``: the ODE when the topology is an open tree, else Richardson; ``ode`` raises
        :class:`MbsimError` when it is not; ``richardson`` forces the fallback.
    repeats : int
        Time each run as the best of this many (only runs faster than 2 s are repeated).
    on_run : callable(index, total, label), optional
        Called before each run (the reference runs included), index from 1.
    on_done : callable(result or None, wall_time), optional
        Called after each run (None for a reference run).

    Raises
    ------
    MbsimError
        ``reference="ode"`` on a model that is not an open tree; or an ODE setting then;
        a setting whose time axis :func:`~mbsim.solver.base.time_axis_problems` refuses.
    ReferenceFailed
        (an MbsimError) The reference ODE run failed: which one, why and what to try.
    ValueError
        An unknown ``reference`` or method, no settings, or options a setting's scheme
        refuses (:class:`~mbsim.schemes.base.SchemeOptionError`).
    """
    if reference not in REFERENCE_CHOICES:
        raise ValueError(f"reference: use one of {REFERENCE_CHOICES}, got {reference!r}")
    if not settings:
        raise ValueError("settings: give at least one")
    for s in settings:
        sc = registry.get(s.method)  # ValueError naming the registered schemes
        if sc.tolerance in dict(s.options):
            raise ValueError(f"{s.label()}: option {sc.tolerance!r} is the setting's "
                             "tolerance: give it as the tolerance, not as an option")
        sc.check_options(dict(s.options))  # SchemeOptionError (a ValueError), by name
    sim = model.simulation
    for s in settings:  # the one time-axis check (mbsim.solver.base), before any run
        problems = time_axis_problems(sim.t_start, sim.t_end, s.dt)
        if problems:
            raise MbsimError([Problem(f"{s.label()}: {p.message}", p.hint,
                                      path=f"simulation.{p.key}") for p in problems])
    kind = _reference_kind(model, reference, settings)
    ref_grids = _grids([s.dt for s in settings]) if kind == REF_ODE else []
    total = len(settings) + len(ref_grids)
    runs, trajectories = [], []
    for i, s in enumerate(settings):
        if on_run is not None:
            on_run(i + 1, total, s.label())
        result, traj = _run(model, s, repeats)
        runs.append(result)
        trajectories.append(traj)
        if on_done is not None:
            on_done(result, result.wall_time)

    if kind == REF_ODE:
        refs = []
        for k, grid in enumerate(ref_grids):
            label = (f"reference ODE {REFERENCE_INTEGRATOR} rtol={REFERENCE_RTOL:g} "
                     f"sampled every {grid:g} s")
            if on_run is not None:
                on_run(len(settings) + k + 1, total, label)
            _, traj, summary = _simulate(model, Setting(ODE.name, grid, REFERENCE_RTOL),
                                         atol=REFERENCE_ATOL, integrator=REFERENCE_INTEGRATOR)
            st = summary.status
            if st.state != FINISHED:
                first = _groups(runs)
                raise ReferenceFailed(Problem(
                    f"the reference run ({label}) failed, so no run can be measured: "
                    f"{st.message}", f"measure against the "
                    f"{group_label(*first[0]) if first else 'fixed-step'} runs themselves: "
                    "--reference richardson", file=model.source_path))
            refs.append(traj)
            if on_done is not None:
                on_done(None, summary.wall_time)
        grids = ", ".join(f"{g:g}" for g in ref_grids)
        ref = Reference(REF_ODE, f"{_reference_kind_name(model)}, {REFERENCE_INTEGRATOR} rtol "
                                 f"{REFERENCE_RTOL:g} atol {REFERENCE_ATOL:g}, sampled every "
                                 f"{grids} s", ref_grids)
        for result, traj in zip(runs, trajectories):
            if result.ok:
                _measure(result, traj, _covering(refs, traj))
    else:
        ref, estimate, itself = _richardson_reference(runs, trajectories, reference)
        for result, traj in zip(runs, trajectories):
            if result.ok and estimate is not None and result is not itself:
                _measure(result, traj, estimate)
    groups = _groups(runs)
    found = {g: _order(runs, g) for g in groups}
    notes = [_order_note(runs, g) for g in groups if found[g] is None] if groups else \
        ["needs fixed-step errors at two dts at least"]
    first = found[groups[0]] if groups else None
    return StudyResult(model.name, tuple(b.name for b in model.bodies),
                       float(model.simulation.t_start), float(model.simulation.t_end),
                       runs, ref, first, "" if first is not None else notes[0],
                       [o for o in found.values() if o is not None], notes)


def observed_order(dts: Sequence[float], errors: Sequence[float]
                   ) -> tuple[float, list[tuple[float, float, float]]]:
    """Least-squares slope of log(error) against log(dt), and the neighbours' orders.

    Parameters
    ----------
    dts, errors : (n,) sequences, n ≥ 2, positive
        Time steps and errors, any order.

    Returns
    -------
    slope : float
    pairwise : list of (coarser dt, finer dt, order), from the coarsest pair down
    """
    dts, errors = np.asarray(dts, float), np.asarray(errors, float)
    if len(dts) < 2 or len(np.unique(dts)) < 2:
        raise ValueError("observed_order: needs errors at two different dts at least")
    if np.any(dts <= 0) or np.any(errors <= 0):
        raise ValueError("observed_order: dts and errors must be positive")
    i = np.argsort(-dts)
    dts, errors = dts[i], errors[i]
    slope = float(np.polyfit(np.log(dts), np.log(errors), 1)[0])
    pairwise = [(float(dts[k]), float(dts[k + 1]),
                 float(math.log(errors[k] / errors[k + 1]) / math.log(dts[k] / dts[k + 1])))
                for k in range(len(dts) - 1) if dts[k] != dts[k + 1]]
    return slope, pairwise


# -- running ---------------------------------------------------------------------------------
def _simulate(model: Model, s: Setting, **options) -> tuple[Model, _Trajectory, RunSummary]:
    """One run of setting ``s``, every step (fixed-step) or every ``dt`` (adaptive) kept in
    memory; the setting's options and ``options`` go to the scheme, with the one its
    ``tolerance`` names."""
    sc = s.scheme
    options = {**dict(s.options), **options}
    m = model.with_output(every=1)
    if sc.tolerance == SIMULATION_TOLERANCE:
        m = m.with_simulation(dt=s.dt, tolerance=s.tolerance)
    else:
        m = m.with_simulation(dt=s.dt)
        if sc.tolerance:
            options[sc.tolerance] = s.tolerance
    marcher = sc.marcher(m, **options)
    sink = _MemorySink()
    summary = simulate(m, sink, marcher=marcher)
    return m, sink.trajectory(), summary


def _run(model: Model, s: Setting, repeats: int) -> tuple[RunResult, _Trajectory]:
    _, traj, summary = _simulate(model, s)
    wall = summary.wall_time
    for _ in range(max(1, repeats) - 1):
        if wall >= REPEAT_BELOW:
            break
        wall = min(wall, _simulate(model, s)[2].wall_time)
    c = summary.counters
    steps = int(c.get("steps", 0))
    st = summary.status
    status = "complete" if st.state == FINISHED else f"failed: {st.message}"
    result = RunResult(
        setting=s, status=status, wall_time=wall, steps=steps,
        iterations_per_step=c.get("iterations", 0) / steps if steps else 0.0,
        energy_change=float(summary.energy_change), max_violation=float(summary.max_violation),
        substepped_steps=int(c.get("substepped_steps", 0)),
        roundoff_steps=int(c.get("roundoff_steps", 0)), stages=int(c.get("stages", 1)),
        body_rms_error=np.full(len(model.bodies), np.nan))
    return result, traj


# -- the reference ---------------------------------------------------------------------------
def _reference_kind(model: Model, reference: str, settings: Sequence[Setting]) -> str:
    """``ode`` or ``richardson``; raises MbsimError when the ODE is needed but impossible, or
    a scheme of the settings cannot march the model."""
    for name in dict.fromkeys(s.method for s in settings):
        registry.get(name).check_model(model)
    try:
        ODE.check_model(model)
        tree = True
    except MbsimError:
        if reference == REF_ODE:
            raise
        tree = False
    if reference == REF_RICHARDSON or not tree:
        return REF_RICHARDSON
    return REF_ODE


def _multiple(dt: float, base: float) -> bool:
    """Whether ``dt`` is a whole multiple of ``base`` (to GRID_SLACK)."""
    k = round(dt / base)
    return k >= 1 and abs(dt - k * base) <= GRID_SLACK * base * k


def _grids(dts: Sequence[float]) -> list[float]:
    """Reference grids: the fewest dts (finest first) of which every dt is a whole multiple."""
    grids: list[float] = []
    for dt in sorted(set(dts)):
        if not any(_multiple(dt, g) for g in grids):
            grids.append(dt)
    return grids


def _common(t_run: np.ndarray, t_ref: np.ndarray, dt: float):
    """Indices (into run, into ref) of the sample times the two share."""
    j = np.clip(np.searchsorted(t_ref, t_run), 1, len(t_ref) - 1) if len(t_ref) > 1 else \
        np.zeros(len(t_run), dtype=np.int64)
    if len(t_ref) > 1:
        j = np.where(np.abs(t_ref[j - 1] - t_run) < np.abs(t_ref[j] - t_run), j - 1, j)
    hit = np.abs(t_ref[j] - t_run) <= GRID_SLACK * dt
    return np.flatnonzero(hit), j[hit]


def _covering(refs: list[_Trajectory], traj: _Trajectory) -> _Trajectory:
    """The reference run whose grid holds every sample time of ``traj``."""
    dt = float(np.min(np.diff(traj.time))) if len(traj.time) > 1 else 1.0
    for ref in refs:
        i, _ = _common(traj.time, ref.time, dt)
        if len(i) == len(traj.time):
            return ref
    raise RuntimeError("no reference grid holds every sample time of a run")  # pragma: no cover


def _measure(result: RunResult, traj: _Trajectory, ref: _Trajectory) -> None:
    """Fill in the errors of ``result`` against ``ref`` on their common sample times."""
    i, j = _common(traj.time, ref.time, result.setting.dt)
    if len(i) == 0:
        return
    d = np.linalg.norm(traj.position[i] - ref.position[j], axis=-1)  # (n, nb)
    result.rms_error = float(np.sqrt(np.mean(d ** 2)))
    result.max_error = float(d.max())
    result.body_rms_error = np.sqrt(np.mean(d ** 2, axis=0))
    result.compared = len(i)


def _reference_kind_name(model: Model) -> str:
    """What the reference scheme integrates for ``model``: its minimum-coordinate ODE, or
    (rigid bodies with a loop or a slider) the index-1 DAE in absolute coordinates."""
    from mbsim.kernels.dae_rigid import needs_dae
    from mbsim.kernels.tree_rigid import is_rigid

    return ("index-1 DAE in absolute coordinates" if is_rigid(model) and needs_dae(model)
            else "minimum-coordinate ODE")


def _groups(runs: Sequence[RunResult]) -> list[tuple[str, Options]]:
    """The fixed-step groups (method, options) of ``runs``, in the order they first appear."""
    return list(dict.fromkeys(r.setting.group for r in runs if r.setting.scheme.fixed_step))


def _extrapolated(runs: Sequence[RunResult]) -> Optional[tuple[str, Options]]:
    """The group a Richardson estimate is made from: the first of the highest declared
    order (of the first group if none declares one); None without fixed-step runs."""
    groups = _groups(runs)
    if not groups:
        return None
    declared = [registry.get(m).order(dict(o)) for m, o in groups]
    known = [(p, -k) for k, p in enumerate(declared) if p is not None]
    return groups[-max(known)[1]] if known else groups[0]


def _richardson_reference(runs, trajectories, reference):
    """The Richardson estimate from the finest two runs of the group of the highest declared
    order (or the finest run as is), with the order its scheme declares for its options.

    Returns (Reference, estimate trajectory or None, the run that is the reference or None).
    """
    why = ("forced (--reference richardson)" if reference == REF_RICHARDSON else
           "the topology is not an open tree, so the minimum-coordinate ODE is not available")
    group = _extrapolated(runs)
    label = group_label(*group) if group is not None else "fixed-step"
    mine = [r.setting.group == group and r.ok for r in runs]
    tight = min((r.setting.tolerance for r, ok in zip(runs, mine) if ok), default=None)
    cand = sorted((r.setting.dt, k) for k, (r, ok) in enumerate(zip(runs, mine))
                  if ok and r.setting.tolerance == tight)
    if not cand:
        return Reference(REF_FINEST, f"none: no {label} run completed ({why})", []), None, None
    h, kh = cand[0]
    sc = runs[kh].setting.scheme
    tol = f", tol {tight:g}" if sc.tolerance else ""
    p = runs[kh].setting.declared_order()  # the order the scheme declares (HWP: 2, 4, 6)
    coarser = [(dt, k) for dt, k in cand if dt > h * (1 + GRID_SLACK)]
    if p is not None and coarser and abs(coarser[0][0] - 2 * h) <= GRID_SLACK * h:
        k2 = coarser[0][1]
        fine, coarse = trajectories[kh], trajectories[k2]
        i, j = _common(coarse.time, fine.time, h)
        xh, x2h = fine.position[j], coarse.position[i]
        est = _Trajectory(coarse.time[i], xh + (xh - x2h) / (2 ** p - 1))
        desc = (f"Richardson estimate from the {label} runs at dt {h:g} and {2 * h:g} s "
                f"({tol[2:] + ', ' if tol else ''}order {p:g}), on the dt {2 * h:g} s "
                f"samples; {why}")
        return Reference(REF_RICHARDSON, desc, []), est, None
    note = ("the scheme declares no fixed order" if p is None else
            f"the two finest dts are not in ratio 2 ({h:g}, {coarser[0][0]:g} s)"
            if coarser else "only one dt")
    desc = (f"the finest {label} run as is (dt {h:g} s{tol}): no Richardson estimate "
            f"because {note}; errors of runs near it are underestimated; {why}")
    return Reference(REF_FINEST, desc, []), trajectories[kh], runs[kh]


def _measured(runs: Sequence[RunResult], group) -> list[RunResult]:
    """The runs of ``group`` that completed and were measured."""
    return [r for r in runs if r.setting.group == group and r.ok and np.isfinite(r.rms_error)]


def _order_note(runs: Sequence[RunResult], group) -> str:
    """Why :func:`_order` finds no order of ``group``."""
    label = group_label(*group)
    measured = _measured(runs, group)
    if len({r.setting.dt for r in measured}) >= 2 and all(r.rms_error == 0 for r in measured):
        return (f"every {label} error is zero (the runs match the reference exactly, e.g. a "
                "mechanism at rest): there is no order to measure")
    return f"needs {label} errors at two dts at least"


def _order(runs: Sequence[RunResult], group) -> Optional[Order]:
    """Observed order of ``group``'s runs at its tightest tolerance (None if < 2 dts)."""
    mine = [r for r in _measured(runs, group) if r.rms_error > 0]
    if not mine:
        return None
    tight = min(r.setting.tolerance for r in mine)
    pick = [r for r in mine if r.setting.tolerance == tight]
    if len({r.setting.dt for r in pick}) < 2:
        return None
    slope, pairwise = observed_order([r.setting.dt for r in pick], [r.rms_error for r in pick])
    method, options = group
    return Order(method, tight, slope, pairwise, options, pick[0].setting.declared_order())
