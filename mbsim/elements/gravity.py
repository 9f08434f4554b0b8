"""Uniform gravity on every body's centre of mass (the paper's Table 1, 'Force' column).

δξ rows of body b: −Δt m_b g (the generalized force Q) in the rows of its position (a
point mass's x, y; a rigid body's centre of mass). Constant, so no Jacobian block.
Its potential, V = −Σ m g·(r − r_low), is zero with every rod hanging along gravity.

Struct of arrays ``(I, F)``, one instance per body: ``I`` (n, 2) the body's ξ slots;
``F`` (n, 5) its mass (kg, column M), g (m/s², columns G, G+1) and its position with every
rod hanging along gravity (m, columns LOW, LOW+1: the zero of the potential).
"""
from __future__ import annotations

import numpy as np

from mbsim.elements.base import ElementType, gather
from mbsim.model.tree import hanging_positions


M, G, LOW = 0, 1, 3  # columns of F


def build(model, layout):
    n = len(model.bodies)
    I = np.zeros((n, 2), dtype=np.int64)
    F = np.zeros((n, 5))
    low = hanging_positions(model)
    for i, b in enumerate(model.bodies):  # a rigid body's centre of mass: its first two ξ
        I[i] = layout.coordinates(b.name)[0][:2]
        F[i, M] = b.mass
        F[i, G:G + 2] = model.gravity
        F[i, LOW:LOW + 2] = low[i]
    return I, F


def residual(e, s, z, zn, t, dt, R):
    I, F = s
    for k in range(2):
        R[I[e, k]] -= dt * F[e, M] * F[e, G + k]


def pattern(s):
    return iter(())


def potential(s, x):
    """V = −Σ m g·(r − r_low), per sample; ``x`` (…, n_ξ) positions by ξ slot."""
    I, F = s
    # contiguous parameters: NumPy's fast paths (and matmul's order, see gather) need them
    m, low, g = (np.ascontiguousarray(F[:, c]) for c in (M, slice(LOW, LOW + 2),
                                                          slice(G, G + 2)))
    return -np.sum((gather(x, I) - low) * g, axis=-1) @ m


def rows(graph, s, e):
    name = graph.model.bodies[e].name
    for k, c in enumerate(("x", "y")):
        mg = s[1][e, M] * s[1][e, G + k]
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
                   jacobian=None, pattern=pattern, rows=rows, potential=potential,
                   doc="uniform gravity on every body")
