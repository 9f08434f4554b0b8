"""Planar point mass (the paper's Table 1, 'Body' column).

Owns four slots: displacements ξ = (x, y) and momenta ρ = (p, q) at t_{n+1}.
δξ rows: ρ_{n+1} − ρ_n;  δρ rows: ξ_{n+1} − ξ_n − Δt ρ̄ / m.

Struct of arrays ``(I, F)``: ``I`` (n, 4) int64 the slots of ξ (columns X, X+1) and ρ
(P, P+1); ``F`` (n, 1) float64 the mass (kg, column M).
"""
from __future__ import annotations

import numpy as np

from mbsim.elements.base import ElementType, Slots, gather
from mbsim.model.types import Body


X, P = 0, 2  # columns of I
M = 0  # column of F


def instances(model):
    """The model's point masses (every body of format 1), in model order."""
    return [b for b in model.bodies if isinstance(b, Body)]


def build(model, layout):
    bodies = instances(model)
    n = len(bodies)
    I = np.zeros((n, 4), dtype=np.int64)
    F = np.zeros((n, 1))
    for i, b in enumerate(bodies):
        I[i, X:X + 2], I[i, P:P + 2] = layout.coordinates(b.name)
        F[i, M] = b.mass
    return I, F


def residual(e, s, z, zn, t, dt, R):
    I, F = s
    m = F[e, M]
    for k in range(2):
        ix = I[e, X + k]
        ip = I[e, P + k]
        R[ix] += z[ip] - zn[ip]
        R[ip] += z[ix] - zn[ix] - dt * 0.5 * (z[ip] + zn[ip]) / m


def jacobian(e, s, z, zn, t, dt, J):
    I, F = s
    m = F[e, M]
    for k in range(2):
        ix = I[e, X + k]
        ip = I[e, P + k]
        J[ix, ip] += 1.0
        J[ip, ix] += 1.0
        J[ip, ip] -= 0.5 * dt / m


def pattern(s):
    """δξ on ρ; δρ on ξ and ρ (component by component)."""
    I = s[0]
    for e in range(I.shape[0]):
        for k in range(2):
            ix, ip = int(I[e, X + k]), int(I[e, P + k])
            yield ix, ip
            yield ip, ix
            yield ip, ip


def slots(model):
    return Slots(tuple(b.name for b in instances(model)), ("x", "y"), ("p", "q"))


def initial(model, layout, s, z0):
    """ξ from the initial positions, ρ = m v from the initial velocities."""
    I, F = s
    nb = len(model.bodies)
    pos0 = np.asarray(model.initial.position, dtype=np.float64).reshape(nb, 2)
    vel0 = np.asarray(model.initial.velocity, dtype=np.float64).reshape(nb, 2)
    idx = [layout.body(b.name) for b in instances(model)]
    z0[I[:, X:X + 2]] = pos0[idx]
    z0[I[:, P:P + 2]] = vel0[idx] * F[:, M:M + 1]


def scales(s, scene, zscale, rscale):
    """ξ: the length from ground; ρ: m times the scene's speed (so the δξ rows, a momentum
    balance, scale as ρ; the δρ rows, kinematics, as ξ)."""
    I, F = s
    for e in range(I.shape[0]):
        m = F[e, M]
        for k in range(2):
            ix, ip = I[e, X + k], I[e, P + k]
            zscale[ix] = scene.length[ix]
            zscale[ip] = m * scene.speed
            rscale[ix] = m * scene.speed
            rscale[ip] = scene.length[ix]


def state(s, z):
    """Position ξ and velocity ρ/m (…, n, 2) from unknowns z (…, nz)."""
    I, F = s
    return gather(z, I[:, X:X + 2]), gather(z, I[:, P:P + 2]) / F[:, M][:, None]


def kinetic(s, x, v):
    """½ m |v|², summed over the point masses, per sample."""
    I, F = s
    return 0.5 * np.sum(gather(v, I[:, X:X + 2]) ** 2, axis=-1) @ np.ascontiguousarray(F[:, M])


def _num(v: float) -> str:
    return f"{v:.6g}"


def _name(graph, e):
    return graph.layout.instances["point_mass"][e]


def rows(graph, s, e):
    name = _name(graph, e)
    m = _num(s[1][e, M])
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


OUTPUTS = (
    ("position", "m", "position of {name} in the scene frame (x right, y up)",
     ("time", "component"), "position"),
    ("velocity", "m/s", "velocity of {name} in the scene frame", ("time", "component"),
     "velocity"),
)

TYPE = ElementType(outputs=OUTPUTS, schema=SCHEMA, name="point_mass", kind="body", build=build, residual=residual,
                   jacobian=jacobian, pattern=pattern, rows=rows, slots=slots,
                   initial=initial, scales=scales, state=state, kinetic=kinetic,
                   noun="point masses", label=_name,
                   doc="planar point mass: x, y, p, q")
