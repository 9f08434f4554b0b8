"""The sweep results file: every record an array over the sweep's axes (HDF5, netCDF-4).

The tree (dims in brackets)::

    /                  @format="mbsim-sweep" @format_version=1 @mbsim_version @created
                       @status = running | complete | interrupted | failed   @message
                       @sweep (the sweep file's text) @sweep_path @model (the base model's
                       text) @model_path @digest (sha256 of both) @mode (grid | random |
                       members) @members @chunk (members per chunk) @order @records
                       @keys (the varied keys: the axes, or the member coordinates)
    /<key>             (n_i,) a grid axis's values, SI, its own dimension scale, named by
                       its key path (initial.shoulder.angle)   @units @long_name
    /member            (N,) random or listed members: their index, the one dimension;
                       /<key> (N,) [member] each key's value (a coordinate)
    /status            [axes] int8: 0 pending, 1 finished, 2 stopped early (settled),
                       3 failed, 4 invalid, 5 bounded (settled at the start: its energy
                       cannot flip it; not marched)   @flag_values @flag_meanings (CF)
    /message           [axes] why a member failed, is invalid or bounded (UTF-8, at most
                       MESSAGE_BYTES bytes; empty otherwise)
    /t_stop            [axes] s, the time each member's march reached
    /<record>          [axes] a record (flip, energy-error, violation, section-points,
                       min, max, mean)   @units @long_name @kind [@of]
    /<final>/time, /angle [axes, joint], /rate, /position [axes, body, component],
                       /velocity   a final record's state; /joint, /body, /component scales
    /chunks/done       (n_chunks,) int8: 1 once chunk k (members k·chunk … ) is written

While a sweep runs the file is in HDF5's SWMR mode: every chunk written is flushed whole, so
a sweep killed at any moment leaves a file that opens (``h5py.File(path, "r", swmr=True)``)
with every finished chunk; ``mbsim sweep --resume`` writes a new file from it (the chunks
done, then the missing ones) and puts it in place of the old.
"""
from __future__ import annotations

import datetime as _dt
import os
from typing import Optional

import h5py
import numpy as np

from mbsim import __version__
from mbsim.errors import MbsimError, Problem

FORMAT = "mbsim-sweep"
FORMAT_VERSION = 1
MESSAGE_BYTES = 400
STATUS_RUNNING, STATUS_COMPLETE = "running", "complete"
STATUS_INTERRUPTED, STATUS_FAILED = "interrupted", "failed"
LONG_NAMES = {"flip": "first time a watched joint's angle left the range",
              "energy-error": "largest |E - E(0)| / |E(0)| of the energy balance",
              "violation": "largest constraint violation",
              "section-points": "points of the section", "min": "smallest", "max": "largest",
              "mean": "mean over the samples"}
STATUS_MEANINGS = "pending finished settled failed invalid bounded"


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


