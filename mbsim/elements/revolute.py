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

import math  # noqa: E402

from mbsim.model.types import GROUND, Revolute, RigidBody  # noqa: E402

# Struct of arrays ``(I, F)`` (n hinges). ``I`` (n, 21) int64: per end (side 0 the child,
# side 1 the parent, columns 8·side + …) the body's ξ slots (x, y, d_x, d_y: columns
# X..X+3) and ρ slots (p, q, π_x, π_y: P..P+3), −1 for ground; the λ and μ slots of the
# two rows (IL, IL+1; IM, IM+1) and the tracked slot of the relative angle (IA). ``F``
# (n, 11) float64: per end (columns 4·side + …) the mass (M, kg; 1 for ground), the
# inertia (JC, kg m²; 1 for ground) and the point (A, B: body frame, m); the ground point
# ``at`` (AT, AT+1, m; zeros for a body parent), a length and a speed of the hinge (ELL, m,
# SPEED, m/s: for the scales, the larger of its bodies', rigid_body.point_speed).
X, P, IL, IM, IA = 0, 4, 16, 18, 20  # columns of I (X, P: plus 8·side)
M, JC, A, B, AT, ELL, SPEED = 0, 1, 2, 3, 8, 10, 11  # columns of F (M, JC, A, B: + 4·side)


def instances(model):
    """The model's hinges of format 2, in model order."""
    return [jt for jt in model.joints if isinstance(jt, Revolute)]


def slots(model):
    """Two constraint pairs (the two components of P_c − P_p) and one tracked coordinate
    (the relative angle) per hinge."""
    return Slots(tuple(jt.name for jt in instances(model)), constraints=2, tracked=1)


def build(model, layout):
    from mbsim.elements.rigid_body import body_length, point_speed

    joints = instances(model)
    n = len(joints)
    I = np.full((n, 21), -1, dtype=np.int64)
    F = np.zeros((n, 12))
    for j, jt in enumerate(joints):
        ends = [(0, jt.child, jt.child_point)]
        if jt.parent == GROUND:
            F[j, 4 + M] = F[j, 4 + JC] = 1.0
            F[j, AT:AT + 2] = jt.parent_point
        else:
            ends.append((1, jt.parent, jt.parent_point))
        ell = speed = 0.0
        for side, name, point in ends:
            b = model.bodies[layout.body(name)]
            if not isinstance(b, RigidBody):
                raise ValueError(f"hinge '{jt.name}': body '{name}' is not a rigid body "
                                 "(a format-2 hinge joins rigid bodies)")
            xi, rho = layout.coordinates(name)
            I[j, 8 * side + X:8 * side + X + 4] = xi
            I[j, 8 * side + P:8 * side + P + 4] = rho
            F[j, 4 * side + M], F[j, 4 * side + JC] = b.mass, b.inertia
            F[j, 4 * side + A:4 * side + B + 1] = point
            ell = max(ell, body_length(b))
            speed = max(speed, point_speed(model, b))
        lam, mu = layout.constraint_slots(jt.name)
        I[j, IL:IL + 2], I[j, IM:IM + 2] = lam, mu
        I[j, IA] = layout.tracked(jt.name)[0]
        F[j, ELL] = ell
        F[j, SPEED] = speed
    return I, F


def residual(e, s, z, zn, t, dt, R):
    """Rows of hinge ``e`` (docs/derivation.md §11). With P = r + A d, A = [[a, −b], [b, a]]
    and sign σ = +1 for the child, −1 for the parent: δr −= σ Δt λ, δd −= σ Δt Aᵀλ,
    δp += σ Δt μ/m, δπ += σ Δt Aᵀμ/J; f = P_c⁺ − P_p⁺, g = Ṗ_c⁺ − Ṗ_p⁺ (Ṗ = p/m + A π/J)."""
    I, F = s
    l0 = z[I[e, IL]]
    l1 = z[I[e, IL + 1]]
    m0 = z[I[e, IM]]
    m1 = z[I[e, IM + 1]]
    fx = -F[e, AT]
    fy = -F[e, AT + 1]
    gx = 0.0
    gy = 0.0
    for side in range(2):
        c = 8 * side
        if I[e, c + X] < 0:  # ground parent
            continue
        sg = 1.0 - 2.0 * side
        m = F[e, 4 * side + M]
        jc = F[e, 4 * side + JC]
        a = F[e, 4 * side + A]
        b = F[e, 4 * side + B]
        ix = I[e, c + X]
        iy = I[e, c + X + 1]
        idx = I[e, c + X + 2]
        idy = I[e, c + X + 3]
        ip = I[e, c + P]
        iq = I[e, c + P + 1]
        ipx = I[e, c + P + 2]
        ipy = I[e, c + P + 3]
        fx += sg * (z[ix] + a * z[idx] - b * z[idy])
        fy += sg * (z[iy] + b * z[idx] + a * z[idy])
        gx += sg * (z[ip] / m + (a * z[ipx] - b * z[ipy]) / jc)
        gy += sg * (z[iq] / m + (b * z[ipx] + a * z[ipy]) / jc)
        h = sg * dt
        R[ix] -= h * l0
        R[iy] -= h * l1
        R[idx] -= h * (a * l0 + b * l1)
        R[idy] -= h * (a * l1 - b * l0)
        R[ip] += h * m0 / m
        R[iq] += h * m1 / m
        R[ipx] += h * (a * m0 + b * m1) / jc
        R[ipy] += h * (a * m1 - b * m0) / jc
    R[I[e, IL]] += fx
    R[I[e, IL + 1]] += fy
    R[I[e, IM]] += gx
    R[I[e, IM + 1]] += gy


