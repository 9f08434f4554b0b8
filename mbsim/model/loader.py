"""Load a mechanism file: read → safe YAML → schema → defaults → SI → semantics → Model.

Each stage reports every problem it finds as :class:`mbsim.errors.MbsimError` rows
``FILE:LINE:COL: key.path: what is wrong (what to do)``; a later stage runs only on input
the earlier ones accepted.
"""
from __future__ import annotations

import math
import os
from dataclasses import replace
from typing import Optional

from mbsim.errors import MbsimError
from mbsim.model import schema as sch
from mbsim.model.semantics import resolve_model
from mbsim.model.types import Model
from mbsim.model.validation import schema_problems
from mbsim.model.yamlsource import parse, read_text


def load_model(path: str | os.PathLike, *, text: Optional[str] = None) -> Model:
    """Load, validate and resolve a mechanism file into a :class:`Model` (SI, defaulted).

    Parameters
    ----------
    path
        The file to read; with ``text``, only the name used in messages and
        ``Model.source_path``.
    text
        The file's contents, if already in memory.

    Raises
    ------
    MbsimError
        With every problem found, each naming file, line, column and key path.
    """
    file = os.fspath(path)
    source = parse(file, read_text(file, text))
    model = model_of(source)
    notes = plain_angle_warnings(source) + gravity_warnings(source) + \
        time_section_warnings(source, model)
    return replace(model, warnings=tuple(notes)) if notes else model


def model_of(source) -> Model:
    """The model of a parsed mechanism file (its data as written): schema, defaults, SI,
    semantics; :class:`MbsimError` with every problem of the first stage that has any."""
    problems = schema_problems(source)
    if problems:
        raise MbsimError(problems)
    data = sch.apply_defaults(source.data)
    problems = []
    data = sch.to_si(data, lambda p, msg, hint: problems.append(source.problem(p, msg, hint)))
    if problems:
        raise MbsimError(problems)
    return resolve_model(source, data)


def time_section_warnings(source, model) -> list:
    """Time sections whose period is shorter than dt: several points in each step, all
    interpolated from the step's Hermite (the cubic; at ``--order 4|6`` the quintic through
    the step before too)."""
    dt = model.simulation.dt
    return [source.problem(("sections", s.name, "every"),
                           f"warning: every = {s.every:g} s is shorter than dt = {dt:g} s: "
                           "the section takes several points inside each step, all from the "
                           "step's interpolant", "give a period of at least dt, or a "
                           "smaller dt")
            for s in model.sections if s.is_time and s.every < dt]


def gravity_warnings(source) -> list:
    """Hinges and no ``gravity`` key: the default is none, so a released pendulum stays put."""
    data = source.data
    if "gravity" in data or not data.get("joints"):
        return []
    return [source.problem((), "warning: the file has hinges but no 'gravity' key, so gravity "
                               "defaults to none ([0, 0]) and a pendulum released hanging "
                               "stays at rest",
                           "add 'gravity: [0, -9.807]' at the top level for Earth's gravity, "
                           "or 'gravity: [0, 0]' to say none and silence this")]


def plain_angle_warnings(source) -> list:
    """Angles given as plain numbers beyond a full turn: radians, but likely meant degrees."""
    data = source.data
    places = [(("initial", name, "angle"), entry.get("angle"))
              for name, entry in (data.get("initial") or {}).items() if isinstance(entry, dict)]
    places += [(("sections", name, "angle"), entry.get("angle"))
               for name, entry in (data.get("sections") or {}).items()
               if isinstance(entry, dict)]
    return [source.problem(path, f"warning: {value:g} has no unit, so it is {value:g} rad "
                                 f"({math.degrees(value):.4g}°, more than a full turn)",
                           f"write '{value:g} deg' if you meant degrees")
            for path, value in places
            if isinstance(value, (int, float)) and not isinstance(value, bool)
            and abs(value) > 2 * math.pi]
