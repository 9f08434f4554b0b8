"""Write ``schemas/mechanism.schema.json`` from ``schema_base.json`` and the element types'
fragments (:mod:`mbsim.elements.registry`).

``python -m mbsim.model.schemagen`` writes it (``--check``: exit 1 if not current; a test
checks it, as ``docs/format.md`` is kept by :mod:`mbsim.model.docs`).

In the base, ``{"x-element": NAME}`` is replaced by type NAME's fragment, and
``{"x-element-collection": KEY}`` by the collection of every type whose ``collection`` is
KEY — entries by name, each one of those types by its ``type:`` — or dropped when no type
has that collection.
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
    refs = [{"$ref": f"#/$defs/{t.name}"} for t in types]
    return OrderedDict([("type", "object"), ("default", {}),
                        ("propertyNames", {"$ref": "#/$defs/new_name"}),
                        ("additionalProperties", refs[0] if len(refs) == 1 else
                         {"oneOf": refs}),
                        ("description", COLLECTIONS[key])])


def generate() -> dict:
    base = json.load(open(BASE, encoding="utf-8"), object_pairs_hook=OrderedDict)
    by_name = {t.name: t for t in TYPES}
    extra: dict = OrderedDict()

    def walk(node):
        if isinstance(node, dict):
            if "x-element" in node:
                return copy.deepcopy(by_name[node["x-element"]].schema)
            out = OrderedDict()
            for k, v in node.items():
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
