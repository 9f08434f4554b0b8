"""Structural validation against the schema, with messages a user can act on.

Every error :class:`jsonschema.Draft202012Validator` finds is turned into one or more
:class:`~mbsim.errors.Problem` rows at the key path and line/column it concerns. jsonschema's
own messages (which quote whole instances) are never shown as they are.
"""
from __future__ import annotations

import difflib
from typing import Any, Iterable

import jsonschema

from mbsim.errors import Problem
from mbsim.model import schema as sch
from mbsim.model.yamlsource import Source

_JSON_WORDS = {
    "object": "a mapping", "array": "a list", "string": "a string", "number": "a number",
    "integer": "a whole number", "boolean": "true or false", "null": "nothing",
}


def schema_problems(source: Source, schema: dict | None = None) -> list[Problem]:
    """Every way ``source.data`` fails the schema (the mechanism schema, or ``schema``: one
    without ``$ref``, such as the sweep file's), as problems sorted by place in the file."""
    validator = jsonschema.Draft202012Validator(sch.load_schema() if schema is None else schema)
    rows: dict[str, Problem] = {}
    for error in validator.iter_errors(source.data):
        for problem in _translate(error, source):
            rows.setdefault(problem.format(), problem)
    return sorted(rows.values(), key=lambda p: (p.line or 0, p.column or 0, p.path))


def suggest(word: str, choices: Iterable[str]) -> str:
    """``"did you mean 'mass'?"`` for the closest of ``choices``, else ``""``."""
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return f"did you mean '{close[0]}'?" if close else ""


def yaml_word(value: Any) -> str:
    """What a YAML user would call ``value``'s type."""
    if isinstance(value, bool):
        return "true/false"
    if value is None:
        return "nothing (null)"
    return {dict: "a mapping", list: "a list", str: f"the string {_show(value)}"}.get(
        type(value), f"the number {value!r}" if isinstance(value, (int, float)) else "?")


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:36] + "...'"


def _translate(error: jsonschema.ValidationError, source: Source) -> list[Problem]:
    path = tuple(error.absolute_path)
    node = sch.resolve(error.schema) if isinstance(error.schema, dict) else {}
    how = error.validator
    value = error.instance
    todo = node.get("x-error", "")
    if "propertyNames" in error.absolute_schema_path:  # a bad name: point at the key
        if how == "maxLength":
            message = f"the name is {len(value)} characters long, more than {error.validator_value}"
            todo = f"give a name of at most {error.validator_value} characters"
        else:
            message = ("'ground' is reserved" if how == "not"
                       else f"{_show(value)} is not a valid name")
        return [source.problem(path + (value,), message, todo, key=True)]
    if how == "additionalProperties":
        allowed = list(node.get("properties", {}))
        return [
            source.problem(path + (key,), f"unknown key '{key}'",
                           suggest(key, allowed) or f"allowed keys: {', '.join(allowed)}",
                           key=True)
            for key in value if key not in allowed
        ]
    if how == "required":
        props = node.get("properties", {})
        unknown = [k for k in value if k not in props] if isinstance(value, dict) else []
        # a misspelt key is reported as unknown, with 'did you mean', where the node
        # forbids other keys: not twice. Where it does not (an entry chosen by its `type`,
        # whose fragments forbid them only once a type is chosen), say it here.
        closed = node.get("additionalProperties") is False
        out = []
        for key in error.validator_value:
            if key in value:
                continue
            misspelt = [u for u in unknown if suggest(u, [key])]
            if misspelt and closed:
                continue
            hint = (f"'{misspelt[0]}' is not a key here: did you mean '{key}'? "
                    if misspelt else "")
            out.append(source.problem(path + (key,), f"missing required key '{key}'",
                                      f"{hint}add '{key}: {_example(key, props)}': "
                                      f"{_lower(sch.resolve(props.get(key, {})))}", key=True))
        return out
    kind = sch.kind_of(node)
    if how in ("anyOf", "oneOf") and kind:
        return [source.problem(path, sch.describe_bad_quantity(value, kind))]
    return [source.problem(path, *_message(how, error.validator_value, value, node, todo))]


def _message(how: str, expected: Any, value: Any, node: dict, todo: str) -> tuple[str, str]:
    unit = f" {node['x-unit']}" if "x-unit" in node else ""
    if how == "type":
        kinds = [expected] if isinstance(expected, str) else expected
        words = " or ".join(_JSON_WORDS.get(k, k) for k in kinds)
        return f"expected {words}, got {yaml_word(value)}", todo or _lower(node)
    if how in ("enum", "const"):
        allowed = expected if how == "enum" else [expected]
        return (f"{_show(value)} is not allowed here; allowed: "
                f"{', '.join(str(a) for a in allowed)}", todo)
    if how == "pattern":
        return f"{_show(value)} is not valid", todo
    if how == "maxLength":
        return (f"{len(value)} characters, more than {expected}",
                f"give at most {expected} characters")
    if how in ("exclusiveMinimum", "minimum", "exclusiveMaximum", "maximum"):
        sign = {"exclusiveMinimum": ">", "minimum": ">=", "exclusiveMaximum": "<",
                "maximum": "<="}[how]
        return (f"{value!r}{unit} must be {sign} {expected}{unit}",
                todo or f"give a value {sign} {expected}{unit}")
    if how in ("minItems", "maxItems"):
        if node.get("minItems") == node.get("maxItems") == 2 and "prefixItems" not in node:
            return f"expected {expected} values [x, y], got {len(value)}", todo
        if node.get("minItems") == node.get("maxItems"):
            return f"expected {expected} values, got {len(value)}", todo
        least = "at least" if how == "minItems" else "at most"
        return f"expected {least} {expected} values, got {len(value)}", todo
    if how == "maxProperties":
        return f"has {len(value)} entries, at most {expected} allowed here", todo
    if how == "minProperties":
        return "needs at least one entry", todo or _lower(node)
    if how == "dependentRequired":
        pairs = [f"'{k}' needs '{', '.join(v)}'" for k, v in expected.items() if k in value]
        return "; ".join(pairs), todo or "give the position with the velocity"
    if how == "uniqueItems":
        return "lists the same name twice", "list each name once"
    return f"not valid ({how})", todo or _lower(node)


def _example(key: str, props: dict) -> str:
    """What to write after ``key:`` in a hint: the constant when there is one, else '...'."""
    node = sch.resolve(props.get(key, {}))
    if "const" in node:
        return str(node["const"])
    return str(node["enum"][0]) if len(node.get("enum", ())) == 1 else "..."


def _lower(node: dict) -> str:
    text = node.get("description", "").rstrip(".")
    return text[:1].lower() + text[1:]
