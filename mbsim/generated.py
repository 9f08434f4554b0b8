"""Checked-in generated files: write one only when it changed, or check that it is current.

Used by the generators (``python -m mbsim.kernels.generate``, ``python -m
mbsim.model.schemagen``); no dependencies, so every layer may import it.
"""
from __future__ import annotations

import os


def write_or_check(path: str, text: str, argv, command: str) -> int:
    """With ``--check`` in ``argv``: 0 when ``path`` holds ``text``, else say so and 1.
    Otherwise write ``text`` to ``path`` if it differs, and 0."""
    current = open(path, encoding="utf-8").read() if os.path.exists(path) else ""
    if "--check" in argv:
        if current != text:
            print(f"{path} is not current: run {command}")
            return 1
        return 0
    if current != text:
        with open(path, "w", encoding="utf-8") as fh:
            fh.write(text)
    print(f"wrote {path}")
    return 0
