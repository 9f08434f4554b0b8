"""Reading a mechanism file safely: bytes → text → YAML node tree → plain data with marks.

PyYAML's loaders build objects straight from the stream; here we only *compose* (a node tree
with line/column marks, using :class:`yaml.SafeLoader`'s scanner, parser and resolver) and
build plain ``dict``/``list``/scalars ourselves. That lets us

* accept only the standard tags (str, int, float, bool, null, map, seq; merge keys ``<<``),
* refuse duplicate keys (PyYAML keeps the last one silently) naming both lines,
* bound the number of nodes built, so an alias bomb ("billion laughs") is refused,
* record where every key and value sits, for error messages.

Every failure raises :class:`mbsim.errors.MbsimError`.
"""
from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from typing import Any, Optional

import yaml

from mbsim.errors import MbsimError, Problem

MAX_BYTES = 1024 * 1024  # 1 MiB: a mechanism file is a few kB; anything bigger is a mistake
MAX_NODES = 10_000  # nodes built, aliases expanded: bounds alias bombs
MAX_DEPTH = 64  # nesting depth: format 1 needs 5; bounds recursive aliases

_TAG = "tag:yaml.org,2002:"
_SCALAR_TAGS = {_TAG + t for t in ("str", "int", "float", "bool", "null")}
_MAP, _SEQ, _MERGE = _TAG + "map", _TAG + "seq", _TAG + "merge"
# A plain scalar such as 1e-10: YAML 1.1 (PyYAML) needs a dot in a float, YAML 1.2 does not.
_EXP_FLOAT = re.compile(r"^[-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)[eE][-+]?[0-9]+$")

Mark = tuple[int, int]  # (line, column), 1-based
KeyPath = tuple  # of str and int


@dataclass
class Source:
    """A parsed document: plain ``data`` and where each part of it is in ``text``.

    ``values[path]`` is where the value at ``path`` starts; ``keys[path]`` where its key
    starts (for mapping entries). ``path`` is a tuple of keys and list indices.
    """

    file: str
    text: str
    data: Any = None
    values: dict[KeyPath, Mark] = field(default_factory=dict)
    keys: dict[KeyPath, Mark] = field(default_factory=dict)

    def mark(self, path: KeyPath, *, key: bool = False) -> Optional[Mark]:
        """Where ``path`` is: its key (``key=True``) or value; else the nearest parent."""
        path = tuple(path)
        first, second = (self.keys, self.values) if key else (self.values, self.keys)
        while True:
            for table in (first, second):
                if path in table:
                    return table[path]
            if not path:
                return None
            path = path[:-1]

    def problem(self, path: KeyPath, message: str, hint: str = "", *, key: bool = False
                ) -> Problem:
        """A :class:`Problem` at ``path`` (its dotted form and its line and column)."""
        where = self.mark(path, key=key)
        line, col = where if where else (None, None)
        return Problem(message, hint, file=self.file, line=line, column=col,
                       path=dotted(path))


def dotted(path: KeyPath) -> str:
    """``("joints", "elbow", "at", 0)`` → ``"joints.elbow.at[0]"``."""
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def read_text(path: str | os.PathLike, text: Optional[str] = None) -> str:
    """The text of a mechanism file, checked: exists, ≤ 1 MiB, UTF-8, no NUL bytes.

    If ``text`` is given it is used instead of reading ``path`` (which names it in messages).
    """
    file = os.fspath(path)
    if text is None:
        if not os.path.exists(file):
            raise MbsimError(Problem("no such file", "check the path", file=file))
        if os.path.isdir(file):
            raise MbsimError(Problem("is a directory, not a mechanism file",
                                     "give the path of a .yaml file", file=file))
        try:
            size = os.path.getsize(file)
            if size > MAX_BYTES:
                raise MbsimError(_too_big(file, size))
            with open(file, "rb") as stream:
                raw = stream.read(MAX_BYTES + 1)
        except OSError as exc:
            raise MbsimError(Problem(f"cannot read the file: {exc.strerror}",
                                     "check the path and its permissions", file=file))
        if len(raw) > MAX_BYTES:
            raise MbsimError(_too_big(file, len(raw)))
        text = _decode(file, raw)
    elif len(text) > MAX_BYTES:
        raise MbsimError(_too_big(file, len(text)))
    if "\0" in text:
        line = text.count("\n", 0, text.index("\0")) + 1
        raise MbsimError(Problem("the file contains NUL bytes: it is binary, not YAML text",
                                 "give a YAML text file", file=file, line=line))
    return text


def _too_big(file: str, size: int) -> Problem:
    return Problem(f"the file is too big ({size / 1e6:.1f} MB; the limit is "
                   f"{MAX_BYTES // 1024} KiB)", "a mechanism file is a few kB of YAML text; "
                   "check you gave the right file", file=file)


def _decode(file: str, raw: bytes) -> str:
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        col = exc.start - (raw.rfind(b"\n", 0, exc.start) + 1) + 1
        raise MbsimError(Problem(f"not UTF-8 text (byte 0x{raw[exc.start]:02x}): binary "
                                 "data or another encoding", "save the file as UTF-8 YAML",
                                 file=file, line=line, column=col))


