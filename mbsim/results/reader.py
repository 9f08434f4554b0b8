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
from mbsim.kernels.crossing import DIRECTION
from mbsim.results import layout as L


def _text(value) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


def _names(value) -> tuple[str, ...]:
    if value is None:
        return ()
    return tuple(_text(v) for v in np.atleast_1d(value))


def _listing(names) -> str:
    return ", ".join(names) if names else "none"


DAMAGED = "the file was altered or damaged: run the model again to rewrite it"


def open_h5(path: str) -> h5py.File:
    """Open a results file read-only; one a writer left marked open (a live run, or one
    killed in SWMR mode) opens as an SWMR reader. Only then: an SWMR open of a truncated
    file retries for minutes, so any other error is raised at once. Shared by the reader
    and by ``mbsim run --resume``."""
    try:
        return h5py.File(path, "r")
    except OSError as exc:
        if "already open for write" not in str(exc):
            raise
        return h5py.File(path, "r", swmr=True)


def checked_dataset(f: h5py.File, path: str, tail: tuple = (), *, file: str,
                    kinds: str = "fiu") -> h5py.Dataset:
    """``f[path]``, checked to be a dataset of ``kinds`` (numpy dtype kinds: f float,
    i/u integer) and shape ``(N,) + tail``; else :class:`MbsimError` naming the path."""
    def fail(what: str) -> MbsimError:
        return MbsimError(Problem(f"/{path} {what}", DAMAGED, file=file))

    try:
        obj = f.get(path)
    except (KeyError, TypeError, ValueError, OSError, RuntimeError):
        obj = None
    if obj is None:
        raise fail("is missing")
    if not isinstance(obj, h5py.Dataset):
        raise fail("is a group, not a dataset")
    if obj.dtype.kind not in kinds or obj.dtype.kind == "b":
        want = {"f": "floating-point", "iu": "integer", "fiu": "numeric"}.get(kinds, kinds)
        raise fail(f"holds {obj.dtype} values, not {want} ones")
    if obj.ndim != 1 + len(tail) or tuple(obj.shape[1:]) != tuple(tail):
        want = "(N" + "".join(f", {t}" for t in tail) + ")"
        raise fail(f"has shape {obj.shape}, not {want}")
    return obj


class Column:
    """One series of a stacked dataset (format 2): its column along the instance axis,
    read as a dataset of its own (``shape``, ``ndim``, ``dtype``, ``attrs``, rows by
    slice)."""

    def __init__(self, ds: h5py.Dataset, column: int, long_name: str = ""):
        self.stored = ds
        self.column = column
        self.name = f"{ds.name}[:, {column}]"
        self.dtype = ds.dtype
        self.attrs = {"units": ds.attrs.get("units", ""),
                      "long_name": long_name or ds.attrs.get("long_name", "")}

    @property
    def shape(self) -> tuple:
        return (self.stored.shape[0],) + tuple(self.stored.shape[2:])

    @property
    def ndim(self) -> int:
        return self.stored.ndim - 1

    def __getitem__(self, rows) -> np.ndarray:
        return self.stored[rows, self.column]


def stored_series(f: h5py.File, places: dict, shapes: dict, *, file: str,
                  long_names: Optional[dict] = None, kinds: Optional[dict] = None,
                  optional=()) -> dict:
    """logical path -> its dataset (format 1) or :class:`Column` (format 2, a column of a
    stacked dataset), every stored dataset checked once for kind, dtype and shape (a
    stacked one: ``(N, n) + tail``, n its instances). ``optional``: paths that may be
    absent (left out). Shared by the reader and ``mbsim run --resume``."""
    long_names = long_names or {}
    kinds = kinds or {}
    width: dict = {}  # stacked path -> its columns
    for p, place in places.items():
        if place.column is not None:
            width[place.path] = max(width.get(place.path, 0), place.column + 1)
    checked: dict = {}
    out: dict = {}
    for p, tail in shapes.items():
        place = places[p]
        if p in optional and place.path not in f:
            continue
        if place.path not in checked:
            full = tuple(tail) if place.column is None else (width[place.path],) + tuple(tail)
            checked[place.path] = checked_dataset(f, place.path, full, file=file,
                                                  kinds=kinds.get(p, "fiu"))
        ds = checked[place.path]
        out[p] = ds if place.column is None else Column(ds, place.column, long_names.get(p, ""))
    return out


