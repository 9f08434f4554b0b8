"""Stream a run into an HDF5 results file, chunk by chunk, in constant memory.

The layout is defined in :mod:`mbsim.results.layout`. The file is marked
``@status = running`` from the start and flushed after every chunk, so a run that fails or
is interrupted leaves a readable file that says so.

Killed runs: every object is created up front, then the file switches to HDF5's SWMR
(single-writer, multiple-reader) mode, in which each flush leaves the file consistent on
disk. A process killed with SIGKILL leaves a file that opens (``h5py.File(path, "r",
swmr=True)``; mbsim's reader does this by itself) and holds every sample up to the last
flush — one chunk, about 0.1 s of wall time. With each chunk the marcher's state is written
to ``/checkpoint`` (two alternating slots, so one is always complete), which is what
``mbsim run --resume`` continues from. At the end the file is reopened normally to record
the status and the summary.
"""
from __future__ import annotations

import datetime as _dt
from typing import Optional

import h5py
import numpy as np

from mbsim import __version__
from mbsim.model.types import Model
from mbsim.results import layout as L
from mbsim.solver.base import Chunk, Crossings

ROWS_PER_HDF5_CHUNK = 4096  # HDF5 chunk length of the time series (storage, not the run)


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).astimezone().isoformat(timespec="seconds")


