"""The wheel carries every subpackage and the schema."""
from __future__ import annotations

import os

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_every_subpackage_is_listed_in_pyproject():
    tomllib = pytest.importorskip("tomllib")
    with open(os.path.join(ROOT, "pyproject.toml"), "rb") as f:
        listed = set(tomllib.load(f)["tool"]["setuptools"]["packages"])
    found = {"mbsim"} | {
        "mbsim." + os.path.relpath(d, os.path.join(ROOT, "mbsim")).replace(os.sep, ".")
        for d, _, files in os.walk(os.path.join(ROOT, "mbsim"))
        if "__init__.py" in files and d != os.path.join(ROOT, "mbsim")}
    assert found | {"mbsim.schemas"} == listed
