"""The mechanism schema: loading it, its unit tables, defaults and SI conversion.

``schemas/mechanism.schema.json`` is the single source of truth of format 1. It ships inside
the package as the resource package ``mbsim.schemas``. Besides standard JSON Schema 2020-12
it carries a few annotations that this module reads:

``x-unit``
    The SI unit of a quantity (``"rad"``).
``x-units``
    The unit table of a quantity kind: unit → factor to SI (``{"deg": 0.0174...}``).
``x-example``
    A string form a user could write (``"30 deg"``), used in error messages.
``x-error``
    What to do when the value fails this schema (used in error messages).
``x-default``
    A default that is not a JSON value (``"all joints"``); resolved by the loader.
``x-relative-tolerance``
    How closely body-form initial conditions must satisfy the rods.

JSON Schema's ``default`` does nothing by itself: :func:`apply_defaults` fills them in, in one
explicit step after validation. :func:`to_si` then turns every quantity into a float in SI.
"""
from __future__ import annotations

import copy
import functools
import json
import math
import re
from importlib import resources
from pathlib import Path
from typing import Any, Callable, Iterator

SCHEMA_RESOURCE = ("mbsim.schemas", "mechanism.schema.json")

# A number followed by a word: the shape of every unit string (unit checked separately).
_QUANTITY_RE = re.compile(
    r"^\s*(?P<number>[-+]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][-+]?[0-9]+)?)"
    r"\s*(?P<unit>\S.*?)?\s*$"
)


@functools.lru_cache(maxsize=4)
def schema_text(name: str = SCHEMA_RESOURCE[1]) -> str:
    """The schema file's text, as shipped in the package (resource ``mbsim.schemas``).

    In a source checkout whose install does not map ``mbsim.schemas`` (an editable install
    made before the mapping worked), the file is read from ``schemas/`` next to the package.
    """
    package = SCHEMA_RESOURCE[0]
    try:
        return resources.files(package).joinpath(name).read_text(encoding="utf-8")
    except ModuleNotFoundError:
        checkout = Path(__file__).resolve().parents[2] / "schemas" / name
        if not checkout.is_file():
            raise RuntimeError(f"mbsim is installed without its schema ({package}/{name}); "
                               "reinstall mbsim") from None
        return checkout.read_text(encoding="utf-8")


@functools.lru_cache(maxsize=1)
def _schema() -> dict:
    return json.loads(schema_text())


def load_schema() -> dict:
    """A fresh copy of the mechanism schema as a dict."""
    return copy.deepcopy(_schema())


def resolve(node: dict, root: dict | None = None) -> dict:
    """Follow a local ``$ref`` (``#/$defs/...``), merging the referring node's own keys.

    Keys written next to ``$ref`` (``description``, ``exclusiveMinimum``, ``default``) win
    over the referenced definition's.
    """
    root = _schema() if root is None else root
    while "$ref" in node:
        target: Any = root
        for part in node["$ref"].removeprefix("#/").split("/"):
            target = target[part]
        merged = dict(target)
        merged.update({k: v for k, v in node.items() if k != "$ref"})
        node = merged
    return node


# -- units --------------------------------------------------------------------------------
def quantity_kinds() -> dict[str, dict]:
    """Every quantity definition in ``$defs`` (those with an ``x-units`` table), by kind."""
    return {k: v for k, v in _schema()["$defs"].items() if "x-units" in v}


def unit_table(kind: str) -> dict[str, float]:
    """The unit → SI factor table of a quantity ``kind`` (``"angle"``, ``"length"``...)."""
    return dict(quantity_kinds()[kind]["x-units"])


def kind_of_unit(unit: str) -> list[str]:
    """The quantity kinds that accept ``unit``."""
    return [k for k, q in quantity_kinds().items() if unit in q["x-units"]]


