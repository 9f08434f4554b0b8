"""Axial spring-damper on a slider's or pin-slot's displacement (format 2, a 'Force').

The displacement s = u·(P_c − O) of the child's point along the line (u = A_u d_p the
parent's axis, O = r_p + A_o d_p the line's point, P_c = r_c + A_c d_c) is a *quadratic
form* of the local natural coordinates q = (r_c, d_c, r_p, d_p): s = ½ qᵀH q + bᵀq + c,
the ALONG row of :func:`mbsim.elements.prismatic.forms` (with a ground parent and a
point-mass bead folded in as there). For a quadratic s the midpoint gradient is exact:

    s₊ − s_n = (H q̄ + b)·Δq      (q̄ = (q_n + q₊)/2),

so with σ = k (s̄ − s₀) + c Δs/Δt, s̄ = (s_n + s₊)/2 (the mean of the end values, not s(q̄)),
the rows δq += Δt σ (H q̄ + b) do work −σ Δs: −ΔV exactly for V = ½k(s − s₀)² (since
½k[(s₊ − s₀)² − (s_n − s₀)²] = k (s̄ − s₀) Δs) and −c Δs²/Δt ≤ 0 for the damper
(:func:`dissipation`). ``docs/derivation.md`` §17.

Struct of arrays ``(I, F)`` (n springs): ``I`` (n, 8) the ξ slots of q (−1: ground, or a
point mass's director); ``F`` (n, 3 + 73): k (K, N/m), s₀ (S0, m), c (C, N s/m), then H
(8 × 8, row-major), b (8), c of the form of s.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from mbsim.elements.base import ElementType, Scale
from mbsim.model.types import GROUND, Prismatic, RigidBody

NAME = "axial_spring"
TYPE_NAME = "axial-spring"

K, S0, C, H, B, CC = 0, 1, 2, 3, 67, 75  # columns of F
NF = 76


def _entries(model):
    return [f for f in model.forces if f.element == NAME]


def _joint(model, name):
    return [j for j in model.joints if j.name == name][0]


def form(model, jt):
    """(H, b, c) of s = u·(P_c − O) for joint ``jt`` in q = (r_c, d_c, r_p, d_p), ground and
    point-mass directors folded (as :func:`mbsim.elements.prismatic.build` folds its rows)."""
    from mbsim.elements import prismatic

    along = dataclasses.replace(jt, locked=False, fixed=True, rod_length=0.0)
    h, b, c = prismatic.forms(along)[1]  # [ON_LINE, ALONG]
    points = []
    for side, name in ((0, jt.child), (1, jt.parent)):
        if name != GROUND and not isinstance(model.bodies[model.body_index(name)], RigidBody):
            points += [4 * side + 2, 4 * side + 3]
    if points:
        h, b, c = prismatic.fold(h, b, c, points, [1.0, 0.0] * (len(points) // 2))
    if jt.parent == GROUND:
        h, b, c = prismatic.fold_ground(h, b, c)
    return h, b, c


def build(model, layout):
    entries = _entries(model)
    n = len(entries)
    I = np.full((n, 8), -1, dtype=np.int64)
    F = np.zeros((n, NF))
    for i, f in enumerate(entries):
        p = f.params
        jt = _joint(model, p["joint"])
        for side, name in ((0, jt.child), (1, jt.parent)):
            if name == GROUND:
                continue
            xi = layout.coordinates(name)[0]
            I[i, 4 * side:4 * side + len(xi)] = xi
        h, b, c = form(model, jt)
        F[i, K], F[i, S0], F[i, C] = p["stiffness"], p["rest"], p["damping"]
        F[i, H:B] = h.ravel()
        F[i, B:CC] = b
        F[i, CC] = c
    return I, F


def ends(I, F, e, z, zn):
    """The displacement at the step's end and start, s = Σ_l q_l (b_l + ½ (H q)_l) + c."""
    s1 = F[e, CC]
    s0 = F[e, CC]
    for l in range(8):
        il = I[e, l]
        if il < 0:
            continue
        g1 = F[e, B + l]
        g0 = F[e, B + l]
        for m in range(8):
            hlm = F[e, H + 8 * l + m]
            if hlm != 0.0:
                g1 += 0.5 * hlm * z[I[e, m]]
                g0 += 0.5 * hlm * zn[I[e, m]]
        s1 += g1 * z[il]
        s0 += g0 * zn[il]
    return s1, s0


