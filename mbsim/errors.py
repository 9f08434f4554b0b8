"""User-facing errors: each names the file, the place and what to do.

Every mistake a user can make (in a mechanism file, a results file or on the command line)
is raised as :class:`MbsimError` carrying one or more :class:`Problem` rows. The CLI prints
them, one per line, as ``FILE:LINE:COL: key.path: what is wrong (what to do)`` and exits 1;
no traceback reaches the user.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Optional


@dataclass(frozen=True)
class Problem:
    """One thing wrong, and where."""

    message: str  # what is wrong
    hint: str = ""  # what to do
    file: Optional[str] = None
    line: Optional[int] = None  # 1-based
    column: Optional[int] = None  # 1-based
    path: str = ""  # dotted key path, e.g. "joints.elbow.length"

    def format(self) -> str:
        where = self.file or "<input>"
        if self.line is not None:
            where += f":{self.line}"
            if self.column is not None:
                where += f":{self.column}"
        text = f"{where}: "
        if self.path:
            text += f"{self.path}: "
        text += self.message
        if self.hint:
            text += f" ({self.hint})"
        return text


class MbsimError(Exception):
    """A mistake in the user's input, with every problem found at once."""

    def __init__(self, problems: Iterable[Problem] | Problem | str):
        if isinstance(problems, str):
            problems = [Problem(problems)]
        elif isinstance(problems, Problem):
            problems = [problems]
        self.problems: list[Problem] = list(problems)
        super().__init__(self.format())

    def format(self) -> str:
        return "\n".join(p.format() for p in self.problems)