def jacobian(e, s, z, zn, t, dt, J):
    """∂/∂z of :func:`residual`: constant (f is linear in ξ, g in ρ, and f_ξ, g_ρ are
    constant, so the δξ, δρ rows are linear in the multipliers)."""
    I, F = s
    il0 = I[e, IL]
    il1 = I[e, IL + 1]
    im0 = I[e, IM]
    im1 = I[e, IM + 1]
    for side in range(2):
        c = 8 * side
        if I[e, c + X] < 0:
            continue
        sg = 1.0 - 2.0 * side
        m = F[e, 4 * side + M]
        jc = F[e, 4 * side + JC]
        a = F[e, 4 * side + A]
        b = F[e, 4 * side + B]
        ix = I[e, c + X]
        iy = I[e, c + X + 1]
        idx = I[e, c + X + 2]
        idy = I[e, c + X + 3]
        ip = I[e, c + P]
        iq = I[e, c + P + 1]
        ipx = I[e, c + P + 2]
        ipy = I[e, c + P + 3]
        h = sg * dt
        J[ix, il0] -= h
        J[iy, il1] -= h
        J[idx, il0] -= h * a
        J[idx, il1] -= h * b
        J[idy, il0] += h * b
        J[idy, il1] -= h * a
        J[ip, im0] += h / m
        J[iq, im1] += h / m
        J[ipx, im0] += h * a / jc
        J[ipx, im1] += h * b / jc
        J[ipy, im0] -= h * b / jc
        J[ipy, im1] += h * a / jc
        J[il0, ix] += sg
        J[il0, idx] += sg * a
        J[il0, idy] -= sg * b
        J[il1, iy] += sg
        J[il1, idx] += sg * b
        J[il1, idy] += sg * a
        J[im0, ip] += sg / m
        J[im0, ipx] += sg * a / jc
        J[im0, ipy] -= sg * b / jc
        J[im1, iq] += sg / m
        J[im1, ipx] += sg * b / jc
        J[im1, ipy] += sg * a / jc


def pattern(s):
    """Per end: δr on λ (component by component), δd on both λ; δp on μ (component by
    component), δπ on both μ; f on r (component by component) and d; g on p (component by
    component) and π."""
    I = s[0]
    for e in range(I.shape[0]):
        il = (int(I[e, IL]), int(I[e, IL + 1]))
        im = (int(I[e, IM]), int(I[e, IM + 1]))
        for side in range(2):
            c = 8 * side
            if I[e, c + X] < 0:
                continue
            xs = [int(I[e, c + X + k]) for k in range(4)]
            ps = [int(I[e, c + P + k]) for k in range(4)]
            for k in range(2):
                yield xs[k], il[k]
                yield ps[k], im[k]
                yield il[k], xs[k]
                yield im[k], ps[k]
                for q in range(2):
                    yield xs[2 + q], il[k]
                    yield ps[2 + q], im[k]
                    yield il[k], xs[2 + q]
                    yield im[k], ps[2 + q]


