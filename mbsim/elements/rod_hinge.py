"""Hinge of format 1: a rigid massless rod of length L from a parent point to a child body
(the paper's Table 1, 'Joint' column).

With d = r_c − r_p and u = ρ_c/m_c − ρ_p/m_p (r_p the fixed pivot ``at`` and u = ρ_c/m_c
for a ground parent), its constraints are f = d·d − L² and g = d·u, so f_ξ = ±2d, g_ξ = ±u,
g_ρ = ±d/m (+ child, − parent). Rows: δξ_c −= Δt (2λ d̄ + μ ū), δρ_c += Δt μ d̄/m_c (the
parent takes the opposite signs), f = |d_{n+1}|² − L², g = d_{n+1}·u_{n+1}.

Departure from the paper's f(ξ_{n+1}) − f(ξ_n) = 0: we enforce f(ξ_{n+1}) = 0. The two agree
while f(ξ_n) = 0 (the loader's initial states are consistent to round-off), and the energy
argument is unchanged, but the difference form lets round-off in f random-walk from step
to step (seen: 4e-12 m after 5e5 steps), while this form keeps the rod lengths at round-off
for any run length.

Struct of arrays ``(I, F)`` (n hinges): ``I`` (n, 11) int64 the slots of the child's ξ and ρ
(columns CX, CP, two each), the parent's (PX, PP; −1 for ground), of λ and μ (IL, IM) and the
joint's angle slot (IA); ``F`` (n, 5) float64 the masses at the ends (MC, MP; 1 for ground),
the ground pivot (A, A+1; zeros for a body parent, m) and the length (L, m).
"""
from __future__ import annotations

import math

import numpy as np

from mbsim.elements.base import ElementType, Slots

from mbsim.model.types import GROUND, Joint  # noqa: E402


CX, CP, PX, PP, IL, IM, IA = 0, 2, 4, 6, 8, 9, 10  # columns of I
MC, MP, A, L = 0, 1, 2, 4  # columns of F


def instances(model):
    """The model's rod hinges (every joint of format 1), in model order."""
    return [jt for jt in model.joints if isinstance(jt, Joint)]


def build(model, layout):
    joints = instances(model)
    n = len(joints)
    I = np.full((n, 11), -1, dtype=np.int64)
    F = np.zeros((n, 5))
    F[:, MP] = 1.0
    for j, jt in enumerate(joints):
        c = layout.body(jt.child)
        I[j, CX:CX + 2], I[j, CP:CP + 2] = layout.xi(c), layout.rho(c)
        F[j, MC] = model.bodies[c].mass
        if jt.parent == GROUND:
            F[j, A:A + 2] = jt.at if jt.at is not None else (0.0, 0.0)
        else:
            p = layout.body(jt.parent)
            I[j, PX:PX + 2], I[j, PP:PP + 2] = layout.xi(p), layout.rho(p)
            F[j, MP] = model.bodies[p].mass
        (I[j, IL],), (I[j, IM],) = layout.constraint_slots(jt.name)
        I[j, IA] = layout.tracked(jt.name)[0]
        F[j, L] = jt.length
    return I, F


def residual(e, s, z, zn, t, dt, R):
    I, F = s
    lam = z[I[e, IL]]
    mu = z[I[e, IM]]
    mc = F[e, MC]
    mp = F[e, MP]
    ground = I[e, PX] < 0
    f = 0.0
    g = 0.0
    for k in range(2):
        c1 = I[e, CX + k]
        c2 = I[e, CP + k]
        if not ground:
            p1 = I[e, PX + k]
            p2 = I[e, PP + k]
            d1 = z[c1] - z[p1]
            d0 = zn[c1] - zn[p1]
            u1 = z[c2] / mc - z[p2] / mp
            u0 = zn[c2] / mc - zn[p2] / mp
        else:
            d1 = z[c1] - F[e, A + k]
            d0 = zn[c1] - F[e, A + k]
            u1 = z[c2] / mc
            u0 = zn[c2] / mc
        f += d1 * d1
        g += d1 * u1
        db = 0.5 * (d1 + d0)
        force = dt * (2.0 * lam * db + mu * 0.5 * (u1 + u0))  # Δt (f_ξᵀλ + g_ξᵀμ)
        R[c1] -= force
        R[c2] += dt * mu * db / mc
        if not ground:
            R[I[e, PX + k]] += force
            R[I[e, PP + k]] -= dt * mu * db / mp
    length = F[e, L]
    R[I[e, IL]] += f - length * length
    R[I[e, IM]] += g


