"""Torsional spring-damper at a format-2 hinge (a 'Force'): a torque on the relative angle
θ = φ_child − φ_parent of the hinge's two rigid bodies (or a rigid body and ground).

The potential V = ½ k (θ − θ₀)² is not quadratic in the directors, so the midpoint rule
would not keep the energy. Over a step, for each body's director (d = d_n, d₊ = d_{n+1},
d̄ = (d + d₊)/2, Δd = d₊ − d, d̄⊥ = R d̄ its turn by +90°):

    a = d × d₊,  b = d·d₊,  Δφ = atan2(a, b)   (the exact turn of the director)
    G = (Δφ / a) d̄⊥,  and  d̄⊥·Δd = a  exactly,  so  G·Δd = Δφ  exactly

(Δφ/a → 1/b as a → 0: a series there, no 0/0). The relative turn is Δθ = Δφ_c − Δφ_p, the
step's mean angle θ̄ = θ_n + Δθ/2 with θ_n − θ₀ wrapped into [−π, π), and the torque
τ = k (θ̄ − θ₀) + c Δθ/Δt acts along G: rows δd_c += Δt τ G_c, δd_p −= Δt τ G_p. Its work
over the step is −τ Δθ: −ΔV exactly for the spring (ΔV = k (θ̄ − θ₀) Δθ = ½k[(θ₊ − θ₀)² −
(θ_n − θ₀)²]), −c Δθ²/Δt ≤ 0 for the damper (:func:`dissipation`). ``docs/derivation.md``
§17.

The wrap: the residual sees only the directors, so θ_n − θ₀ is taken in [−π, π): a spring
wound more than half a turn from its rest angle is not supported (its potential would jump
from one branch to the other). The run checks it (:func:`wound`, from the hinge's tracked,
unwrapped angle) and warns.

Struct of arrays ``(I, F)`` (n springs): ``I`` (n, 4) the director slots of the child
(DC, DC+1) and of the parent (DP, DP+1; −1: ground); ``F`` (n, 3): k (K, N m/rad), θ₀
(THETA0, rad), c (C, N m s/rad).
"""
from __future__ import annotations

import math

import numpy as np

from mbsim.elements.base import ElementType, Scale
from mbsim.model.types import GROUND

NAME = "torsional_spring"
TYPE_NAME = "torsional-spring"

DC, DP = 0, 2  # columns of I
K, THETA0, C = 0, 1, 2  # columns of F
SERIES = 1e-2  # |a| < SERIES b: Δφ/a by its series in x = a/b (truncation ~x¹⁰/11)


def _entries(model):
    return [f for f in model.forces if f.element == NAME]


def _joint(model, name):
    return [j for j in model.joints if j.name == name][0]


def build(model, layout):
    entries = _entries(model)
    n = len(entries)
    I = np.full((n, 4), -1, dtype=np.int64)
    F = np.zeros((n, 3))
    for i, f in enumerate(entries):
        p = f.params
        jt = _joint(model, p["joint"])
        I[i, DC:DC + 2] = layout.coordinates(jt.child)[0][2:4]
        if jt.parent != GROUND:
            I[i, DP:DP + 2] = layout.coordinates(jt.parent)[0][2:4]
        F[i, K], F[i, THETA0], F[i, C] = p["stiffness"], p["rest_angle"], p["damping"]
    return I, F


def start_and_turn(I, F, e, z, zn):
    """The relative angle at the step's start less the rest angle, wrapped into [−π, π)
    (the turns are not seen: the module docstring), and the step's exact turn
    Δθ = Δφ_c − Δφ_p (each Δφ = atan2(d_n × d₊, d_n · d₊))."""
    cx = zn[I[e, DC]]
    cy = zn[I[e, DC + 1]]
    px = 1.0
    py = 0.0
    if I[e, DP] >= 0:
        px = zn[I[e, DP]]
        py = zn[I[e, DP + 1]]
    w = math.atan2(px * cy - py * cx, px * cx + py * cy) - F[e, THETA0]
    w -= 2.0 * math.pi * math.floor(w / (2.0 * math.pi) + 0.5)
    turn = 0.0
    for side in range(2):
        c = DC + 2 * side
        if I[e, c] < 0:
            continue
        nx = zn[I[e, c]]
        ny = zn[I[e, c + 1]]
        qx = z[I[e, c]]
        qy = z[I[e, c + 1]]
        phi = math.atan2(nx * qy - ny * qx, nx * qx + ny * qy)
        turn += phi if side == 0 else -phi
    return w, turn


