"""Linear drag on a body (format 2, a 'Force'): −c v on its centre of mass and, for a rigid
body, the torque −c_θ ω.

Over a step both act on midpoint velocities: the centre's Δr/Δt and the director's Δd/Δt.
Rows: δr += c Δr, δd += c_θ Δd (linear in z). Work over the step: −c |Δr|²/Δt −
c_θ |Δd|²/Δt ≤ 0, exactly the decrease of the energy (:func:`dissipation`). The director
term is the torque: ḋ = ω R d on |d| = 1, so the generalised force −c_θ ḋ on d has the
moment d × (−c_θ ḋ) = −c_θ ω; with both ends of the step on |d| = 1, Δd ⟂ d̄ exactly, and
|Δd|/Δt = 2 sin(Δφ/2)/Δt = ω + O(Δt²) (``docs/derivation.md`` §17).

Struct of arrays ``(I, F)`` (n drags): ``I`` (n, 4) the ξ slots of r (R0, R0+1) and d (D0,
D0+1; −1 for a point mass); ``F`` (n, 2): c (C, N s/m), c_θ (CA, N m s/rad).
"""
from __future__ import annotations

import numpy as np

from mbsim.elements.base import ElementType, Scale

NAME = "drag"
TYPE_NAME = "drag"

R0, D0 = 0, 2  # columns of I
C, CA = 0, 1  # columns of F


def _entries(model):
    return [f for f in model.forces if f.element == NAME]


def build(model, layout):
    entries = _entries(model)
    n = len(entries)
    I = np.full((n, 4), -1, dtype=np.int64)
    F = np.zeros((n, 2))
    for i, f in enumerate(entries):
        xi = layout.coordinates(f.params["body"])[0]
        I[i, :len(xi)] = xi
        F[i, C], F[i, CA] = f.params["damping"], f.params["angular_damping"]
    return I, F


def residual(e, s, z, zn, t, dt, R):
    """δr += c Δr, δd += c_θ Δd."""
    I, F = s
    for k in range(4):
        i = I[e, k]
        if i >= 0:
            R[i] += (F[e, C] if k < 2 else F[e, CA]) * (z[i] - zn[i])


def jacobian(e, s, z, zn, t, dt, J):
    I, F = s
    for k in range(4):
        i = I[e, k]
        if i >= 0:
            J[i, i] += F[e, C] if k < 2 else F[e, CA]


def dissipation(e, s, z, zn, t, dt):
    """c |Δr|²/Δt + c_θ |Δd|²/Δt ≥ 0 (J)."""
    I, F = s
    w = 0.0
    for k in range(4):
        i = I[e, k]
        if i >= 0:
            d = z[i] - zn[i]
            w += (F[e, C] if k < 2 else F[e, CA]) * d * d
    return w / dt


def pattern(s):
    I = s[0]
    for e in range(I.shape[0]):
        for k in range(4):
            if I[e, k] >= 0:
                yield int(I[e, k]), int(I[e, k])


def rows(graph, s, e):
    f = _entries(graph.model)[e]
    b, p = f.params["body"], f.params
    for c in ("x", "y"):
        yield f"δ{c}[{b}]", f"+ {p['damping']:.6g} ({c}⁺ − {c})[{b}]"
    if s[0][e, D0] >= 0:
        for c in ("dx", "dy"):
            yield f"δ{c}[{b}]", f"+ {p['angular_damping']:.6g} ({c}⁺ − {c})[{b}]"


def check(checker, name, entry):
    """The body exists; a point mass has no angular damping."""
    from mbsim.model.validation import suggest

    path = ("forces", name)
    if checker.data.get("mbsim") != 2:
        checker.add(path + ("type",), "drag acts on a body of format 2", "write the file in "
                    "format 2 ('mbsim: 2'), or use a 'spring-damper' with zero stiffness")
        return
    body = entry["body"]
    if body not in checker.bodies:
        checker.add(path + ("body",), f"unknown body '{body}'",
                    suggest(body, checker.bodies) or f"use a body: {', '.join(checker.bodies)}")
        return
    if checker.is_point_mass(body) and entry["angular_damping"] != 0:
        checker.add(path + ("angular_damping",), f"'{body}' is a point mass: it has no "
                    "rotation to damp", f"remove 'angular_damping', or make '{body}' 'type: "
                    "rigid' or 'type: bar'")
    b = checker.bodies[body]
    entry["_mass"] = b["mass"]
    if not checker.is_point_mass(body):
        entry["_inertia"] = (b["mass"] * b["length"] ** 2 / 12.0 if b["type"] == "bar"
                             else b["inertia"])


def bodies(entry):
    return [entry["body"]]


def timescales(entry, masses):
    """Decay rates c/m of the centre's speed and c_θ/J of the spin (J about the centre: for a
    body on a hinge, an upper bound)."""
    p = entry.params
    out = []
    if p["damping"] > 0:
        out.append(Scale("decay", p["damping"] / masses[p["body"]],
                         f"the drag '{entry.name}' on '{p['body']}'", "damping",
                         (p["body"],)))
    if p["angular_damping"] > 0 and p.get("_inertia"):
        out.append(Scale("decay", p["angular_damping"] / p["_inertia"],
                         f"the angular drag '{entry.name}' on '{p['body']}'",
                         "angular_damping", (p["body"],)))
    return out


SCHEMA = {
    "type": "object",
    "additionalProperties": False,
    "required": ["type", "body", "damping"],
    "description": "Linear drag on a body (format 2): the force -damping v on its centre of "
                   "mass and the torque -angular_damping omega (rigid bodies; exact energy "
                   "budget in the HWP scheme).",
    "properties": {
        "type": {"type": "string", "const": TYPE_NAME,
                 "description": f"The force type: '{TYPE_NAME}'."},
        "body": {"type": "string", "description": "The body it acts on."},
        "damping": {"$ref": "#/$defs/damping", "minimum": 0,
                    "description": "The coefficient c of the drag -c v on the centre of "
                                   "mass (N s/m, >= 0, finite)."},
        "angular_damping": {"$ref": "#/$defs/torsional_damping", "minimum": 0, "default": 0,
                            "description": "The coefficient of the torque -c omega (N m "
                                           "s/rad, >= 0; rigid bodies only)."},
    },
}

TYPE = ElementType(schema=SCHEMA, collection="forces", type_name=TYPE_NAME, name=NAME,
                   kind="force", build=build, residual=residual, jacobian=jacobian,
                   pattern=pattern, rows=rows, dissipation=dissipation,
                   check=check, bodies=bodies, timescales=timescales, inline=False,
                   label=lambda graph, e: _entries(graph.model)[e].name,
                   reference="native",
                   doc="linear drag on a body's centre and spin (exact energy budget)")
