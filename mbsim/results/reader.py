"""Open, validate and read a results file written by :mod:`mbsim.results.writer`.

The layout is defined in :mod:`mbsim.results.layout`. Every problem a user can meet (no
such file, not HDF5, truncated, another format or version, a name that is not there) is
raised as :class:`mbsim.errors.MbsimError` naming the file and what to do.

A file whose run did not complete (``@status`` running, failed or interrupted) is still
read: :attr:`Results.warning` says so, and every time series is cut to the length of the
shortest one, so a run that stopped mid-chunk still gives consistent arrays.

Examples
--------
>>> with open_results("dp.h5") as res:                      # doctest: +SKIP
...     t = res.time
...     theta = res.joint("elbow", "angle")
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Optional

import h5py
import numpy as np

from mbsim.errors import MbsimError, Problem
from mbsim.results import layout as L


def _text(value) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


def _names(value) -> tuple[str, ...]:
    if value is None:
        return ()
    return tuple(_text(v) for v in np.atleast_1d(value))


def _listing(names) -> str:
    return ", ".join(names) if names else "none"


@dataclass(frozen=True)
class SectionData:
    """A Poincaré section as stored in the file (located during the run).

    Attributes
    ----------
    name, joint : str
        The section's name and the joint whose angle defines it.
    angle : float
        The section's level (rad, mod 2π).
    direction : str
        ``decreasing``, ``increasing`` or ``both``.
    time : (K,) ndarray
        Crossing times (s).
    angle_of, rate_of : dict of str to (K,) ndarray
        Per recorded joint, its continuous angle (rad) and rate (rad/s) at the crossings.
    """

    name: str
    joint: str
    angle: float
    direction: str
    time: np.ndarray
    angle_of: dict
    rate_of: dict

    @property
    def record(self) -> tuple[str, ...]:
        return tuple(self.angle_of)

    def __len__(self) -> int:
        return int(self.time.shape[0])


class Results:
    """An open results file. Use :func:`open_results`; close it (or use ``with``)."""

    def __init__(self, path: str, file: h5py.File):
        self.path = path
        self._f = file
        a = file.attrs
        self.attrs = {k: a[k] for k in a.keys()}
        self.name = _text(self.attrs.get("name", os.path.basename(path)))
        self.status = _text(self.attrs.get("status", "unknown"))
        self.message = _text(self.attrs.get("message", ""))
        self.method = _text(self.attrs.get("method", "unknown"))
        self.bodies = _names(self.attrs.get("bodies"))
        self.joints = _names(self.attrs.get("joints"))
        self.sections = tuple(file["sections"].keys()) if "sections" in file else ()
        self.n = self._consistent_length()

    # -- context manager ------------------------------------------------------------------
    def __enter__(self) -> "Results":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self._f.close()

    # -- metadata -------------------------------------------------------------------------
    def _problem(self, message: str, hint: str = "", path: str = "") -> MbsimError:
        return MbsimError(Problem(message, hint, file=self.path, path=path))

    def _series_paths(self) -> list[str]:
        paths = ["time"]
        paths += [f"bodies/{b}/{k}" for b in self.bodies for k in L.BODY]
        paths += [f"joints/{j}/{k}" for j in self.joints for k in L.JOINT]
        paths += [f"energy/{k}" for k in L.ENERGY]
        paths += [f"solver/{k}" for k in L.SOLVER]
        return [p for p in paths if p in self._f]

    def _consistent_length(self) -> int:
        if "time" not in self._f:
            raise self._problem("no /time dataset: the file is incomplete",
                                "run the model again")
        paths = self._series_paths()
        n = min(self._f[p].shape[0] for p in paths)
        for p in paths:  # read the last row of each: a truncated file fails here, not later
            self._f[p][max(n - 1, 0): n]
        return n

    @property
    def complete(self) -> bool:
        return self.status == L.STATUS_COMPLETE

    @property
    def warning(self) -> Optional[str]:
        """A one-line warning when the run did not complete, else ``None``."""
        if self.complete:
            return None
        span = f"t = {self.time[0]:.6g} … {self.time[-1]:.6g} s" if self.n else "no samples"
        return (f"{self.path}: the run is marked '{self.status}' ({self.message}); "
                f"showing what is there ({span})")

    @property
    def dt(self) -> float:
        return float(self.attrs.get("dt", np.nan))

    @property
    def model_text(self) -> str:
        return _text(self.attrs.get("model", ""))

    def label(self) -> str:
        """A short legend label: file name and method."""
        return f"{os.path.basename(self.path)} ({self.method})"

    def model(self):
        """The mechanism stored in the file, as a :class:`mbsim.model.Model`."""
        from mbsim.model.loader import load_model

        source = _text(self.attrs.get("model_path", "")) or f"{self.path}@model"
        try:
            return load_model(source, text=self.model_text)
        except MbsimError as exc:
            raise self._problem("the mechanism stored in @model does not load: "
                                + exc.problems[0].message, "run the model again") from None

    # -- data -----------------------------------------------------------------------------
    @property
    def time(self) -> np.ndarray:
        """(N,) sample times (s)."""
        return self._f["time"][: self.n]

    def _check(self, kind: str, name: str, names: tuple[str, ...]) -> None:
        if name not in names:
            raise self._problem(f"no {kind} '{name}'", f"{kind}s in the file: {_listing(names)}",
                                path=f"{kind}s.{name}")

    def joint(self, name: str, key: str = "angle") -> np.ndarray:
        """(N,) a joint's ``angle`` (rad, continuous), ``rate``, ``lambda`` or ``mu``."""
        self._check("joint", name, self.joints)
        return self._f[f"joints/{name}/{key}"][: self.n]

    def body(self, name: str, key: str = "position") -> np.ndarray:
        """(N, 2) a body's ``position`` (m) or ``velocity`` (m/s)."""
        self._check("body", name, self.bodies)
        return self._f[f"bodies/{name}/{key}"][: self.n]

    def energy(self, key: str = "total") -> np.ndarray:
        """(N,) ``kinetic``, ``potential`` or ``total`` energy (J)."""
        return self._f[f"energy/{key}"][: self.n]

    def section(self, name: Optional[str] = None) -> SectionData:
        """A section recorded during the run; ``None`` picks the only (or first) one."""
        if name is None:
            if not self.sections:
                raise self._problem("the file has no sections recorded during the run",
                                    "define one after the fact with --when JOINT=ANGLE")
            name = self.sections[0]
        self._check("section", name, self.sections)
        g = self._f[f"sections/{name}"]
        record = _names(g.attrs.get("record"))
        k = g["time"].shape[0]
        k = min([k] + [g[f"{j}/{q}"].shape[0] for j in record for q in L.SECTION_JOINT])
        return SectionData(
            name=name, joint=_text(g.attrs.get("joint", "")),
            angle=float(g.attrs.get("angle", 0.0)),
            direction=_text(g.attrs.get("direction", "both")), time=g["time"][:k],
            angle_of={j: g[f"{j}/angle"][:k] for j in record},
            rate_of={j: g[f"{j}/rate"][:k] for j in record})

    def dataset_paths(self) -> list[str]:
        """Every time series (first axis the samples), as HDF5 paths without the slash."""
        out: list[str] = []

        def visit(path, obj):
            if isinstance(obj, h5py.Dataset) and obj.ndim >= 1:
                out.append(f"{group}/{path}")
        for group in L.TIME_SERIES_GROUPS:
            if group in self._f:
                self._f[group].visititems(visit)
        return out

    def series(self, dotted: str) -> tuple[np.ndarray, str, str]:
        """A stored time series by dotted (``joints.elbow.angle``) or slash path.

        Returns
        -------
        values : (N,) or (N, 2) ndarray
        units, long_name : str
            From the dataset's attributes.
        """
        paths = self.dataset_paths()
        path = dotted.strip("/").replace("/", ".")
        match = [p for p in paths if p.replace("/", ".") == path]
        if not match:
            raise self._problem(f"no stored quantity '{dotted}'",
                                "stored: " + _listing(p.replace("/", ".") for p in paths))
        ds = self._f[match[0]]
        return (ds[: self.n], _text(ds.attrs.get("units", "")),
                _text(ds.attrs.get("long_name", match[0])))


