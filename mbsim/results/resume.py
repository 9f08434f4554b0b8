"""Read an interrupted or killed run back, to continue it (``mbsim run --resume``).

Nothing is continued that the file does not prove: the model, the settings and each
checkpoint slot are checked against the digests written with them
(:mod:`mbsim.results.checkpoint`), and every object read is checked for kind, dtype, shape
and consistency (sample counts, time axis, section counts). A file that fails is refused
with one message and left as it is (it is only ever opened read-only here).
"""
from __future__ import annotations

import datetime
import math
import os
from typing import Iterator

import h5py
import numpy as np

from mbsim.errors import MbsimError, Problem
from mbsim.results import layout as L
from mbsim.results.checkpoint import SLOT_ARRAYS, settings_digest, slot_digest
from mbsim.results.reader import open_h5  # noqa: F401 (open_h5: API)
from mbsim.results.reader import check_names, section_series, stored_series
from mbsim.schemes import registry

COPY_BLOCK = 1_000_000  # rows copied at a time: constant memory for any run length
ALTERED = ("the file was altered or damaged after the run wrote it; it is left as it is: "
           "run the model again")
STATUSES = (L.STATUS_RUNNING, L.STATUS_COMPLETE, L.STATUS_INTERRUPTED, L.STATUS_FAILED)


def _show(value):
    """A value for a message: numpy scalars as plain Python."""
    return repr(value.item() if isinstance(value, np.generic) else value)


def _text(value):
    if isinstance(value, bytes):
        return value.decode(errors="replace")
    return value if isinstance(value, str) else None