def check_names(f: h5py.File, path: str, names, *, file: str) -> None:
    """A stacked group's scale of names (``bodies/<type>/body``, ``sections/<s>/joint``)
    must list ``names`` in order: its columns are theirs."""
    try:
        obj = f.get(path)
        stored = _names(obj[()]) if isinstance(obj, h5py.Dataset) and obj.ndim == 1 else None
    except (TypeError, ValueError, OSError, RuntimeError):
        stored = None
    if stored != tuple(names):
        raise MbsimError(Problem(f"/{path} lists {_listing(stored or ())}, not the "
                                 f"{_listing(names)} of its columns", DAMAGED, file=file))


@dataclass(frozen=True)
class SectionData:
    """A Poincaré section as stored in the file (located during the run).

    Attributes
    ----------
    name, joint : str
        The section's name and the joint whose angle defines it ("" for a time section).
    angle : float
        The section's level (rad, mod 2π).
    direction : str
        ``decreasing``, ``increasing`` or ``both``.
    time : (K,) ndarray
        Crossing times (s).
    angle_of, rate_of : dict of str to (K,) ndarray
        Per recorded joint, its continuous angle (rad) and rate (rad/s) at the crossings.
    every, phase : float
        A time section's period and phase (s): its points are at phase + k·every (``every``
        0: an angle section).
    """

    name: str
    joint: str
    angle: float
    direction: str
    time: np.ndarray
    angle_of: dict
    rate_of: dict
    every: float = 0.0
    phase: float = 0.0

    @property
    def record(self) -> tuple[str, ...]:
        return tuple(self.angle_of)

    def __len__(self) -> int:
        return int(self.time.shape[0])


# what a (N, 2) series may be taken by (Results.series): a component or its magnitude
COMPONENT_PARTS = L.COMPONENTS + ("magnitude",)
# the coordinate (and its rate) of each kind of instance that has one: a joint's relative
# angle, a rigid body's angle (a slider's displacement joins here when it writes one)
# a joint's coordinate: a slider's or pin-slot's displacement (m) first, else its angle
COORDINATES = {"joint": (("displacement", "displacement_rate"), ("angle", "rate")),
               "body": (("angle", "angular_rate"),)}


@dataclass(frozen=True)
class Coordinate:
    """A joint's or a rigid body's coordinate over the samples (:meth:`Results.coordinate`).

    Attributes
    ----------
    kind : str
        ``"joint"`` or ``"body"``.
    name, key, rate_key : str
        The instance and the datasets read (e.g. ``angle``, ``angular_rate``).
    values, rate : (N,) ndarray
        The coordinate (rad, continuous) and its rate (rad/s).
    """

    kind: str
    name: str
    key: str
    rate_key: str
    values: np.ndarray
    rate: np.ndarray


