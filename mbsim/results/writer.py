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
``mbsim run --resume`` continues from, with the digests of what it was made from
(:mod:`mbsim.results.checkpoint`). At the end the file is reopened normally to record the
status and the summary (see :meth:`ResultsWriter.finish` for why that needs no HDF5 lock).

One writer per file is the caller's job: ``mbsim run`` holds :class:`mbsim.results.lock.
WriteLock` for the whole run.

HDF5 chunks are sized to the run (:func:`rows_per_chunk`): each dataset's storage grows a
chunk at a time, so a fixed 4096-row chunk made a short run of a large model mostly empty
chunks.
"""
from __future__ import annotations

import datetime as _dt
import os
from typing import Optional

import h5py
import numpy as np

from mbsim import __version__
from mbsim.assembly.graph import Layout
from mbsim.elements.registry import TYPES
from mbsim.model.types import Model
from mbsim.results import layout as L
from mbsim.results.checkpoint import settings_digest, slot_digest
from mbsim.schemes import registry
from mbsim.solver.base import Chunk, Crossings, step_count

ROWS_PER_HDF5_CHUNK = 4096  # the longest HDF5 chunk of a time series (storage, not the run)
MIN_ROWS_PER_CHUNK = 16
SECTION_ROWS_PER_CHUNK = 1024  # the longest chunk of a section's datasets


def expected_samples(model: Model) -> int:
    """An upper bound on the samples a run of ``model`` stores (initial + every k-th step
    + the last)."""
    sim = model.simulation
    steps, _ = step_count(sim.t_start, sim.t_end, sim.dt)
    return steps // model.output.every + 2


def rows_per_chunk(samples: int, longest: int = ROWS_PER_HDF5_CHUNK) -> int:
    """HDF5 chunk length for a dataset expected to hold ``samples`` rows: the whole run in
    one chunk when short, bounded so long runs keep chunks of a few tens of kB."""
    return int(max(MIN_ROWS_PER_CHUNK, min(longest, samples)))


STACKED_CHUNK_BYTES = 64 * 1024  # a stacked dataset's HDF5 chunk: as a per-instance one


def stacked_chunks(rows: int, tail: tuple) -> tuple:
    """HDF5 chunk shape of a stacked dataset (rows, instances, ...) of ``tail`` = (n, ...):
    ``rows`` samples (the run's, when short: no empty rows) and as many instances as fit in
    :data:`STACKED_CHUNK_BYTES` — all of them for a short run, one for a long one (each
    instance's series then reads as in format 1)."""
    rows = max(1, int(rows))
    item = 8 * int(np.prod(tail[1:], dtype=np.int64))
    width = int(min(tail[0], max(1, STACKED_CHUNK_BYTES // (rows * item))))
    return (rows, max(width, 1)) + tuple(tail[1:])


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).astimezone().isoformat(timespec="seconds")


def _scale(scales: dict, group: str, dim: str) -> h5py.Dataset:
    """The dimension scale ``dim`` resolves to for a dataset in ``group`` (a path), as
    netCDF-4 resolves a dimension: the scale of that name in the group or its nearest
    ancestor. ``scales``: every scale made so far, by path."""
    g = group.rstrip("/")
    while True:
        scale = scales.get(f"{g}/{dim}")
        if scale is not None:
            return scale
        if not g:
            raise ValueError(f"no dimension scale '{dim}' for the datasets of {group}")
        g = g.rsplit("/", 1)[0]


def _attach_scales(ds: h5py.Dataset, dims: tuple, scales: dict, links: dict) -> None:
    """Attach to each axis of ``ds`` the scale its name in ``dims`` resolves to, and note in
    ``links`` (group path/dim -> scale path) each scale found in an ancestor, to be
    hard-linked into ``ds``'s group when the run finishes: one HDF5 object under two names,
    so the group opened alone (xarray reads only the group's own variables) has the
    coordinate, and netCDF-4 readers resolve the dimension to that same scale.

    The links are made at the finish, outside SWMR mode: HDF5 2.0's SWMR writer breaks
    ("Child entry doesn't have a flush dependency parent array", then a crash) once a
    few thousand multiply-linked objects are in its metadata cache (a 1000-link chain),
    while the same links made in a file opened normally are fine."""
    if len(dims) != ds.ndim:
        raise ValueError(f"{ds.name}: {len(dims)} dims {dims} for {ds.ndim} axes")
    group = ds.name.rsplit("/", 1)[0] or "/"
    for axis, dim in enumerate(dims):
        scale = _scale(scales, group, dim)
        where = scale.name.rsplit("/", 1)[0] or "/"
        if where != group:
            links[f"{group.rstrip('/')}/{dim}"] = scale.name
        h5py.h5ds.attach_scale(ds.id, scale.id, axis)  # as ds.dims[axis].attach_scale
        h5py.h5ds.set_label(ds.id, axis, dim.encode())


def make_scale_links(f: h5py.File, links: dict) -> None:
    """Hard-link each dimension scale into the groups whose datasets use it (see
    :func:`_attach_scales`)."""
    for path, target in links.items():
        if path not in f:
            f[path] = f[target]


class ResultsWriter:
    """Write one run. Use as a context manager; call :meth:`append` per chunk, then
    :meth:`finish`. Leaving the context without ``finish`` marks the file ``failed``."""

    def __init__(self, path: str, model: Model, *, method, settings: Optional[dict] = None,
                 checkpoint: Optional[dict] = None, copy_from=None,
                 max_bytes: Optional[float] = None, stacked: Optional[bool] = None):
        """``method``: the scheme (or its registered name); ``settings``: its options, of
        which the scheme says which are stored as root attributes
        (:meth:`mbsim.schemes.base.Scheme.recorded`). ``checkpoint``: a template
        checkpoint (shapes of its arrays) or None when the method cannot resume;
        ``copy_from``: a :class:`mbsim.results.resume.Resumable` whose samples (up to its
        checkpoint) start this file; ``max_bytes``: after each flush, :attr:`over_limit`
        says whether the file has grown past it (the caller stops the run); ``stacked``:
        the layout (format 2's stacked datasets, or format 1's group per body and joint;
        default: :func:`mbsim.results.layout.stacked_for` the model's size)."""
        self.path = str(path)
        self.model = model
        self.scheme = registry.get(method) if isinstance(method, str) else method
        self.method = self.scheme.name
        self.settings = self.scheme.recorded(settings)
        self.checkpoint_template = checkpoint
        self.copy_from = copy_from
        self._file: Optional[h5py.File] = None
        self._links: dict = {}  # group/dim -> scale path, hard-linked at the finish
        self._scales: dict = {}  # path -> the dimension scales made so far
        self._layout = Layout(model)
        self._types = {t.name: t for t in TYPES}
        self._type_of = self._layout.types()  # instance name -> its element type's name
        self._place = {n: k for names in self._layout.instances.values()
                       for k, n in enumerate(names)}  # its place among its type's
        self._derived_arrays: dict = {}  # type name -> its struct of arrays (derived outputs)
        self._chunks = 0
        self.n = 0
        self.section_counts = {s.name: 0 for s in model.sections}
        self.max_bytes = max_bytes
        self.over_limit = False
        self.size = 0  # bytes, after the last flush
        self.t_written = float("nan")  # the last sample time in the file
        # bytes a sample row and a crossing row of each section add (data, not metadata)
        self._row_bytes = 8 * (1 + 4 * len(model.bodies) + 4 * len(model.joints) + 7)
        self._crossing_bytes = np.array([8 * (1 + 2 * len(s.record)) for s in model.sections],
                                        dtype=np.float64)
        self._settings_digest = ""
        self._samples = expected_samples(model)
        self._rows = rows_per_chunk(self._samples)
        self._section_rows = rows_per_chunk(self._samples, SECTION_ROWS_PER_CHUNK)
        # format 2 (stacked) for a large model, else 1 (a group per body and joint)
        if stacked is None:
            stacked = L.stacked_for(len(model.bodies), len(model.joints))
        self.version = L.STACKED if stacked else L.PER_INSTANCE
        self._places = L.places([b.name for b in model.bodies],
                                [j.name for j in model.joints], self._type_of,
                                [(d.name, d.kind) for d in model.drives], self.version)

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
                try:
                    self.finish(status, f"run {what}: {exc_type.__name__}: {exc}", {})
                except Exception:  # noqa: BLE001 - best effort: the original error is raised
                    self._file = None
            else:
                self.close()

    def open(self) -> None:
        m = self.model
        if os.path.isfile(self.path):
            # a new file, not the old one truncated in place: a reader that holds the old
            # file open (HDF5 locks it) keeps reading it, and this run can still start
            os.unlink(os.path.realpath(self.path))
        f = h5py.File(self.path, "w", libver="latest")
        self._file = f
        f.attrs["format"] = L.FORMAT
        f.attrs["format_version"] = self.version
        if self.version >= L.STACKED:
            f.attrs["layout"] = "stacked"
        f.attrs["mbsim_version"] = __version__
        f.attrs["status"] = L.STATUS_RUNNING
        f.attrs["message"] = "run in progress (or stopped before it could say otherwise)"
        f.attrs["created"] = _now()
        f.attrs["model"] = m.source_text
        f.attrs["model_path"] = m.source_path or ""
        f.attrs["name"] = m.name
        f.attrs["method"] = self.method
        f.attrs["exact"] = self.scheme.exact(self.settings, m)
        sim = m.simulation
        for key, value in dict(dt=sim.dt, t_start=sim.t_start, t_end=sim.t_end,
                               tolerance=sim.tolerance, max_iterations=sim.max_iterations,
                               every=m.output.every, **self.settings).items():
            f.attrs[key] = value
        f.attrs["bodies"] = np.array([b.name for b in m.bodies], dtype=h5py.string_dtype())
        f.attrs["joints"] = np.array([j.name for j in m.joints], dtype=h5py.string_dtype())

        # the dimension scales first: every dataset's dims name one of them
        time = self._dataset(f, "time", L.TIME)
        self._time = time
        component = f.create_dataset("component", data=np.array(
            L.COMPONENTS, dtype=h5py.string_dtype()))
        component.attrs["long_name"] = L.COMPONENT.long_name
        component.make_scale("component")
        self._scales["/component"] = component
        types = self._type_of
        if any(types.get(x.name, "") != L.DEFAULT_TYPE[kind] for kind, xs in
               (("body", m.bodies), ("joint", m.joints)) for x in xs):
            for key, kind, xs in (("body_types", "body", m.bodies),
                                  ("joint_types", "joint", m.joints)):
                f.attrs[key] = np.array([types.get(x.name, L.DEFAULT_TYPE[kind]) for x in xs],
                                        dtype=h5py.string_dtype())
        # per instance (format 1) or per element type (format 2): the datasets, the Chunk
        # field each is written from and its column(s) there
        self._groups = []
        index = {x.name: i for xs in (m.bodies, m.joints) for i, x in enumerate(xs)}
        if self.version >= L.STACKED:
            for kind, t, group, names in L.stacked_groups([b.name for b in m.bodies],
                                                          [j.name for j in m.joints], types):
                self._names_scale(f, group, L.INSTANCE_DIM[kind], names)
                for k, (q, source) in L.outputs(kind, t).items():
                    cols = np.array([self._column(kind, index[n], n, source) for n in names],
                                    dtype=np.int64)
                    self._groups.append((self._dataset(f, f"{group}/{k}",
                                                       L.stacked_quantity(kind, q),
                                                       width=len(names)),
                                         source, cols, names[0]))
        else:
            for kind, group, xs in (("body", "bodies", m.bodies),
                                    ("joint", "joints", m.joints)):
                for i, x in enumerate(xs):
                    for k, (q, source) in L.outputs(kind, types.get(x.name, "")).items():
                        self._groups.append((self._dataset(f, f"{group}/{x.name}/{k}", q,
                                                           name=x.name), source,
                                             self._column(kind, i, x.name, source), x.name))
        # per drive: what it applies (from its multipliers) and its work and power
        self._drives = []
        working = [n for t in TYPES if t.work is not None
                   for n in self._layout.instances.get(t.name, ())]
        for d in m.drives:
            for k, q in L.DRIVE[d.kind].items():
                self._drives.append((self._dataset(f, f"drives/{d.name}/{k}", q, name=d.name),
                                     k, self._place[d.name], working.index(d.name), d.name))
        self._energy = {k: self._dataset(f, f"energy/{k}", q) for k, q in L.ENERGY.items()}
        self._solver = {k: self._dataset(f, f"solver/{k}", q,
                                         dtype=np.int64 if k == "iterations" else np.float64)
                        for k, q in L.SOLVER.items()}
        self._sections = []
        for s in m.sections:
            g = f.create_group(f"sections/{s.name}")
            if s.is_time:  # a time section: its period and phase
                g.attrs.update(every=s.every, phase=s.phase)
            else:
                g.attrs.update(joint=s.joint, angle=s.angle, direction=s.direction)
            g.attrs["record"] = np.array(s.record, dtype=h5py.string_dtype())
            rows = self._section_rows
            sec = {"time": self._dataset(f, f"sections/{s.name}/time", L.SECTION_TIME,
                                         rows=rows)}
            # sections/<name>/time is the section's own scale: its datasets resolve to it
            if self.version >= L.STACKED and s.record:  # a dataset per quantity, a column
                self._names_scale(f, f"sections/{s.name}", "joint", s.record)
                for k, q in L.SECTION_STACKED.items():
                    sec[k] = self._dataset(f, f"sections/{s.name}/{k}", q, rows=rows,
                                           width=len(s.record))
            elif self.version < L.STACKED:
                for jn in s.record:
                    for k, q in L.SECTION_JOINT.items():
                        sec[(jn, k)] = self._dataset(f, f"sections/{s.name}/{jn}/{k}", q,
                                                     name=jn, rows=rows)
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
            g.create_dataset("sha256", shape=(2,), dtype="S64")
            # every root attribute is set by now: the digest of what the checkpoint is of
            self._settings_digest = settings_digest(f.attrs, [s.name for s in m.sections])
            g.attrs["settings_sha256"] = self._settings_digest
        if self.copy_from is not None:
            self._copy(self.copy_from)
        f.flush()
        f.swmr_mode = True
        self.size = f.id.get_filesize()

    def _copy(self, source) -> None:
        """Start with the samples and crossings of an earlier file, up to its checkpoint
        (read series by series, by logical path, whichever layout it has)."""
        f = self._file
        filled: dict = {}  # logical path -> rows written so far
        for path, values in source.series():
            place = self._places[path]
            lo = filled.get(path, 0)
            self._put(f[place.path], place.column, lo, values)
            filled[path] = lo + values.shape[0]
        for s, sec in enumerate(self._sections):
            name = self.model.sections[s].name
            for sub, place in L.section_places(self.model.sections[s].record,
                                               self.version).items():
                self._put(f[f"sections/{name}/{place.path}"], place.column, 0,
                          source.section_values(name, sub))
            self.section_counts[name] = source.section_counts[name]
        self.n = source.samples
        self.t_written = source.t_reached

    @staticmethod
    def _put(ds: h5py.Dataset, column: Optional[int], lo: int, values: np.ndarray) -> None:
        """Write ``values`` at rows ``lo``… of ``ds`` (its ``column``, if stacked), growing it."""
        hi = lo + values.shape[0]
        if ds.shape[0] < hi:
            ds.resize(hi, axis=0)
        if column is None:
            ds[lo:hi] = values
        elif hi > lo:
            ds[lo:hi, column] = values

    def _column(self, kind: str, i: int, name: str, source: str) -> int:
        """The column of Chunk field ``source`` that instance ``i`` (``name``) is written
        from: its tracked slot for ``tracked``/``tracked_rate`` (``tracked@k``: its k-th),
        its place among its type's instances for an output the type derives from z, else
        its place in the model."""
        field, _, k = source.partition("@")
        if field in ("tracked", "tracked_rate"):
            return self._layout.tracked(name)[int(k or 0)]
        t = self._types.get(self._type_of.get(name, ""))
        if t is not None and source in t.derived:
            return self._place[name]
        return i

    def _values(self, chunk: Chunk, source: str, name: str, derived: dict) -> np.ndarray:
        """Chunk field ``source``, or the output the instance's type derives from z (once
        per chunk and type: ``derived`` holds what this chunk computed already)."""
        field = source.partition("@")[0]
        if hasattr(chunk, field):
            return getattr(chunk, field)
        t = self._types[self._type_of[name]]
        if (t.name, source) not in derived:
            if chunk.z is None:  # every scheme that marches such a type reports z
                raise ValueError(f"{t.name}'s {source} needs the unknowns z, which the "
                                 "scheme did not report")
            if t.name not in self._derived_arrays:
                from mbsim.assembly.graph import elements

                index = [u.name for u in TYPES].index(t.name)
                self._derived_arrays[t.name] = elements(self.model, self._layout)[index]
            derived[t.name, source] = t.derived[source](self._derived_arrays[t.name], chunk.z)
        return derived[t.name, source]

    def _dataset(self, f, path, q: L.Quantity, *, name: str = "", dtype=np.float64,
                 rows=None, width: Optional[int] = None):
        """Create the dataset of quantity ``q`` at ``path``, its first axis growing, and
        attach the dimension scales its ``dims`` name (a dataset that is itself a scale is
        attached to by the others). ``width``: a stacked dataset's instances (its second
        axis, ``q.dims[1]``)."""
        tail = L.tail(q) if width is None else (width,) + tuple(L.SIZES[d] for d in q.dims[2:])
        rows = rows or self._rows
        chunks = (rows,) + tail
        if width is not None:
            chunks = stacked_chunks(min(rows, self._samples), tail)
        ds = f.create_dataset(path, shape=(0,) + tail, maxshape=(None,) + tail, dtype=dtype,
                              chunks=chunks)
        ds.attrs["units"] = q.units
        ds.attrs["long_name"] = q.long_name.format(name=name)
        if path.rsplit("/", 1)[-1] in q.dims:  # a scale: the others are attached to it
            ds.make_scale(path.rsplit("/", 1)[-1])
            self._scales["/" + path.lstrip("/")] = ds
        else:
            _attach_scales(ds, q.dims, self._scales, self._links)
        return ds

    def _names_scale(self, f, group: str, dim: str, names) -> None:
        """A stacked group's scale of its instances' names (dim ``body`` or ``joint``)."""
        ds = f.create_dataset(f"{group}/{dim}", data=np.array(list(names),
                                                              dtype=h5py.string_dtype()))
        ds.attrs["long_name"] = f"name of the {dim} (model order)"
        ds.make_scale(dim)
        self._scales[f"/{group}/{dim}"] = ds

    # -- data ----------------------------------------------------------------------------
    @staticmethod
    def _extend(ds: h5py.Dataset, values: np.ndarray) -> None:
        n0 = ds.shape[0]
        ds.resize(n0 + values.shape[0], axis=0)
        ds[n0:] = values

    def append(self, chunk: Chunk, energy: tuple, crossings: Crossings,
               checkpoint: Optional[dict] = None) -> None:
        """Append a chunk of samples, their energy (kinetic, potential, total, dissipated,
        input: the keys of ``layout.ENERGY``), crossings,
        and the checkpoint after them; then flush.

        With ``max_bytes``: a chunk that would grow the file past it is not written and
        :attr:`over_limit` is set, so the file ends with the last chunk that fitted (and
        its checkpoint) and the caller stops the run."""
        if self.max_bytes is not None and self.size:
            added = len(chunk) * self._row_bytes
            if len(crossings) and len(self._crossing_bytes):
                added += float(np.bincount(crossings.section, minlength=len(
                    self._crossing_bytes)) @ self._crossing_bytes)
            if self.size + added > self.max_bytes:
                self.over_limit = True
                return
        if len(chunk):
            self._extend(self._time, chunk.time)
            derived: dict = {}
            for ds, source, column, name in self._groups:
                self._extend(ds, self._values(chunk, source, name, derived)[:, column])
            for ds, key, place, k, name in self._drives:
                if key in ("work", "power"):
                    self._extend(ds, chunk.work[:, k, 0 if key == "work" else 1])
                else:  # the multipliers: a path's two, a coordinate's one
                    force = self._values(chunk, "force", name, derived)[:, place]
                    self._extend(ds, force if ds.ndim > 1 else force[:, 0])
            for key, values in zip(L.ENERGY, energy):
                self._extend(self._energy[key], values)
            self._extend(self._solver["iterations"], chunk.iterations)
            self._extend(self._solver["constraint_violation"], chunk.violation)
            self.n += len(chunk)
            self.t_written = float(chunk.time[-1])
        if len(crossings):
            jidx = {j.name: i for i, j in enumerate(self.model.joints)}
            for s, sec in enumerate(self._sections):
                rows = crossings.section == s
                if not rows.any():
                    continue
                self._extend(sec["time"], crossings.time[rows])
                record = self.model.sections[s].record
                if self.version >= L.STACKED and record:
                    cols = [jidx[jn] for jn in record]
                    self._extend(sec["angle"], crossings.angle[rows][:, cols])
                    self._extend(sec["rate"], crossings.rate[rows][:, cols])
                elif self.version < L.STACKED:
                    for jn in record:
                        self._extend(sec[(jn, "angle")], crossings.angle[rows, jidx[jn]])
                        self._extend(sec[(jn, "rate")], crossings.rate[rows, jidx[jn]])
                self.section_counts[self.model.sections[s].name] += int(rows.sum())
        if checkpoint is not None and "checkpoint" in self._file:
            g = self._file["checkpoint"]
            slot = self._chunks % 2
            arrays = dict(checkpoint, sections=np.array(
                [self.section_counts[s.name] for s in self.model.sections], dtype=np.int64))
            g["sha256"][slot] = b""  # a slot torn by a kill has no valid digest
            for key, value in arrays.items():
                if np.size(value):
                    g[key][slot] = value
            g["sha256"][slot] = slot_digest(self._settings_digest, arrays)
        self._chunks += 1
        self._file.flush()
        self.size = self._file.id.get_filesize()

    def finish(self, status: str, message: str, summary: dict) -> None:
        """Close the SWMR file, reopen it normally and record the status and summary.

        The reopening passes ``locking=False``: HDF5's own file lock would make it fail
        (``unable to lock file``) whenever a reader has the file open, and the run would
        end ``running`` with no summary. That is safe because HDF5's lock only guards
        against a second *writer*, and mbsim runs exclude each other with their own lock
        (:class:`mbsim.results.lock.WriteLock`, held by ``mbsim run`` until after this);
        readers never write, so the file on disk is whole when this closes. A reader that
        stays open across the finish may see the old status or an error for the objects
        rewritten here; opened again, it sees the finished file.
        """
        self.close()
        f = self._file = h5py.File(self.path, "a", libver="latest", locking=False)
        f.attrs["status"] = status
        f.attrs["message"] = message
        f.attrs["finished"] = _now()
        g = f.require_group("summary")
        for k, v in summary.items():
            g.attrs[k] = v
        make_scale_links(f, self._links)
        self.close()

    def close(self) -> None:
        if self._file is not None:
            self._file.flush()
            self._file.close()
            self._file = None
