"""Hostile mechanism files (issue #10): each is refused with FILE:LINE:COL rows, never a
traceback, a hang or a wrong answer that looks right."""
from __future__ import annotations

import os
import re
import threading

import pytest

from mbsim.errors import MbsimError
from mbsim.model import yamlsource
from mbsim.model.loader import load_model

BASE = """mbsim: 1
name: p
gravity: [0, -9.807]
bodies:
  a: {mass: 1}
joints:
  j: {parent: ground, child: a, length: 1}
"""


def problems(text: str, file: str = "m.yaml") -> list:
    with pytest.raises(MbsimError) as info:
        load_model(file, text=text)
    return info.value.problems


def one(text: str):
    rows = problems(text)
    assert len(rows) == 1, [p.format() for p in rows]
    return rows[0]


def chain(n: int) -> str:
    """A chain of ``n`` links, written out (no aliases)."""
    lines = ["mbsim: 1", "name: chain", "gravity: [0, -9.807]", "bodies:"]
    lines += [f"  b{i}: {{mass: 1}}" for i in range(n)]
    lines += ["joints:"]
    lines += [f"  j{i}: {{parent: {'ground' if i == 0 else f'b{i - 1}'}, child: b{i}, "
              f"length: 0.1}}" for i in range(n)]
    lines += ["initial:"] + [f"  j{i}: {{angle: 0.1, rate: 0}}" for i in range(n)]
    return "\n".join(lines) + "\n"


# -- 1. deep nesting ----------------------------------------------------------------------
@pytest.mark.parametrize("text", [
    BASE + "description: " + "[" * 600 + "]" * 600 + "\n",
    BASE + "description: " + "{a: " * 600 + "1" + "}" * 600 + "\n",
    BASE + "description:\n" + "".join(" " * i + "-\n" for i in range(0, 400, 2)),
], ids=["flow-lists", "flow-maps", "block-lists"])
def test_deep_nesting_is_refused_with_line_and_column(text):
    p = one(text)
    assert "nested more than 64 levels" in p.message
    assert p.file == "m.yaml" and p.line is not None and p.column is not None


def test_nesting_within_the_limit_is_only_a_schema_problem():
    p = one(BASE + "description: " + "[" * 40 + "]" * 40 + "\n")
    assert p.path == "description" and "expected a string" in p.message


# -- 6. characters and file kinds -----------------------------------------------------------
@pytest.mark.parametrize("char, name", [("\x1b", "ESC"), ("\x07", "BEL"), ("\x7f", "control"),
                                        ("\ufffe", "U+FFFE"), ("\x00", "NUL")])
def test_every_refused_character_has_line_and_column(char, name):
    p = one(BASE + "description: ab" + char + "c\n")
    assert (p.line, p.column) == (8, 16), p.format()
    assert name in p.format()


def test_refused_character_is_found_on_a_later_line_too():
    p = one(BASE + "description: |\n  ok\n  x\x1b\n")
    assert (p.line, p.column) == (10, 4), p.format()


def test_a_fifo_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "m.yaml"
    os.mkfifo(fifo)
    result: dict = {}

    def load():
        try:
            load_model(fifo)
        except MbsimError as exc:
            result["error"] = exc.format()

    thread = threading.Thread(target=load, daemon=True)
    thread.start()
    thread.join(10)
    if thread.is_alive():  # unblock the reader before failing
        with open(fifo, "w"):
            pass
        pytest.fail("load_model blocked on a FIFO")
    assert "is a named pipe (FIFO), not a mechanism file" in result["error"]


@pytest.mark.parametrize("path, kind", [("/dev/null", "character device")])
def test_devices_are_refused(path, kind):
    with pytest.raises(MbsimError, match=kind):
        load_model(path)


def test_a_directory_is_refused(tmp_path):
    with pytest.raises(MbsimError, match="is a directory"):
        load_model(tmp_path)


# -- 7. the node bound follows the file's size -------------------------------------------
def test_a_2000_link_chain_validates(tmp_path):
    path = tmp_path / "chain.yaml"
    path.write_text(chain(2000))
    model = load_model(path)
    assert len(model.joints) == 2000 and model.joints[-1].name == "j1999"


def test_an_alias_bomb_is_still_refused_and_says_the_limit():
    text = BASE + "x0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1]\n" + "".join(
        f"x{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]\n" for i in range(1, 9))
    p = one(text)
    assert "expand into too much data" in p.message
    assert re.search(r"4 x the values written in the file \+ 10,000", p.message)
    assert yamlsource.node_limit(100) == 10_400
