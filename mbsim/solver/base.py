"""The marcher contract shared by every method (HWP, reference ODE, ...).

A *marcher* advances a model in time in chunks. Python asks it for the next chunk of up to
``n`` stored samples; the marcher returns them with the section crossings found inside the
chunk and a status. Between chunks the driver (:mod:`mbsim.solver.driver`) writes output,
updates progress and checks for interruption. No Python runs inside an HWP step.

Rules every marcher obeys (after scipy.integrate's OdeSolver contract):

1. ``__init__(model)`` prepares everything; it does not step. ``initial_sample()`` returns the
   state at ``model.simulation.t_start`` as a one-row :class:`Chunk`.
2. ``advance(n_samples)`` returns ``(chunk, crossings, status)``. ``chunk`` holds at most
   ``n_samples`` stored samples, each ``model.output.every`` steps apart (the last sample of the
   run may be closer, at exactly ``t_end``). ``crossings`` holds every section crossing located
   inside the steps taken, stored or not.
3. ``status`` is a :class:`Status`: ``RUNNING`` (more to do), ``FINISHED`` (``t_end`` reached),
   or a failure with ``message`` (what, when, how far off) and ``remedy`` (what to try).
   After a failure the chunk still holds every good sample before it.
4. ``counters`` (a dict) accumulates over the whole run: ``steps``, ``iterations``,
   ``max_iterations``, ``max_violation`` (m) and whatever else the method measures.
5. ``prepare()`` does any one-off work before the first step (loading or compiling
   kernels), so that the driver can time it apart from the run.
6. ``checkpoint()`` returns the marching state between chunks as ``(floats, ints)`` (two
   vectors of fixed size for the model) or None if the method cannot resume;
   ``restore(floats, ints)`` continues from it exactly.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

# The most steps a run may take: 1e12 steps are about 17 days at 1.5 µs a step (the double
# pendulum); more is a mistake in dt or t_end (a unit, a missing minus sign).
MAX_STEPS = 10 ** 12
# float64 times near T are math.ulp(T) apart; that spacing must stay below this fraction of
# dt, or the time axis cannot tell the steps apart (t_start = 1e17 s, dt = 1 s: times are
# 16 s apart). From t_start = 0 any run of at most MAX_STEPS steps passes (ulp(T) <= 2.2e-16 T).
TIME_RESOLUTION = 1e-3


@dataclass(frozen=True)
class TimeProblem:
    """What is wrong with a run's time axis: ``key`` is ``t_start``, ``t_end`` or ``dt``;
    ``code`` one of ``not-finite``, ``dt``, ``order``, ``longer``, ``steps``, ``resolution``."""

    key: str
    message: str
    hint: str
    code: str


def time_axis_problems(t_start: float, t_end: float, dt: float) -> list[TimeProblem]:
    """Everything wrong with running from ``t_start`` to ``t_end`` in steps of ``dt``.

    The one check of a run's time settings, used by the model's semantic checks, ``mbsim
    run`` (its --t-end/--dt and --resume --t-end) and ``mbsim study``, before any work:
    finite values, ``dt > 0``, ``t_end > t_start``, ``dt <= t_end - t_start``, at most
    :data:`MAX_STEPS` steps, and a time axis whose float64 spacing at ``max(|t_start|,
    |t_end|)`` is below :data:`TIME_RESOLUTION` x ``dt``. Returns at most one problem.
    """
    for key, value in (("t_start", t_start), ("t_end", t_end), ("dt", dt)):
        if not math.isfinite(value):
            return [TimeProblem(key, f"{key} = {value} s is not a finite number",
                                "give a finite value", "not-finite")]
    if not dt > 0:
        return [TimeProblem("dt", f"dt = {_g(dt)} s must be > 0", "give a positive dt", "dt")]
    span = t_end - t_start
    if not span > 0:
        return [TimeProblem("t_end", f"t_end = {_g(t_end)} s must be after t_start = "
                            f"{_g(t_start)} s", "give a later t_end", "order")]
    if dt > span:
        return [TimeProblem("dt", f"dt = {_g(dt)} s is longer than the run (t_end - t_start = "
                            f"{_g(span)} s)", "give a smaller dt or a later t_end", "longer")]
    steps = span / dt
    if not steps <= MAX_STEPS:
        count = _g(steps, 3) if math.isfinite(steps) else "more than 1e308"
        return [TimeProblem("dt", f"the run would take {count} steps (t_end - t_start = "
                            f"{_g(span)} s in steps of dt = {_g(dt)} s), more than the limit "
                            f"of {_g(MAX_STEPS)} steps (about 17 days of computing)",
                            "give a larger dt or an earlier t_end", "steps")]
    scale = max(abs(t_start), abs(t_end))
    spacing = math.ulp(scale)
    if spacing > TIME_RESOLUTION * dt:
        shifted = t_start != 0
        return [TimeProblem(
            "t_start" if shifted else "dt",
            f"times near {_g(scale)} s are float64 numbers {_g(spacing, 3)} s apart, more "
            f"than {_g(TIME_RESOLUTION)} x dt = {_g(TIME_RESOLUTION * dt, 3)} s: the time axis "
            "cannot resolve the steps (times would repeat or round)",
            f"shift time to start at 0 (t_start: 0, t_end: {_g(span)})" if shifted else
            "give a larger dt or an earlier t_end", "resolution")]
    return []


def _g(x: float, digits: int = 6) -> str:
    """``1e12`` rather than ``1e+12``."""
    return f"{x:.{digits}g}".replace("e+0", "e").replace("e+", "e").replace("e-0", "e-")


def check_time_axis(t_start: float, t_end: float, dt: float) -> None:
    """Raise :class:`~mbsim.errors.MbsimError` with :func:`time_axis_problems`' rows."""
    problems = time_axis_problems(t_start, t_end, dt)
    if problems:
        _raise(problems)