def kinematics(e, s, z, zn, t, h, theta_prev, omega_prev, theta, omega):
    """The relative angle φ_c − φ_p = atan2(d_p × d_c, d_p · d_c) (φ_p = 0 for ground),
    continuous (the multiple of 2π nearest θ_prev + h (ω_prev + ω)/2), and its rate
    ω_c − ω_p (ω = d × π / (J |d|²)), into the hinge's tracked slot. Returns |P_c − P_p| (m)."""
    I, F = s
    j = I[e, IA]
    cx = z[I[e, X + 2]]
    cy = z[I[e, X + 3]]
    wc = (cx * z[I[e, P + 3]] - cy * z[I[e, P + 2]]) / (F[e, JC] * (cx * cx + cy * cy))
    gx = z[I[e, X]] + F[e, A] * cx - F[e, B] * cy - F[e, AT]
    gy = z[I[e, X + 1]] + F[e, B] * cx + F[e, A] * cy - F[e, AT + 1]
    px = 1.0
    py = 0.0
    wp = 0.0
    if I[e, 8 + X] >= 0:
        px = z[I[e, 8 + X + 2]]
        py = z[I[e, 8 + X + 3]]
        wp = (px * z[I[e, 8 + P + 3]] - py * z[I[e, 8 + P + 2]]) / (F[e, 4 + JC]
                                                                      * (px * px + py * py))
        gx -= z[I[e, 8 + X]] + F[e, 4 + A] * px - F[e, 4 + B] * py
        gy -= z[I[e, 8 + X + 1]] + F[e, 4 + B] * px + F[e, 4 + A] * py
    omega[j] = wc - wp
    guess = theta_prev[j] + 0.5 * h * (omega_prev[j] + omega[j])
    a = math.atan2(px * cy - py * cx, px * cx + py * cy)
    theta[j] = a + 2.0 * math.pi * math.floor((guess - a) / (2.0 * math.pi) + 0.5)
    return math.sqrt(gx * gx + gy * gy)


def points(s, z):
    """The hinge points P_c and P_p (…, n, 2) from unknowns z (…, nz) (P_p = ``at`` for
    ground)."""
    I, F = s
    out = []
    for side in range(2):
        c, q = 8 * side, 4 * side
        xs = I[:, c + X:c + X + 4]
        ground = xs[:, 0] < 0
        v = z[..., np.maximum(xs, 0)]
        a, b = F[:, q + A], F[:, q + B]
        pt = np.stack([v[..., 0] + a * v[..., 2] - b * v[..., 3],
                       v[..., 1] + b * v[..., 2] + a * v[..., 3]], axis=-1)
        out.append(np.where(ground[:, None], F[:, AT:AT + 2], pt))
    return out[0], out[1]


def violation(s, z):
    """|P_c − P_p| per hinge (m), from unknowns z (…, nz)."""
    pc, pp = points(s, z)
    return np.hypot(*np.moveaxis(pc - pp, -1, 0))


def reaction(s, z):
    """The force the hinge applies to its child (…, n, 2) (N; the parent gets its
    opposite), at the child's point: its multipliers λ (docs/derivation.md §11)."""
    I = s[0]
    return z[..., I[:, IL:IL + 2]]


def tracked_initial(model, layout, s, theta, omega):
    """The hinges' relative angle and rate at t_start (``model.initial.angle``, ``rate``, by
    joint) into ``theta``, ``omega`` (n_tracked,) at their tracked slots."""
    for jt in instances(model):
        j = model.joint_index(jt.name)
        (k,) = layout.tracked(jt.name)
        theta[k], omega[k] = model.initial.angle[j], model.initial.rate[j]


def scales(s, scene, zscale, rscale):
    """λ: a force, what the child carries at the scene's speed (m_c (|g| + v²/ℓ), ℓ the
    hinge's length, v the scene's speed, at least its bodies' point speed); μ: a momentum,
    m_c v; the f rows a distance ℓ, the g rows a speed v."""
    I, F = s
    for e in range(I.shape[0]):
        ell = F[e, ELL]
        v = max(scene.speed, F[e, SPEED])
        carried = scene.carried[I[e, X]]
        for k in range(2):
            zscale[I[e, IL + k]] = carried * (scene.gravity + v * v / ell)
            zscale[I[e, IM + k]] = F[e, M] * v
            rscale[I[e, IL + k]] = ell
            rscale[I[e, IM + k]] = v


def _num(v: float) -> str:
    """A coefficient as ``mbsim graph`` prints it: negatives in parentheses (``+ (−0.3) dx``,
    not ``+ -0.3 dx``)."""
    return f"{v:.6g}" if v >= 0 else f"(−{-v:.6g})"


def _name(graph, e):
    return graph.layout.instances[NAME][e]


