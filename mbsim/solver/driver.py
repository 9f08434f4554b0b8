"""Drive a marcher through a whole run, chunk by chunk, into a sink.

Python runs here once per chunk: it hands the chunk (with its energy) to the sink, reports
progress and checks whether to stop. The sink is anything with ``append(chunk, energy,
crossings)`` (e.g. :class:`mbsim.results.writer.ResultsWriter`); the solver never imports
the results layer.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from mbsim.assembly.compact import energy as _energy
from mbsim.assembly.graph import build
from mbsim.model.types import Model
from mbsim.solver.base import FAILED, FINISHED, Crossings, Marcher, Status

# Stored samples per chunk handed back by the compiled loop: the larger of a sample bound
# (memory) and a step budget (so progress and interruption are checked about every 0.1 s).
CHUNK_STEPS = 50_000
CHUNK_MAX_SAMPLES = 20_000

INTERRUPTED = "interrupted"


@dataclass
class RunSummary:
    """What a run did; ``as_dict()`` goes into the results file's ``/summary``."""

    status: Status
    method: str
    counters: dict
    samples: int
    t_start: float
    t_reached: float
    wall_time: float  # s, marching and output, after prepare
    prepare_time: float  # s, loading or compiling kernels (once per process)
    energy_change: float  # max |E − E(0)| / |E(0)| over the stored samples (J if E(0) = 0)
    max_violation: float  # m
    energy_reference: float = 0.0  # |E(0)|, J (potential zero hanging along gravity)

    @property
    def simulated(self) -> float:
        """Simulated time covered (s)."""
        return self.t_reached - self.t_start

    def as_dict(self) -> dict:
        d = {k: v for k, v in self.counters.items() if isinstance(v, (int, float))}
        d.update(samples=self.samples, t_reached=self.t_reached, wall_time=self.wall_time,
                 prepare_time=self.prepare_time, energy_change=self.energy_change, max_violation=self.max_violation)
        return d


# The options each method's marcher takes (make_marcher refuses any other).
METHOD_OPTIONS = {"hwp": (), "reference": ("rtol", "atol", "integrator")}


def make_marcher(model: Model, method: str = "hwp", **options) -> Marcher:
    """The marcher of ``method``: ``"hwp"`` (no options) or ``"reference"`` (options: rtol,
    atol, integrator). An option the method does not take raises TypeError."""
    unknown = sorted(set(options) - set(METHOD_OPTIONS.get(method, options)))
    if unknown:
        takes = ", ".join(METHOD_OPTIONS[method]) or "no options"
        raise TypeError(f"method {method!r} does not take option "
                        f"{', '.join(repr(k) for k in unknown)} (it takes: {takes})")
    if method == "hwp":
        from mbsim.solver.hwp import HWPMarcher

        return HWPMarcher(model)
    if method == "reference":
        from mbsim.solver.reference import ReferenceMarcher

        return ReferenceMarcher(model, **options)
    raise ValueError(f"unknown method {method!r}: use 'hwp' or 'reference'")


def chunk_samples(every: int) -> int:
    return max(1, min(CHUNK_MAX_SAMPLES, CHUNK_STEPS // max(every, 1)))


def checkpoint(marcher: Marcher, samples: int, worst: float, t_reached: float):
    """The state to resume from after the samples written so far (None if unsupported)."""
    state = marcher.checkpoint()
    if state is None:
        return None
    floats, ints = state
    return {"floats": floats, "ints": ints,
            "driver": np.array([samples, worst, t_reached], dtype=np.float64)}


def simulate(model: Model, sink=None, *, method: str = "hwp", marcher: Optional[Marcher] = None,
             progress: Optional[Callable[[float], None]] = None,
             should_stop: Optional[Callable[[], bool]] = None, resume: Optional[dict] = None,
             **options) -> RunSummary:
    """Run ``model`` from t_start to t_end (or until failure or ``should_stop()``).

    Parameters
    ----------
    sink : object with ``append(chunk, energy, crossings, checkpoint)``, optional
    progress : called with the simulated time reached after every chunk
    should_stop : polled after every chunk; when it returns True the run stops there with
        status ``interrupted``
    resume : a checkpoint (as passed to the sink) to continue from instead of t_start; the
        sink already holds the samples up to it
    options : passed to the marcher (reference: ``rtol``, ``atol``, ``integrator``)
    """
    graph = build(model)
    t_prep = time.perf_counter()
    marcher = marcher if marcher is not None else make_marcher(model, method, **options)
    marcher.prepare()
    t_wall = time.perf_counter()
    prepare_time = t_wall - t_prep
    first = marcher.initial_sample()
    e0 = _energy(graph, first.position, first.velocity)
    e_ref = abs(float(e0[2][0]))
    if resume is None:
        worst = 0.0
        samples = len(first)
        t_reached = float(first.time[-1])
        if sink is not None:
            sink.append(first, e0, Crossings.empty(len(model.joints)),
                        checkpoint(marcher, samples, worst, t_reached))
    else:
        marcher.restore(resume["floats"], resume["ints"])
        samples, worst, t_reached = resume["driver"]
        samples = int(samples)
    n = chunk_samples(model.output.every)
    while True:
        chunk, crossings, status = marcher.advance(n)
        en = _energy(graph, chunk.position, chunk.velocity)
        if len(chunk):
            worst = max(worst, float(np.max(np.abs(en[2] - e0[2][0]))))
            t_reached = float(chunk.time[-1])
            samples += len(chunk)
        if sink is not None:
            sink.append(chunk, en, crossings, checkpoint(marcher, samples, worst, t_reached))
        if progress is not None:
            progress(t_reached)
        if status.done:
            break
        if should_stop is not None and should_stop():
            status = Status(INTERRUPTED, "interrupted",
                            f"interrupted at t = {t_reached:.6g} s", "")
            break
    wall = time.perf_counter() - t_wall
    counters = dict(marcher.counters)
    return RunSummary(status, marcher.method, counters, samples, model.simulation.t_start,
                      t_reached, wall, prepare_time, worst / e_ref if e_ref > 0 else worst,
                      float(counters.get("max_violation", 0.0)), e_ref)


__all__ = ["simulate", "make_marcher", "RunSummary", "FINISHED", "FAILED", "INTERRUPTED"]