def jacobian(e, s, z, zn, t, dt, J):
    """∂/∂z of :func:`residual` (ξ̄ = (ξ_n + ξ_{n+1})/2, so ∂ξ̄/∂ξ_{n+1} = 1/2)."""
    I, F = s
    il = I[e, IL]
    im = I[e, IM]
    lam = z[il]
    mu = z[im]
    mc = F[e, MC]
    mp = F[e, MP]
    ground = I[e, PX] < 0
    for k in range(2):
        cx = I[e, CX + k]
        cp = I[e, CP + k]
        px = I[e, PX + k]
        pp = I[e, PP + k]
        if not ground:
            d1 = z[cx] - z[px]
            d0 = zn[cx] - zn[px]
            u1 = z[cp] / mc - z[pp] / mp
            u0 = zn[cp] / mc - zn[pp] / mp
        else:
            d1 = z[cx] - F[e, A + k]
            d0 = zn[cx] - F[e, A + k]
            u1 = z[cp] / mc
            u0 = zn[cp] / mc
        db = 0.5 * (d1 + d0)
        ub = 0.5 * (u1 + u0)
        J[cx, cx] -= dt * lam
        J[cx, cp] -= 0.5 * dt * mu / mc
        J[cx, il] -= 2.0 * dt * db
        J[cx, im] -= dt * ub
        J[cp, cx] += 0.5 * dt * mu / mc
        J[cp, im] += dt * db / mc
        J[il, cx] += 2.0 * d1
        J[im, cx] += u1
        J[im, cp] += d1 / mc
        if not ground:
            J[cx, px] += dt * lam
            J[cx, pp] += 0.5 * dt * mu / mp
            J[px, cx] += dt * lam
            J[px, px] -= dt * lam
            J[px, cp] += 0.5 * dt * mu / mc
            J[px, pp] -= 0.5 * dt * mu / mp
            J[px, il] += 2.0 * dt * db
            J[px, im] += dt * ub
            J[cp, px] -= 0.5 * dt * mu / mc
            J[pp, cx] -= 0.5 * dt * mu / mp
            J[pp, px] += 0.5 * dt * mu / mp
            J[pp, im] -= dt * db / mp
            J[il, px] -= 2.0 * d1
            J[im, px] -= u1
            J[im, pp] -= d1 / mp


def kinematics(e, s, z, zn, t, h, theta_prev, omega_prev, theta, omega):
    """Angle θ (continuous) and rate ω of hinge ``e`` from ``z``, a step ``h`` after θ_prev.

    The rate is unambiguous (ω = d × u / |d|²); the angle is atan2's value shifted by the
    multiple of 2π nearest θ_prev + h (ω_prev + ω)/2, so a joint may turn by more than π in
    a step (a whirling start, a large dt) without losing a turn. Returns | |d| − L | (m).
    """
    I, F = s
    j = I[e, IA]
    mc = F[e, MC]
    mp = F[e, MP]
    if I[e, PX] >= 0:
        dx = z[I[e, CX]] - z[I[e, PX]]
        dy = z[I[e, CX + 1]] - z[I[e, PX + 1]]
        ux = z[I[e, CP]] / mc - z[I[e, PP]] / mp
        uy = z[I[e, CP + 1]] / mc - z[I[e, PP + 1]] / mp
    else:
        dx = z[I[e, CX]] - F[e, A]
        dy = z[I[e, CX + 1]] - F[e, A + 1]
        ux = z[I[e, CP]] / mc
        uy = z[I[e, CP + 1]] / mc
    d2 = dx * dx + dy * dy
    omega[j] = (dx * uy - dy * ux) / d2
    guess = theta_prev[j] + 0.5 * h * (omega_prev[j] + omega[j])
    a = math.atan2(dx, -dy)
    theta[j] = a + 2.0 * math.pi * math.floor((guess - a) / (2.0 * math.pi) + 0.5)
    return abs(math.sqrt(d2) - F[e, L])


