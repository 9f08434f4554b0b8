"""Linear spring-damper between two bodies, or a body and a fixed point (a 'Force').

With d = r_b − r_a (r_a the fixed point ``at`` when one end is ground), stiffness k, rest
length L₀ and damping coefficient c, the spring's potential is V = ½ k (|d| − L₀)² and the
damper's force on b is −c (u·e) e along e = d/|d| (u the relative velocity); a takes the
opposite force. Over a step both act through one scalar σ on the midpoint d̄:

    force on b = −σ d̄,   σ = k (1 − 2 L₀ / (|d₊| + |d|)) + c (d̄·Δd) / (Δt |d̄|²)

with d₊, d the ends of the step, Δd = d₊ − d. Rows: δξ_b += Δt σ d̄, δξ_a −= Δt σ d̄.

* The first term is the **discrete gradient** of V = U(½|d|²): with c = ½|d|²,
  (U(c₊) − U(c)) / (c₊ − c) = k (1 − 2L₀/(|d₊| + |d|)) exactly (the factor |d₊| − |d| cancels
  in closed form, so there is no 0/0 as c₊ → c and no threshold), and c₊ − c = d̄·Δd, so
  the spring's discrete work equals −ΔV exactly: energy stays conserved to round-off
  (``docs/derivation.md`` §9).
* The second is the damper on midpoint quantities: e = d̄/|d̄|, u = Δd/Δt (the step's mean
  relative velocity). It removes W = c (d̄·Δd)² / (Δt |d̄|²) ≥ 0 per step, exactly the
  decrease of the mechanical energy; :func:`dissipation` returns it for ``/energy/dissipated``.

Struct of arrays ``(I, F)`` (n springs): ``I`` (n, 4) the slots of body b's ξ (XB, XB+1)
and body a's (XA, XA+1; −1: the fixed point); ``F`` (n, 5) the fixed point (A, A+1, m),
k (K, N/m), L₀ (L0, m) and c (C, N s/m = kg/s).

The minimum-coordinate reference solver gets it as a generalised force (:func:`reference_force`:
the continuous force k(|d| − L₀) + c ḋ·e along e on the bodies, which the solver maps by Jᵀ;
``docs/derivation.md`` §10).
"""
from __future__ import annotations

import math

import numpy as np

from mbsim.elements.base import ElementType, Scale
from mbsim.model.types import GROUND, RigidBody

NAME = "spring_damper"


def _entries(model):
    return [f for f in model.forces if f.element == NAME]


XB, XA, DB, DA = 0, 2, 4, 6  # columns of I (DB, DA: directors of rigid ends, format 2)
A, K, L0, C, PB, PA = 0, 2, 3, 4, 5, 7  # columns of F (PB, PA: body points, format 2)


def build(model, layout):
    entries = _entries(model)
    n = len(entries)
    I = np.full((n, 8), -1, dtype=np.int64)
    F = np.zeros((n, 9))
    for i, f in enumerate(entries):
        p = f.params
        a, b = p["between"]
        if b == GROUND:  # the body end is b
            a, b = b, a
        I[i, XB:XB + 2] = layout.xi(layout.body(b))[:2]  # rigid: its centre of mass
        if a == GROUND:
            F[i, A:A + 2] = p["at"]
        else:
            I[i, XA:XA + 2] = layout.xi(layout.body(a))[:2]
        for end, d, pt in ((b, DB, PB), (a, DA, PA)):  # format 2: a rigid end's point
            if end == GROUND or not isinstance(model.bodies[layout.body(end)], RigidBody):
                continue
            I[i, d:d + 2] = layout.xi(layout.body(end))[2:4]
            F[i, pt:pt + 2] = body_point(model.bodies[layout.body(end)],
                                         (p.get("points") or {}).get(end, [0.0, 0.0]))
        F[i, K], F[i, L0], F[i, C] = p["stiffness"], p["rest_length"], p["damping"]
    return I, F


def body_point(body, point):
    """A point of a rigid body in its frame: a name, or [a, b] (m)."""
    if isinstance(point, str):
        return body.point(point)
    return (float(point[0]), float(point[1]))


