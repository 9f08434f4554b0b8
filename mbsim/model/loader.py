"""Load a mechanism file: read → safe YAML → schema → defaults → SI → semantics → Model.

Each stage reports every problem it finds as :class:`mbsim.errors.MbsimError` rows
``FILE:LINE:COL: key.path: what is wrong (what to do)``; a later stage runs only on input
the earlier ones accepted.
"""
from __future__ import annotations

import os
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
    problems = schema_problems(source)
    if problems:
        raise MbsimError(problems)
    data = sch.apply_defaults(source.data)
    problems = []
    data = sch.to_si(data, lambda p, msg, hint: problems.append(source.problem(p, msg, hint)))
    if problems:
        raise MbsimError(problems)
    return resolve_model(source, data)
