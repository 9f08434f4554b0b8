"""Reading a mechanism file safely: bytes → text → YAML node tree → plain data with marks.

PyYAML's loaders build objects straight from the stream; here we only *compose* (a node tree
with line/column marks, using :class:`yaml.SafeLoader`'s scanner, parser and resolver) and
build plain ``dict``/``list``/scalars ourselves. That lets us

* accept only the standard tags (str, int, float, bool, null, map, seq; merge keys ``<<``),
* refuse duplicate keys (PyYAML keeps the last one silently) naming both lines,
* refuse nesting deeper than :data:`MAX_DEPTH` while composing (before PyYAML's own
  recursion could overflow Python's stack),
* bound the number of nodes built relative to the nodes written in the file
  (:func:`node_limit`), so an alias bomb ("billion laughs") is refused but a long file
  without aliases is not,
* record where every key and value sits, for error messages.

Every failure raises :class:`mbsim.errors.MbsimError`.
"""
from __future__ import annotations

import os
import re
import stat
import unicodedata
from dataclasses import dataclass, field
from typing import Any, Optional

import yaml

from mbsim.errors import MbsimError, Problem

MAX_BYTES = 1024 * 1024  # 1 MiB: a mechanism file is a few kB; anything bigger is a mistake
# Nodes built (aliases expanded) may not exceed NODES_PER_WRITTEN x the nodes written in the
# file plus NODES_EXTRA: aliases and merge keys may repeat a few values, an alias bomb
# ("billion laughs") expands exponentially and is refused.
NODES_PER_WRITTEN = 4
NODES_EXTRA = 10_000
MAX_DEPTH = 64  # nesting depth: format 1 needs 5; bounds deep nesting and recursive aliases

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
        try:
            _check_regular(file, os.stat(file).st_mode)
            # O_NONBLOCK: a FIFO swapped in after the check does not block the open
            fd = os.open(file, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
            with open(fd, "rb") as stream:
                info = os.fstat(stream.fileno())
                _check_regular(file, info.st_mode)
                if info.st_size > MAX_BYTES:
                    raise MbsimError(_too_big(file, info.st_size))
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
        line, col = line_col(text, text.index("\0"))
        raise MbsimError(Problem("the file contains NUL bytes: it is binary, not YAML text",
                                 "give a YAML text file", file=file, line=line, column=col))
    return text


_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a named pipe (FIFO)"),
          (stat.S_ISSOCK, "a socket"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"))


def _check_regular(file: str, mode: int) -> None:
    """Refuse anything but a regular file (a FIFO or a device would block or never end)."""
    if stat.S_ISREG(mode):
        return
    kind = next((name for test, name in _KINDS if test(mode)), "not a regular file")
    raise MbsimError(Problem(f"is {kind}, not a mechanism file",
                             "give the path of a .yaml file", file=file))


def line_col(text: str, index: int) -> Mark:
    """The 1-based line and column of character ``index`` of ``text``."""
    line = text.count("\n", 0, index) + 1
    return line, index - (text.rfind("\n", 0, index) + 1) + 1


_C0 = ("NUL SOH STX ETX EOT ENQ ACK BEL BS TAB LF VT FF CR SO SI DLE DC1 DC2 DC3 DC4 NAK "
       "SYN ETB CAN EM SUB ESC FS GS RS US").split()


def _character_problem(file: str, text: str, exc: yaml.reader.ReaderError) -> Problem:
    """A character YAML refuses (control characters, U+FFFE...), at its line and column."""
    index = exc.position
    if not (0 <= index < len(text)) or ord(text[index]) != exc.character:
        found = next((i for i, ch in enumerate(text) if ord(ch) == exc.character), None)
        index = found if found is not None else -1
    line, col = line_col(text, index) if index >= 0 else (None, None)
    code = exc.character
    name = (f"{_C0[code]}, a control character" if code < len(_C0) else
            "a control character" if code == 0x7F or 0x80 <= code < 0xA0 else
            unicodedata.name(chr(code), "not a character"))
    hint = "remove it"
    if code < 0x100:
        hint += f"; inside a double-quoted string write it as the escape \\x{code:02x}"
    return Problem(f"the character U+{code:04X} ({name}) is not allowed in YAML", hint,
                   file=file, line=line, column=col)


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


# libyaml (PyYAML's C composer) is used for a file whose nesting it cannot take too deep:
# its composer recurses in C, so the file's possible depth, bounded by its flow brackets and
# its longest line (block nesting needs indentation), must stay below this.
FAST_DEPTH_BOUND = 20_000


def _compose_fast(text: str):
    """(root node, nodes written) composed by libyaml, or None: no libyaml, a file that
    could nest too deep for it, any error, nesting past MAX_DEPTH (the pure-Python composer
    then says what is wrong, with the same messages as always). The nodes are as
    :class:`_Loader` makes them (a plain scalar's style None), marks included."""
    if not getattr(yaml, "__with_libyaml__", False):
        return None
    bound = text.count("[") + text.count("{") + max(map(len, text.splitlines()), default=0)
    if bound > FAST_DEPTH_BOUND:
        return None
    try:
        loader = yaml.CSafeLoader(text)
        try:
            root = loader.get_single_node()
        finally:
            loader.dispose()
    except Exception:  # noqa: BLE001 - the pure-Python composer reports it
        return None
    if root is None:
        return None
    # depth and count of the nodes written (an alias is the node it names: seen once, at
    # its anchor, which comes first in document order), iteratively
    seen = {id(root)}
    stack = [(root, 1)]
    while stack:
        node, depth = stack.pop()
        if depth > MAX_DEPTH:
            return None
        if isinstance(node, yaml.ScalarNode):
            if node.style == "":
                node.style = None
            continue
        children = (node.value if isinstance(node, yaml.SequenceNode) else
                    [n for pair in node.value for n in pair])
        for child in reversed(children):
            if id(child) not in seen:
                seen.add(id(child))
                stack.append((child, depth + 1))
    return root, len(seen)


def parse(file: str, text: str) -> Source:
    """Compose ``text`` safely and build plain data with marks (see the module docstring)."""
    source = Source(file=file, text=text)
    fast = _compose_fast(text)
    try:
        if fast is not None:
            root, written = fast
        else:
            loader = _Loader(text)
            try:
                root = loader.get_single_node()
            finally:
                loader.dispose()
            written = loader.written
    except _TooDeep as exc:
        raise MbsimError(Problem(
            f"values nested more than {MAX_DEPTH} levels deep", "a mechanism file needs 5 "
            "levels at most: check the brackets [ ] and { } near this place", file=file,
            line=exc.mark.line + 1, column=exc.mark.column + 1))
    except yaml.reader.ReaderError as exc:  # a character YAML does not allow
        raise MbsimError(_character_problem(file, text, exc))
    except yaml.MarkedYAMLError as exc:
        raise MbsimError(_yaml_problem(file, exc))
    except yaml.YAMLError as exc:  # any other unmarked error
        raise MbsimError(Problem(f"not valid YAML: {exc}", file=file))
    if root is None or (isinstance(root, yaml.ScalarNode) and root.tag == _TAG + "null"
                        and not root.value):
        raise MbsimError(Problem("file is empty", "a mechanism needs at least 'mbsim: 1', "
                                 "'name', 'bodies' and 'joints'; `mbsim new` writes a starter",
                                 file=file, line=1, column=1))
    builder = _Builder(source, node_limit(written))
    source.data = builder.build(root, ())
    if builder.problems:
        raise MbsimError(builder.problems)
    if not isinstance(source.data, dict):
        raise MbsimError(source.problem((), f"the top level is a {_kind(root)}, not a "
                                        "mapping", "write keys such as 'mbsim: 1', "
                                        "'name: ...', 'bodies:' at the top level"))
    return source


def node_limit(written: int) -> int:
    """The most nodes a file of ``written`` nodes may build with its aliases expanded."""
    return NODES_PER_WRITTEN * written + NODES_EXTRA


class _TooDeep(Exception):
    def __init__(self, mark):
        super().__init__("too deep")
        self.mark = mark


class _Loader(yaml.SafeLoader):
    """SafeLoader's composer, refusing deep nesting and counting the nodes written."""

    def __init__(self, stream):
        super().__init__(stream)
        self.depth = 0
        self.written = 0  # nodes in the file (an alias is not a new node)

    def compose_node(self, parent, index):
        if not self.check_event(yaml.AliasEvent):
            self.written += 1
            if self.depth >= MAX_DEPTH:
                raise _TooDeep(self.peek_event().start_mark)
        self.depth += 1
        try:
            return super().compose_node(parent, index)
        finally:
            self.depth -= 1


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

    def __init__(self, source: Source, limit: int):
        self.source = source
        self.problems: list[Problem] = []
        self.count = 0
        self.limit = limit
        self.constructor = yaml.SafeLoader("")  # only its scalar constructors are used

    def fail(self, node: yaml.Node, path: KeyPath, message: str, hint: str = "") -> None:
        line, col = _mark(node)
        self.problems.append(Problem(message, hint, file=self.source.file, line=line,
                                     column=col, path=dotted(path)))

    def build(self, node: yaml.Node, path: KeyPath) -> Any:
        self.count += 1
        if self.count > self.limit or len(path) > MAX_DEPTH:
            line, col = _mark(node)
            what = (f"more than {self.limit:,} values (the limit is {NODES_PER_WRITTEN} x the "
                    f"values written in the file + {NODES_EXTRA:,})"
                    if self.count > self.limit else f"more than {MAX_DEPTH} levels deep")
            raise MbsimError(Problem(
                f"aliases (*name) expand into too much data: {what}",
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
            value = self.constructor.construct_object(node, deep=True)
            if isinstance(value, int) and not isinstance(value, bool):
                try:
                    float(value)
                except OverflowError:
                    digits = len(str(abs(value)))
                    self.fail(node, path, f"the number ({digits} digits) is too large: "
                              "numbers must fit a float64 (at most about 1.8e308)",
                              "give a smaller number")
                    return None
            return value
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