def section_series(f: h5py.File, where: str, record, *, file: str, version: int,
                   kinds: str = "fiu") -> dict:
    """A section's series, "time", "<joint>/angle", "<joint>/rate" (see
    :func:`mbsim.results.layout.section_places`) -> dataset or stacked :class:`Column`,
    checked (shared by the reader and ``mbsim run --resume``)."""
    places = L.section_places(record, version)
    if version >= L.STACKED and record:
        check_names(f, f"{where}/joint", record, file=file)
    shapes = {p: () for p in places}
    return stored_series(f, {p: L.Place(f"{where}/{pl.path}", pl.column)
                             for p, pl in places.items()},
                         shapes, file=file,
                         kinds={p: kinds for p in places})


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
        self.version = int(self.attrs.get("format_version", L.PER_INSTANCE))
        self.bodies = self._name_list("bodies")
        self.joints = self._name_list("joints")
        self.types = self._instance_types()
        if self.stacked:
            self._check_stacked()
        sections = file.get("sections")
        if sections is not None and not isinstance(sections, h5py.Group):
            raise self._problem("/sections is a dataset, not a group", DAMAGED)
        self.sections = tuple(sections.keys()) if sections is not None else ()
        for key in ("dt", "t_start", "t_end", "tolerance"):  # settings: numbers or absent
            if key in self.attrs:
                self._number(key, np.nan)
        for key in ("every", "max_iterations"):
            if key in self.attrs:
                self._number(key, 1, int)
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

    def _series_shapes(self) -> dict:
        """Every time series of the layout: path -> shape after the sample axis."""
        return L.series_shapes(self.bodies, self.joints, self.types)

    @property
    def stacked(self) -> bool:
        """Format 2's layout: the series of each element type's instances stacked."""
        return self.version >= L.STACKED

    def _places(self) -> dict:
        return L.places(self.bodies, self.joints, self.types, version=self.version)

    def _long_names(self) -> dict:
        """A stacked series' long name, as format 1 gives it (naming its instance)."""
        out = {}
        for kind, names in (("body", self.bodies), ("joint", self.joints)):
            for name in names:
                for key, (q, _source) in L.outputs(kind, self.types.get(name, "")).items():
                    out[f"{L.GROUP[kind]}/{name}/{key}"] = q.long_name.format(name=name)
        return out

    def _check_stacked(self) -> None:
        """Format 2: /bodies and /joints hold one group per element type with instances,
        each with its scale of their names, in model order."""
        groups = L.stacked_groups(self.bodies, self.joints, self.types)
        for kind in ("body", "joint"):
            want = {g.split("/", 1)[1] for k, _t, g, _n in groups if k == kind}
            top = self._f.get(L.GROUP[kind])
            stored = set(top.keys()) if isinstance(top, h5py.Group) else None
            if stored != want:
                held = "nothing" if stored is None else _listing(sorted(stored))
                raise self._problem(f"/{L.GROUP[kind]} holds {held}, not a group per {kind} "
                                    f"type ({_listing(sorted(want))})", DAMAGED)
        for kind, _t, group, names in groups:
            check_names(self._f, f"{group}/{L.INSTANCE_DIM[kind]}", names, file=self.path)

    def _consistent_length(self) -> int:
        if "time" not in self._f:
            raise self._problem("no /time dataset: the file is incomplete",
                                "run the model again")
        # every object handed out later is checked here once: kind, dtype, shape
        self._ds = stored_series(self._f, self._places(), self._series_shapes(),
                                 file=self.path,
                                 long_names=self._long_names() if self.stacked else None,
                                 optional=L.ADDED_LATER)
        stored = {id(ds): ds for ds in (getattr(d, "stored", d) for d in self._ds.values())}
        n = min(ds.shape[0] for ds in stored.values())
        for ds in stored.values():  # read the last row of each: truncation fails here
            ds[max(n - 1, 0): n]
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

    def _name_list(self, key: str) -> tuple[str, ...]:
        """@bodies / @joints: the names in model order, which must be the groups' names."""
        if key not in self.attrs:
            raise self._problem(f"@{key} (the list of {key} in model order) is missing",
                                DAMAGED)
        names = _names(self.attrs[key])
        if self.stacked:  # its groups are the element types' (checked with the types)
            if not names or len(set(names)) != len(names):
                raise self._problem(f"@{key} lists {_listing(names)}", DAMAGED)
            return names
        group = self._f.get(key)
        stored = set(group.keys()) if isinstance(group, h5py.Group) else None
        if not names or stored is None or set(names) != stored:
            raise self._problem(
                f"@{key} lists {_listing(names)}, but /{key} holds "
                f"{'nothing' if stored is None else _listing(sorted(stored))}", DAMAGED)
        return names

    def _instance_types(self) -> dict:
        """@body_types / @joint_types (files with more than format 1's types): the element
        type of each body and joint, which says its group's datasets."""
        types: dict = {}
        for key, kind, names in (("body_types", "body", self.bodies),
                                 ("joint_types", "joint", self.joints)):
            if key not in self.attrs:
                continue
            given = _names(self.attrs[key])
            known = L.OUTPUTS[kind]
            if len(given) != len(names) or any(t not in known for t in given):
                raise self._problem(f"@{key} is {_listing(given)}: not one known {kind} type "
                                    f"per {kind} ({_listing(sorted(known))})", DAMAGED)
            types.update(zip(names, given))
        return types

    def _number(self, key: str, default, kind=float):
        value = self.attrs.get(key, default)
        try:
            if kind is int and float(value) != int(value):
                raise ValueError
            return kind(value)
        except (TypeError, ValueError):
            raise self._problem(f"@{key} is {value!r}, not a number", DAMAGED) from None

    @property
    def dt(self) -> float:
        return self._number("dt", np.nan)

    @property
    def every(self) -> int:
        """Steps per stored sample (``@every``)."""
        return self._number("every", 1, int)

    def scheme_options(self):
        """The scheme that wrote the file (:func:`mbsim.schemes.registry.find` of
        ``@method``; None for one not registered) and its options as the root attributes
        record them (:meth:`mbsim.schemes.base.Scheme.recorded`: the set ones; ``{}`` for
        None). Ask it for what depends on the scheme (its order, ...), not the method's name.
        """
        from mbsim.schemes import registry

        scheme = registry.find(self.method)
        options = {}
        for name in scheme.option_names() if scheme is not None else ():
            if name in self.attrs:
                v = self.attrs[name]
                options[name] = _text(v) if isinstance(v, bytes) else (
                    v.item() if hasattr(v, "item") else v)
        return scheme, options

    def order(self):
        """The order of accuracy of the run (its scheme's with its options), or None: a
        scheme with no fixed order, not registered, or options it refuses."""
        scheme, options = self.scheme_options()
        if scheme is None:
            return None
        try:
            return scheme.order(options)
        except (ValueError, KeyError):  # options the scheme refuses: the file says no order
            return None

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
        return self._ds["time"][: self.n]

    def _check_key(self, kind: str, key: str, keys) -> None:
        if key not in keys:
            raise self._problem(f"no {kind} quantity '{key}'", f"use one of {_listing(keys)}")

    def _check(self, kind: str, name: str, names: tuple[str, ...]) -> None:
        if name not in names:
            raise self._problem(f"no {kind} '{name}'", f"{kind}s in the file: {_listing(names)}",
                                path=f"{kind}s.{name}")

    def keys(self, kind: str, name: str) -> tuple[str, ...]:
        """The datasets a ``kind`` ("body" or "joint") instance's element type writes."""
        return tuple(L.outputs(kind, self.types.get(name, "")))

    def _instance(self, kind: str, name: str, key: str) -> np.ndarray:
        self._check(kind, name, self.bodies if kind == "body" else self.joints)
        self._check_key(kind, key, L.BODY if kind == "body" else L.JOINT)
        keys = self.keys(kind, name)
        if key not in keys:
            raise self._problem(f"{kind} '{name}' ({self._type_noun(kind, name)}) stores no "
                                f"'{key}'", f"it stores {_listing(keys)}",
                                path=f"{kind}s.{name}.{key}")
        return self._ds[f"{'bodies' if kind == 'body' else 'joints'}/{name}/{key}"][: self.n]

    def _type_noun(self, kind: str, name: str) -> str:
        """``a point mass``, ``a rigid body``, ``a revolute``: the instance's element type."""
        return "a " + (self.types.get(name, "") or L.DEFAULT_TYPE[kind]).replace("_", " ")

    def joint(self, name: str, key: str = "angle") -> np.ndarray:
        """(N,) a joint's ``angle`` (rad, continuous), ``rate``, ``lambda`` or ``mu``; (N, 2)
        a format-2 hinge's ``reaction`` (N)."""
        return self._instance("joint", name, key)

    def body(self, name: str, key: str = "position") -> np.ndarray:
        """(N, 2) a body's ``position`` (m) or ``velocity`` (m/s); (N,) a rigid body's
        ``angle`` (rad, continuous) or ``angular_rate`` (rad/s)."""
        return self._instance("body", name, key)

    def coordinate(self, name: str) -> "Coordinate":
        """The angle and its rate of a joint or a rigid body, by name (names are unique
        across bodies and joints): what a phase plane or a section takes.

        Raises
        ------
        MbsimError
            Naming the joints and the bodies that have an angle, when ``name`` is none of
            them (:meth:`coordinate_keys`).
        """
        kind, key, rate = self.coordinate_keys(name)
        get = self.joint if kind == "joint" else self.body
        return Coordinate(kind, name, key, rate, get(name, key), get(name, rate))

    def coordinate_keys(self, name: str) -> tuple[str, str, str]:
        """(kind, coordinate key, rate key) of :meth:`coordinate`, checked, nothing read."""
        kind = "joint" if name in self.joints else "body" if name in self.bodies else ""
        keys = self.keys(kind, name) if kind else ()
        for coord, rate in COORDINATES.get(kind, ()):
            if coord in keys and rate in keys:
                return kind, coord, rate
        angled = [b for b in self.bodies if any(c in self.keys("body", b)
                                                for c, _ in COORDINATES["body"])]
        hint = f"joints in the file: {_listing(self.joints)}; bodies with an angle: " \
               f"{_listing(angled)}"
        if not kind:
            raise self._problem(f"no joint or body '{name}'", hint)
        raise self._problem(f"{kind} '{name}' ({self._type_noun(kind, name)}) has no angle",
                            hint)

    def energy(self, key: str = "total") -> np.ndarray:
        """(N,) ``kinetic``, ``potential`` or ``total`` energy (J)."""
        self._check_key("energy", key, L.ENERGY)
        path = f"energy/{key}"
        if path not in self._ds:  # L.ADDED_LATER, in a file written before it existed
            return np.zeros(self.n)
        return self._ds[path][: self.n]

    def section(self, name: Optional[str] = None) -> SectionData:
        """A section recorded during the run; ``None`` picks the only (or first) one."""
        if name is None:
            if not self.sections:
                raise self._problem("the file has no sections recorded during the run",
                                    "define one after the fact with --when NAME=ANGLE")
            name = self.sections[0]
        self._check("section", name, self.sections)
        where = f"sections/{name}"
        g = self._f[where]
        if not isinstance(g, h5py.Group):
            raise self._problem(f"/{where} is a dataset, not a group", DAMAGED)
        record = _names(g.attrs.get("record"))
        joint = _text(g.attrs.get("joint", ""))
        direction = _text(g.attrs.get("direction", "both"))
        timed = "every" in g.attrs  # a time section
        try:
            angle = float(g.attrs.get("angle", 0.0))
            every, phase = float(g.attrs.get("every", 0.0)), float(g.attrs.get("phase", 0.0))
        except (TypeError, ValueError):
            raise self._problem(f"/{where} @angle, @every or @phase is not a number",
                                DAMAGED) from None
        if direction not in DIRECTION or not np.isfinite(angle):
            raise self._problem(f"/{where} has @direction {direction!r} and @angle {angle}",
                                DAMAGED)
        if timed and not (every > 0 and np.isfinite(every) and np.isfinite(phase)):
            raise self._problem(f"/{where} has @every {every} and @phase {phase}", DAMAGED)
        for j in ((joint,) if not timed else ()) + record:
            if j not in self.joints:
                raise self._problem(f"/{where} names joint '{j}', which the file does not "
                                    f"have (joints: {_listing(self.joints)})", DAMAGED)
        ds = section_series(self._f, where, record, file=self.path, version=self.version)
        k = min(d.shape[0] for d in ds.values())
        return SectionData(
            name=name, joint=joint, angle=angle, direction=direction, time=ds["time"][:k],
            angle_of={j: ds[f"{j}/angle"][:k] for j in record},
            rate_of={j: ds[f"{j}/rate"][:k] for j in record}, every=every, phase=phase)

    def dataset_paths(self) -> list[str]:
        """Every time series (first axis the samples), as logical paths without the slash
        (``joints/elbow/angle``: in a stacked file, a column of ``joints/<type>/angle``);
        not the dimension scales linked into the groups (``time``, ``component``)."""
        out: list[str] = []

        def visit(path, obj):
            if isinstance(obj, h5py.Dataset) and obj.ndim >= 1 \
                    and path.rsplit("/", 1)[-1] not in L.SCALES:
                out.append(f"{group}/{path}")
        for group in L.TIME_SERIES_GROUPS:
            if self.stacked and group in L.GROUP.values():
                out.extend(p for p in self._ds if p.split("/", 1)[0] == group)
            elif group in self._f:
                self._f[group].visititems(visit)
        return out

    def _stored(self, path: str):
        """The dataset (or stacked column) of a logical path of :meth:`dataset_paths`."""
        return self._ds[path] if path in self._ds else self._f[path]

    def series(self, dotted: str) -> tuple[np.ndarray, str, str]:
        """A stored time series by dotted (``joints.elbow.angle``) or slash path; an (N, 2)
        one also by a component: ``.x``, ``.y`` or ``.magnitude`` (the Euclidean norm of
        x and y), e.g. ``joints.A.reaction.magnitude``.

        Returns
        -------
        values : (N,) or (N, 2) ndarray
        units, long_name : str
            From the dataset's attributes (the long name says which component).

        Raises
        ------
        MbsimError
            When there is no such quantity, naming what there is: the bodies or joints of
            the file, or the quantities of the body or joint named.
        """
        paths = {p.replace("/", "."): p for p in self.dataset_paths()}
        path = dotted.strip("/").replace("/", ".")
        head, _, part = path.rpartition(".")
        if path in paths:
            head, part = path, ""
        elif head not in paths or part not in COMPONENT_PARTS:
            raise self._no_series(dotted, path, paths)
        where = paths[head]
        ds = self._ds[where] if where in self._ds else checked_dataset(
            self._f, where, self._f[where].shape[1:], file=self.path)
        if ds.shape[0] < self.n:
            raise self._problem(f"/{where} has {ds.shape[0]} rows, fewer than the "
                                f"{self.n} samples of /time", DAMAGED)
        values = ds[: self.n]
        units = _text(ds.attrs.get("units", ""))
        long_name = _text(ds.attrs.get("long_name", where))
        if not part:
            return values, units, long_name
        if values.ndim != 2 or values.shape[1] != len(L.COMPONENTS):
            raise self._problem(f"'{head}' holds one number per sample: it has no component "
                                f"'{part}'", f"plot it as {head}")
        if part == "magnitude":
            return np.hypot(values[:, 0], values[:, 1]), units, f"magnitude of the {long_name}"
        return (values[:, L.COMPONENTS.index(part)], units,
                f"{part} component of the {long_name}")

    def _no_series(self, dotted: str, path: str, paths: dict) -> MbsimError:
        """The problem of a quantity that is not stored, naming what is, as near to what
        was asked as can be: the instance's quantities, the group's instances, or all."""
        def described(p: str) -> str:
            two_d = self._stored(paths[p]).ndim == 2
            return p + (" (also " + ", ".join(f".{c}" for c in COMPONENT_PARTS) + ")"
                        if two_d else "")

        parts = path.split(".")
        if parts[0] in ("bodies", "joints") and len(parts) > 1:
            kind = "body" if parts[0] == "bodies" else "joint"
            names = self.bodies if kind == "body" else self.joints
            if parts[1] not in names:
                return self._problem(f"no {kind} '{parts[1]}' (asked for '{dotted}')",
                                     f"{kind}s in the file: {_listing(names)}")
            mine = [p for p in paths if p.startswith(f"{parts[0]}.{parts[1]}.")]
            rest = ".".join(parts[2:])
            return self._problem(f"{kind} '{parts[1]}' stores no '{rest}' (asked for "
                                 f"'{dotted}')", "it stores " + _listing(map(described, mine)))
        mine = [p for p in paths if p.split(".")[0] == parts[0]]
        if mine:
            return self._problem(f"no stored quantity '{dotted}'",
                                 "stored: " + _listing(map(described, mine)))
        groups = [{"bodies": "bodies.BODY", "joints": "joints.JOINT"}.get(g, g) + ".KEY"
                  for g in L.TIME_SERIES_GROUPS]
        return self._problem(f"no stored quantity '{dotted}'",
                             f"quantities are {_listing(groups)}; `mbsim plot {self.path} ?` "
                             "lists them all")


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
        f = open_h5(file)
    except OSError as exc:
        raise fail(f"HDF5 file is truncated or damaged ({exc})",
                   "run the model again to rewrite it") from None
    try:
        fmt = _text(f.attrs.get("format", ""))
        if fmt != L.FORMAT:
            raise fail(f"not an mbsim results file (@format is '{fmt or 'missing'}')",
                       "give a file written by `mbsim run`")
        version = f.attrs.get("format_version")
        try:
            known = version is not None and float(version) == int(version) \
                and int(version) in L.VERSIONS
        except (TypeError, ValueError):
            known = False
        if not known:
            raise fail(f"results format version {version} is not supported (this mbsim "
                       f"reads versions {', '.join(map(str, L.VERSIONS))})",
                       "run the model again with this mbsim, or use the mbsim that wrote it")
        return Results(file, f)
    except MbsimError:
        f.close()
        raise
    except (OSError, KeyError, ValueError, RuntimeError) as exc:  # what h5py raises on damage
        f.close()
        raise fail(f"HDF5 file is truncated or damaged ({exc})",
                   "run the model again to rewrite it") from None