def separations(I, F, e, z, zn):
    """d = P_b − P_a at the step's end (d₊) and start (d), its x and y: (d₊x, d₊y, dx, dy)."""
    ground = I[e, XA] < 0
    d1x = z[I[e, XB]]
    d1y = z[I[e, XB + 1]]
    d0x = zn[I[e, XB]]
    d0y = zn[I[e, XB + 1]]
    if ground:
        d1x -= F[e, A]
        d1y -= F[e, A + 1]
        d0x -= F[e, A]
        d0y -= F[e, A + 1]
    else:
        d1x -= z[I[e, XA]]
        d1y -= z[I[e, XA + 1]]
        d0x -= zn[I[e, XA]]
        d0y -= zn[I[e, XA + 1]]
    if I[e, DB] >= 0:  # a rigid end b (format 2): its point r + A d, A = [[a, −b], [b, a]]
        pa = F[e, PB]
        pb = F[e, PB + 1]
        d1x += pa * z[I[e, DB]] - pb * z[I[e, DB + 1]]
        d1y += pb * z[I[e, DB]] + pa * z[I[e, DB + 1]]
        d0x += pa * zn[I[e, DB]] - pb * zn[I[e, DB + 1]]
        d0y += pb * zn[I[e, DB]] + pa * zn[I[e, DB + 1]]
    if I[e, DA] >= 0:
        pa = F[e, PA]
        pb = F[e, PA + 1]
        d1x -= pa * z[I[e, DA]] - pb * z[I[e, DA + 1]]
        d1y -= pb * z[I[e, DA]] + pa * z[I[e, DA + 1]]
        d0x -= pa * zn[I[e, DA]] - pb * zn[I[e, DA + 1]]
        d0y -= pb * zn[I[e, DA]] + pa * zn[I[e, DA + 1]]
    return d1x, d1y, d0x, d0y


def residual(e, s, z, zn, t, dt, R):
    I, F = s
    ground = I[e, XA] < 0
    d1x, d1y, d0x, d0y = separations(I, F, e, z, zn)
    s1 = math.sqrt(d1x * d1x + d1y * d1y)
    s0 = math.sqrt(d0x * d0x + d0y * d0y)
    dbx = 0.5 * (d1x + d0x)
    dby = 0.5 * (d1y + d0y)
    sigma = F[e, K]
    if s1 + s0 > 0.0:
        sigma = F[e, K] * (1.0 - 2.0 * F[e, L0] / (s1 + s0))
    nn = dbx * dbx + dby * dby
    if nn > 0.0:
        sigma += F[e, C] * (dbx * (d1x - d0x) + dby * (d1y - d0y)) / (dt * nn)
    fx = dt * sigma * dbx
    fy = dt * sigma * dby
    R[I[e, XB]] += fx
    R[I[e, XB + 1]] += fy
    if not ground:
        R[I[e, XA]] -= fx
        R[I[e, XA + 1]] -= fy
    if I[e, DB] >= 0:  # the director rows: Aᵀ of the point's force
        R[I[e, DB]] += F[e, PB] * fx + F[e, PB + 1] * fy
        R[I[e, DB + 1]] += F[e, PB] * fy - F[e, PB + 1] * fx
    if I[e, DA] >= 0:
        R[I[e, DA]] -= F[e, PA] * fx + F[e, PA + 1] * fy
        R[I[e, DA + 1]] -= F[e, PA] * fy - F[e, PA + 1] * fx