def _raise(problems: list[TimeProblem]) -> None:
    from mbsim.errors import MbsimError, Problem

    raise MbsimError([Problem(p.message, p.hint, path=f"simulation.{p.key}")
                      for p in problems])


def step_count(t_start: float, t_end: float, dt: float) -> tuple[int, float]:
    """Number of steps covering [t_start, t_end] and the size of the last one.

    All steps are ``dt`` except the last, which ends exactly at ``t_end``; a remainder
    shorter than 1e-9 dt is absorbed into the previous step rather than taken alone.

    Raises
    ------
    MbsimError
        When :func:`time_axis_problems` refuses the time axis (non-finite values, dt <= 0,
        more than :data:`MAX_STEPS` steps, a time axis that cannot resolve dt). A run
        shorter than dt, or an empty one, is one step.
    """
    problems = [p for p in time_axis_problems(t_start, t_end, dt)
                if p.code not in ("order", "longer")]
    if problems:
        _raise(problems)
    span = t_end - t_start
    n = max(1, math.ceil(span / dt - 1e-9))
    last = span - (n - 1) * dt
    # a last step equal to dt up to rounding is dt, so that t_end on the grid gives equal
    # steps (and a run extended later continues exactly as one that never stopped)
    return n, dt if abs(last - dt) <= 1e-9 * dt else last


RUNNING = "running"
FINISHED = "finished"
FAILED = "failed"


@dataclass
class Status:
    state: str = RUNNING  # RUNNING | FINISHED | FAILED
    code: str = ""  # machine-readable reason on failure, e.g. "newton-maxiter"
    message: str = ""  # what happened, when and how far off
    remedy: str = ""  # what to try

    @property
    def done(self) -> bool:
        return self.state != RUNNING


