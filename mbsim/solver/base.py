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

import numpy as np

def step_count(t_start: float, t_end: float, dt: float) -> tuple[int, float]:
    """Number of steps covering [t_start, t_end] and the size of the last one.

    All steps are ``dt`` except the last, which ends exactly at ``t_end``; a remainder
    shorter than 1e-9 dt is absorbed into the previous step rather than taken alone.
    """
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