def jacobian(e, s, z, zn, t, dt, J):
    """∂/∂z of :func:`residual`: d₊ depends on ξ_b (+1) and ξ_a (−1); ∂d̄/∂d₊ = ½."""
    I, F = s
    ground = I[e, XA] < 0
    d1x, d1y, d0x, d0y = separations(I, F, e, z, zn)
    s1 = math.sqrt(d1x * d1x + d1y * d1y)
    s0 = math.sqrt(d0x * d0x + d0y * d0y)
    dbx = 0.5 * (d1x + d0x)
    dby = 0.5 * (d1y + d0y)
    ddx = d1x - d0x
    ddy = d1y - d0y
    sigma = F[e, K]
    gx = 0.0  # ∂σ/∂d₊
    gy = 0.0
    if s1 + s0 > 0.0:
        sigma = F[e, K] * (1.0 - 2.0 * F[e, L0] / (s1 + s0))
        if s1 > 0.0:
            q = 2.0 * F[e, K] * F[e, L0] / ((s1 + s0) * (s1 + s0) * s1)
            gx += q * d1x
            gy += q * d1y
    nn = dbx * dbx + dby * dby
    if nn > 0.0:
        a = dbx * ddx + dby * ddy
        w = F[e, C] / (dt * nn)
        sigma += w * a
        # ∂a/∂d₊ = Δd/2 + d̄, ∂n/∂d₊ = d̄
        gx += w * (0.5 * ddx + dbx - a * dbx / nn)
        gy += w * (0.5 * ddy + dby - a * dby / nn)
    # ∂(Δt σ d̄_k)/∂d₊_m = Δt (d̄_k g_m + ½ σ δ_km)
    jxx = dt * (dbx * gx + 0.5 * sigma)
    jxy = dt * dbx * gy
    jyx = dt * dby * gx
    jyy = dt * (dby * gy + 0.5 * sigma)
    bx = I[e, XB]
    by = I[e, XB + 1]
    J[bx, bx] += jxx
    J[bx, by] += jxy
    J[by, bx] += jyx
    J[by, by] += jyy
    if not ground:
        ax = I[e, XA]
        ay = I[e, XA + 1]
        J[bx, ax] -= jxx
        J[bx, ay] -= jxy
        J[by, ax] -= jyx
        J[by, ay] -= jyy
        J[ax, bx] -= jxx
        J[ax, by] -= jxy
        J[ay, bx] -= jyx
        J[ay, by] -= jyy
        J[ax, ax] += jxx
        J[ax, ay] += jxy
        J[ay, ax] += jyx
        J[ay, ay] += jyy
    if I[e, DB] >= 0 or I[e, DA] >= 0:
        # format 2, a rigid end: with K the 2 × 2 block above and ∂d₊/∂q = E = [I, A_b, −I,
        # −A_a] over the local coordinates q = (r_b, d_b, r_a, d_a), the blocks E_lᵀ K E_m
        # not yet added (those with a director row or column). Column l of E: a unit
        # column for r, A's columns (a, b) and (−b, a) for d, negated for end a.
        for lx in range(8):
            side = lx // 4
            kx = lx % 4
            ri = I[e, 2 * side + kx] if kx < 2 else I[e, DB + 2 * side + kx - 2]
            if ri < 0:
                continue
            sx = 1.0 - 2.0 * side
            px_ = F[e, PB + 2 * side]
            pxb = F[e, PB + 2 * side + 1]
            ex0 = sx if kx == 0 else 0.0 if kx == 1 else sx * px_ if kx == 2 else -sx * pxb
            ex1 = 0.0 if kx == 0 else sx if kx == 1 else sx * pxb if kx == 2 else sx * px_
            for ly in range(8):
                sd = ly // 4
                ky = ly % 4
                if kx < 2 and ky < 2:
                    continue  # a position block: added above
                ci = I[e, 2 * sd + ky] if ky < 2 else I[e, DB + 2 * sd + ky - 2]
                if ci < 0:
                    continue
                sy = 1.0 - 2.0 * sd
                py_ = F[e, PB + 2 * sd]
                pyb = F[e, PB + 2 * sd + 1]
                ey0 = sy if ky == 0 else 0.0 if ky == 1 else sy * py_ if ky == 2 else -sy * pyb
                ey1 = 0.0 if ky == 0 else sy if ky == 1 else sy * pyb if ky == 2 else sy * py_
                J[ri, ci] += ex0 * (jxx * ey0 + jxy * ey1) + ex1 * (jyx * ey0 + jyy * ey1)