def rods(s, z):
    """Rod vectors d = r_c − r_p, (…, n, 2), from unknowns z (…, nz) — the one place the
    rod vector is computed outside the compiled terms."""
    I, F = s
    child = z[..., I[:, CX:CX + 2]]
    px = I[:, PX:PX + 2]
    parent = np.where(px[:, :1] >= 0, z[..., np.maximum(px, 0)], F[:, A:A + 2])
    return child - parent


def pattern(s):
    """δξ_c, δξ_p on ξ_c, ξ_p, ρ_c, ρ_p (component by component) and on λ, μ; δρ_c, δρ_p on
    ξ_c, ξ_p (component by component) and μ; f on ξ_c, ξ_p; g on ξ_c, ξ_p, ρ_c, ρ_p."""
    I = s[0]
    for e in range(I.shape[0]):
        ground = I[e, PX] < 0
        lm = [int(I[e, IL]), int(I[e, IM])]
        for k in range(2):
            xs = [int(I[e, CX + k])] + ([] if ground else [int(I[e, PX + k])])
            ps = [int(I[e, CP + k])] + ([] if ground else [int(I[e, PP + k])])
            for r in xs:
                for c in xs + ps + lm:
                    yield r, c
            for r in ps:
                for c in xs + [lm[1]]:
                    yield r, c
            for c in xs:
                yield lm[0], c
            for c in xs + ps:
                yield lm[1], c


def _num(v: float) -> str:
    return f"{v:.6g}"


def slots(model):
    """One constraint pair (f, g) and one tracked coordinate (the angle) per hinge."""
    return Slots(tuple(jt.name for jt in instances(model)), constraints=1, tracked=1)


def scales(s, scene, zscale, rscale):
    """λ: the rod's tension at the scene's speed over 2L (f_ξ = 2d); μ: the child's momentum
    over L; the f rows scale as 2L², the g rows as L times the speed."""
    I, F = s
    for e in range(I.shape[0]):
        length = F[e, L]
        c = I[e, CX]
        force = scene.carried[c] * (scene.gravity + scene.speed * scene.speed / length)
        zscale[I[e, IL]] = force / (2.0 * length)
        zscale[I[e, IM]] = F[e, MC] * scene.speed / length
        rscale[I[e, IL]] = 2.0 * length * length
        rscale[I[e, IM]] = length * scene.speed


def violation(s, z):
    """| |d| − L | per hinge (m), from unknowns z (nz,)."""
    return np.abs(np.hypot(*(rods(s, z).T)) - s[1][:, L])


def _name(graph, e):
    return graph.layout.instances["rod_hinge"][e]


