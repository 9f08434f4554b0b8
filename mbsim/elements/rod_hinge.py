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

Struct of arrays (n hinges): ``(cx, cp, px, pp (n, 2) slots of the child's ξ, ρ and the
parent's (−1 for ground), il, im (n,) slots of λ and μ, ia (n,) the joint's angle slot,
mc, mp (n,) masses at the ends (1 for ground), anchor (n, 2) the ground pivot (zeros for
a body parent), length (n,))``.
"""
from __future__ import annotations

import math

import numpy as np

from mbsim.elements.base import ElementType

from mbsim.model.types import GROUND  # noqa: E402


def build(model, layout):
    n = len(model.joints)
    cx = np.full((n, 2), -1, dtype=np.int64)
    cp = np.full((n, 2), -1, dtype=np.int64)
    px = np.full((n, 2), -1, dtype=np.int64)
    pp = np.full((n, 2), -1, dtype=np.int64)
    il = np.zeros(n, dtype=np.int64)
    im = np.zeros(n, dtype=np.int64)
    ia = np.zeros(n, dtype=np.int64)
    mc = np.zeros(n)
    mp = np.ones(n)
    anchor = np.zeros((n, 2))
    length = np.zeros(n)
    for j, jt in enumerate(model.joints):
        c = layout.body(jt.child)
        cx[j], cp[j] = layout.xi(c), layout.rho(c)
        mc[j] = model.bodies[c].mass
        if jt.parent == GROUND:
            anchor[j] = jt.at if jt.at is not None else (0.0, 0.0)
        else:
            p = layout.body(jt.parent)
            px[j], pp[j] = layout.xi(p), layout.rho(p)
            mp[j] = model.bodies[p].mass
        il[j], im[j] = layout.multipliers(j)
        ia[j] = j
        length[j] = jt.length
    return cx, cp, px, pp, il, im, ia, mc, mp, anchor, length


def residual(e, s, z, zn, dt, R):
    cx, cp, px, pp, il, im, ia, mc_, mp_, anchor, length = s
    lam = z[il[e]]
    mu = z[im[e]]
    mc = mc_[e]
    mp = mp_[e]
    ground = px[e, 0] < 0
    f = 0.0
    g = 0.0
    for k in range(2):
        c1 = cx[e, k]
        c2 = cp[e, k]
        if not ground:
            p1 = px[e, k]
            p2 = pp[e, k]
            d1 = z[c1] - z[p1]
            d0 = zn[c1] - zn[p1]
            u1 = z[c2] / mc - z[p2] / mp
            u0 = zn[c2] / mc - zn[p2] / mp
        else:
            d1 = z[c1] - anchor[e, k]
            d0 = zn[c1] - anchor[e, k]
            u1 = z[c2] / mc
            u0 = zn[c2] / mc
        f += d1 * d1
        g += d1 * u1
        db = 0.5 * (d1 + d0)
        force = dt * (2.0 * lam * db + mu * 0.5 * (u1 + u0))  # Δt (f_ξᵀλ + g_ξᵀμ)
        R[c1] -= force
        R[c2] += dt * mu * db / mc
        if not ground:
            R[px[e, k]] += force
            R[pp[e, k]] -= dt * mu * db / mp
    R[il[e]] += f - length[e] * length[e]
    R[im[e]] += g


def jacobian(e, s, z, zn, dt, J):
    """∂/∂z of :func:`residual` (ξ̄ = (ξ_n + ξ_{n+1})/2, so ∂ξ̄/∂ξ_{n+1} = 1/2)."""
    cx_, cp_, px_, pp_, il_, im_, ia, mc_, mp_, anchor, length = s
    il = il_[e]
    im = im_[e]
    lam = z[il]
    mu = z[im]
    mc = mc_[e]
    mp = mp_[e]
    ground = px_[e, 0] < 0
    for k in range(2):
        cx = cx_[e, k]
        cp = cp_[e, k]
        px = px_[e, k]
        pp = pp_[e, k]
        if not ground:
            d1 = z[cx] - z[px]
            d0 = zn[cx] - zn[px]
            u1 = z[cp] / mc - z[pp] / mp
            u0 = zn[cp] / mc - zn[pp] / mp
        else:
            d1 = z[cx] - anchor[e, k]
            d0 = zn[cx] - anchor[e, k]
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


def kinematics(e, s, z, h, theta_prev, omega_prev, theta, omega):
    """Angle θ (continuous) and rate ω of hinge ``e`` from ``z``, a step ``h`` after θ_prev.

    The rate is unambiguous (ω = d × u / |d|²); the angle is atan2's value shifted by the
    multiple of 2π nearest θ_prev + h (ω_prev + ω)/2, so a joint may turn by more than π in
    a step (a whirling start, a large dt) without losing a turn. Returns | |d| − L | (m).
    """
    cx, cp, px, pp, il, im, ia, mc, mp, anchor, length = s
    j = ia[e]
    if px[e, 0] >= 0:
        dx = z[cx[e, 0]] - z[px[e, 0]]
        dy = z[cx[e, 1]] - z[px[e, 1]]
        ux = z[cp[e, 0]] / mc[e] - z[pp[e, 0]] / mp[e]
        uy = z[cp[e, 1]] / mc[e] - z[pp[e, 1]] / mp[e]
    else:
        dx = z[cx[e, 0]] - anchor[e, 0]
        dy = z[cx[e, 1]] - anchor[e, 1]
        ux = z[cp[e, 0]] / mc[e]
        uy = z[cp[e, 1]] / mc[e]
    d2 = dx * dx + dy * dy
    omega[j] = (dx * uy - dy * ux) / d2
    guess = theta_prev[j] + 0.5 * h * (omega_prev[j] + omega[j])
    a = math.atan2(dx, -dy)
    theta[j] = a + 2.0 * math.pi * math.floor((guess - a) / (2.0 * math.pi) + 0.5)
    return abs(math.sqrt(d2) - length[e])


def rods(s, pos_xi):
    """Rod vectors d = r_c − r_p, (…, n, 2), from the ξ part of z (…, nz) — the one place
    the rod vector is computed outside the compiled terms."""
    cx, cp, px, pp, il, im, ia, mc, mp, anchor, length = s
    child = pos_xi[..., cx]
    parent = np.where((px[:, :1] >= 0), pos_xi[..., np.maximum(px, 0)], anchor)
    return child - parent


def pattern(s):
    """δξ_c, δξ_p on ξ_c, ξ_p, ρ_c, ρ_p (component by component) and on λ, μ; δρ_c, δρ_p on
    ξ_c, ξ_p (component by component) and μ; f on ξ_c, ξ_p; g on ξ_c, ξ_p, ρ_c, ρ_p."""
    cx, cp, px, pp, il, im = s[:6]
    for e in range(cx.shape[0]):
        ground = px[e, 0] < 0
        lm = [int(il[e]), int(im[e])]
        for k in range(2):
            xs = [int(cx[e, k])] + ([] if ground else [int(px[e, k])])
            ps = [int(cp[e, k])] + ([] if ground else [int(pp[e, k])])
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


def rows(graph, e):
    jt = graph.model.joints[e]
    lam, mu = f"λ[{jt.name}]", f"μ[{jt.name}]"
    c, mc = jt.child, _num(graph.mass[graph.jchild[e]])
    ground = graph.jparent[e] < 0
    p = jt.parent
    mp = None if ground else _num(graph.mass[graph.jparent[e]])

    def d(coord: str, when: str) -> str:
        if ground:
            a = graph.janchor[e][0 if coord == "x" else 1]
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
    yield f"f[{jt.name}]", (f"{d('x', '⁺')}² + {d('y', '⁺')}² − {d('x', '')}² − "
                            f"{d('y', '')}²")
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


TYPE = ElementType(schema=SCHEMA, name="rod_hinge", kind="joint", build=build, residual=residual,
                   jacobian=jacobian, pattern=pattern, rows=rows,
                   label=lambda graph, e: graph.model.joints[e].name, kinematics=kinematics,
                   doc="hinge of format 1: a massless rod of fixed length")
