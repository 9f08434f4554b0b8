"""Hinge of format 2 (revolute joint): a point of the child body held at a point of the parent
body, or at a fixed point of ground (the paper's Table 1, 'Joint' column).

With P(ξ) = r + a d + b R d, the constraint f = P_child − P_parent (two rows, linear in ξ)
and g = Ṗ_child − Ṗ_parent (linear in ρ): two multiplier pairs. Its tracked coordinate is
the relative angle φ_child − φ_parent (continuous) and its rate. The reaction force on the
child follows from λ (docs/derivation.md §11).

Terms, arrays and tests: see the functions below.
"""
from __future__ import annotations

import numpy as np  # noqa: F401  (the terms' NumPy twin)

from mbsim.elements.base import ElementType, Slots  # noqa: F401

NAME = "revolute"

# Its schema fragment (format 2), placed where schema_base.json says ``x-element: revolute``.
# A point is a body point's name, or [a, b] in the body frame (m).
POINT_REF = {"anyOf": [{"type": "string"},
                       {"type": "array", "x-unit": "m", "items": {"$ref": "#/$defs/length"},
                        "minItems": 2, "maxItems": 2}],
             "description": "A point of the body: its name, or [a, b] in the body frame (m)."}
SCHEMA = {
    "type": "object",
    "additionalProperties": False,
    "required": ["type", "parent", "child", "child_point"],
    "description": "A hinge (revolute joint): the point `child_point` of `child` is held at "
                   "the point `parent_point` of `parent` (a body), or at the fixed point `at` "
                   "(parent 'ground'); the relative rotation is free. Its angle is the "
                   "child's rotation relative to the parent's, phi_child - phi_parent "
                   "(phi of ground = 0; continuous). Parent and child are rigid bodies or "
                   "bars; each body is the child of at most one joint.",
    "properties": {
        "type": {"type": "string", "const": "hinge", "description": "The joint type: "
                 "'hinge'."},
        "parent": {"type": "string", "description": "'ground' or the name of a body."},
        "child": {"type": "string", "description": "The name of the body it holds."},
        "parent_point": dict(POINT_REF, description="The parent body's point (not with "
                             "ground)."),
        "child_point": dict(POINT_REF, description="The child body's point."),
        "at": {"type": "array", "description": "The fixed point [x, y] of a hinge to ground.",
               "x-unit": "m", "items": {"$ref": "#/$defs/length"}, "minItems": 2,
               "maxItems": 2},
    },
    "if": {"properties": {"parent": {"const": "ground"}}},
    "then": {"properties": {"at": {"default": [0, 0]}}},
}