def factor(a, b):
    """f = atan2(a, b)/a (a series where a is small against b: no 0/0) and ∂f/∂a."""
    if b > 0.0 and abs(a) < SERIES * b:
        x = a / b
        x2 = x * x
        f = (1.0 - x2 * (1.0 / 3.0 - x2 * (1.0 / 5.0 - x2 * (1.0 / 7.0 - x2 / 9.0)))) / b
        fa = x * (-2.0 / 3.0 + x2 * (4.0 / 5.0 - x2 * (6.0 / 7.0 - x2 * 8.0 / 9.0))) / (b * b)
        return f, fa
    if a != 0.0:
        phi = math.atan2(a, b)
        return phi / a, (a * b / (a * a + b * b) - phi) / (a * a)
    return 0.0, 0.0  # a half turn in one step: no direction (not a step the scheme can take)


def residual(e, s, z, zn, t, dt, R):
    """δd_c += Δt τ G_c, δd_p −= Δt τ G_p (see the module docstring)."""
    I, F = s
    w, turn = start_and_turn(I, F, e, z, zn)
    tau = F[e, K] * (w + 0.5 * turn) + F[e, C] * turn / dt
    for side in range(2):
        c = DC + 2 * side
        if I[e, c] < 0:
            continue
        nx = zn[I[e, c]]
        ny = zn[I[e, c + 1]]
        qx = z[I[e, c]]
        qy = z[I[e, c + 1]]
        f, _fa = factor(nx * qy - ny * qx, nx * qx + ny * qy)
        h = dt * tau * f if side == 0 else -dt * tau * f
        # G = f d̄⊥, d̄⊥ = (−d̄_y, d̄_x)
        R[I[e, c]] -= h * 0.5 * (ny + qy)
        R[I[e, c + 1]] += h * 0.5 * (nx + qx)


def jacobian(e, s, z, zn, t, dt, J):
    """∂/∂d₊ of :func:`residual`: with σ = ±1 (child, parent), row block δd_s on column
    block d_t: Δt σ_s [G_s (∂τ/∂d_t)ᵀ + δ_st τ ∂G_s/∂d_s], ∂τ/∂d_t = (k/2 + c/Δt) σ_t ∇φ_t,
    ∇φ = (b ∇a − a ∇b)/(a² + b²), ∇a = R d (= (−d_y, d_x)), ∇b = d;
    ∂G/∂d₊ = d̄⊥ (f_a ∇a + f_b ∇b)ᵀ + ½ f R, f_b = −1/(a² + b²)."""
    if dt == 0.0:  # (the constraint rows' Jacobian alone: a diagnosis) no rows of its own
        return
    I, F = s
    w, turn = start_and_turn(I, F, e, z, zn)
    tau = F[e, K] * (w + 0.5 * turn) + F[e, C] * turn / dt
    kc = 0.5 * F[e, K] + F[e, C] / dt
    for rs in range(2):
        c = DC + 2 * rs
        if I[e, c] < 0:
            continue
        nx = zn[I[e, c]]
        ny = zn[I[e, c + 1]]
        qx = z[I[e, c]]
        qy = z[I[e, c + 1]]
        a = nx * qy - ny * qx
        b = nx * qx + ny * qy
        rr = a * a + b * b
        f, fa = factor(a, b)
        fb = -1.0 / rr
        gx = -0.5 * (ny + qy) * f  # G_s
        gy = 0.5 * (nx + qx) * f
        sg = 1.0 if rs == 0 else -1.0
        h = sg * dt
        # τ ∂G_s/∂d_s: d̄⊥ (f_a ∇a + f_b ∇b)ᵀ + ½ f R, ∇a = (−n_y, n_x), ∇b = (n_x, n_y)
        dfx = -fa * ny + fb * nx
        dfy = fa * nx + fb * ny
        mx = -0.5 * (ny + qy)
        my = 0.5 * (nx + qx)
        ix = I[e, c]
        iy = I[e, c + 1]
        J[ix, ix] += h * tau * (mx * dfx)
        J[ix, iy] += h * tau * (mx * dfy - 0.5 * f)
        J[iy, ix] += h * tau * (my * dfx + 0.5 * f)
        J[iy, iy] += h * tau * (my * dfy)
        for cs in range(2):
            k = DC + 2 * cs
            if I[e, k] < 0:
                continue
            ux = zn[I[e, k]]
            uy = zn[I[e, k + 1]]
            vx = z[I[e, k]]
            vy = z[I[e, k + 1]]
            a2 = ux * vy - uy * vx
            b2 = ux * vx + uy * vy
            r2 = a2 * a2 + b2 * b2
            st = kc / r2 if cs == 0 else -kc / r2
            # ∂τ/∂d_t = σ_t kc (b ∇a − a ∇b)/(a² + b²)
            tx = st * (-b2 * uy - a2 * ux)
            ty = st * (b2 * ux - a2 * uy)
            jx = I[e, k]
            jy = I[e, k + 1]
            J[ix, jx] += h * gx * tx
            J[ix, jy] += h * gx * ty
            J[iy, jx] += h * gy * tx
            J[iy, jy] += h * gy * ty