def parse(file: str, text: str) -> Source:
    """Compose ``text`` safely and build plain data with marks (see the module docstring)."""
    source = Source(file=file, text=text)
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.MarkedYAMLError as exc:
        raise MbsimError(_yaml_problem(file, exc))
    except yaml.YAMLError as exc:  # unmarked reader errors
        raise MbsimError(Problem(f"not valid YAML: {exc}", file=file))
    if root is None or (isinstance(root, yaml.ScalarNode) and root.tag == _TAG + "null"
                        and not root.value):
        raise MbsimError(Problem("file is empty", "a mechanism needs at least 'mbsim: 1', "
                                 "'name', 'bodies' and 'joints'; `mbsim new` writes a starter",
                                 file=file, line=1, column=1))
    builder = _Builder(source)
    source.data = builder.build(root, ())
    if builder.problems:
        raise MbsimError(builder.problems)
    if not isinstance(source.data, dict):
        raise MbsimError(source.problem((), f"the top level is a {_kind(root)}, not a "
                                        "mapping", "write keys such as 'mbsim: 1', "
                                        "'name: ...', 'bodies:' at the top level"))
    return source


def _yaml_problem(file: str, exc: yaml.MarkedYAMLError) -> Problem:
    mark = exc.problem_mark or exc.context_mark
    problem = exc.problem or "not valid YAML"
    hint = "check the indentation and the quoting near this place"
    if "'\\t'" in problem or "\t" in problem:
        problem, hint = "a tab character: YAML does not allow tabs for indentation", \
            "indent with spaces"
    elif exc.context:
        problem = f"{problem} ({exc.context}"
        if exc.context_mark and mark is not exc.context_mark:
            problem += f" at line {exc.context_mark.line + 1}"
        problem += ")"
    return Problem(problem, hint, file=file,
                   line=mark.line + 1 if mark else None,
                   column=mark.column + 1 if mark else None)


def _kind(node: yaml.Node) -> str:
    return {_MAP: "mapping", _SEQ: "list"}.get(node.tag, "single value")


def _mark(node: yaml.Node) -> Mark:
    return node.start_mark.line + 1, node.start_mark.column + 1


class _Builder:
    """Builds plain data from a node tree, counting nodes and recording marks."""

    def __init__(self, source: Source):
        self.source = source
        self.problems: list[Problem] = []
        self.count = 0
        self.constructor = yaml.SafeLoader("")  # only its scalar constructors are used

    def fail(self, node: yaml.Node, path: KeyPath, message: str, hint: str = "") -> None:
        line, col = _mark(node)
        self.problems.append(Problem(message, hint, file=self.source.file, line=line,
                                     column=col, path=dotted(path)))

    def build(self, node: yaml.Node, path: KeyPath) -> Any:
        self.count += 1
        if self.count > MAX_NODES or len(path) > MAX_DEPTH:
            line, col = _mark(node)
            raise MbsimError(Problem(
                f"too many nested or repeated values (more than {MAX_NODES} nodes or "
                f"{MAX_DEPTH} levels): aliases (*name) expand into too much data",
                "write the values out; a mechanism file needs no aliases",
                file=self.source.file, line=line, column=col, path=dotted(path)))
        self.source.values.setdefault(path, _mark(node))
        if isinstance(node, yaml.MappingNode) and node.tag == _MAP:
            return self.mapping(node, path)
        if isinstance(node, yaml.SequenceNode) and node.tag == _SEQ:
            return [self.build(item, path + (i,)) for i, item in enumerate(node.value)]
        if isinstance(node, yaml.ScalarNode) and node.tag in _SCALAR_TAGS:
            if node.tag == _TAG + "str" and node.style is None and _EXP_FLOAT.match(node.value):
                return float(node.value)  # YAML 1.2 reads 1e-10 as a number, 1.1 as text
            return self.constructor.construct_object(node, deep=True)
        self.fail(node, path, f"unsupported YAML tag {node.tag.replace(_TAG, '!!')}",
                  "use plain values (numbers, strings, lists, mappings); quote a value "
                  "that should be a string")
        return None

    def mapping(self, node: yaml.MappingNode, path: KeyPath) -> dict:
        out: dict = {}
        seen: dict[str, Mark] = {}
        merged: list[tuple[str, Any, yaml.Node]] = []
        for key_node, value_node in node.value:
            if key_node.tag == _MERGE:
                merged.extend(self.merge_items(value_node, path))
                continue
            if not isinstance(key_node, yaml.ScalarNode):
                self.fail(key_node, path, "a key must be a plain name, not a "
                          f"{_kind(key_node)}")
                continue
            key = key_node.value  # keys are names: keep their text (so `no:` stays "no")
            if key in seen:
                self.fail(key_node, path + (key,), f"duplicate key '{key}' at lines "
                          f"{seen[key][0]} and {_mark(key_node)[0]}", "keep one of them")
                continue
            seen[key] = _mark(key_node)
            self.source.keys[path + (key,)] = seen[key]
            out[key] = self.build(value_node, path + (key,))
        for key, value, key_node in merged:  # explicit keys win over merged ones
            if key not in out:
                self.source.keys.setdefault(path + (key,), _mark(key_node))
                out[key] = value
        return out

    def merge_items(self, node: yaml.Node, path: KeyPath) -> list[tuple[str, Any, yaml.Node]]:
        sources = node.value if isinstance(node, yaml.SequenceNode) else [node]
        items = []
        for src in sources:
            if not isinstance(src, yaml.MappingNode):
                self.fail(src, path, "a merge key (<<) needs a mapping or a list of mappings")
                continue
            for key_node, value_node in src.value:
                if isinstance(key_node, yaml.ScalarNode) and key_node.tag != _MERGE:
                    key = key_node.value
                    items.append((key, self.build(value_node, path + (key,)), key_node))
        return items
