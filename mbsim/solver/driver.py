"""Drive a marcher through a whole run, chunk by chunk, into a sink.

Python runs here once per chunk: it hands the chunk (with its energy) to the sink, reports
progress and checks whether to stop. The sink is anything with ``append(chunk, energy,
crossings)`` (e.g. :class:`mbsim.results.writer.ResultsWriter`); the solver never imports
the results layer.
"""
from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass
from typing import Callable, ContextManager, Optional

import numpy as np

from mbsim.assembly.graph import build
from mbsim.model.types import Model
from mbsim.solver.base import FAILED, FINISHED, Marcher, Status, initial_points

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
    # max |E − input + dissipated − E(0)| / |E(0)| over the stored samples (J if E(0) = 0):
    # the drift of the energy balance, which is that of E when nothing does work
    energy_change: float
    max_violation: float  # m
    # |E(0)| (J; potential zero hanging along gravity), or the work put in or dissipated
    # when larger: what energy_change is relative to
    energy_reference: float = 0.0
    dissipated: float = 0.0  # J, work removed by dampers over the run (to t_reached)
    input: float = 0.0  # J, work done by drives and loads over the run

    @property
    def scheme(self):
        """The registered scheme that ran (None for a marcher of no registered scheme)."""
        from mbsim.schemes import registry

        return registry.find(self.method)

    @property
    def simulated(self) -> float:
        """Simulated time covered (s)."""
        return self.t_reached - self.t_start

    def as_dict(self) -> dict:
        d = {k: v for k, v in self.counters.items() if isinstance(v, (int, float))}
        d.update(samples=self.samples, t_reached=self.t_reached, wall_time=self.wall_time,
                 prepare_time=self.prepare_time, energy_change=self.energy_change, max_violation=self.max_violation,
                 dissipated=self.dissipated, input=self.input)
        return d


def make_marcher(model: Model, method: Optional[str] = None, **options) -> Marcher:
    """The marcher of the scheme ``method`` (default: the registry's first) with ``options``.

    Raises ValueError for an unknown method, and
    :class:`~mbsim.schemes.base.SchemeOptionError` (a ValueError) for an option the scheme
    does not take, naming it and listing those it takes.
    """
    from mbsim.schemes import registry

    return registry.get(registry.DEFAULT if method is None else method).marcher(model,
                                                                                **options)


def _energy(graph, chunk):
    """(kinetic, potential, total, dissipated, input) of the chunk's samples (J)."""
    return graph.energy(chunk.position, chunk.velocity, chunk.z) + (chunk.dissipated, chunk.input)


def _balance(en):
    """total − input + dissipated: constant (E(0)) for any model, dissipative or not."""
    return en[2] - en[4] + en[3]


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


class _Wound:
    """The torsional springs wound more than half a turn from rest (their terms take
    θ − θ₀ in [−π, π): docs/derivation.md §17), from the samples' tracked hinge angles."""

    def __init__(self, model, graph):
        from mbsim.elements import torsional_spring as ts

        self.on = any(f.element == ts.NAME for f in model.forces)
        self.model, self.graph, self.worst = model, graph, {}

    def see(self, chunk) -> None:
        if not self.on or chunk.tracked is None or not len(chunk):
            return
        from mbsim.elements import torsional_spring as ts

        for name, turn in ts.wound(self.model, chunk.tracked, self.graph.layout):
            self.worst[name] = max(turn, self.worst.get(name, 0.0))

    def counters(self) -> dict:
        if not self.worst:
            return {}
        name = max(self.worst, key=self.worst.get)
        return {"wound_spring": name, "wound_turn": self.worst[name]}


def simulate(model: Model, sink=None, *, method: Optional[str] = None,
             marcher: Optional[Marcher] = None,
             progress: Optional[Callable[[float], None]] = None,
             should_stop: Optional[Callable[[], bool]] = None, resume: Optional[dict] = None,
             preparing: Optional[Callable[[], ContextManager]] = None,
             **options) -> RunSummary:
    """Run ``model`` from t_start to t_end (or until failure or ``should_stop()``).

    Parameters
    ----------
    sink : object with ``append(chunk, energy, crossings, checkpoint)``, optional
    progress : called with the simulated time reached after every chunk
    should_stop : polled after every chunk; when it returns True the run stops there with
        status ``interrupted``
    preparing : a context manager factory entered around ``marcher.prepare()`` (loading or,
        the first time, compiling the kernels): how a command tells its user what a long
        first start is doing
    resume : a checkpoint (as passed to the sink) to continue from instead of t_start; the
        sink already holds the samples up to it
    method : a registered scheme's name (default: :data:`mbsim.schemes.registry.DEFAULT`);
        ignored when ``marcher`` is given
    options : the scheme's options (:attr:`mbsim.schemes.base.Scheme.options`)
    """
    t_prep = time.perf_counter()
    marcher = marcher if marcher is not None else make_marcher(model, method, **options)
    graph = getattr(marcher, "graph", None)  # the HWP marcher's own; the energy needs one
    graph = graph if graph is not None and graph.model is model else build(model)
    with (preparing() if preparing is not None else contextlib.nullcontext()):
        marcher.prepare()
    t_wall = time.perf_counter()
    prepare_time = t_wall - t_prep
    first = marcher.initial_sample()
    e0 = _energy(graph, first)
    e_ref = abs(float(e0[2][0]))
    budget = (float(first.dissipated[-1]), float(first.input[-1]))
    if resume is None:
        worst = 0.0
        samples = len(first)
        t_reached = float(first.time[-1])
        if sink is not None:
            sink.append(first, e0, initial_points(model, first),
                        checkpoint(marcher, samples, worst, t_reached))
    else:
        marcher.restore(resume["floats"], resume["ints"])
        samples, worst, t_reached = resume["driver"]
        samples = int(samples)
    n = chunk_samples(model.output.every)
    wound = _Wound(model, graph)
    while True:
        chunk, crossings, status = marcher.advance(n)
        en = _energy(graph, chunk)
        wound.see(chunk)
        if len(chunk):
            worst = max(worst, float(np.max(np.abs(_balance(en) - e0[2][0]))))
            t_reached = float(chunk.time[-1])
            samples += len(chunk)
            budget = (float(chunk.dissipated[-1]), float(chunk.input[-1]))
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
    counters.update(wound.counters())
    # relative to the energy that flowed too: a scene driven from rest has E(0) = 0
    scale = max(e_ref, abs(budget[0]), abs(budget[1]))
    return RunSummary(status, marcher.method, counters, samples, model.simulation.t_start,
                      t_reached, wall, prepare_time, worst / scale if scale > 0 else worst,
                      float(counters.get("max_violation", 0.0)), scale, *budget)


__all__ = ["simulate", "make_marcher", "RunSummary", "FINISHED", "FAILED", "INTERRUPTED"]