def dissipation(e, s, z, zn, t, dt):
    """Work the damper removes over the step, c Δθ²/Δt ≥ 0 (J)."""
    I, F = s
    if F[e, C] == 0.0:
        return 0.0
    _w, turn = start_and_turn(I, F, e, z, zn)
    return F[e, C] * turn * turn / dt


def relative_angle(s, xi):
    """θ − θ₀ wrapped into [−π, π) (…, n), from positions by ξ slot (the directors)."""
    I, F = s
    c = xi[..., I[:, DC:DC + 2]]
    ground = I[:, DP] < 0
    p = xi[..., np.maximum(I[:, DP:DP + 2], 0)]
    p = np.where(ground[:, None], np.array([1.0, 0.0]), p)
    theta = np.arctan2(p[..., 0] * c[..., 1] - p[..., 1] * c[..., 0],
                       p[..., 0] * c[..., 0] + p[..., 1] * c[..., 1])
    w = theta - F[:, THETA0]
    return w - 2.0 * np.pi * np.floor(w / (2.0 * np.pi) + 0.5)


def potential(s, xi):
    """½ k (θ − θ₀)² summed over the springs, per sample (θ − θ₀ wrapped, as the terms)."""
    w = relative_angle(s, xi)
    return np.sum(0.5 * s[1][:, K] * w * w, axis=-1)


def torque(s, xi):
    """The spring's torque on the child, −k (θ − θ₀) (…, n) (N m; the parent gets its
    opposite); the damper's part needs the step, not a sample."""
    return -s[1][:, K] * relative_angle(s, xi)


def wound(model, chunk_tracked, layout) -> list:
    """The springs whose hinge's tracked (unwrapped) angle went more than half a turn from
    the rest angle in the samples ``chunk_tracked`` (m, n_tracked): (name, largest |θ − θ₀|)."""
    out = []
    for f in _entries(model):
        if f.params["stiffness"] == 0.0:  # a damper alone: the wrap touches only the spring
            continue
        slot = layout.tracked(f.params["joint"])[0]
        worst = float(np.max(np.abs(chunk_tracked[:, slot] - f.params["rest_angle"]),
                             initial=0.0))
        if worst >= math.pi:
            out.append((f.name, worst))
    return out


def pattern(s):
    """δd_c, δd_p on d_c, d_p (both components)."""
    I = s[0]
    for e in range(I.shape[0]):
        cols = [int(v) for v in I[e, :] if v >= 0]
        for r in cols:
            for c in cols:
                yield r, c


def rows(graph, s, e):
    f = _entries(graph.model)[e]
    p = f.params
    jt = _joint(graph.model, p["joint"])
    tau = f"τ[{f.name}]"
    ends = [("+", jt.child)] + ([] if jt.parent == GROUND else [("−", jt.parent)])
    for sign, b in ends:
        yield f"δdx[{b}]", f"{sign} Δt {tau} Gx[{b}]"
        yield f"δdy[{b}]", f"{sign} Δt {tau} Gy[{b}]"
    yield f"δdx[{jt.child}]", (
        f"  where {tau} = {p['stiffness']:.6g} (θ̄ − {p['rest_angle']:.6g}) + "
        f"{p['damping']:.6g} Δθ/Δt, θ = angle of hinge '{jt.name}', Δθ = Δφ[{jt.child}]"
        + ("" if jt.parent == GROUND else f" − Δφ[{jt.parent}]")
        + ", Δφ = atan2(d × d⁺, d·d⁺), G = (Δφ/(d × d⁺)) R d̄ (G·Δd = Δφ exactly)")


def check(checker, name, entry):
    """A format-2 hinge between rigid bodies (or a rigid body and ground)."""
    path = ("forces", name)
    if checker.data.get("mbsim") != 2:
        checker.add(path + ("type",), "a torsional spring acts at a hinge of format 2 (rigid "
                    "bodies)", "write the file in format 2 ('mbsim: 2'), or use a "
                    "'spring-damper' between point masses")
        return
    if _check_joint(checker, path, entry, "hinge", "torsional spring",
                    "a torsional spring acts at a hinge's relative angle: name a hinge"):
        j = checker.joints[entry["joint"]]
        ends = [(j["child"], j["child_point"])] + ([] if j["parent"] == GROUND
                                                   else [(j["parent"], j["parent_point"])])
        if any(b not in checker.bodies for b, _pt in ends):
            return  # the joint's own check reports the unknown body
        # for the dt check (timescales): the inertia of the relative rotation about the hinge
        entry["_inertia"] = 1.0 / sum(1.0 / about(checker, b, pt) for b, pt in ends)
        entry["_bodies"] = [b for b, _pt in ends]