def dissipation(e, s, z, zn, t, dt):
    """Work the damper removes over the step, c (d̄·Δd)² / (Δt |d̄|²) ≥ 0 (J)."""
    I, F = s
    if F[e, C] == 0.0:
        return 0.0
    dbx = 0.5 * (z[I[e, XB]] + zn[I[e, XB]])
    dby = 0.5 * (z[I[e, XB + 1]] + zn[I[e, XB + 1]])
    ddx = z[I[e, XB]] - zn[I[e, XB]]
    ddy = z[I[e, XB + 1]] - zn[I[e, XB + 1]]
    if I[e, XA] < 0:
        dbx -= F[e, A]
        dby -= F[e, A + 1]
    else:
        dbx -= 0.5 * (z[I[e, XA]] + zn[I[e, XA]])
        dby -= 0.5 * (z[I[e, XA + 1]] + zn[I[e, XA + 1]])
        ddx -= z[I[e, XA]] - zn[I[e, XA]]
        ddy -= z[I[e, XA + 1]] - zn[I[e, XA + 1]]
    for side in range(2):  # format 2: a rigid end's arm A d (b: +, a: −)
        d = DB + 2 * side
        if I[e, d] < 0:
            continue
        sg = 1.0 - 2.0 * side
        pa = F[e, PB + 2 * side]
        pb = F[e, PB + 2 * side + 1]
        mx = 0.5 * (z[I[e, d]] + zn[I[e, d]])
        my = 0.5 * (z[I[e, d + 1]] + zn[I[e, d + 1]])
        qx = z[I[e, d]] - zn[I[e, d]]
        qy = z[I[e, d + 1]] - zn[I[e, d + 1]]
        dbx += sg * (pa * mx - pb * my)
        dby += sg * (pb * mx + pa * my)
        ddx += sg * (pa * qx - pb * qy)
        ddy += sg * (pb * qx + pa * qy)
    nn = dbx * dbx + dby * dby
    if not nn > 0.0:
        return 0.0
    a = dbx * ddx + dby * ddy
    return F[e, C] * a * a / (dt * nn)


def potential(s, xi):
    """½ k (|d| − L₀)² summed over the springs, per sample; ``xi`` (…, n_ξ) positions by ξ
    slot."""
    I, F = s
    xb, xa = I[:, XB:XB + 2], I[:, XA:XA + 2]
    rb = xi[..., xb]
    ra = np.where(xa >= 0, xi[..., np.maximum(xa, 0)], F[:, A:A + 2])
    if np.any(I[:, DB:DA + 2] >= 0):  # format 2: the rigid ends' points r + A d
        rb = rb + _arm(xi, I[:, DB:DB + 2], F[:, PB:PB + 2])
        ra = ra + _arm(xi, I[:, DA:DA + 2], F[:, PA:PA + 2])
    length = np.hypot(*np.moveaxis(rb - ra, -1, 0))
    return np.sum(0.5 * F[:, K] * (length - F[:, L0]) ** 2, axis=-1)


def _arm(xi, dslots, point):
    """A d (…, n, 2) of each end (zero where it has no director): A = [[a, −b], [b, a]]."""
    d = np.where(dslots >= 0, xi[..., np.maximum(dslots, 0)], 0.0)
    a, b = point[:, 0], point[:, 1]
    return np.stack([a * d[..., 0] - b * d[..., 1], b * d[..., 0] + a * d[..., 1]], axis=-1)


def reference_force(s, x, v):
    """The continuous spring-damper, for the reference ODE (independent of the terms above).

    ``x``, ``v`` (…, n_ξ): positions and velocities by ξ slot. With d = r_b − r_a, e = d/|d|
    and the tension T = k (|d| − L₀) + c ḋ·e, body b takes −T e and a takes +T e; the damper
    dissipates the power c (ḋ·e)² ≥ 0. Returns ``(f, power)``: (…, n_ξ) N and (…,) W. At
    |d| = 0 the direction is undefined and the force is taken as zero.
    """
    I, F = s
    f = np.zeros(np.shape(x))
    power = np.zeros(np.shape(x)[:-1])
    for e in range(I.shape[0]):
        b = I[e, XB:XB + 2]
        d = x[..., b] - F[e, A:A + 2] if I[e, XA] < 0 else x[..., b] - x[..., I[e, XA:XA + 2]]
        w = v[..., b] if I[e, XA] < 0 else v[..., b] - v[..., I[e, XA:XA + 2]]
        r = np.sqrt(np.sum(d * d, axis=-1))
        unit = np.divide(d, r[..., None], out=np.zeros_like(d), where=r[..., None] > 0.0)
        rate = np.sum(w * unit, axis=-1)  # ḋ·e, the rate of stretch
        force = -(F[e, K] * (r - F[e, L0]) + F[e, C] * rate)[..., None] * unit  # on b
        f[..., b] += force
        if I[e, XA] >= 0:
            f[..., I[e, XA:XA + 2]] -= force
        power = power + F[e, C] * rate * rate
    return f, power