def mid_gradient(I, F, e, l, z, zn):
    """(H q̄ + b)_l: the gradient of s at the step's midpoint."""
    grad = F[e, B + l]
    for m in range(8):
        hlm = F[e, H + 8 * l + m]
        if hlm != 0.0:
            grad += hlm * 0.5 * (z[I[e, m]] + zn[I[e, m]])
    return grad


def residual(e, s, z, zn, t, dt, R):
    """δq_l += Δt σ (H q̄ + b)_l, σ = k (s̄ − s₀) + c Δs/Δt."""
    I, F = s
    s1, s0 = ends(I, F, e, z, zn)
    sigma = F[e, K] * (0.5 * (s1 + s0) - F[e, S0]) + F[e, C] * (s1 - s0) / dt
    for l in range(8):
        il = I[e, l]
        if il < 0:
            continue
        grad = mid_gradient(I, F, e, l, z, zn)
        R[il] += dt * sigma * grad


def jacobian(e, s, z, zn, t, dt, J):
    """Δt [(H q̄ + b)_l (k/2 + c/Δt) (H q₊ + b)_m + ½ σ H_lm]."""
    if dt == 0.0:  # (the constraint rows' Jacobian alone: a diagnosis) no rows of its own
        return
    I, F = s
    s1, s0 = ends(I, F, e, z, zn)
    sigma = F[e, K] * (0.5 * (s1 + s0) - F[e, S0]) + F[e, C] * (s1 - s0) / dt
    kc = 0.5 * F[e, K] + F[e, C] / dt
    for l in range(8):
        il = I[e, l]
        if il < 0:
            continue
        gbar = F[e, B + l]
        for m in range(8):
            hlm = F[e, H + 8 * l + m]
            if hlm != 0.0:
                gbar += hlm * 0.5 * (z[I[e, m]] + zn[I[e, m]])
                J[il, I[e, m]] += 0.5 * dt * sigma * hlm
        for m in range(8):
            im = I[e, m]
            if im < 0:
                continue
            gm = F[e, B + m]
            for q in range(8):
                hmq = F[e, H + 8 * m + q]
                if hmq != 0.0:
                    gm += hmq * z[I[e, q]]
            if gm != 0.0:
                J[il, im] += dt * gbar * kc * gm


def dissipation(e, s, z, zn, t, dt):
    """Work the damper removes over the step, c Δs²/Δt ≥ 0 (J)."""
    I, F = s
    if F[e, C] == 0.0:
        return 0.0
    ds = 0.0
    for l in range(8):  # Δs = (H q̄ + b)·Δq exactly
        il = I[e, l]
        if il < 0:
            continue
        grad = mid_gradient(I, F, e, l, z, zn)
        ds += grad * (z[il] - zn[il])
    return F[e, C] * ds * ds / dt


def displacement(s, xi):
    """s = ½ qᵀH q + bᵀq + c (…, n) from positions by ξ slot."""
    I, F = s
    n = I.shape[0]
    out = np.zeros(xi.shape[:-1] + (n,))
    for e in range(n):
        q = np.where(I[e] >= 0, xi[..., np.maximum(I[e], 0)], 0.0)
        h = F[e, H:B].reshape(8, 8)
        out[..., e] = 0.5 * np.einsum("...l,lm,...m->...", q, h, q) + q @ F[e, B:CC] + F[e, CC]
    return out


def potential(s, xi):
    """½ k (s − s₀)² summed over the springs, per sample."""
    w = displacement(s, xi) - s[1][:, S0]
    return np.sum(0.5 * s[1][:, K] * w * w, axis=-1)


def pattern(s):
    I, F = s
    for e in range(I.shape[0]):
        h = F[e, H:B].reshape(8, 8)
        live = [l for l in range(8) if I[e, l] >= 0
                and (F[e, B + l] != 0.0 or np.any(h[l] != 0.0))]
        for l in live:
            for m in range(8):
                if I[e, m] >= 0:
                    yield int(I[e, l]), int(I[e, m])


def rows(graph, s, e):
    I, F = s
    f = _entries(graph.model)[e]
    p = f.params
    jt = _joint(graph.model, p["joint"])
    sig = f"σ[{f.name}]"
    h = F[e, H:B].reshape(8, 8)
    first = None
    for l in range(8):
        if I[e, l] < 0 or (F[e, B + l] == 0.0 and not np.any(h[l] != 0.0)):
            continue
        body = jt.child if l < 4 else jt.parent
        row = f"δ{('x', 'y', 'dx', 'dy')[l % 4]}[{body}]"
        first = first or row
        yield row, f"+ Δt {sig} ∂s/∂{('x', 'y', 'dx', 'dy')[l % 4]}[{body}](q̄)"
    if first:
        yield first, (f"  where {sig} = {p['stiffness']:.6g} ((s + s⁺)/2 − {p['rest']:.6g}) + "
                      f"{p['damping']:.6g} (s⁺ − s)/Δt, s = displacement of '{jt.name}' "
                      "(quadratic in q: the midpoint gradient is exact)")


