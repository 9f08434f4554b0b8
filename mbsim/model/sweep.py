"""Sweep files: a base mechanism, the keys its members vary, and what to record of each.

A sweep file (``schemas/sweep.schema.json``) is read like a mechanism file — safe YAML with
marks, the schema, then the checks here — so every mistake is one ``FILE:LINE:COL: key.path:
what (what to do)`` row. The base model is loaded by :func:`mbsim.model.loader.load_model`
first: its own errors keep their own file and place.

A member is the base model with the ``set`` keys and its axis values written in. Key paths are
dotted (``initial.shoulder.angle``); a name with a dot in it (``upper.arm``) is matched
against the names the model has. Every key a sweep varies must be a number or a quantity of
the base model's schema; values are given as numbers (SI) or strings with units, and are
checked against the key's own range (each listed value, a range's two ends) with the model's
own messages, placed at the sweep file's value.

Members are built cheaply: the base file's data, with every varied key written once, is
defaulted and converted to SI a single time (:attr:`Sweep.template`); a member then sets its
SI values into a copy and only the model's semantic checks and build run (0.3 ms for the
double pendulum, against 6 ms for loading a file). Defaults and units of the other keys do not
depend on a number's value, so this gives the model a file with those values would give.
"""
from __future__ import annotations

import copy
import functools
import hashlib
import json
import math
import os
from dataclasses import dataclass, field
from typing import Any, Optional

import numpy as np

from mbsim.errors import MbsimError, Problem
from mbsim.model import schema as sch
from mbsim.model.loader import load_model, model_of
from mbsim.model.semantics import resolve_model
from mbsim.model.types import Model
from mbsim.model.validation import schema_problems, suggest
from mbsim.model.yamlsource import Source, dotted, parse, read_text

SCHEMA_NAME = "sweep.schema.json"
FORMAT_KEY = "mbsim-sweep"
# A sweep of more members is refused unless --max-members allows it: 10⁶ members of the
# double pendulum over 10 s are about 20 minutes on two cores, and a typo in a count
# (317000 for 317) should not start a week-long job.
MAX_MEMBERS = 1_000_000
# trajectory records are for small sweeps: all of them together at most this many bytes
MAX_TRAJECTORY_BYTES = 2e9
# how many of a values list are checked against the model one by one (each a model check);
# the others are checked against the key's range only
CHECK_VALUES = 64

# the time series a min/max/mean record can take, and their units
SERIES_UNITS = {"angle": "rad", "rate": "rad/s", "position": "m", "velocity": "m/s",
                "kinetic": "J", "potential": "J", "total": "J", "iterations": "1",
                "constraint_violation": "m"}
RECORD_UNITS = {"lyapunov": "1/s", "flip": "s", "energy-error": "1", "violation": "m", "section-points": "1"}
SETTLING = ("flip",)  # records that are settled before the end (the member may stop then)


@functools.lru_cache(maxsize=1)
def sweep_schema() -> dict:
    return json.loads(sch.schema_text(SCHEMA_NAME))


@dataclass(frozen=True)
class Axis:
    """One varied key: its dotted ``key`` as written, its ``path`` in the model's data, its
    SI values (a grid axis: its own values; random or listed members: one per member) and
    the SI unit."""

    key: str
    path: tuple
    values: np.ndarray
    unit: str
    description: str = ""


@dataclass(frozen=True)
class Record:
    """One reduction per member (``kind`` as in the schema). ``joints``: tracked slots of a
    flip's joints; ``low``/``high`` its range (rad); ``section``: its index; ``series``:
    (group, name, item, component) of a min/max/mean's time series."""

    name: str
    kind: str
    unit: str
    joints: tuple = ()
    low: float = -math.pi
    high: float = math.pi
    section: int = -1
    series: tuple = ()
    of: str = ""
    every: int = 1  # trajectory: the stride in steps
    samples: int = 0  # trajectory: samples kept of the longest member
    joint: str = ""  # lyapunov: the joint whose initial angle the twin changes
    perturbation: float = 1e-8  # lyapunov: d0 (rad), the twin's distance