def about(checker, body, point) -> float:
    """The inertia (kg m²) of ``body`` about its ``point`` (a name or [a, b]): J + m |p|²."""
    b = checker.bodies[body]
    inertia = b["mass"] * b["length"] ** 2 / 12.0 if b["type"] == "bar" else b["inertia"]
    a = checker._point(body, point)
    return inertia + b["mass"] * (a[0] * a[0] + a[1] * a[1])


def _check_joint(checker, path, entry, wanted, what, remedy):
    """The entry's ``joint`` exists and is of a kind in ``wanted`` between rigid bodies."""
    from mbsim.model.validation import suggest

    joint = entry["joint"]
    if joint not in checker.joints:
        hinges = [n for n, j in checker.joints.items() if j["type"] in wanted]
        checker.add(path + ("joint",), f"unknown joint '{joint}'",
                    suggest(joint, checker.joints)
                    or (f"name a {' or '.join(wanted.split())}: {', '.join(hinges)}"
                        if hinges else f"add a {wanted} to 'joints' first"))
        return False
    kind = checker.joints[joint]["type"]
    if kind not in wanted.split():
        checker.add(path + ("joint",), f"'{joint}' is a {kind}: a {what} needs a "
                    f"{' or a '.join(wanted.split())}", remedy)
        return False
    j = checker.joints[joint]
    for key in ("child", "parent"):
        body = j[key]
        if body != GROUND and checker.is_point_mass(body):
            checker.add(path + ("joint",), f"'{joint}' holds point mass '{body}' (its "
                        f"{key}), which has no orientation: a {what} needs rigid bodies at "
                        "both ends (or ground)", f"make '{body}' 'type: rigid' or 'type: "
                        "bar'")
            return False
    return True


def bodies(entry):
    return []


def timescales(entry, masses):
    """The oscillation ω = √(k/J_h) of the hinge's relative rotation and the damper's decay
    rate c/J_h, J_h the inertia about the hinge stored by the check (the child's about its
    hinge point; with a body parent, 1/J_h = 1/J_child + 1/J_parent, each about the hinge:
    an estimate, exact for a body on a fixed pivot without gravity)."""
    p = entry.params
    inertia = p.get("_inertia")
    if not inertia:
        return []
    out = []
    if p["stiffness"] > 0:
        out.append(Scale("oscillation", math.sqrt(p["stiffness"] / inertia),
                         f"the oscillation of torsional spring '{entry.name}' at hinge "
                         f"'{p['joint']}'", "stiffness", tuple(p.get("_bodies", ()))))
    if p["damping"] > 0:
        out.append(Scale("decay", p["damping"] / inertia,
                         f"the damping of torsional spring '{entry.name}' at hinge "
                         f"'{p['joint']}'", "damping", tuple(p.get("_bodies", ()))))
    return out


SCHEMA = {
    "type": "object",
    "additionalProperties": False,
    "required": ["type", "joint", "stiffness"],
    "description": "A torsional spring-damper at a hinge (format 2): the torque "
                   "-stiffness (theta - rest_angle) - damping d(theta)/dt on the hinge's "
                   "child (the opposite on its parent), theta the hinge's angle "
                   "phi_child - phi_parent (energy-exact in the HWP scheme; at most half a "
                   "turn from rest_angle).",
    "properties": {
        "type": {"type": "string", "const": TYPE_NAME,
                 "description": f"The force type: '{TYPE_NAME}'."},
        "joint": {"type": "string", "description": "The hinge it acts at (between rigid "
                  "bodies or bars, or one and ground)."},
        "stiffness": {"$ref": "#/$defs/torsional_stiffness", "minimum": 0,
                      "description": "The stiffness k (N m/rad, >= 0, finite)."},
        "rest_angle": {"$ref": "#/$defs/angle", "default": 0,
                       "description": "The hinge angle theta0 at which the spring is "
                                      "relaxed (default 0). A plain number is in radians."},
        "damping": {"$ref": "#/$defs/torsional_damping", "minimum": 0, "default": 0,
                    "description": "The damping coefficient c (N m s/rad, >= 0, finite)."},
    },
}

TYPE = ElementType(schema=SCHEMA, collection="forces", type_name=TYPE_NAME, name=NAME,
                   kind="force", build=build, residual=residual, jacobian=jacobian,
                   pattern=pattern, rows=rows, dissipation=dissipation, potential=potential,
                   check=check, bodies=bodies, timescales=timescales, inline=False,
                   helpers=(start_and_turn, factor),
                   label=lambda graph, e: _entries(graph.model)[e].name,
                   reference="native",
                   doc="torsional spring-damper at a hinge (discrete gradient of the "
                   "relative angle, exact energy budget)")