@dataclass
class Chunk:
    """Stored samples; ``n`` rows, bodies and joints in model order."""

    time: np.ndarray  # (n,) s
    position: np.ndarray  # (n, n_bodies, 2) m
    velocity: np.ndarray  # (n, n_bodies, 2) m/s
    angle: np.ndarray  # (n, n_joints) rad, continuous (not wrapped)
    rate: np.ndarray  # (n, n_joints) rad/s
    lam: np.ndarray  # (n, n_joints) displacement-constraint multiplier λ
    mu: np.ndarray  # (n, n_joints) momentum-constraint multiplier μ
    iterations: np.ndarray  # (n,) int, Newton iterations of the step (0 where not applicable)
    violation: np.ndarray  # (n,) m, max over joints of | |child - pivot| - length |
    # The energy budget, accumulated step by step by the marcher (exact whatever the output
    # stride): work removed by dampers and work done by drives and loads since t_start.
    dissipated: np.ndarray  # (n,) J, ≥ 0
    input: np.ndarray  # (n,) J
    # Where the scheme has them (HWP): the unknowns z (n, nz) and the tracked coordinates
    # and rates (n, n_tracked) of mbsim.assembly.graph.Layout, from which element types
    # declare outputs beyond the fields above (a rigid body's angle, its spin).
    z: Optional[np.ndarray] = None
    tracked: Optional[np.ndarray] = None
    tracked_rate: Optional[np.ndarray] = None
    # per drive or load (the types with a ``work`` hook, registry order): the work it has put
    # in since t_start and its mean power over the step ending at the sample (n, n_w, 2)
    work: Optional[np.ndarray] = None

    def __len__(self) -> int:
        return int(self.time.shape[0])

    @classmethod
    def empty(cls, n_bodies: int, n_joints: int) -> "Chunk":
        z = np.zeros
        return cls(z(0), z((0, n_bodies, 2)), z((0, n_bodies, 2)), z((0, n_joints)),
                   z((0, n_joints)), z((0, n_joints)), z((0, n_joints)),
                   z(0, dtype=np.int64), z(0), z(0), z(0))


@dataclass
class Crossings:
    """Section crossings located inside steps; ``k`` rows."""

    section: np.ndarray  # (k,) int, index into model.sections
    time: np.ndarray  # (k,) s
    angle: np.ndarray  # (k, n_joints) rad, every joint (the writer keeps those recorded)
    rate: np.ndarray  # (k, n_joints) rad/s

    def __len__(self) -> int:
        return int(self.time.shape[0])

    @classmethod
    def empty(cls, n_joints: int) -> "Crossings":
        return cls(np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros((0, n_joints)),
                   np.zeros((0, n_joints)))


def initial_points(model, first: "Chunk") -> Crossings:
    """The time sections' points at t_start, from the initial state ``first`` (one row).

    A time section whose times t_k = phase + k·every include t_start (to the slack of
    :func:`mbsim.kernels.crossing.time_first`) records the initial state there, as a
    stroboscopic map starts with the initial point; the marchers find the times after it,
    t_start < t_k ≤ t_end, inside their steps. Every joint's column of ``first``.
    """
    from mbsim.kernels.crossing import time_first, time_slack

    t0 = float(first.time[0])
    rows = []
    for i, s in enumerate(model.sections):
        if s.is_time:
            tk = s.phase + (time_first(t0, s.phase, s.every) - 1.0) * s.every
            if abs(tk - t0) <= time_slack(t0):
                rows.append((i, float(tk)))
    if not rows:
        return Crossings.empty(first.angle.shape[1])
    n = len(rows)
    return Crossings(np.array([r[0] for r in rows], dtype=np.int64),
                     np.array([r[1] for r in rows]), np.repeat(first.angle[:1], n, axis=0),
                     np.repeat(first.rate[:1], n, axis=0))


@dataclass
class Marcher:
    """Base class; see the module docstring for the contract."""

    counters: dict = field(default_factory=dict)

    method = "abstract"

    def prepare(self) -> None:
        """One-off work before the first step (default: none)."""

    def checkpoint(self):
        """The state to resume from, or None when the method cannot resume (default)."""
        return None

    def restore(self, floats, ints) -> None:  # pragma: no cover - interface
        raise NotImplementedError(f"method {self.method!r} cannot resume")

    def initial_sample(self) -> Chunk:  # pragma: no cover - interface
        raise NotImplementedError

    def advance(self, n_samples: int) -> tuple[Chunk, Crossings, Status]:  # pragma: no cover
        raise NotImplementedError
