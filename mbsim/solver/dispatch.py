"""Send a sweep's chunks to workers and hand back their results as they finish.

The engine is Dask's ``distributed``: by default a :class:`distributed.LocalCluster` of one
single-threaded worker process per core, started and stopped here; with an address (``mbsim
sweep --scheduler``, or ``DASK_SCHEDULER_ADDRESS``) an existing cluster, unchanged. A task
is a chunk (member indices ``k·chunk …``): a worker loads the sweep once (from its text: no
file needs to be shared) and marches the chunk (:func:`mbsim.solver.sweep.run_chunk`). A
worker lost mid-chunk is survived: the scheduler gives its task to another (Dask's
``distributed.scheduler.allowed-failures`` times, 3 by default). Chunks are independent and
deterministic, so where and in which order they run does not change a member's result.

``serial`` runs the chunks in this process, one after the other (no Dask), each chunk's
members spread over the cores by the batched kernel's ``prange``: for debugging and small
sweeps.
"""
from __future__ import annotations

import functools
import os
from dataclasses import dataclass
from typing import Iterator, Optional

import numpy as np


@dataclass(frozen=True)
class Spec:
    """What a worker needs to rebuild the sweep: both files' texts and names."""

    file: str
    text: str
    model_file: str
    model_text: str
    max_members: int
    chunk: int
    n_members: int
    digest: str  # Sweep.digest(): names the sweep's tasks on a shared scheduler

    def indices(self, k: int) -> np.ndarray:
        return np.arange(k * self.chunk, min((k + 1) * self.chunk, self.n_members),
                         dtype=np.int64)


def spec_of(sweep, chunk: int, max_members: int) -> Spec:
    return Spec(sweep.file, sweep.text, sweep.model_file, sweep.model.source_text,
                max_members, int(chunk), sweep.n_members, sweep.digest())


@functools.lru_cache(maxsize=4)
def _sweep(spec: Spec):
    from mbsim.model.sweep import load_sweep

    return load_sweep(spec.file, text=spec.text, model_text=spec.model_text,
                      model_file=spec.model_file, max_members=spec.max_members)


def run_one(spec: Spec, k: int, should_stop=None, parallel: bool = False):
    """Chunk ``k`` of the sweep ``spec`` (what a worker runs: one thread, a worker per
    core; ``parallel`` spreads its members over numba's threads instead)."""
    from mbsim.solver.sweep import run_chunk

    return k, run_chunk(_sweep(spec), spec.indices(k), should_stop=should_stop,
                        parallel=parallel)


def default_chunk(n_members: int, workers: int) -> int:
    """About 16 chunks per worker (so a lost worker or an interruption costs little, and the
    progress moves), at most 2000 members and at least 64 (a chunk's own costs: building
    its members, its compiled calls)."""
    return int(max(1, min(2000, max(64, -(-n_members // (16 * max(workers, 1)))))))


def cores() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def run_serial(spec: Spec, todo, should_stop=None) -> Iterator[tuple]:
    """The chunks in this process, one after the other, each chunk's members over the cores
    (numba's prange: the same results, bit for bit); :class:`mbsim.solver.sweep.Stopped`
    once ``should_stop()`` (polled between compiled calls)."""
    for k in todo:
        yield run_one(spec, k, should_stop, parallel=cores() > 1)


class DaskRunner:
    """A Dask client (an embedded LocalCluster, or an existing scheduler's) for one sweep.

    Use as a context manager; :meth:`run` yields ``(k, ChunkResult)`` as chunks finish."""

    def __init__(self, address: Optional[str] = None, workers: Optional[int] = None):
        self.address = address
        self.workers = workers
        self.cluster = None
        self.client = None
        self._futures: list = []

    def __enter__(self) -> "DaskRunner":
        import logging

        import dask
        from distributed import Client, LocalCluster

        dask.config.set({"distributed.worker.daemon": False,
                         "distributed.admin.tick.limit": "60s"})
        if self.address:
            self.client = Client(self.address, timeout="20s")
        else:
            n = self.workers or cores()
            self.cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                        dashboard_address=None, silence_logs=logging.ERROR,
                                        scheduler_port=0, memory_limit=0)
            self.client = Client(self.cluster)
        return self

    def run(self, spec: Spec, todo, should_stop=None) -> Iterator[tuple]:
        """``(k, ChunkResult)`` as chunks finish; :class:`mbsim.solver.sweep.Stopped` once
        ``should_stop()`` (polled every 0.2 s while waiting)."""
        from distributed import wait

        from mbsim.solver.sweep import Stopped

        futures = [self.client.submit(run_one, spec, int(k), pure=False,
                                      key=f"mbsim-sweep-{spec.digest[:12]}-{int(k)}")
                   for k in todo]
        self._futures = futures
        pending = set(futures)
        while pending:
            if should_stop is not None and should_stop():
                raise Stopped()
            try:
                done, pending = wait(pending, timeout=0.2, return_when="FIRST_COMPLETED")
            except TimeoutError:
                continue
            for fut in done:
                yield fut.result()
                fut.release()

    def __exit__(self, *exc) -> None:
        for fut in self._futures:
            fut.cancel()
        if self.client is not None:
            self.client.close(timeout=10)
        if self.cluster is not None:
            self.cluster.close(timeout=10)
