"""Stream a run into an HDF5 results file, chunk by chunk, in constant memory.

The layout is defined in :mod:`mbsim.results.layout`. The file is marked
``@status = running`` from the start and flushed after every chunk, so a run that fails or
is interrupted leaves a readable file that says so.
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

    def __init__(self, path: str, model: Model, *, method: str, settings: Optional[dict] = None):
        self.path = str(path)
        self.model = model
        self.method = method
        self.settings = dict(settings or {})
        self._file: Optional[h5py.File] = None
        self.n = 0
        self.section_counts = {s.name: 0 for s in model.sections}

    # -- lifecycle -------------------------------------------------------------------------
    def __enter__(self) -> "ResultsWriter":
        self.open()
        return self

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
        f.flush()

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

    def append(self, chunk: Chunk, energy: tuple, crossings: Crossings) -> None:
        """Append a chunk of samples, their (kinetic, potential, total) energy, and crossings."""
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
        self._file.flush()

    def finish(self, status: str, message: str, summary: dict) -> None:
        f = self._file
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
