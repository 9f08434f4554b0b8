"""Uniform gravity on every body (the paper's Table 1, 'Force' column).

δξ rows of body b: −Δt m_b g (the generalized force Q). Constant, so no Jacobian block.
Its potential, V = −Σ m g·(r − r_low), is zero with every rod hanging along gravity.

Struct of arrays: ``(mass (n,), g (n, 2), xs (n, 2))``, one instance per body.
"""
from __future__ import annotations

import numpy as np

from mbsim.elements.base import ElementType


def build(model, layout):
    n = len(model.bodies)
    mass = np.array([b.mass for b in model.bodies], dtype=np.float64)
    g = np.tile(np.array(model.gravity, dtype=np.float64), (n, 1)).reshape(n, 2)
    xs = np.array([layout.xi(i) for i in range(n)], dtype=np.int64).reshape(n, 2)
    return mass, g, xs


def residual(e, s, z, zn, dt, R):
    m, g, xs = s
    for k in range(2):
        R[xs[e, k]] -= dt * m[e] * g[e, k]


def pattern(s):
    return iter(())


def rows(graph, e):
    name = graph.model.bodies[e].name
    for k, c in enumerate(("x", "y")):
        mg = graph.mass[e] * graph.gravity[k]
        if mg != 0.0:
            yield f"δ{c}[{name}]", f"{'−' if mg > 0 else '+'} Δt·{abs(mg):.6g}"

# Its schema fragment (placed where schema_base.json says ``x-element: gravity``).
SCHEMA = {'type': 'array',
          'description': 'The gravitational acceleration [gx, gy] in the scene frame (x right, y '
                         'up), e.g. [0, -9.807]. The default [0, 0] is no gravity: a pendulum file '
                         'almost always wants [0, -9.807].',
          'x-unit': 'm/s^2',
          'items': {'$ref': '#/$defs/acceleration'},
          'minItems': 2,
          'maxItems': 2,
          'default': [0, 0]}


TYPE = ElementType(schema=SCHEMA, name="gravity", kind="force", build=build, residual=residual,
                   jacobian=None, pattern=pattern, rows=rows,
                   doc="uniform gravity on every body")