@dataclass(frozen=True)
class Sweep:
    """A checked sweep file. ``shape`` is the members' array: a grid's axis lengths, else
    (count,); member k is the C-order element k."""

    file: str
    text: str
    name: str
    description: str
    model_file: str
    model: Model
    mode: str  # grid | random | members
    axes: tuple
    shape: tuple
    fixed: tuple  # (path, SI value) set for every member
    records: tuple
    stop_early: bool
    order: int
    chunk: Optional[int]
    template: dict = field(repr=False, default_factory=dict)  # defaulted SI data
    raw: dict = field(repr=False, default_factory=dict)  # written data, every key present

    @property
    def n_members(self) -> int:
        return int(np.prod(self.shape, dtype=np.int64))

    @property
    def initial_only(self) -> bool:
        """Whether the members differ in their initial state only (every varied key under
        ``initial``): then they share one mechanism's element arrays."""
        return all(a.path[0] == "initial" for a in self.axes)

    @property
    def settles(self) -> bool:
        """Whether a member may stop early: every record is settled once it flipped."""
        return self.stop_early and all(r.kind in SETTLING for r in self.records)

    def digest(self) -> str:
        """What identifies the sweep's results: its text and the base model's."""
        h = hashlib.sha256(self.text.encode())
        h.update(b"\0" + self.model.source_text.encode())
        return h.hexdigest()

    def member_values(self, index: int) -> list[tuple[tuple, float]]:
        """(path, SI value) of every varied key of member ``index``."""
        if self.mode == "grid":
            at = np.unravel_index(int(index), self.shape)
            return [(a.path, float(a.values[i])) for a, i in zip(self.axes, at)]
        return [(a.path, float(a.values[index])) for a in self.axes]

    def member_model(self, index: int, twin: Optional[Record] = None) -> Model:
        """Member ``index``'s model (raises MbsimError if its combination of values is not a
        valid mechanism, e.g. a start that is not on the rods). With a lyapunov record
        ``twin``: the member's twin, its joint's initial angle ``perturbation`` further."""
        data = self.template
        for path, value in list(self.fixed) + self.member_values(index):
            data = _replaced(data, path, value)
        if twin is not None:
            path = ("initial", twin.joint, "angle")
            data = _replaced(data, path, _with_path(data, path) + twin.perturbation)
        source = Source(file=self.model.source_path, text=self.model.source_text,
                        data=self.raw, values={}, keys={})
        return resolve_model(source, data)

    def member_file_text(self, index: int) -> str:
        """A mechanism file of member ``index`` alone (the base file's data with its values
        written as plain SI numbers): ``mbsim run`` of it marches exactly as the sweep did."""
        import yaml

        data = copy.deepcopy(self.model_raw())
        for path, value in list(self.fixed) + self.member_values(index):
            _set_creating(data, path, value)
        return yaml.safe_dump(data, sort_keys=False)

    def model_raw(self) -> dict:
        return parse(self.model.source_path, self.model.source_text).data


def is_sweep_text(text: str) -> bool:
    """Whether a file's text is a sweep file's: a top-level ``mbsim-sweep:`` key (a cheap
    look at the lines, before any parsing)."""
    return any(line.startswith(FORMAT_KEY + ":") for line in text.splitlines())


def _replaced(data: dict, path: tuple, value: Any) -> dict:
    """A copy of ``data`` with ``path`` set to ``value``: the mappings along the path are
    copied, everything else is shared (the model's checks only read their data)."""
    out = dict(data)
    node = out
    for part in path[:-1]:
        node[part] = dict(node[part])
        node = node[part]
    node[path[-1]] = value
    return out


def _set_creating(data: Any, path: tuple, value: Any) -> None:
    for part in path[:-1]:
        data = data.setdefault(part, {})
    data[path[-1]] = value