def pattern(s):
    """δξ_b, δξ_a on ξ_b, ξ_a (both components)."""
    I = s[0]
    for e in range(I.shape[0]):
        ends = [int(v) for v in I[e, XB:XB + 2]] + \
            ([] if I[e, XA] < 0 else [int(v) for v in I[e, XA:XA + 2]]) + \
            [int(v) for v in I[e, DB:DA + 2] if v >= 0]  # format 2: rigid ends' directors
        for r in ends:
            for col in ends:
                yield r, col


def rows(graph, s, e):
    f = _entries(graph.model)[e]
    p = f.params
    a, b = p["between"]
    if b == GROUND:
        a, b = b, a
    k, L0, c = (f"{p[key]:.6g}" for key in ("stiffness", "rest_length", "damping"))
    sigma = f"σ[{f.name}]"
    for i, coord in enumerate(("x", "y")):
        if a == GROUND:
            v = p["at"][i]
            d = f"{coord}̄[{b}]" + ("" if v == 0 else f" − {v:.6g}" if v > 0 else f" + {-v:.6g}")
        else:
            d = f"{coord}̄[{b}] − {coord}̄[{a}]"
        yield f"δ{coord}[{b}]", f"+ Δt {sigma} ({d})"
        if a != GROUND:
            yield f"δ{coord}[{a}]", f"− Δt {sigma} ({d})"
    I = s[0]
    for name, d, sign in ((b, DB, "+"), (a, DA, "−")):  # format 2: a rigid end's point
        if I[e, d] >= 0:
            yield f"δdx[{name}]", f"{sign} Δt {sigma} (Aᵀ (P[{b}] − P[{a}])̄)x"
            yield f"δdy[{name}]", f"{sign} Δt {sigma} (Aᵀ (P[{b}] − P[{a}])̄)y"
    yield f"δx[{b}]", (f"  where {sigma} = {k} (1 − 2·{L0}/(|d⁺| + |d|)) + {c} (d̄·(d⁺ − d))"
                       f"/(Δt |d̄|²), d = r[{b}] − r[{a if a != GROUND else 'at'}]")


def check(checker, name, entry):
    """Both ends exist, are different and not both ground; ``at`` only with a ground end."""
    path = ("forces", name)
    ends = entry["between"]
    for i, end in enumerate(ends):
        if end != GROUND and end not in checker.bodies:
            checker.add(path + ("between", i), f"unknown body '{end}'",
                        f"use 'ground' or a body: {', '.join(checker.bodies)}")
    if ends[0] == ends[1]:
        checker.add(path + ("between",), f"the spring joins '{ends[0]}' to itself",
                    "give two different ends")
    if GROUND not in ends and "at" in checker.raw["forces"][name]:
        checker.add(path + ("at",), "'at' is only for a spring with a ground end",
                    "remove it, or make one end 'ground'", key=True)
    points = entry.get("points")
    if points is None:
        return
    if checker.data.get("mbsim") != 2:
        checker.add(path + ("points",), "'points' are for rigid bodies (format 2)",
                    "remove it: a point mass is held at its centre", key=True)
        return
    for body, point in points.items():
        if body not in ends or body == GROUND:
            checker.add(path + ("points", body), f"'{body}' is not an end of the spring",
                        f"give points of its ends: {', '.join(e for e in ends if e != GROUND)}"
                        " (a ground end is 'at')", key=True)
        elif body not in checker.bodies:
            continue  # reported above
        elif checker.is_point_mass(body):
            if isinstance(point, str) or any(float(v) != 0.0 for v in point):
                checker.add(path + ("points", body), f"'{body}' is a point mass: the spring "
                            "holds it at its centre", f"remove 'points.{body}', or make "
                            f"'{body}' 'type: rigid' with that point")
        elif isinstance(point, str) and point not in checker.points(body):
            from mbsim.model.validation import suggest

            checker.add(path + ("points", body), f"'{point}' is not a point of '{body}'",
                        suggest(point, checker.points(body)) or checker._points_of(body)
                        + f"; or give [a, b] (m, in the frame of '{body}')")