class SweepWriter:
    """Create a sweep's file and write chunks into it (SWMR: a reader never blocks it and a
    kill leaves every written chunk readable)."""

    def __init__(self, path: str, sweep, chunk: int, arrays: dict):
        """``arrays``: name → (trailing shape, unit) of every per-member record array
        (:func:`mbsim.solver.sweep.record_arrays`)."""
        self.path, self.sweep, self.chunk, self.arrays = str(path), sweep, int(chunk), arrays
        self.f: Optional[h5py.File] = None
        self.n_chunks = -(-sweep.n_members // self.chunk)

    def open(self, done_from: Optional["SweepFile"] = None) -> None:
        """Create the file (replacing any at the path), every dataset at its full size;
        with ``done_from`` (a resumed sweep's old file) copy its finished chunks first."""
        sw = self.sweep
        tmp = self.path + ".partial"
        if os.path.lexists(tmp):
            os.unlink(tmp)
        f = h5py.File(tmp, "w", libver="latest")
        self.f = f
        a = f.attrs
        a["format"], a["format_version"], a["mbsim_version"] = FORMAT, FORMAT_VERSION, __version__
        a["status"], a["message"], a["created"] = STATUS_RUNNING, "", _now()
        a["sweep"], a["sweep_path"] = sw.text, os.path.abspath(sw.file)
        a["model"], a["model_path"] = sw.model.source_text, os.path.abspath(sw.model_file)
        a["digest"], a["mode"], a["members"] = sw.digest(), sw.mode, sw.n_members
        a["chunk"], a["order"], a["name"] = self.chunk, sw.order, sw.name
        a["description"] = sw.description
        a["records"] = [r.name for r in sw.records]
        a["keys"] = [axis.key for axis in sw.axes]
        shape = tuple(sw.shape)
        scales = []
        if sw.mode == "grid":
            for axis in sw.axes:
                ds = f.create_dataset(axis.key, data=axis.values)
                ds.attrs["units"], ds.attrs["long_name"] = axis.unit, axis.key
                ds.make_scale(axis.key)
                scales.append(ds)
        else:
            ds = f.create_dataset("member", data=np.arange(sw.n_members, dtype=np.int64))
            ds.attrs["long_name"] = "member index"
            ds.make_scale("member")
            scales.append(ds)
            for axis in sw.axes:
                c = f.create_dataset(axis.key, data=axis.values)
                c.attrs["units"], c.attrs["long_name"] = axis.unit, axis.key
                c.dims[0].attach_scale(ds)
        extra = {}
        if any(r.kind in ("final", "trajectory") for r in sw.records):
            for name, values in (("joint", [j.name for j in sw.model.joints]),
                                 ("body", [b.name for b in sw.model.bodies]),
                                 ("component", ["x", "y"])):
                s = f.create_dataset(name, data=np.array(values, dtype=h5py.string_dtype()))
                s.make_scale(name)
                extra[name] = s
        chunks = _chunks(shape, self.chunk)

        def make(name, dtype, trailing=(), tdims=(), fill=np.nan, **kw):
            ds = f.create_dataset(name, shape=shape + trailing, dtype=dtype,
                                  chunks=chunks + trailing, fillvalue=fill, **kw)
            for i, s in enumerate(scales):
                ds.dims[i].attach_scale(s)
            for j, d in enumerate(tdims):
                ds.dims[len(shape) + j].attach_scale(extra[d])
            return ds

        st = make("status", np.int8, fill=0)
        st.attrs["long_name"] = "member status"
        st.attrs["flag_values"] = np.arange(6, dtype=np.int8)
        st.attrs["flag_meanings"] = STATUS_MEANINGS
        make("message", f"S{MESSAGE_BYTES}", fill=b"",
             compression="gzip").attrs["long_name"] = "why the member failed"
        t = make("t_stop", np.float64)
        t.attrs["units"], t.attrs["long_name"] = "s", "time the member's march reached"
        kinds = {r.name: r for r in sw.records}
        for name, (trailing, unit) in self.arrays.items():
            rec = kinds.get(name.split("/")[0])
            tdims = {"angle": ("joint",), "rate": ("joint",), "position": ("body", "component"),
                     "velocity": ("body", "component")}.get(name.split("/")[-1], ())
            if rec is not None and rec.kind == "trajectory":
                key = f"sample_{rec.name}"  # its samples' own scale: the step of each
                if key not in extra:
                    sc = f.create_dataset(key, data=np.arange(rec.samples, dtype=np.int64)
                                          * rec.every)
                    sc.attrs["long_name"] = f"step of each sample of {rec.name}"
                    sc.make_scale(key)
                    extra[key] = sc
                tdims = (key,) + tdims
            ds = make(name, np.float64, tuple(trailing), tdims if "/" in name else ())
            ds.attrs["units"] = unit
            ds.attrs["kind"] = rec.kind if rec else ""
            long = LONG_NAMES.get(rec.kind, "") if rec else ""
            if rec is not None and rec.of:
                ds.attrs["of"] = rec.of
                long = f"{long} of {rec.of}"
            ds.attrs["long_name"] = long or name
        f.create_dataset("chunks/done", shape=(self.n_chunks,), dtype=np.int8, fillvalue=0,
                         chunks=(min(self.n_chunks, 4096),))
        if done_from is not None:
            done_from.copy_into(self)
        f.flush()
        f.close()
        os.replace(tmp, self.path)
        self.f = h5py.File(self.path, "r+", libver="latest")
        self.f.swmr_mode = True

    def done(self) -> np.ndarray:
        return self.f["chunks/done"][:].astype(bool)

    def write(self, k: int, result) -> None:
        """Chunk ``k``'s members (a :class:`mbsim.solver.sweep.ChunkResult`), then its mark
        in /chunks/done, then a flush: a chunk is in the file whole or not at all."""
        f = self.f
        sw = self.sweep
        start = k * self.chunk
        stop = min(start + self.chunk, sw.n_members)
        assert result.index.size == stop - start and result.index[0] == start
        msgs = np.array([m.encode("utf-8")[:MESSAGE_BYTES] for m in result.message],
                        dtype=f"S{MESSAGE_BYTES}")
        _put(f["status"], sw.shape, start, stop, result.status)
        _put(f["message"], sw.shape, start, stop, msgs)
        _put(f["t_stop"], sw.shape, start, stop, result.t_stop)
        for name, values in result.records.items():
            _put(f[name], sw.shape, start, stop, values)
        f.flush()
        f["chunks/done"][k] = 1
        f.flush()

    def finish(self, status: str, message: str = "", summary: Optional[dict] = None) -> None:
        f = self.f
        if f is None:
            return
        self.f = None
        try:
            f.close()  # attributes cannot change in SWMR mode: reopen to mark the end
        finally:
            with h5py.File(self.path, "r+", libver="latest") as g:
                g.attrs["status"], g.attrs["message"] = status, message
                for k, v in (summary or {}).items():
                    g.attrs[f"summary_{k}"] = v


def _chunks(shape: tuple, per_chunk: int) -> tuple:
    """HDF5 chunk shape: the trailing axes whole, as many leading rows as fit in about
    ``per_chunk`` members (at least one)."""
    out = []
    room = max(1, per_chunk)
    for n in reversed(shape):
        take = max(1, min(n, room))
        out.append(take)
        room = max(1, room // max(n, 1))
    return tuple(reversed(out))


def _put(ds, shape, start: int, stop: int, values: np.ndarray) -> None:
    """Write flat members start … stop−1 (C order over ``shape``) of a dataset: one write
    per run of the last axis."""
    values = np.asarray(values)
    last = shape[-1]
    at = start
    while at < stop:
        idx = np.unravel_index(at, shape)
        run = min(stop - at, last - idx[-1])
        sel = tuple(int(i) for i in idx[:-1]) + (slice(int(idx[-1]), int(idx[-1]) + run),)
        ds[sel] = values[at - start:at - start + run]
        at += run


def _open(path: str) -> h5py.File:
    """Open read-only (as the run reader does: SWMR only for a file a writer left open, as
    an SWMR open of a truncated file retries for minutes); OSError for anything else."""
    import stat

    from mbsim.results.reader import open_h5

    if not stat.S_ISREG(os.stat(path).st_mode) or not h5py.is_hdf5(path):
        raise OSError("not an HDF5 file")
    return open_h5(path)


def is_sweep_file(path: str) -> bool:
    """Whether ``path`` is an HDF5 file written by mbsim sweep (False for anything else)."""
    try:
        with _open(path) as f:
            return f.attrs.get("format") == FORMAT
    except (OSError, ValueError, KeyError, RuntimeError):
        return False


class SweepFile:
    """A sweep results file opened for reading (also a killed sweep's: SWMR)."""

    def __init__(self, path: str):
        self.path = str(path)
        if not os.path.isfile(self.path):
            raise MbsimError(Problem("no such file", "check the path", file=self.path))
        try:
            self.f = _open(self.path)
        except (OSError, ValueError, KeyError, RuntimeError) as exc:
            raise MbsimError(Problem(f"not a readable HDF5 file ({exc})",
                                     "give a file written by mbsim sweep", file=self.path))
        try:
            fmt = self.f.attrs.get("format")
            if fmt != FORMAT:
                raise MbsimError(Problem(
                    f"not a sweep results file (format: {fmt or 'none'})",
                    "give a file written by mbsim sweep" + ("; `mbsim info` reads run "
                                                            "results" if fmt else ""),
                    file=self.path))
            self._check()
        except BaseException:
            self.f.close()
            raise

    def _check(self) -> None:
        """The attributes and datasets every reader relies on, of the right kinds."""
        a = self.f.attrs
        bad = None
        try:
            for key in ("sweep", "model", "digest", "mode", "name", "sweep_path",
                        "model_path", "status"):
                if not isinstance(a[key], str):
                    bad = f"@{key}"
            if int(a["members"]) < 1 or int(a["chunk"]) < 1:
                bad = "@members"
            n = int(a["members"])
            status = self.f["status"]
            if status.size != n or self.f["message"].shape != status.shape \
                    or self.f["t_stop"].shape != status.shape:
                bad = "/status"
            for key in a["keys"]:
                if self.f[key].ndim != 1 or self.f[key].shape[0] not in status.shape:
                    bad = f"/{key}"
            done = self.f["chunks/done"]
            if done.shape != (-(-n // int(a["chunk"])),):
                bad = "/chunks/done"
            for name in a["records"]:
                self.f[name]
        except (KeyError, TypeError, ValueError, OSError, RuntimeError) as exc:
            bad = bad or str(exc)
        if bad is not None:
            raise MbsimError(Problem(f"the sweep file is damaged ({bad} missing or wrong)",
                                     "run the sweep again to rewrite it", file=self.path))

    def close(self):
        self.f.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    @property
    def attrs(self):
        return self.f.attrs

    def done(self) -> np.ndarray:
        return self.f["chunks/done"][:].astype(bool)

    def dims(self, name: str) -> list[str]:
        return [d.label or (d[0].name.lstrip("/") if len(d) else "") for d in self.f[name].dims]

    def keys(self) -> list[str]:
        """The keys the sweep varies (a grid's axes, or random or listed members' keys, each
        a dataset over ``member``)."""
        return [str(k) for k in self.f.attrs["keys"]]

    def axis(self, name: str) -> np.ndarray:
        return self.f[name][:]

    def records(self) -> list[str]:
        out = []
        for name in self.f.attrs["records"]:
            obj = self.f[name]
            if isinstance(obj, h5py.Group):
                out += [f"{name}/{k}" for k in obj]
            else:
                out.append(name)
        return out

    def copy_into(self, writer: SweepWriter) -> None:
        """Every finished chunk's members into a new file's writer (same sweep, chunking)."""
        done = self.done()
        if done.size != writer.n_chunks:
            raise MbsimError(Problem("the file's chunks do not match the sweep's",
                                     "start the sweep afresh with --force", file=self.path))
        names = ["status", "message", "t_stop"] + list(writer.arrays)
        for name in names:
            src, dst = self.f[name], writer.f[name]
            # members not done are still pending (status 0, NaN): copying whole is exact
            dst[...] = src[...]
        writer.f["chunks/done"][:] = done.astype(np.int8)