# -- loading ---------------------------------------------------------------------------------
def load_sweep(path: str | os.PathLike, *, text: Optional[str] = None,
               max_members: int = MAX_MEMBERS, model_text: Optional[str] = None,
               model_file: Optional[str] = None) -> Sweep:
    """Read and check a sweep file and its base model.

    ``model_text``/``model_file`` give the base model's text and name instead of reading the
    file the sweep names (a resumed sweep uses the copy embedded in its results file).
    Raises :class:`MbsimError` with every problem found (the base model's with its own file
    and places); a sweep of more than ``max_members`` members is refused before any is built.
    """
    file = os.fspath(path)
    text = read_text(file, text)
    try:
        source = parse(file, text)
    except MbsimError as exc:
        if exc.problems and exc.problems[0].message == "file is empty":
            raise MbsimError(Problem("file is empty", "a sweep file needs at least "
                                     "'mbsim-sweep: 1', 'model: FILE', one of grid:, random: "
                                     "or members:, and record:", file=file, line=1, column=1))
        raise
    problems = schema_problems(source, sweep_schema())
    if problems:
        raise MbsimError(problems)
    data = source.data
    modes = [m for m in ("grid", "random", "members") if m in data]
    if len(modes) != 1:
        raise MbsimError(source.problem(
            (modes[1],) if modes else (), "a sweep has exactly one of grid:, random: or "
            "members:" + (f"; this one has {' and '.join(modes)}" if modes else ""),
            "keep one: a grid's axes, random members, or listed members"))
    mode = modes[0]
    if model_text is None:
        model_file = os.path.normpath(os.path.join(os.path.dirname(file), data["model"]))
    else:
        model_file = model_file or data["model"]
    try:
        model = load_model(model_file, text=model_text)
    except MbsimError as exc:  # its own places, and where the sweep names it
        head = source.problem(("model",), f"the base model {data['model']} has errors "
                              "(below)", "fix them: `mbsim validate " + model_file + "`")
        raise MbsimError([head] + exc.problems) from None
    raw = copy.deepcopy(parse(model.source_path, model.source_text).data)
    checker = _Checker(source, model, raw)
    fixed = checker.fixed(data.get("set", {}))
    axes, shape = checker.axes(mode, data[mode], max_members)
    checker.done()
    checker._axes, checker._shape = axes, shape
    records = tuple(checker.record(name, spec) for name, spec in data["record"].items())
    checker.done()
    template = checker.template()  # (with the keys a record varies: a lyapunov twin's)
    return Sweep(file=file, text=text, name=data.get("name", _stem(file)),
                 description=data.get("description", ""), model_file=model_file,
                 model=model, mode=mode, axes=tuple(axes), shape=tuple(shape),
                 fixed=tuple(fixed), records=records,
                 stop_early=bool(data.get("stop-early", True)), order=int(data.get("order", 2)),
                 chunk=data.get("chunk"), template=template, raw=checker.raw)


def _stem(file: str) -> str:
    stem = os.path.splitext(os.path.basename(file))[0]
    return stem or "sweep"