class ResultsWriter:
    """Write one run. Use as a context manager; call :meth:`append` per chunk, then
    :meth:`finish`. Leaving the context without ``finish`` marks the file ``failed``."""

    def __init__(self, path: str, model: Model, *, method: str, settings: Optional[dict] = None,
                 checkpoint: Optional[dict] = None, copy_from=None):
        """``checkpoint``: a template checkpoint (shapes of its arrays) or None when the
        method cannot resume; ``copy_from``: a :class:`mbsim.results.resume.Resumable`
        whose samples (up to its checkpoint) start this file."""
        self.path = str(path)
        self.model = model
        self.method = method
        self.settings = dict(settings or {})
        self.checkpoint_template = checkpoint
        self.copy_from = copy_from
        self._file: Optional[h5py.File] = None
        self._chunks = 0
        self.n = 0
        self.section_counts = {s.name: 0 for s in model.sections}

    # -- lifecycle -------------------------------------------------------------------------
    def __enter__(self) -> "ResultsWriter":
        try:
            self.open()
        except BaseException as exc:
            self._abandon(exc)
            raise
        return self

    def _abandon(self, exc: BaseException) -> None:
        """Mark a file that could not be set up as failed (best effort) and close it."""
        f = self._file
        self._file = None
        if f is None:
            return
        try:
            f.attrs["status"] = L.STATUS_FAILED
            f.attrs["message"] = f"could not set up the results file: {exc}"
        except Exception:  # noqa: BLE001 - the original error is what matters
            pass
        f.close()

    def __exit__(self, exc_type, exc, tb) -> None:
        if self._file is not None:
            if exc_type is not None:
                what = "interrupted" if issubclass(exc_type, KeyboardInterrupt) else "failed"
                status = L.STATUS_INTERRUPTED if what == "interrupted" else L.STATUS_FAILED
                self.finish(status, f"run {what}: {exc_type.__name__}: {exc}", {})
            else:
                self.close()

    def open(self) -> None:
        m = self.model
        f = h5py.File(self.path, "w", libver="latest")
        self._file = f
        f.attrs["format"] = L.FORMAT
        f.attrs["format_version"] = L.FORMAT_VERSION
        f.attrs["mbsim_version"] = __version__
        f.attrs["status"] = L.STATUS_RUNNING
        f.attrs["message"] = "run in progress (or stopped before it could say otherwise)"
        f.attrs["created"] = _now()
        f.attrs["model"] = m.source_text
        f.attrs["model_path"] = m.source_path or ""
        f.attrs["name"] = m.name
        f.attrs["method"] = self.method
        sim = m.simulation
        for key, value in dict(dt=sim.dt, t_start=sim.t_start, t_end=sim.t_end,
                               tolerance=sim.tolerance, max_iterations=sim.max_iterations,
                               every=m.output.every, **self.settings).items():
            f.attrs[key] = value
        f.attrs["bodies"] = np.array([b.name for b in m.bodies], dtype=h5py.string_dtype())
        f.attrs["joints"] = np.array([j.name for j in m.joints], dtype=h5py.string_dtype())

        time = self._dataset(f, "time", (), *L.TIME)
        time.make_scale("time")
        self._time = time
        self._body = [{k: self._dataset(f, f"bodies/{b.name}/{k}", (2,), u, n.format(name=b.name))
                       for k, (u, n) in L.BODY.items()} for b in m.bodies]
        self._joint = [{k: self._dataset(f, f"joints/{j.name}/{k}", (), u, n.format(name=j.name))
                        for k, (u, n) in L.JOINT.items()} for j in m.joints]
        self._energy = {k: self._dataset(f, f"energy/{k}", (), u, n)
                        for k, (u, n) in L.ENERGY.items()}
        self._solver = {k: self._dataset(f, f"solver/{k}", (), u, n,
                                         dtype=np.int64 if k == "iterations" else np.float64)
                        for k, (u, n) in L.SOLVER.items()}
        for ds in [ds for group in self._body + self._joint for ds in group.values()] + \
                list(self._energy.values()) + list(self._solver.values()):
            ds.dims[0].attach_scale(time)
            ds.dims[0].label = "time"
        self._sections = []
        for s in m.sections:
            g = f.create_group(f"sections/{s.name}")
            g.attrs.update(joint=s.joint, angle=s.angle, direction=s.direction)
            g.attrs["record"] = np.array(s.record, dtype=h5py.string_dtype())
            sec = {"time": self._dataset(f, f"sections/{s.name}/time", (), *L.SECTION_TIME)}
            for jn in s.record:
                for k, (u, n) in L.SECTION_JOINT.items():
                    sec[(jn, k)] = self._dataset(f, f"sections/{s.name}/{jn}/{k}", (), u,
                                                 n.format(name=jn))
            self._sections.append(sec)
        if self.checkpoint_template is not None:
            g = f.create_group("checkpoint")
            g.attrs["description"] = ("marching state after the samples written so far, in "
                                      "two alternating slots; read by mbsim run --resume")
            arrays = dict(self.checkpoint_template,
                          sections=np.zeros(len(m.sections), dtype=np.int64))
            for key, value in arrays.items():
                shape = (2,) + np.shape(value)
                g.create_dataset(key, shape=shape, dtype=np.asarray(value).dtype,
                                 fillvalue=-1, chunks=shape if all(shape) else None)
        if self.copy_from is not None:
            self._copy(self.copy_from)
        f.flush()
        f.swmr_mode = True

    def _copy(self, source) -> None:
        """Start with the samples and crossings of an earlier file, up to its checkpoint."""
        f = self._file
        for path, values in source.series():
            self._extend(f[path], values)
        for s, sec in enumerate(self._sections):
            name = self.model.sections[s].name
            for key, ds in sec.items():
                sub = "time" if key == "time" else f"{key[0]}/{key[1]}"
                self._extend(ds, source.section_values(name, sub))
            self.section_counts[name] = source.section_counts[name]
        self.n = source.samples

    def _dataset(self, f, path, tail, units, long_name, dtype=np.float64):
        ds = f.create_dataset(path, shape=(0,) + tail, maxshape=(None,) + tail, dtype=dtype,
                              chunks=(ROWS_PER_HDF5_CHUNK,) + tail)
        ds.attrs["units"] = units
        ds.attrs["long_name"] = long_name
        return ds

    # -- data ----------------------------------------------------------------------------
    @staticmethod
    def _extend(ds: h5py.Dataset, values: np.ndarray) -> None:
        n0 = ds.shape[0]
        ds.resize(n0 + values.shape[0], axis=0)
        ds[n0:] = values

    def append(self, chunk: Chunk, energy: tuple, crossings: Crossings,
               checkpoint: Optional[dict] = None) -> None:
        """Append a chunk of samples, their (kinetic, potential, total) energy, crossings,
        and the checkpoint after them; then flush."""
        if len(chunk):
            self._extend(self._time, chunk.time)
            for b, group in enumerate(self._body):
                self._extend(group["position"], chunk.position[:, b])
                self._extend(group["velocity"], chunk.velocity[:, b])
            for j, group in enumerate(self._joint):
                self._extend(group["angle"], chunk.angle[:, j])
                self._extend(group["rate"], chunk.rate[:, j])
                self._extend(group["lambda"], chunk.lam[:, j])
                self._extend(group["mu"], chunk.mu[:, j])
            for key, values in zip(("kinetic", "potential", "total"), energy):
                self._extend(self._energy[key], values)
            self._extend(self._solver["iterations"], chunk.iterations)
            self._extend(self._solver["constraint_violation"], chunk.violation)
            self.n += len(chunk)
        if len(crossings):
            jidx = {j.name: i for i, j in enumerate(self.model.joints)}
            for s, sec in enumerate(self._sections):
                rows = crossings.section == s
                if not rows.any():
                    continue
                self._extend(sec["time"], crossings.time[rows])
                for jn in self.model.sections[s].record:
                    self._extend(sec[(jn, "angle")], crossings.angle[rows, jidx[jn]])
                    self._extend(sec[(jn, "rate")], crossings.rate[rows, jidx[jn]])
                self.section_counts[self.model.sections[s].name] += int(rows.sum())
        if checkpoint is not None and "checkpoint" in self._file:
            g = self._file["checkpoint"]
            slot = self._chunks % 2
            for key, value in checkpoint.items():
                g[key][slot] = value
            if self.model.sections:
                g["sections"][slot] = [self.section_counts[s.name]
                                       for s in self.model.sections]
        self._chunks += 1
        self._file.flush()

    def finish(self, status: str, message: str, summary: dict) -> None:
        """Close the SWMR file, reopen it normally and record the status and summary."""
        self.close()
        f = self._file = h5py.File(self.path, "a", libver="latest")
        f.attrs["status"] = status
        f.attrs["message"] = message
        f.attrs["finished"] = _now()
        g = f.require_group("summary")
        for k, v in summary.items():
            g.attrs[k] = v
        self.close()

    def close(self) -> None:
        if self._file is not None:
            self._file.flush()
            self._file.close()
            self._file = None