def rows(graph, s, e):
    jt = graph.model.joints[graph.model.joint_index(_name(graph, e))]
    I, F = s
    lam, mu = f"λ[{jt.name}]", f"μ[{jt.name}]"
    c, mc = jt.child, _num(F[e, MC])
    ground = I[e, PX] < 0
    p = jt.parent
    mp = None if ground else _num(F[e, MP])

    def d(coord: str, when: str) -> str:
        if ground:
            a = F[e, A + (0 if coord == "x" else 1)]
            off = "" if a == 0 else (f" − {_num(a)}" if a > 0 else f" + {_num(-a)}")
            return f"{coord}{when}[{c}]{off}" if not off else f"({coord}{when}[{c}]{off})"
        return f"({coord}{when}[{c}] − {coord}{when}[{p}])"

    def u(mom: str, when: str) -> str:
        if ground:
            return f"{mom}{when}[{c}]/{mc}"
        return f"({mom}{when}[{c}]/{mc} − {mom}{when}[{p}]/{mp})"

    for coord, mom in (("x", "p"), ("y", "q")):
        force = f"Δt (2{lam} {d(coord, '̄')} + {mu} {u(mom, '̄')})"
        yield f"δ{coord}[{c}]", f"− {force}"
        yield f"δ{mom}[{c}]", f"+ Δt {mu} {d(coord, '̄')}/{mc}"
        if not ground:
            yield f"δ{coord}[{p}]", f"+ {force}"
            yield f"δ{mom}[{p}]", f"− Δt {mu} {d(coord, '̄')}/{mp}"
    yield f"f[{jt.name}]", (f"{d('x', '⁺')}² + {d('y', '⁺')}² − L²   "
                            f"(L = {_num(F[e, L])})")
    yield f"g[{jt.name}]", f"{d('x', '⁺')} {u('p', '⁺')} + {d('y', '⁺')} {u('q', '⁺')}"

# Its schema fragment (placed where schema_base.json says ``x-element: rod_hinge``).
SCHEMA = {'type': 'object',
          'additionalProperties': False,
          'required': ['parent', 'child', 'length'],
          'description': 'A hinge: `parent` (ground or a body) and `child` joined by a rigid '
                         'massless rod of `length`. Its angle is measured from straight down (-y), '
                         'counter-clockwise positive: child = pivot + length * (sin(angle), '
                         '-cos(angle)).',
          'properties': {'type': {'type': 'string',
                                  'enum': ['hinge'],
                                  'default': 'hinge',
                                  'description': "The joint type: 'hinge' (a rigid massless rod, "
                                                 'free to turn in the plane).'},
                         'parent': {'type': 'string',
                                    'description': "'ground' or the name of a body: where the rod "
                                                   'starts.'},
                         'child': {'type': 'string',
                                   'description': 'The name of the body at the end of the rod; each '
                                                  'body is the child of exactly one joint.'},
                         'length': {'$ref': '#/$defs/length',
                                    'exclusiveMinimum': 0,
                                    'description': 'The rod length (> 0, finite).'},
                         'at': {'type': 'array',
                                'description': 'The pivot [x, y] in the scene frame; only for a '
                                               'joint whose parent is ground (the pivot of any '
                                               'other joint is its parent body).',
                                'x-unit': 'm',
                                'items': {'$ref': '#/$defs/length'},
                                'minItems': 2,
                                'maxItems': 2}},
          'if': {'properties': {'parent': {'const': 'ground'}}},
          'then': {'properties': {'at': {'default': [0, 0]}}}}


OUTPUTS = (
    ("angle", "rad", "angle of {name} from straight down, counter-clockwise (continuous)",
     ("time",), "angle"),
    ("rate", "rad/s", "angular rate of {name}", ("time",), "rate"),
    ("lambda", "N/m", "multiplier λ of the displacement constraint of {name} (rod force on "
                      "the child = 2λ(child − pivot))", ("time",), "lam"),
    ("mu", "kg", "multiplier μ of the momentum constraint of {name}", ("time",), "mu"),
)

TYPE = ElementType(outputs=OUTPUTS, schema=SCHEMA, name="rod_hinge", kind="joint", build=build, residual=residual,
                   jacobian=jacobian, pattern=pattern, rows=rows, slots=slots,
                   scales=scales, violation=violation, noun="hinges",
                   label=_name, kinematics=kinematics,
                   doc="hinge of format 1: a massless rod of fixed length")