class _Checker:
    """The checks past the schema, collecting problems at the sweep file's places."""

    def __init__(self, source: Source, model: Model, raw: dict):
        self.source, self.model, self.raw = source, model, raw
        self.problems: list[Problem] = []
        self.defaulted = sch.apply_defaults(raw)
        self.kinds: dict[tuple, dict] = {}  # path -> its schema node
        self._lyap_seen = False
        # what the checks so far gave: the set keys, the axes and the members' shape (the
        # value checks apply the set keys; a trajectory's size needs all three)
        self._fixed: list = []
        self._axes: list = []
        self._shape: list = []

    def add(self, path, message, hint="", *, key=False):
        self.problems.append(self.source.problem(path, message, hint, key=key))

    def done(self):
        if self.problems:
            raise MbsimError(self.problems)

    # -- key paths -------------------------------------------------------------------------
    def resolve_key(self, where: tuple, key: str, *, whole: bool = False) -> Optional[tuple]:
        """The model path a dotted ``key`` names (names with dots matched against the
        model's), with its schema node in :attr:`kinds`; None (and a problem) if none."""
        parts = key.split(".")
        path: tuple = ()
        data: Any = self.defaulted
        i = 0
        while i < len(parts):
            if not isinstance(data, dict):
                self.add(where, f"'{key}': {dotted(path)} is a value, not a group of keys",
                         "give the path of a number in the base model", key=True)
                return None
            for j in range(len(parts), i, -1):  # the longest name that the data has
                name = ".".join(parts[i:j])
                if name in data:
                    break
            else:
                name = parts[i] if len(parts) - i > 1 else ".".join(parts[i:])
                choices = list(data) + self._allowed(path)
                new = self._creatable(path, ".".join(parts[i:]))
                if new is not None:  # a key the schema allows but the file does not write
                    path = path + new
                    break
                hint = suggest(name, choices)
                self.add(where, f"'{key}': the base model has no key '{name}'"
                         + (f" under {dotted(path)}" if path else ""),
                         hint or (f"keys there: {', '.join(map(str, choices))}" if choices
                                  else "give the path of a number in the base model"),
                         key=True)
                return None
            path = path + (name,)
            data = data[name]
            i = j
        node = self._node(path)
        if node is None or not (sch.kind_of(node) or node.get("type") in ("number", "integer")):
            self.add(where, f"'{key}' is not a number or quantity of the model "
                     f"({_what(data)}): a sweep varies numbers",
                     "give the path of a mass, length, angle, rate, time, … "
                     "(docs/format.md lists the keys)", key=True)
            return None
        if (node.get("type") == "integer" and not whole) or node.get("const") is not None:
            self.add(where, f"'{key}' is a whole number or a constant of the format, "
                     "not a quantity", "vary a quantity (a mass, a length, an angle, …)",
                     key=True)
            return None
        self.kinds[path] = node
        return path

    def _allowed(self, path):
        node = self._node(path) or {}
        return [k for k in node.get("properties", {})]

    def _creatable(self, path, rest):
        """The path (under ``path``) of a key the file omits but the schema allows: a
        property with its own default absent, or an entry for a named joint or body
        (``initial.elbow`` when the file gives the elbow no initial entry)."""
        node = self._node(path) or {}
        parts = rest.split(".")
        if parts[-1] in {k for k in node.get("properties", {})} and len(parts) == 1:
            return (parts[0],)
        names = [j.name for j in self.model.joints] + [b.name for b in self.model.bodies]
        if isinstance(node.get("additionalProperties"), dict):
            for name in sorted(names, key=len, reverse=True):
                if rest.startswith(name + ".") and path == ("initial",):
                    entry = sch.resolve(node["additionalProperties"])
                    leaf = rest[len(name) + 1:]
                    if leaf in entry.get("properties", {}):
                        return (name, leaf)
        return None

    def _node(self, path):
        """The schema node at ``path`` of the defaulted data (its parent's entry schema when
        the file does not write it)."""
        parent = None
        for p, node, _ in sch.walk(self.defaulted):
            if p == path:
                return node
            if p == path[:-1]:
                parent = node
        if parent is not None:
            sub = parent.get("properties", {}).get(path[-1])
            if sub is None and isinstance(parent.get("additionalProperties"), dict):
                sub = parent["additionalProperties"]
            return sch.resolve(sub) if sub is not None else None
        return None

    # -- values ----------------------------------------------------------------------------
    def si(self, where: tuple, path: tuple, value: Any) -> Optional[float]:
        node = self.kinds[path]
        kind = sch.kind_of(node)
        try:
            v = sch.parse_quantity(value, kind) if kind else _plain(value)
        except ValueError as exc:
            self.add(where, str(exc))
            return None
        if node.get("type") == "integer":
            if v != int(v):
                self.add(where, f"{value} is not a whole number", "give a whole number")
                return None
            return int(v)
        if not math.isfinite(v):
            self.add(where, f"{value} is not a finite number", "give a finite value")
            return None
        return v

    def fixed(self, entries: dict) -> list:
        out = []
        for key, value in entries.items():
            path = self.resolve_key(("set", key), key, whole=True)
            if path is None:
                continue
            v = self.si(("set", key), path, value)
            if v is not None:
                out.append((path, v))
                self._check_value(("set", key), key, path, v, value)
        self._fixed = out
        return out

    def axes(self, mode: str, spec: Any, max_members: int):
        axes, shape, seen = [], [], {}
        if mode == "grid":
            count = 1
            for key, entry in spec.items():
                where = ("grid", key)
                path = self.resolve_key(where, key)
                if path is None:
                    continue
                if self._repeated(where, key, path, seen):
                    continue
                (how, arg), = entry.items()
                n = len(arg) if how == "values" else int(arg[2])
                count *= n
                if count > max_members:
                    self.add(where, f"the grid has {_count(self._grid_count(spec))} members,"
                             f" more than {max_members:,}", "use fewer values, or allow "
                             "them with --max-members N", key=True)
                    return axes, shape
                values = self._axis_values(where + (how,), path, how, arg)
                if values is None:
                    continue
                axes.append(Axis(key, path, values, self._unit(path), _describe(self, path)))
                shape.append(len(values))
            return axes, shape
        if mode == "random":
            n = int(spec["count"])
            if n > max_members:
                self.add(("random", "count"), f"{n:,} members, more than {max_members:,}",
                         "use fewer, or allow them with --max-members N")
                return axes, shape
            rng = np.random.Generator(np.random.PCG64(int(spec.get("seed", 0))))
            for key, entry in spec["ranges"].items():
                where = ("random", "ranges", key)
                path = self.resolve_key(where, key)
                if path is None or self._repeated(where, key, path, seen):
                    continue
                (how, (lo, hi)), = entry.items()
                ends = [self.si(where + (how, i), path, v) for i, v in enumerate((lo, hi))]
                if None in ends:
                    continue
                a, b = ends
                if how == "loguniform" and not _one_sign(a, b, self, where + (how,)):
                    continue
                for i, v in enumerate(ends):
                    self._check_value(where + (how, i), key, path, v, (lo, hi)[i])
                u = rng.random(n)  # drawn for every key, in file order: reproducible
                values = (a + (b - a) * u if how == "uniform"
                          else np.sign(a) * np.exp(math.log(abs(a)) + (math.log(abs(b))
                                                   - math.log(abs(a))) * u))
                axes.append(Axis(key, path, values, self._unit(path), _describe(self, path)))
            return axes, [n]
        # listed members
        n = len(spec)
        keys = list(spec[0])
        for k, member in enumerate(spec):
            if list(member) != keys:
                self.add(("members", k), "a member names other keys than the first "
                         f"({', '.join(keys)})", "give every member the same keys")
        self.done()
        for key in keys:
            path = self.resolve_key(("members", 0, key), key)
            if path is None or self._repeated(("members", 0, key), key, path, seen):
                continue
            values = []
            for k, member in enumerate(spec):
                v = self.si(("members", k, key), path, member[key])
                values.append(np.nan if v is None else v)
                if v is not None and k < CHECK_VALUES:
                    self._check_value(("members", k, key), key, path, v, member[key])
            axes.append(Axis(key, path, np.array(values), self._unit(path),
                             _describe(self, path)))
        return axes, [n]

    def _grid_count(self, spec):
        total = 1
        for entry in spec.values():
            (how, arg), = entry.items()
            total *= len(arg) if how == "values" else int(arg[2])
        return total

    def _repeated(self, where, key, path, seen):
        if path in seen:
            self.add(where, f"'{key}' is the same key as '{seen[path]}'", "vary each key "
                     "once", key=True)
            return True
        seen[path] = key
        return False

    def _axis_values(self, where, path, how, arg):
        if how == "values":
            out = []
            for i, v in enumerate(arg):
                si = self.si(where + (i,), path, v)
                out.append(si)
                if si is not None and i < CHECK_VALUES:
                    self._check_value(where + (i,), dotted(path), path, si, v)
            if None in out:
                return None
            if len(out) > CHECK_VALUES:  # the rest against the range the first fit
                self._check_value(where, dotted(path), path, min(out), min(out))
                self._check_value(where, dotted(path), path, max(out), max(out))
            return np.array(out, dtype=np.float64)
        lo, hi, n = arg
        ends = [self.si(where + (i,), path, v) for i, v in enumerate((lo, hi))]
        if None in ends:
            return None
        if how == "logspace" and not _one_sign(ends[0], ends[1], self, where):
            return None
        for i, v in enumerate(ends):
            self._check_value(where + (i,), dotted(path), path, v, (lo, hi)[i])
        spaced = _spaced_in(lo, hi, sch.kind_of(self.kinds[path]))
        a, b, factor = spaced if spaced else (ends[0], ends[1], 1.0)
        if how == "linspace":
            return np.linspace(a, b, int(n)) * factor
        return np.geomspace(a, b, int(n)) * factor

    def _check_value(self, where, key, path, value, written):
        """The base model with ``path`` = ``value`` (and the ``set`` keys) checked as a file
        would be: its range, and the model's semantic checks; problems placed at ``where``."""
        raw = copy.deepcopy(self.raw)
        for p, v in self._fixed:
            _set_creating(raw, p, v)
        _set_creating(raw, path, value)
        problems = _model_problems(self.model, raw)
        shown = written if isinstance(written, str) else f"{value:g}"
        for p in problems:
            self.add(where, f"with {key} = {shown}: {p.path + ': ' if p.path else ''}"
                     f"{p.message}", p.hint)

    def _unit(self, path):
        return self.kinds[path].get("x-unit", "1")

    def template(self) -> dict:
        """The defaulted SI data with every varied key present (written with its first
        value), from which members are built."""
        for path in self.kinds:
            try:
                _with_path(self.raw, path)
            except (KeyError, TypeError):
                _set_creating(self.raw, path, 0.0)
        data = sch.to_si(sch.apply_defaults(self.raw), lambda *a: None)
        data["output"]["every"] = 1  # records see every step (samples do not change a march)
        return data

    # -- records -----------------------------------------------------------------------------
    def record(self, name: str, spec: dict) -> Optional[Record]:
        kind = spec["kind"]
        where = ("record", name)
        m = self.model
        if kind == "flip":
            from mbsim.assembly.graph import Layout

            layout = Layout(m)
            names = spec.get("joints") or [j.name for j in m.joints]
            slots = []
            for i, jn in enumerate(names):
                s = layout.tracked(jn) if jn in {j.name for j in m.joints} else ()
                if not s:
                    self.add(where + ("joints", i), f"the base model has no joint '{jn}'",
                             suggest(jn, [j.name for j in m.joints]) or
                             f"joints: {', '.join(j.name for j in m.joints)}")
                    continue
                slots.append(s[0])
            lo, hi = spec.get("range", [-math.pi, math.pi])
            low = self._angle(where + ("range", 0), lo)
            high = self._angle(where + ("range", 1), hi)
            if low is not None and high is not None and not low < high:
                self.add(where + ("range",), f"the range [{lo}, {hi}] is empty",
                         "give [low, high] with low < high")
            if not m.joints:
                self.add(where, "the base model has no joints to flip", "")
            return Record(name, kind, "s", joints=tuple(slots), low=low or 0.0,
                          high=high or 0.0)
        if kind == "section-points":
            names = [s.name for s in m.sections]
            if spec["section"] not in names:
                self.add(where + ("section",), f"the base model has no section "
                         f"'{spec['section']}'", suggest(spec["section"], names) or
                         (f"sections: {', '.join(names)}" if names else "add one to the "
                          "base model's sections:"))
                return None
            return Record(name, kind, "1", section=names.index(spec["section"]))
        if kind in ("min", "max", "mean"):
            series = self._series(where + ("of",), spec["of"])
            if series is None:
                return None
            return Record(name, kind, SERIES_UNITS[series[1]], series=series, of=spec["of"])
        if kind == "lyapunov":
            return self._lyapunov(where, name, spec)
        if kind == "trajectory":
            return self._trajectory(where, name, spec)
        return Record(name, kind, RECORD_UNITS.get(kind, ""))

    def _lyapunov(self, where, name, spec):
        m = self.model
        joints = [j.name for j in m.joints]
        joint = spec.get("joint", joints[0] if joints else "")
        if joint not in joints:
            self.add(where + ("joint",), f"the base model has no joint '{joint}'",
                     suggest(joint, joints) or f"joints: {', '.join(joints)}")
            return None
        if m.format_version != 1:
            self.add(where, "a lyapunov record takes format 1 models (hinges and point "
                     "masses) for now", "record flip, min, max or final instead")
        if int(self.source.data.get("order", 2)) != 2:
            self.add(where, "a lyapunov record takes order 2 for now (its twin restarts "
                     "the predictor at each renormalisation)", "give order: 2")
        entry = (self.template_entry(joint) or {})
        if "position" in entry:
            self.add(where + ("joint",), f"the base model gives joint '{joint}''s child a "
                     "position (body form): the twin needs the joint's angle",
                     f"give initial.{joint} as {{angle, rate}} in the base model")
        d0 = self._angle(where + ("perturbation",), spec.get("perturbation", 1e-8))
        if d0 is not None and not 0 < d0 < 1e-2:
            self.add(where + ("perturbation",), f"{d0:g} rad is not a small perturbation",
                     "give a value in (0, 0.01) rad, e.g. 1e-8")
        if self._lyap_seen:
            self.add(where, "one lyapunov record per sweep", "keep one")
        self._lyap_seen = True
        self.kinds.setdefault(("initial", joint, "angle"), {})
        return Record(name, "lyapunov", "1/s", joint=joint, perturbation=d0 or 1e-8)

    def _trajectory(self, where, name, spec):
        """Samples kept: of the member with the most steps (the smallest dt, the longest
        span among the values given); refused past MAX_TRAJECTORY_BYTES in all."""
        from mbsim.solver.base import step_count

        every = int(spec.get("every", 1))
        sim = self.model.simulation
        span = {"t_start": [sim.t_start], "t_end": [sim.t_end], "dt": [sim.dt]}
        for path, value in self._fixed:
            if path[0] == "simulation" and path[-1] in span:
                span[path[-1]] = [value]
        for axis in self._axes:
            if axis.path[0] == "simulation" and axis.path[-1] in span:
                span[axis.path[-1]] = list(axis.values)
        steps = step_count(min(span["t_start"]), max(span["t_end"]), min(span["dt"]))[0]
        samples = steps // every + 1
        members = int(np.prod(self._shape, dtype=np.int64))
        size = 8.0 * members * samples * (1 + 2 * len(self.model.joints))
        if size > MAX_TRAJECTORY_BYTES:
            self.add(where, f"the trajectories would take {size / 1e9:.3g} GB "
                     f"({members:,} members x {samples:,} samples), more than "
                     f"{MAX_TRAJECTORY_BYTES / 1e9:g} GB", "keep fewer samples (a larger "
                     "every:) or sweep fewer members")
        return Record(name, "trajectory", "", every=every, samples=samples)

    def template_entry(self, joint):
        return (self.raw.get("initial") or {}).get(joint)

    def _angle(self, where, value):
        try:
            return sch.parse_quantity(value, "angle")
        except ValueError as exc:
            self.add(where, str(exc))
            return None

    def _series(self, where, of: str):
        m = self.model
        joints = [j.name for j in m.joints]
        bodies = [b.name for b in m.bodies]
        for group, names, items in (("joints", joints, ("angle", "rate")),
                                    ("bodies", bodies, ("position", "velocity"))):
            if of.startswith(group + "."):
                rest = of[len(group) + 1:]
                for n in sorted(names, key=len, reverse=True):
                    for item in items:
                        if group == "joints" and rest == f"{n}.{item}":
                            return ("joints", item, joints.index(n), -1)
                        for c, comp in enumerate("xy"):
                            if group == "bodies" and rest == f"{n}.{item}.{comp}":
                                return ("bodies", item, bodies.index(n), c)
        for group, items in (("energy", ("kinetic", "potential", "total")),
                             ("solver", ("iterations", "constraint_violation"))):
            for item in items:
                if of == f"{group}.{item}":
                    return (group, item, -1, -1)
        examples = [f"joints.{joints[0]}.angle" if joints else None,
                    f"bodies.{bodies[0]}.position.x" if bodies else None, "energy.total"]
        self.add(where, f"'{of}' is not a time series of this model's results",
                 "give one of joints.J.angle|rate, bodies.B.position|velocity.x|y, "
                 "energy.kinetic|potential|total, solver.iterations|constraint_violation "
                 f"(e.g. {', '.join(e for e in examples if e)})")
        return None