class Resumable:
    """What an earlier run left: its model, settings and the newest valid checkpoint.

    ``Resumable(path)`` checks the file as a whole and loads its model (:attr:`model`);
    :meth:`choose` then picks the newest checkpoint slot that is valid for a marcher's
    template. Both raise :class:`MbsimError` (one row) and close the file on failure.
    """

    def __init__(self, path: str):
        self.path = path
        self.file = None
        if not os.path.isfile(path):
            raise self._fail("no such results file", "give the .h5 file of the run to continue")
        try:
            self.file = open_h5(path)
        except OSError as exc:
            raise self._fail(f"cannot open it as HDF5 ({exc})",
                             "the file is truncated or damaged: run the model again") from None
        self._guarded(self._read_header)

    # -- checks ----------------------------------------------------------------------------
    def _fail(self, message: str, hint: str = ALTERED) -> MbsimError:
        return MbsimError(Problem(message, hint, file=self.path))

    def _guarded(self, step, *args):
        """Run a check; on any failure close the file and raise one MbsimError."""
        try:
            return step(*args)
        except MbsimError:
            self.close()
            raise
        except (OSError, KeyError, ValueError, TypeError, RuntimeError, IndexError) as exc:
            self.close()
            raise self._fail(f"cannot read it ({type(exc).__name__}: {exc})") from None

    def _read_header(self) -> None:
        f = self.file
        a = f.attrs
        if _text(a.get("format")) != L.FORMAT:
            raise self._fail("not an mbsim results file", "give a file written by `mbsim run`")
        version = a.get("format_version")
        if not isinstance(version, (int, np.integer)) or int(version) not in L.VERSIONS:
            raise self._fail(f"@format_version is {_show(version)}: this mbsim resumes "
                             f"versions {', '.join(map(str, L.VERSIONS))}",
                             "run the model again with this mbsim")
        self.version = int(version)
        self.status = _text(a.get("status"))
        if self.status not in STATUSES:
            raise self._fail(f"@status is {_show(a.get('status'))}, not one of "
                             f"{', '.join(STATUSES)}")
        if _text(a.get("message")) is None:
            raise self._fail("@message is missing or not text")
        self.method = _text(a.get("method"))
        if self.status == L.STATUS_FAILED:
            raise self._fail("this run failed; resuming would fail the same way",
                             "run it again with a smaller --dt or a looser --tolerance")
        # the scheme says whether its runs resume (and with which options they ran)
        self.scheme = registry.find(self.method)
        if "checkpoint" not in f:
            if self.scheme is not None and not self.scheme.resumable:
                raise self._fail(f"method '{self.method}' runs cannot be resumed",
                                 self.scheme.resume_hint or "run the model again")
            raise self._fail("the file has no /checkpoint")
        if self.scheme is None or not self.scheme.resumable:
            can = ", ".join(s.name for s in registry.schemes() if s.resumable)
            raise self._fail(f"@method is {_show(a.get('method'))}, but only runs of {can} "
                             "resume")
        self.options = {}
        for name in self.scheme.option_names():
            value = a.get(name)
            if value is not None:
                self.options[name] = _text(value) if isinstance(value, (bytes, str)) else (
                    value.item() if isinstance(value, np.generic) else value)
        try:
            self.scheme.check_options(self.options)
        except ValueError as exc:
            raise self._fail(f"the options in the file are not those of a run: {exc}") from None
        self.model_text = _text(a.get("model"))
        self.model_path = _text(a.get("model_path"))
        if self.model_text is None or self.model_path is None:
            raise self._fail("@model or @model_path is missing or not text")
        from mbsim.model.loader import load_model

        try:
            self.model = load_model(self.model_path or self.path, text=self.model_text)
        except MbsimError as exc:
            raise self._fail("the mechanism stored in @model does not load: "
                             + exc.problems[0].message) from None
        g = f["checkpoint"]
        if not isinstance(g, h5py.Group):
            raise self._fail("/checkpoint is a dataset, not a group")
        stored = _text(g.attrs.get("settings_sha256"))
        if stored is None:
            raise self._fail("/checkpoint has no @settings_sha256 (the digest of the model and "
                             "settings it was made from)")
        if stored != settings_digest(a, [s.name for s in self.model.sections]):
            raise self._fail("the model or settings in the file are not the ones its "
                             "checkpoint was made from (@settings_sha256 differs)")
        # the digest vouches for these; checked all the same, they drive the continuation
        self.settings = {}
        for key in ("dt", "t_start", "t_end", "tolerance", "max_iterations", "every"):
            value = a.get(key)
            if not isinstance(value, (int, float, np.integer, np.floating)) or \
                    not math.isfinite(float(value)):
                raise self._fail(f"@{key} is {_show(value)}, not a finite number")
            self.settings[key] = value.item() if isinstance(value, np.generic) else value
        st = self.settings
        if not (st["dt"] > 0 and st["tolerance"] > 0 and st["t_end"] > st["t_start"]
                and isinstance(st["every"], int) and st["every"] >= 1
                and isinstance(st["max_iterations"], int) and st["max_iterations"] >= 1):
            raise self._fail(f"the settings are not those of a run: {st}")
        for key, names in (("bodies", [b.name for b in self.model.bodies]),
                           ("joints", [j.name for j in self.model.joints])):
            value = a.get(key)
            if value is None or [_text(v) for v in np.atleast_1d(value)] != names:
                raise self._fail(f"@{key} does not list the model's {key} ({', '.join(names)})")
        if self.status != L.STATUS_RUNNING:
            if not isinstance(f.get("summary"), h5py.Group):
                raise self._fail(f"the run is marked '{self.status}' but /summary is missing")
            try:
                datetime.datetime.fromisoformat(_text(a.get("finished")) or "")
            except ValueError:
                raise self._fail(f"the run is marked '{self.status}' but @finished is "
                                 f"{_show(a.get('finished'))}, not the time it finished") from None

    def choose(self, template: dict) -> None:
        """Pick the newest valid checkpoint slot for a marcher's ``template`` checkpoint
        (:func:`mbsim.solver.driver.checkpoint`): sets :attr:`samples`, :attr:`checkpoint`,
        :attr:`section_counts` and :attr:`t_reached`."""
        self._guarded(self._choose, template)

    def _choose(self, template: dict) -> None:
        f, m, path = self.file, self.model, self.path
        self._zeros = [p for p in L.ADDED_LATER if p not in f]  # an older file: zeros
        shapes = self._series_shapes()
        names, types = self._names_types()
        if self.version >= L.STACKED:
            for kind, _t, group, group_names in L.stacked_groups(*names, types):
                check_names(f, f"{group}/{L.INSTANCE_DIM[kind]}", group_names, file=path)
        places = L.places(*names, types, [(d.name, d.kind) for d in m.drives], self.version)
        kinds = {p: "iu" if p == "solver/iterations" else "f" for p in shapes}
        self._series = stored_series(f, places, shapes, file=path,
                                     kinds=kinds, optional=self._zeros)
        length = min(ds.shape[0] for ds in self._series.values())
        self._section_ds = {s.name: section_series(f, f"sections/{s.name}", s.record,
                                                   file=path, version=self.version, kinds="f")
                            for s in m.sections}
        g = f["checkpoint"]
        shapes = {k: np.shape(v) for k, v in template.items()}
        shapes["sections"] = (len(m.sections),)
        arrays = {}
        for key, dtype in SLOT_ARRAYS.items():
            ds = g.get(key)
            want = (2,) + shapes[key]
            if not isinstance(ds, h5py.Dataset) or ds.shape != want or ds.dtype != dtype:
                what = "missing" if ds is None else (
                    f"a {type(ds).__name__}" + (f" of {ds.dtype} {ds.shape}"
                                                if isinstance(ds, h5py.Dataset) else ""))
                raise self._fail(f"/checkpoint/{key} is {what}, not {np.dtype(dtype)} {want}")
            arrays[key] = ds[()]
        extra = set(g.keys()) - set(SLOT_ARRAYS) - {"sha256"}
        if extra:
            raise self._fail(f"/checkpoint holds unknown objects: {', '.join(sorted(extra))}")
        sha = g.get("sha256")
        if not isinstance(sha, h5py.Dataset) or sha.shape != (2,) or sha.dtype.kind != "S":
            raise self._fail("/checkpoint/sha256 (the digests of the two slots) is missing or "
                             "not two digests")
        digests = sha[()]
        time = self._series["time"][:length]
        if not np.all(np.isfinite(time)) or np.any(np.diff(time) <= 0):
            raise self._fail("/time is not finite and increasing")
        settings = g.attrs["settings_sha256"]
        settings = settings.decode() if isinstance(settings, bytes) else settings
        best, why = None, []
        for slot in range(2):
            slot_arrays = {k: v[slot] for k, v in arrays.items()}
            if np.all(slot_arrays["driver"] == -1):
                why.append(f"slot {slot} was never written")
                continue
            if digests[slot] != slot_digest(settings, slot_arrays):
                why.append(f"slot {slot} does not match its digest")
                continue
            problem = self._slot_problem(slot_arrays, time, length)
            if problem:
                why.append(f"slot {slot}: {problem}")
                continue
            n = int(slot_arrays["driver"][0])
            if best is None or n > best[0]:
                best = (n, slot)
        if best is None:
            if all("never written" in w for w in why):
                raise self._fail("no complete checkpoint in the file (the run stopped before "
                                 "its first chunk was written)", "run the model again")
            raise self._fail("no usable checkpoint (" + "; ".join(why) + ")")
        self.samples, slot = best
        self.checkpoint = {k: arrays[k][slot] for k in template}
        self.section_counts = {s.name: int(c) for s, c in
                               zip(m.sections, arrays["sections"][slot])}  # model order
        self.t_reached = float(time[self.samples - 1])

    def _slot_problem(self, a: dict, time: np.ndarray, length: int) -> str:
        """Why one slot cannot be continued from, or '' when it can."""
        st = self.settings
        if not (np.all(np.isfinite(a["floats"])) and np.all(np.isfinite(a["driver"]))):
            return "the state is not finite"
        samples, worst, t_reached = (float(v) for v in a["driver"])
        step, n_hist = (int(v) for v in a["ints"][:2])
        if samples != int(samples) or not 1 <= samples <= length:
            return f"{samples:g} samples, but the file holds {length}"
        samples = int(samples)
        if worst < 0:
            return "a negative energy error"
        if t_reached != time[samples - 1]:
            return f"t = {t_reached!r} s is not the time of sample {samples}"
        if step < 0 or n_hist < 0 or n_hist > max(step, 0) + 1:
            return f"step {step} and history {n_hist} are not those of a run"
        if samples - 1 - step // st["every"] not in (0, 1):
            return f"step {step} does not go with {samples} samples of every {st['every']}"
        t0, dt = st["t_start"], st["dt"]
        if not (t0 + (step - 1) * dt - 1e-9 * dt < t_reached <= t0 + step * dt + 1e-6 * dt) \
                and not (step == 0 and t_reached == t0):
            return f"step {step} is not at t = {t_reached:.6g} s (dt {dt:g} s)"
        for s, count in zip(self.model.sections, a["sections"]):
            sec = self._section_ds[s.name]
            k = min(ds.shape[0] for ds in sec.values())
            if not 0 <= count <= k:
                return f"section {s.name}: {count} crossings, but the file holds {k}"
            if count and not sec["time"][count - 1] <= t_reached:
                return f"section {s.name}: crossing {count} is after t = {t_reached:.6g} s"
        return ""

    # -- data ------------------------------------------------------------------------------
    def _names_types(self):
        from mbsim.assembly.graph import Layout

        return ([b.name for b in self.model.bodies], [j.name for j in self.model.joints]), \
            Layout(self.model).types()

    def _series_shapes(self) -> dict:
        names, types = self._names_types()
        return L.series_shapes(*names, types, [(d.name, d.kind) for d in self.model.drives])

    def series(self) -> Iterator[tuple[str, np.ndarray]]:
        """(path, rows) blocks of every time series, up to the checkpoint's sample count."""
        for path, ds in self._series.items():
            for lo in range(0, self.samples, COPY_BLOCK):
                yield path, ds[lo:min(self.samples, lo + COPY_BLOCK)]
        for path in self._zeros:
            for lo in range(0, self.samples, COPY_BLOCK):
                yield path, np.zeros(min(self.samples, lo + COPY_BLOCK) - lo)

    def section_values(self, name: str, sub: str) -> np.ndarray:
        return self._section_ds[name][sub][: self.section_counts[name]]

    def close(self) -> None:
        if self.file is not None:
            self.file.close()
            self.file = None