def bodies(entry):
    return [b for b in entry["between"] if b != GROUND]


def timescales(entry, masses):
    """The entry's axial oscillation ω = √(k/μ) and its damper's decay rate 1/τ = c/μ, with
    1/μ = 1/m_a + 1/m_b (1/m = 0 for ground): exact for two bodies (or one and ground) alone
    on the spring; in a scene, they add up per body (``docs/derivation.md`` §8a)."""
    p = entry.params
    ends = tuple(end for end in p["between"] if end != GROUND)
    pair = " and ".join(f"'{end}'" for end in ends) + (" against ground" if len(ends) < 2
                                                        else "")
    inverse = sum(1.0 / masses[end] for end in ends)  # 1/μ
    out = []
    if p["stiffness"] > 0:
        out.append(Scale("oscillation", math.sqrt(p["stiffness"] * inverse),
                         f"the axial oscillation of spring '{entry.name}' ({pair})",
                         "stiffness", ends))
    if p["damping"] > 0:
        out.append(Scale("decay", p["damping"] * inverse,
                         f"the damping of spring '{entry.name}' ({pair})", "damping", ends))
    return out


def length(s):
    return float(np.max(s[1][:, L0], initial=0.0))


SCHEMA = {
    "type": "object",
    "additionalProperties": False,
    "required": ["type", "between", "stiffness"],
    "description": "A linear spring-damper between two bodies, or a body and a fixed point "
                   "`at` (one end 'ground'): potential 1/2 stiffness (|d| - rest_length)^2 "
                   "and a damping force -damping (u.e) e along the spring (energy-exact in "
                   "the HWP scheme; a generalised force in --method reference).",
    "properties": {
        "type": {"type": "string", "const": "spring-damper",
                 "description": "The force type: 'spring-damper'."},
        "between": {"type": "array", "items": {"type": "string"}, "minItems": 2,
                    "maxItems": 2, "description": "The two ends: body names, or one body and "
                    "'ground' (the fixed point `at`)."},
        "at": {"type": "array", "description": "The fixed point [x, y] of a spring with a "
               "ground end.", "x-unit": "m", "items": {"$ref": "#/$defs/length"},
               "minItems": 2, "maxItems": 2, "default": [0, 0]},
        "stiffness": {"$ref": "#/$defs/stiffness", "minimum": 0,
                      "description": "The stiffness k (>= 0, finite)."},
        "rest_length": {"$ref": "#/$defs/length", "minimum": 0, "default": 0,
                        "description": "The rest length L0 (>= 0)."},
        "damping": {"$ref": "#/$defs/damping", "minimum": 0, "default": 0,
                    "description": "The damping coefficient c (>= 0, finite)."},
        "points": {"type": "object", "description": "Format 2: where the spring is attached "
                   "on its rigid ends, by body name: a point name or [a, b] in the body's "
                   "frame (default: the centre of mass).",
                   "additionalProperties": {"anyOf": [
                       {"type": "string"},
                       {"type": "array", "x-unit": "m", "items": {"$ref": "#/$defs/length"},
                        "minItems": 2, "maxItems": 2}]}},
    },
}

TYPE = ElementType(schema=SCHEMA, collection="forces", type_name="spring-damper", name=NAME,
                   kind="force", build=build, residual=residual, jacobian=jacobian,
                   pattern=pattern, rows=rows, dissipation=dissipation, potential=potential,
                   check=check, bodies=bodies, length=length, timescales=timescales,
                   inline=False, helpers=(separations,),
                   label=lambda graph, e: _entries(graph.model)[e].name,
                   reference="force", reference_force=reference_force,
                   doc="linear spring-damper (discrete gradient, exact energy budget)")
