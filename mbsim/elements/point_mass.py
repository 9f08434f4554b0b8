"""Planar point mass (the paper's Table 1, 'Body' column).

Owns four slots: displacements ξ = (x, y) and momenta ρ = (p, q) at t_{n+1}.
δξ rows: ρ_{n+1} − ρ_n;  δρ rows: ξ_{n+1} − ξ_n − Δt ρ̄ / m.

Struct of arrays: ``(mass (n,), xs (n, 2), ps (n, 2))`` — mass (kg) and the slots of ξ and ρ.
"""
from __future__ import annotations

import numpy as np

from mbsim.elements.base import ElementType


def build(model, layout):
    mass = np.array([b.mass for b in model.bodies], dtype=np.float64)
    xs = np.array([layout.xi(i) for i in range(len(model.bodies))], dtype=np.int64)
    ps = np.array([layout.rho(i) for i in range(len(model.bodies))], dtype=np.int64)
    return mass, xs.reshape(-1, 2), ps.reshape(-1, 2)


def residual(e, s, z, zn, dt, R):
    m, xs, ps = s
    for k in range(2):
        ix = xs[e, k]
        ip = ps[e, k]
        R[ix] += z[ip] - zn[ip]
        R[ip] += z[ix] - zn[ix] - dt * 0.5 * (z[ip] + zn[ip]) / m[e]


def jacobian(e, s, z, zn, dt, J):
    m, xs, ps = s
    for k in range(2):
        ix = xs[e, k]
        ip = ps[e, k]
        J[ix, ip] += 1.0
        J[ip, ix] += 1.0
        J[ip, ip] -= 0.5 * dt / m[e]


def pattern(s):
    """δξ on ρ; δρ on ξ and ρ (component by component)."""
    _m, xs, ps = s
    for e in range(xs.shape[0]):
        for k in range(2):
            ix, ip = int(xs[e, k]), int(ps[e, k])
            yield ix, ip
            yield ip, ix
            yield ip, ip


def _num(v: float) -> str:
    return f"{v:.6g}"


def rows(graph, e):
    name = graph.model.bodies[e].name
    m = _num(graph.mass[e])
    for c, mom in (("x", "p"), ("y", "q")):
        yield f"δ{c}[{name}]", f"{mom}⁺[{name}] − {mom}[{name}]"
        yield f"δ{mom}[{name}]", f"{c}⁺[{name}] − {c}[{name}] − Δt {mom}̄[{name}]/{m}"

# Its schema fragment (placed where schema_base.json says ``x-element: point_mass``).
SCHEMA = {'type': 'object',
          'additionalProperties': False,
          'required': ['mass'],
          'description': 'A body. Format 1 has one type: a planar point mass.',
          'properties': {'type': {'type': 'string',
                                  'enum': ['point-mass'],
                                  'default': 'point-mass',
                                  'description': "The body type: 'point-mass' (a particle with two "
                                                 'translational coordinates).'},
                         'mass': {'$ref': '#/$defs/mass',
                                  'exclusiveMinimum': 0,
                                  'description': 'The mass (> 0, finite).'}}}


TYPE = ElementType(schema=SCHEMA, name="point_mass", kind="body", build=build, residual=residual,
                   jacobian=jacobian, pattern=pattern, rows=rows,
                   label=lambda graph, e: graph.model.bodies[e].name,
                   doc="planar point mass: x, y, p, q")
