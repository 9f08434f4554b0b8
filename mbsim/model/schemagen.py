"""Write ``schemas/mechanism.schema.json`` from ``schema_base.json`` and the element types'
fragments (:mod:`mbsim.elements.registry`).

``python -m mbsim.model.schemagen`` writes it (``--check``: exit 1 if not current; a test
checks it, as ``docs/format.md`` is kept by :mod:`mbsim.model.docs`).

In the base, ``{"x-element": NAME}`` is replaced by type NAME's fragment (or, for
``MODULE.ATTR``, by the dict ``ATTR`` of :mod:`mbsim.elements.MODULE`: the fragments of a
module that declares more than one, or of one not registered yet), and
``{"x-element-collection": KEY}`` by the collection of every type whose ``collection`` is
KEY — entries by name, each one of those types by its ``type:`` — or dropped when no type
has that collection.

``{"x-element-by-type": {"key": KEY, "default": T0, "types": {T: DEF, ...}, ...}}`` is an
entry chosen by its ``KEY`` (e.g. a format-2 body by its ``type``): an object whose KEY is
one of the T (T0 when not given; required without a default), validated by ``if``/``then``
against ``#/$defs/DEF`` of its T, so that errors are the chosen fragment's own (jsonschema's
``oneOf`` reports every alternative). It keeps ``x-by-type`` (``key``, ``default``,
``refs``: T → ``$ref``), which :func:`mbsim.model.schema.walk` follows.
"""
from __future__ import annotations

import copy
import json
import os
import sys
from collections import OrderedDict

from mbsim.elements.registry import TYPES

HERE = os.path.dirname(os.path.abspath(__file__))
BASE = os.path.join(HERE, "schema_base.json")
TARGET = os.path.join(os.path.dirname(os.path.dirname(HERE)), "schemas",
                      "mechanism.schema.json")

COLLECTIONS = {
    "forces": "Forces between bodies or between a body and a fixed point, by name "
              "(default none). Each entry names its `type`.",
}


def _collection(key: str, defs: dict):
    types = [t for t in TYPES if t.collection == key]
    if not types:
        return None
    for t in types:
        defs[t.name] = copy.deepcopy(t.schema)
    if len(types) == 1:
        entry = {"$ref": f"#/$defs/{types[0].name}"}
    else:  # chosen by its `type` (as a format-2 body): errors are the chosen type's own
        names = ", ".join(f"'{t.type_name}'" for t in types)
        entry = _by_type({"key": "type", "types": {t.type_name: t.name for t in types},
                          "description": f"The {key[:-1]} type: {names}.",
                          "x-error": f"the {key} types are {names}"})
    return OrderedDict([("type", "object"), ("default", {}),
                        ("propertyNames", {"$ref": "#/$defs/new_name"}),
                        ("additionalProperties", entry),
                        ("description", COLLECTIONS[key])])


def _fragment(name: str, by_name: dict) -> dict:
    if "." in name:
        from importlib import import_module

        module, attr = name.split(".")
        return copy.deepcopy(getattr(import_module(f"mbsim.elements.{module}"), attr))
    return copy.deepcopy(by_name[name].schema)


def _by_type(spec: dict) -> dict:
    key, default, types = spec["key"], spec.get("default"), spec["types"]
    refs = OrderedDict((t, f"#/$defs/{d}") for t, d in types.items())
    prop = OrderedDict([("type", "string"), ("enum", list(types))])
    if default is not None:
        prop["default"] = default
    prop["description"] = spec["description"]
    if "x-error" in spec:
        prop["x-error"] = spec["x-error"]
    out = OrderedDict([("type", "object")])
    if default is None:
        out["required"] = [key]
    out["properties"] = OrderedDict([(key, prop)])
    out["allOf"] = [OrderedDict([("if", OrderedDict(
        [("properties", {key: {"const": t}})] + ([] if t == default else
                                                 [("required", [key])]))),
        ("then", {"$ref": ref})]) for t, ref in refs.items()]
    out["x-by-type"] = OrderedDict([("key", key), ("default", default), ("refs", refs)])
    return out


def generate() -> dict:
    base = json.load(open(BASE, encoding="utf-8"), object_pairs_hook=OrderedDict)
    by_name = {t.name: t for t in TYPES}
    extra: dict = OrderedDict()

    def walk(node):
        if isinstance(node, dict):
            if "x-element" in node:
                return _fragment(node["x-element"], by_name)
            out = OrderedDict()
            if "x-element-by-type" in node:
                out.update(_by_type(node["x-element-by-type"]))
            for k, v in node.items():
                if k == "x-element-by-type":
                    continue
                if isinstance(v, dict) and "x-element-collection" in v:
                    c = _collection(v["x-element-collection"], extra)
                    if c is not None:
                        out[k] = c
                    continue
                out[k] = walk(v)
            return out
        if isinstance(node, list):
            return [walk(v) for v in node]
        return node

    schema = walk(base)
    schema["$defs"].update(extra)
    return schema


def source() -> str:
    return json.dumps(generate(), indent=2, ensure_ascii=False) + "\n"


def main(argv=None) -> int:
    from mbsim.generated import write_or_check

    return write_or_check(TARGET, source(), sys.argv[1:] if argv is None else argv,
                          "python -m mbsim.model.schemagen")


if __name__ == "__main__":
    raise SystemExit(main())