def _open(file: str) -> h5py.File:
    """Open read-only; a file a writer left marked open (killed in SWMR mode) opens as an
    SWMR reader. Only then: SWMR reading of a truncated file retries for minutes."""
    try:
        return h5py.File(file, "r")
    except OSError as exc:
        if "already open for write" not in str(exc):
            raise
        return h5py.File(file, "r", swmr=True)


def open_results(path: str | os.PathLike) -> Results:
    """Open and validate a results file.

    Parameters
    ----------
    path
        The HDF5 file written by ``mbsim run``.

    Raises
    ------
    MbsimError
        When the file is missing, not HDF5, truncated or unreadable, not an mbsim results
        file, or of another format version.
    """
    file = os.fspath(path)

    def fail(message: str, hint: str) -> MbsimError:
        return MbsimError(Problem(message, hint, file=file))

    if not os.path.exists(file):
        raise fail("no such file", "check the path; `mbsim run MODEL.yaml -o FILE` writes one")
    if os.path.isdir(file):
        raise fail("is a folder, not a results file", "give the .h5 file written by mbsim run")
    try:
        is_hdf5 = h5py.is_hdf5(file)
    except OSError as exc:
        raise fail(f"cannot read the file ({exc.strerror or exc})", "check its permissions") \
            from None
    if not is_hdf5:
        raise fail("not an HDF5 file", "give the .h5 file written by `mbsim run`")
    try:
        f = _open(file)
    except OSError as exc:
        raise fail(f"HDF5 file is truncated or damaged ({exc})",
                   "run the model again to rewrite it") from None
    try:
        fmt = _text(f.attrs.get("format", ""))
        if fmt != L.FORMAT:
            raise fail(f"not an mbsim results file (@format is '{fmt or 'missing'}')",
                       "give a file written by `mbsim run`")
        version = f.attrs.get("format_version")
        if version is None or int(version) != L.FORMAT_VERSION:
            raise fail(f"results format version {version} is not supported (this mbsim "
                       f"reads version {L.FORMAT_VERSION})",
                       "run the model again with this mbsim, or use the mbsim that wrote it")
        return Results(file, f)
    except MbsimError:
        f.close()
        raise
    except (OSError, KeyError, ValueError, RuntimeError) as exc:  # what h5py raises on damage
        f.close()
        raise fail(f"HDF5 file is truncated or damaged ({exc})",
                   "run the model again to rewrite it") from None
