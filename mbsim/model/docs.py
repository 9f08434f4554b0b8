"""Generate the format reference (``docs/format.md``) from the schema.

Run ``python -m mbsim.model.docs > docs/format.md`` after changing the schema; a test checks
the file is up to date.
"""
from __future__ import annotations

import json
from typing import Any

from mbsim.model import schema as sch
from mbsim.model import yamlsource as ys

HEADER = (
    "<!-- DO NOT EDIT — generated from schemas/mechanism.schema.json by "
    "`python -m mbsim.model.docs > docs/format.md` -->"
)

# (heading, key path shown, JSON pointer of the object schema)
TABLES = (
    ("Top level", "", "#"),
    ("`bodies.<name>` (format 1; format 2's type `point-mass`)", "bodies.<name>",
     "#/$defs/body"),
    ("`bodies.<name>` of type `rigid` (format 2)", "bodies.<name>", "#/$defs/rigid_body"),
    ("`bodies.<name>` of type `bar` (format 2)", "bodies.<name>", "#/$defs/bar"),
    ("`joints.<name>` (format 1)", "joints.<name>", "#/$defs/joint"),
    ("`joints.<name>` of type `hinge` (format 2)", "joints.<name>", "#/$defs/revolute"),
    ("`joints.<name>` of type `slider` or `pin-slot` (format 2)", "joints.<name>",
     "#/$defs/prismatic"),
    ("`initial.<joint or body>` (format 1)", "initial.<name>", "#/$defs/initial_entry"),
    ("`initial.<joint or body>` (format 2)", "initial.<name>", "#/$defs/initial_entry_2"),
    ("`simulation`", "simulation", "#/$defs/simulation"),
    ("`output`", "output", "#/$defs/output"),
    ("`sections.<name>`", "sections.<name>", "#/$defs/section"),
)


def render() -> str:
    """The whole reference as Markdown."""
    root = sch.load_schema()
    out = [HEADER, "", f"# {root['title']}", "", root["description"], ""]
    out += [
        "Keys marked *required* must be given; every other key has the default shown,",
        "applied after validation. A typo in a key is an error. Names of bodies, joints and",
        f"sections match `{root['$defs']['name']['pattern']}`; `ground` is reserved.", "",
        "For completion and checks in an editor, begin a file with",
        "`# yaml-language-server: $schema=PATH/TO/schemas/mechanism.schema.json`",
        "(`mbsim schema` prints the schema). The files in `models/` are commented examples.",
        "",
        f"A file is at most {ys.MAX_BYTES // 1024} KiB of UTF-8 text, nested at most "
        f"{ys.MAX_DEPTH} levels deep; aliases",
        f"(`*name`) and merge keys (`<<`) may build at most {ys.NODES_PER_WRITTEN} times the "
        f"values written in the file plus {ys.NODES_EXTRA:,}",
        "(a file without aliases never reaches it; an alias bomb does).",
        "",
    ]
    from mbsim.elements.registry import TYPES

    tables = list(TABLES)
    for t in TYPES:  # entries of element collections (forces), after the joints
        if t.collection is not None:
            at = next(i for i, row in enumerate(tables) if row[1] == "joints.<name>") + 2
            tables.insert(at, (f"`{t.collection}.<name>` of type `{t.type_name}`",
                               f"{t.collection}.<name>", f"#/$defs/{t.name}"))
    for heading, prefix, pointer in tables:
        node = sch.resolve({"$ref": pointer}, root) if pointer != "#" else root
        intro = node["description"] if pointer != "#" else "The keys of a file's top level."
        out += [f"## {heading}", "", intro, ""]
        out += _table(node, prefix)
        out.append("")
    out += ["## Units", "",
            "A quantity is a number in its SI unit or a string `NUMBER UNIT`, e.g. `30 deg`.",
            "", "| quantity | SI unit | units accepted (factor to SI) | example |",
            "| --- | --- | --- | --- |"]
    for kind, q in sch.quantity_kinds().items():
        units = ", ".join(f"`{u}` ({f!r})" for u, f in q["x-units"].items())
        out.append(f"| {q['title']} | {q['x-unit']} | {units} | `{q['x-example']}` |")
    return "\n".join(out) + "\n"


def _table(node: dict, prefix: str) -> list[str]:
    rows = ["| key | type | default | unit | range | description |",
            "| --- | --- | --- | --- | --- | --- |"]
    branch = _branch_defaults(node)
    required = node.get("required", [])
    for key, sub in node.get("properties", {}).items():
        sub = sch.resolve(sub)
        if key in required:
            default = "*required*"
        elif "default" in sub:
            default = _json(sub["default"])
        elif key in branch:
            default = branch[key]
        else:
            default = sub.get("x-default", "—")
        name = f"{prefix}.{key}" if prefix else key
        rows.append(f"| `{name}` | {_type(sub)} | {default} | {_unit(sub)} | {_range(sub)} "
                    f"| {_cell(sub.get('description', ''))} |")
    return rows


def _branch_defaults(node: dict) -> dict[str, str]:
    """Defaults (and required keys) declared in ``then``/``else``, labelled with the ``if``
    condition."""
    if "if" not in node:
        return {}
    cond = node["if"]
    if "required" in cond:
        when = f"when {', '.join(cond['required'])} is given"
        otherwise = f"when {', '.join(cond['required'])} is not given"
    else:
        key, test = next(iter(cond["properties"].items()))
        when, otherwise = f"when {key} is {test['const']}", f"when {key} is not {test['const']}"
    out = {}
    for branch, label in (("then", when), ("else", otherwise)):
        for key in node.get(branch, {}).get("required", []):
            out[key] = f"*required* ({label})"
        for key, sub in node.get(branch, {}).get("properties", {}).items():
            if "default" in sub:
                out[key] = f"{_json(sub['default'])} ({label})"
    return out


def _type(node: dict) -> str:
    if "x-units" in node:
        return f"{node['title']}"
    if isinstance(node.get("type"), list):  # e.g. a time function: its title
        return node.get("title", " or ".join(_JSON_WORDS.get(t, t) for t in node["type"]))
    if node.get("type") == "array":
        items = sch.resolve(node["items"])
        what = items.get("title", items.get("type", ""))
        if node.get("minItems") == node.get("maxItems") == 2:
            return f"[x, y] of {what}"
        return f"list of {what}s"
    if "enum" in node:
        return " \\| ".join(f"`{v}`" for v in node["enum"])
    return {"object": "mapping"}.get(node.get("type", ""), str(node.get("type", "")))


def _unit(node: dict) -> str:
    return node.get("x-unit", "")


def _range(node: dict) -> str:
    parts = []
    for word, sign in (("exclusiveMinimum", ">"), ("minimum", "≥"), ("maximum", "≤")):
        if word in node:
            parts.append(f"{sign} {node[word]:,}" if isinstance(node[word], int)
                         else f"{sign} {node[word]}")
    if "maxLength" in node:
        parts.append(f"at most {node['maxLength']} characters")
    if "pattern" in node and "x-units" not in node:
        parts.append(f"`{node['pattern']}`")
    return ", ".join(parts)


_JSON_WORDS = {"object": "mapping", "array": "list"}


def _json(value: Any) -> str:
    return f"`{json.dumps(value)}`"


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


if __name__ == "__main__":
    print(render(), end="")