def rows(graph, s, e):
    """The terms, symbolically: P = r + A d, Ṗ = p/m + A π/J (A from the points)."""
    jt = [j for j in graph.model.joints if j.name == _name(graph, e)][0]
    I, F = s
    ends = [(1.0, jt.child, 0)] + ([] if I[e, 8 + X] < 0 else [(-1.0, jt.parent, 1)])
    lam = [f"λ{k}[{jt.name}]" for k in (1, 2)]
    mu = [f"μ{k}[{jt.name}]" for k in (1, 2)]
    for sg, b, side in ends:
        pm = "−" if sg > 0 else "+"
        mp = "+" if sg > 0 else "−"
        a_, b_ = _num(F[e, 4 * side + A]), _num(F[e, 4 * side + B])
        m, jc = _num(F[e, 4 * side + M]), _num(F[e, 4 * side + JC])
        yield f"δx[{b}]", f"{pm} Δt {lam[0]}"
        yield f"δy[{b}]", f"{pm} Δt {lam[1]}"
        yield f"δdx[{b}]", f"{pm} Δt ({a_} {lam[0]} + {b_} {lam[1]})"
        yield f"δdy[{b}]", f"{pm} Δt ({a_} {lam[1]} − {b_} {lam[0]})"
        yield f"δp[{b}]", f"{mp} Δt {mu[0]}/{m}"
        yield f"δq[{b}]", f"{mp} Δt {mu[1]}/{m}"
        yield f"δπx[{b}]", f"{mp} Δt ({a_} {mu[0]} + {b_} {mu[1]})/{jc}"
        yield f"δπy[{b}]", f"{mp} Δt ({a_} {mu[1]} − {b_} {mu[0]})/{jc}"
    for k, c in enumerate(("x", "y")):
        def point(sg, b, side, when, k=k, c=c):
            a_, b_ = _num(F[e, 4 * side + A]), _num(F[e, 4 * side + B])
            d1, d2 = ("dx", "dy") if k == 0 else ("dy", "dx")
            turn = "−" if k == 0 else "+"
            return f"{c}{when}[{b}] + {a_} {d1}{when}[{b}] {turn} {b_} {d2}{when}[{b}]"

        def rate(sg, b, side, when, k=k):
            a_, b_ = _num(F[e, 4 * side + A]), _num(F[e, 4 * side + B])
            m, jc = _num(F[e, 4 * side + M]), _num(F[e, 4 * side + JC])
            p1, p2 = ("πx", "πy") if k == 0 else ("πy", "πx")
            turn = "−" if k == 0 else "+"
            return (f"{'pq'[k]}{when}[{b}]/{m} + ({a_} {p1}{when}[{b}] {turn} {b_} "
                    f"{p2}{when}[{b}])/{jc}")

        at = _num(F[e, AT + k])
        fp = (f"({point(*ends[1], '⁺')})" if len(ends) > 1 else at)
        gp = (f"({rate(*ends[1], '⁺')})" if len(ends) > 1 else "0")
        yield f"f{k + 1}[{jt.name}]", f"({point(*ends[0], '⁺')}) − {fp}"
        yield f"g{k + 1}[{jt.name}]", f"({rate(*ends[0], '⁺')}) − {gp}"


OUTPUTS = (
    ("angle", "rad", "angle of {name}: the child's rotation relative to the parent's "
     "(continuous)", ("time",), "angle"),
    ("rate", "rad/s", "angular rate of {name} (relative)", ("time",), "rate"),
)
# datasets only a format-2 hinge has: its reaction, derived from z (ElementType.derived)
OUTPUTS_OWN = (
    ("reaction", "N", "force of {name} on its child, at the child's point (= λ; the parent "
     "gets its opposite)", ("time", "component"), "reaction"),
)

TYPE = ElementType(
    name=NAME, kind="joint", build=build, residual=residual, jacobian=jacobian,
    pattern=pattern, rows=rows, kinematics=kinematics,
    tracked_initial=tracked_initial, slots=slots, scales=scales,
    violation=violation, outputs=OUTPUTS + OUTPUTS_OWN, derived={"reaction": reaction},
    schema=None, inline=True,  # inlined: drives' and loads' arrays and the time
    # argument made the four-bar 8-10 % slower called (0.0601 s vs 0.0545 s a 10 s run,
    # CPU best of 20); inlined 0.0558 s, for 2.5 s more of a cold compile (29.7 → 32.2 s)
    noun="hinges at points",
    reference="the reference solver does not model hinges between rigid bodies yet",
    label=_name, doc="hinge of format 2: a child point held at a parent point")
