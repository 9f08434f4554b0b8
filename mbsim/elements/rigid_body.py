"""Planar rigid body in natural coordinates (format 2; the paper's Table 1, 'Body' column).

Owns eight slots: ξ = (x, y, d_x, d_y), the centre of mass r and a unit director d (the
body's local x axis), and their momenta ρ = (p, q, π_x, π_y) = (m ṙ, J ḋ); one constraint
of its own, the director's length (f = d·d − 1, g = d·π/J: its time derivative over 2); and
one tracked coordinate, its angle φ = atan2(d_y, d_x) (continuous). A body point with
body-frame coordinates (a, b) sits at r + a d + b R d (R the rotation by +90°): linear in ξ,
so a hinge at it is a linear constraint. The kinetic energy ½ m |ṙ|² + ½ J |ḋ|² has the
constant mass matrix diag(m, m, J, J) (|ḋ| = |ω| while |d| = 1): every term of the scheme's
energy proof (docs/derivation.md §4) holds, so energy is conserved exactly (§11).

Terms, arrays and tests: see the functions below.
"""
from __future__ import annotations

import numpy as np  # noqa: F401  (the terms' NumPy twin)

from mbsim.elements.base import ElementType, Slots  # noqa: F401

NAME = "rigid_body"

# Its schema fragments (format 2), placed where schema_base.json says
# ``x-element: rigid_body`` (a body of type rigid or bar).
POINT = {"type": "array", "description": "A point [a, b] in the body frame (m): a along the "
         "body's x axis, b across it, from the centre of mass.", "x-unit": "m",
         "items": {"$ref": "#/$defs/length"}, "minItems": 2, "maxItems": 2}
SCHEMA_RIGID = {
    "type": "object",
    "additionalProperties": False,
    "required": ["type", "mass", "inertia"],
    "description": "A planar rigid body: mass, moment of inertia about its centre of mass and "
                   "named points in its own frame (origin at the centre of mass). Its angle phi "
                   "is its local x axis from the scene's x axis, counter-clockwise; its "
                   "point (a, b) sits at r + R(phi) (a, b), r its centre of mass.",
    "properties": {
        "type": {"type": "string", "const": "rigid", "description": "The body type: 'rigid'."},
        "mass": {"$ref": "#/$defs/mass", "exclusiveMinimum": 0,
                 "description": "The mass (> 0, finite)."},
        "inertia": {"$ref": "#/$defs/inertia", "exclusiveMinimum": 0,
                    "description": "The moment of inertia about the centre of mass (> 0)."},
        "points": {"type": "object", "default": {},
                   "propertyNames": {"$ref": "#/$defs/new_name"},
                   "additionalProperties": POINT,
                   "description": "Named points in the body frame, for joints and forces."},
    },
}
SCHEMA_BAR = {
    "type": "object",
    "additionalProperties": False,
    "required": ["type", "mass", "length"],
    "description": "A uniform slender bar: its mass and length give the inertia m L^2/12; its "
                   "ends are the points 'a' (-L/2, 0) and 'b' (+L/2, 0) of its frame, which "
                   "has x along the bar from a to b (a bar hanging straight down from its "
                   "end 'a' has phi = -90 deg).",
    "properties": {
        "type": {"type": "string", "const": "bar", "description": "The body type: 'bar'."},
        "mass": {"$ref": "#/$defs/mass", "exclusiveMinimum": 0,
                 "description": "The mass (> 0, finite)."},
        "length": {"$ref": "#/$defs/length", "exclusiveMinimum": 0,
                   "description": "The length (> 0, finite)."},
        "points": {"type": "object", "default": {},
                   "propertyNames": {"$ref": "#/$defs/new_name"},
                   "additionalProperties": POINT,
                   "description": "More named points in the body frame ('a' and 'b' are "
                                  "the ends)."},
    },
}