def check(checker, name, entry):
    """A slider or a pin-slot of format 2."""
    from mbsim.elements.torsional_spring import _check_joint

    path = ("forces", name)
    if checker.data.get("mbsim") != 2:
        checker.add(path + ("type",), "an axial spring acts along a slider or pin-slot of "
                    "format 2", "write the file in format 2 ('mbsim: 2'), or use a "
                    "'spring-damper'")
        return
    joint = entry["joint"]
    if joint in checker.joints and checker.joints[joint]["type"] not in ("slider",
                                                                        "pin-slot"):
        kind = checker.joints[joint]["type"]
        checker.add(path + ("joint",), f"'{joint}' is a {kind}: an axial spring acts on a "
                    "slider's or pin-slot's displacement", "name a slider or a pin-slot"
                    + ("; for a hinge's angle use 'type: torsional-spring'" if kind == "hinge"
                       and not any(checker.is_point_mass(b) for b in
                                   (checker.joints[joint]["child"],
                                    checker.joints[joint]["parent"]))
                       else "; or use a 'spring-damper' between the two bodies' points"))
        return
    if joint not in checker.joints:
        _check_joint(checker, path, entry, "slider pin-slot", "axial spring", "")
        return
    j = checker.joints[joint]
    if any(b != GROUND and b not in checker.bodies for b in (j["child"], j["parent"])):
        return  # the joint's own check reports the unknown body
    m = [checker.bodies[b]["mass"] for b in (j["child"], j["parent"]) if b != GROUND]
    entry["_inertia"] = 1.0 / sum(1.0 / v for v in m)  # the reduced mass, for timescales
    entry["_bodies"] = [b for b in (j["child"], j["parent"]) if b != GROUND]


def bodies(entry):
    return []


def timescales(entry, masses):
    """ω = √(k/μ) and c/μ, μ the reduced mass of the joint's two bodies (the child's mass
    with ground): exact for a block on a fixed slider; with a rotating line, an estimate."""
    p = entry.params
    mu = p.get("_inertia")
    if not mu:
        return []
    out = []
    if p["stiffness"] > 0:
        out.append(Scale("oscillation", math.sqrt(p["stiffness"] / mu),
                         f"the oscillation of axial spring '{entry.name}' on '{p['joint']}'",
                         "stiffness", tuple(p.get("_bodies", ()))))
    if p["damping"] > 0:
        out.append(Scale("decay", p["damping"] / mu,
                         f"the damping of axial spring '{entry.name}' on '{p['joint']}'",
                         "damping", tuple(p.get("_bodies", ()))))
    return out


SCHEMA = {
    "type": "object",
    "additionalProperties": False,
    "required": ["type", "joint", "stiffness"],
    "description": "An axial spring-damper on a slider's or pin-slot's displacement s "
                   "(format 2): the force -stiffness (s - rest) - damping ds/dt along the "
                   "line on the child's point (the opposite on the parent; energy-exact in "
                   "the HWP scheme).",
    "properties": {
        "type": {"type": "string", "const": TYPE_NAME,
                 "description": f"The force type: '{TYPE_NAME}'."},
        "joint": {"type": "string", "description": "The slider or pin-slot it acts along."},
        "stiffness": {"$ref": "#/$defs/stiffness", "minimum": 0,
                      "description": "The stiffness k (N/m, >= 0, finite)."},
        "rest": {"$ref": "#/$defs/length", "default": 0,
                 "description": "The displacement s0 at which the spring is relaxed (m, "
                                "default 0; any sign)."},
        "damping": {"$ref": "#/$defs/damping", "minimum": 0, "default": 0,
                    "description": "The damping coefficient c (N s/m, >= 0, finite)."},
    },
}

TYPE = ElementType(schema=SCHEMA, collection="forces", type_name=TYPE_NAME, name=NAME,
                   kind="force", build=build, residual=residual, jacobian=jacobian,
                   pattern=pattern, rows=rows, dissipation=dissipation, potential=potential,
                   check=check, bodies=bodies, timescales=timescales, inline=False,
                   helpers=(ends, mid_gradient),
                   label=lambda graph, e: _entries(graph.model)[e].name,
                   reference="native",
                   doc="axial spring-damper on a slider's displacement (a quadratic form: "
                   "the midpoint gradient is exact)")