def parse_quantity(value: Any, kind: str) -> float:
    """Turn a number (already SI) or a unit string such as ``"30 deg"`` into SI.

    Raises
    ------
    ValueError
        With a message saying what is wrong and which units ``kind`` takes.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise ValueError(describe_bad_quantity(value, kind))
    if not isinstance(value, str):
        return float(value)
    match = _QUANTITY_RE.match(value)
    table = unit_table(kind)
    if not match or match["unit"] not in table:
        raise ValueError(describe_bad_quantity(value, kind))
    return float(match["number"]) * table[match["unit"]]


def describe_bad_quantity(value: Any, kind: str) -> str:
    """A human message for a value that is not a valid quantity of ``kind``."""
    import difflib

    q = quantity_kinds()[kind]
    units = ", ".join(q["x-units"])
    expected = (
        f"expected a number ({q['x-unit']}) or a string with a unit such as "
        f"'{q['x-example']}' (units: {units})"
    )
    if not isinstance(value, str):
        return f"{q['title']} {_short(value)} is not valid: {expected}"
    match = _QUANTITY_RE.match(value)
    if not match:
        article = "an" if q["title"][0] in "aeiou" else "a"
        return f"'{value}' is not {article} {q['title']}: {expected}"
    unit = match["unit"]
    if unit is None:
        return f"'{value}' is a string, not a number: {expected}"
    other = kind_of_unit(unit)
    if other:
        return (
            f"'{unit}' is a unit of {quantity_kinds()[other[0]]['title']}, not of "
            f"{q['title']}: {expected}"
        )
    close = difflib.get_close_matches(unit, list(q["x-units"]), n=1, cutoff=0.5)
    guess = f" (did you mean '{close[0]}'?)" if close else ""
    return f"unknown unit '{unit}' in '{value}'{guess}: {expected}"


def _short(value: Any) -> str:
    text = repr(value) if not isinstance(value, (list, dict)) else type(value).__name__
    return text if len(text) <= 40 else text[:37] + "..."


# -- walking the schema and the data together -----------------------------------------------
KeyPath = tuple  # of str (mapping keys) and int (list indices)


def walk(
    data: Any, node: dict | None = None, path: KeyPath = ()
) -> Iterator[tuple[KeyPath, dict, Any]]:
    """Yield ``(path, schema node, value)`` for every value of valid ``data``, parents first.

    ``node`` defaults to the root schema. ``$ref`` is followed; ``if/then/else`` branches are
    merged by evaluating ``if`` on the value.
    """
    node = resolve(_schema() if node is None else node)
    node = _with_branch(node, data)
    yield path, node, data
    if isinstance(data, dict):
        props = node.get("properties", {})
        extra = node.get("additionalProperties")
        for key, value in data.items():
            sub = props.get(key, extra if isinstance(extra, dict) else None)
            if sub is not None:
                yield from walk(value, sub, path + (key,))
    elif isinstance(data, list) and isinstance(node.get("items"), dict):
        for i, value in enumerate(data):
            yield from walk(value, node["items"], path + (i,))


_JSON_TYPES = {"array": list, "string": str, "object": dict}


def _with_branch(node: dict, data: Any) -> dict:
    """``node`` with the ``then`` or ``else`` branch its ``if`` selects for ``data`` merged;
    an entry chosen by a key (``x-by-type``, :mod:`mbsim.model.schemagen`) is first replaced
    by the fragment its key names."""
    by_type = node.get("x-by-type")
    if by_type is not None and isinstance(data, dict):
        ref = by_type["refs"].get(data.get(by_type["key"], by_type["default"]))
        if ref is not None:
            node = resolve({"$ref": ref})
    if "anyOf" in node and "x-units" not in node:  # e.g. a point: a name or [a, b]
        for alt in node["anyOf"]:
            if _JSON_TYPES.get(alt.get("type")) and isinstance(data, _JSON_TYPES[alt["type"]]):
                node = {**{k: v for k, v in node.items() if k != "anyOf"}, **alt}
                break
    if "if" not in node:
        return node
    import jsonschema

    branch = node.get("then" if jsonschema.Draft202012Validator(node["if"]).is_valid(data)
                      else "else", {})
    merged = dict(node)
    props = dict(node.get("properties", {}))
    for key, sub in branch.get("properties", {}).items():
        props[key] = {**resolve(props.get(key, {})), **sub}
    merged["properties"] = props
    return merged


def apply_defaults(data: Any, node: dict | None = None) -> Any:
    """A copy of schema-valid ``data`` with every declared ``default`` filled in.

    For each mapping, a key the schema's ``properties`` give a ``default`` (also through the
    ``then``/``else`` branch its ``if`` selects) and that the data lacks is added, then its
    value is defaulted in turn. This is the only place format-1 defaults enter a model.
    """
    node = _with_branch(resolve(_schema() if node is None else node), data)
    if isinstance(data, dict):
        out = {}
        props = node.get("properties", {})
        extra = node.get("additionalProperties")
        for key, sub in props.items():
            sub = resolve(sub)
            if key not in data and "default" in sub:
                out[key] = apply_defaults(copy.deepcopy(sub["default"]), sub)
        for key, value in data.items():
            sub = props.get(key, extra if isinstance(extra, dict) else None)
            out[key] = apply_defaults(value, sub) if sub is not None else value
        # keep the file's key order, defaults after
        return {**{k: out[k] for k in data}, **{k: v for k, v in out.items() if k not in data}}
    if isinstance(data, list) and isinstance(node.get("items"), dict):
        return [apply_defaults(v, node["items"]) for v in data]
    return data


def to_si(
    data: Any, on_problem: Callable[[KeyPath, str, str], None], node: dict | None = None
) -> Any:
    """A copy of schema-valid, defaulted ``data`` with every quantity as a float in SI.

    Unit strings are converted with the schema's ``x-units`` tables. Non-finite numbers
    (YAML ``.nan``, ``.inf``) and unit strings outside the property's range
    (``minimum``/``exclusiveMinimum``, which JSON Schema checks only for plain numbers) are
    reported through ``on_problem(path, message, hint)``.
    """
    out = copy.deepcopy(data)
    for path, sub, value in walk(data, node):
        kind = kind_of(sub)
        if kind is None:
            if isinstance(value, float) and not math.isfinite(value):
                on_problem(path, f"{value} is not a finite number", "give a finite value")
            continue
        si = parse_quantity(value, kind)
        unit = sub["x-unit"]
        if not math.isfinite(si):
            on_problem(path, f"{value} is not a finite {sub['title']}", "give a finite value")
        elif isinstance(value, str):
            bad = _out_of_range(si, sub)
            if bad:
                shown = value if value.split()[-1] == unit else f"{value} = {si:g} {unit}"
                on_problem(path, f"{shown} must be {bad} {unit}", f"give a value {bad} {unit}")
        _set(out, path, si)
    return out


def kind_of(node: dict) -> str | None:
    """The quantity kind a (resolved) schema node describes, or ``None``."""
    for kind, q in quantity_kinds().items():
        if node.get("x-units") == q["x-units"]:
            return kind
    return None


def _out_of_range(value: float, node: dict) -> str:
    if "exclusiveMinimum" in node and not value > node["exclusiveMinimum"]:
        return f"> {node['exclusiveMinimum']}"
    if "minimum" in node and not value >= node["minimum"]:
        return f">= {node['minimum']}"
    return ""


def _set(data: Any, path: KeyPath, value: Any) -> None:
    if not path:
        raise ValueError("cannot replace the whole document")
    for part in path[:-1]:
        data = data[part]
    data[path[-1]] = value