def _model_problems(model: Model, raw: dict) -> list[Problem]:
    """Every problem of the base model's file with ``raw`` as its data (the loader's
    stages: schema, units, semantics), or []."""
    try:
        model_of(Source(file=model.source_path, text=model.source_text, data=raw))
    except MbsimError as exc:
        return exc.problems
    return []


def _with_path(data, path):
    for part in path:
        data = data[part]
    return data


def _plain(value):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"expected a number, got {value!r}")
    return float(value)


def _one_sign(a, b, checker, where) -> bool:
    if a == 0 or b == 0 or (a > 0) != (b > 0):
        checker.add(where, f"a logarithmic spacing needs both ends of one sign and not 0 "
                    f"(got {a:g} and {b:g})", "use linspace, or ends such as 0.1 and 10")
        return False
    return True


def _spaced_in(lo, hi, kind):
    """The unit both written ends share and its factor to SI, so that '-180 deg' … '180 deg'
    spaces whole degrees as a file would write them; else the ends in SI and factor 1."""
    ma = sch._QUANTITY_RE.match(lo) if isinstance(lo, str) else None
    mb = sch._QUANTITY_RE.match(hi) if isinstance(hi, str) else None
    if kind and ma and mb and ma["unit"] and ma["unit"] == mb["unit"]:
        return float(ma["number"]), float(mb["number"]), sch.unit_table(kind)[ma["unit"]]
    return None


def _what(value) -> str:
    if isinstance(value, dict):
        return "a group of keys"
    if isinstance(value, str):
        return f"the text '{value}'"
    return "a " + type(value).__name__


def _describe(checker: _Checker, path: tuple) -> str:
    return checker.kinds[path].get("description", "")


def _count(n: int) -> str:
    return f"{n:,}" if n < 10 ** 12 else f"{n:.3g}"
