"""Drives of format 2: prescribed motion as rheonomic constraints (``docs/derivation.md`` §16).

A drive holds one coordinate to a function of time: a hinge's angle θ(t) (a motor in
position mode; in speed mode θ(t) = θ₀ + ∫ω), a slider's displacement s(t), or a body
point on a path (x(t), y(t)) (two rows). In the natural coordinates q = (r_c, d_c, r_p, d_p)
of the two bodies (or the one body of a path) each row is

    f(q, t) = w₁(t) F₁(q) + w₂(t) F₂(q) + w₀(t)

with F₁, F₂ quadratic forms ½qᵀHq + bᵀq + c built once from the geometry (a ground parent
and a point mass's director folded in, as for the sliders of §13):

* angle:        F₁ = d_p × d_c,  F₂ = d_p · d_c,  w₁ = cos θ(t), w₂ = −sin θ(t), w₀ = 0, so
                f = sin(φ_c − φ_p − θ(t)) for unit directors;
* displacement: F₁ = u(d_p)·(P_c − O) (a weld's third row), w₁ = 1, w₂ = 0, w₀ = −s(t);
* path (x, y):  F₁ = P_x(q) (or P_y), linear, w₁ = 1, w₂ = 0, w₀ = −x(t) (or −y(t)).

The momentum constraint is the rate of f: g = f_q M⁻¹ρ + f_t with
f_t = ẇ₁F₁ + ẇ₂F₂ + ẇ₀. Over a step the δξ and δρ rows are evaluated at the midpoint (q̄, ρ̄,
t̄ = t_n + Δt/2), f and g at the end (q⁺, ρ⁺, t_{n+1}), so the driven coordinate is exact at
every step end whatever Δt (it is kinematics). The multiplier λ of a row is the generalised
force the drive applies: for an angle the torque on the child (its parent gets −λ), for a
displacement the force along the axis, for a path the force on the point (λ_x, λ_y).

The work a drive puts in over a step is what its rows add to the momentum balance, taken
along the step: W = Δq·(f_q λ + g_q μ) + Δρ·(g_ρ μ) (its ``work``), which makes the energy
budget total − input + dissipated = E(0) exact to round-off (§16).

Struct of arrays ``(I, F)`` (n drives): ``I`` (n, 23) int64: per end (side 0 the child or
the path's body, side 1 the parent; columns 8·side + …) the body's ξ slots (X..X+3) and ρ
slots (P..P+3), −1 for ground or a point mass's director; the λ and μ slots of its rows
(IL, IL+1, IM, IM+1), its number of rows (NR), each row's kind (KIND, KIND+1: ANGLE or
LINEAR) and the column of ``F`` where each row's time function starts (FN, FN+1). ``F``
(n, PROG + the longest programs): the masses and inertias of the ends (MC, JCC, MP, JP; 1 where there
is none), a length (ELL, m) and a speed (SPEED, m/s) for the scales, then per row k at
ROW + ROWLEN·k the forms F₁ and F₂: H (8 × 8), b (8), c each, then from PROG the rows'
time functions (:mod:`mbsim.elements.timefn` programs). Two arrays, as every type's: a third
measured 4 % slower on the four-bar, which has no drive (numba passes every array of every
type to the step's Newton solve).
"""
from __future__ import annotations

import math

import numpy as np

from mbsim.elements import timefn
from mbsim.elements.base import ElementType, Slots
from mbsim.elements.prismatic import folded, form_pattern, forms, place_ends
from mbsim.elements.timefn import evaluate
from mbsim.model.types import GROUND, Prismatic

NAME = "drive"

X, P, IL, IM, NR, KIND, FN = 0, 4, 16, 18, 20, 21, 23  # columns of I (X, P: plus 8·side)
NI = 25
ANGLE, LINEAR = 0, 1  # row kinds
MC, JCC, MP, JP, ELL, SPEED, ROW = 0, 1, 2, 3, 4, 5, 6  # columns of F
H, B, C, FORM = 0, 64, 72, 73  # offsets inside one form's block
ROWLEN = 2 * FORM
PROG = ROW + 2 * ROWLEN  # where its rows' time functions start


from mbsim.elements.revolute import POINT_REF  # noqa: E402  (one definition of a point)

SCHEMA = {
    "type": "object",
    "additionalProperties": False,
    "description": "A drive: prescribed motion. Either a joint's coordinate as a function "
                   "of time ('joint' with one of 'angle' or 'rate' for a hinge — a motor in "
                   "position or speed mode — or 'displacement' or 'displacement_rate' for a "
                   "slider or pin-slot), or a free body's point on a path ('body', 'point', "
                   "'x', 'y'). A function of time is a number or quantity (a constant), a "
                   "mapping naming its kind (sine, ramp, smooth_step, polynomial, table) or "
                   "a list of those (their sum). At t_start the drive sets the coordinate "
                   "and its rate (an initial value that differs is an error). Its results: "
                   "drives/<name>/force (the torque or force it applies), power, work.",
    "properties": {
        "joint": {"type": "string", "description": "The driven joint."},
        "angle": {"$ref": "#/$defs/function_angle", "description": "A hinge's angle "
                  "phi_child - phi_parent as a function of time (rad; position mode)."},
        "rate": {"$ref": "#/$defs/function_angular_rate", "description": "A hinge's angular "
                 "rate as a function of time (rad/s; speed mode: the angle is its integral "
                 "from the initial angle)."},
        "displacement": {"$ref": "#/$defs/function_length", "description": "A slider's or "
                         "pin-slot's displacement along its axis as a function of time (m)."},
        "displacement_rate": {"$ref": "#/$defs/function_velocity", "description": "A "
                              "slider's or pin-slot's rate along its axis (m/s; speed mode)."},
        "body": {"type": "string", "description": "The body whose point follows a path (a "
                 "free body: no joint holds it)."},
        "point": dict(POINT_REF, description="The body's point on the path (default its "
                      "centre of mass)."),
        "x": {"$ref": "#/$defs/function_length", "description": "The point's x (m) as a "
              "function of time."},
        "y": {"$ref": "#/$defs/function_length", "description": "The point's y (m) as a "
              "function of time."},
    },
}


def instances(model):
    return list(model.drives)


def slots(model):
    """One constraint pair per driven coordinate: one row for an angle or a displacement,
    two for a path."""
    drives = instances(model)
    return Slots(tuple(d.name for d in drives),
                 constraints=tuple(2 if d.kind == "path" else 1 for d in drives))


def _zero_form():
    return np.zeros((8, 8)), np.zeros(8), 0.0


def _angle_forms():
    """F₁ = d_p × d_c, F₂ = d_p · d_c in q = (r_c, d_c, r_p, d_p)."""
    dc, dp = slice(2, 4), slice(6, 8)
    cross = np.zeros((8, 8))
    cross[dp, dc] = [[0.0, 1.0], [-1.0, 0.0]]
    cross[dc, dp] = cross[dp, dc].T
    dot = np.zeros((8, 8))
    dot[dp, dc] = np.eye(2)
    dot[dc, dp] = np.eye(2)
    return [(cross, np.zeros(8), 0.0), (dot, np.zeros(8), 0.0)]


def _path_forms(point):
    """P_x and P_y of the body's point (a, b): P = r + a d + b R d (linear)."""
    a, b = point
    fx = np.zeros(8)
    fy = np.zeros(8)
    fx[[0, 2, 3]] = 1.0, a, -b
    fy[[1, 2, 3]] = 1.0, b, a
    return [[(np.zeros((8, 8)), fx, 0.0), _zero_form()],
            [(np.zeros((8, 8)), fy, 0.0), _zero_form()]]


def _rows(model, d):
    """Per row: (kind, [F₁, F₂]) before folding, the ends [(side, body name)], and whether
    the parent is ground."""
    if d.kind == "path":
        return [(LINEAR, f) for f in _path_forms(d.point)], [(0, d.body)], True
    jt = model.joints[model.joint_index(d.joint)]
    ends = [(0, jt.child)] + ([] if jt.parent == GROUND else [(1, jt.parent)])
    if d.kind == "angle":
        return [(ANGLE, _angle_forms())], ends, jt.parent == GROUND
    # the displacement along the line: a weld's third row of the same slider
    along = Prismatic(name=jt.name, parent=jt.parent, child=jt.child,
                      parent_point=jt.parent_point, axis=jt.axis, child_point=jt.child_point,
                      locked=False, fixed=True)
    f_along = forms(along)[1]  # its rows: on the line, along the line
    return [(LINEAR, [f_along, _zero_form()])], ends, jt.parent == GROUND


def build(model, layout):
    drives = instances(model)
    n = len(drives)
    I = np.full((n, NI), -1, dtype=np.int64)
    width = max([sum(np.size(p) for p in d.programs) for d in drives], default=0)
    F = np.zeros((n, PROG + width))
    for j, d in enumerate(drives):
        offset = PROG
        rows, ends, ground = _rows(model, d)
        F[j, MC:JP + 1] = 1.0
        points, ell, speed = place_ends(model, layout, I, F, j, ends, f"drive '{d.name}'")
        F[j, ELL] = ell or 1.0
        F[j, SPEED] = speed
        lam, mu = layout.constraint_slots(d.name)
        I[j, IL:IL + len(lam)], I[j, IM:IM + len(mu)] = lam, mu
        I[j, NR] = len(rows)
        for k, (kind, pair) in enumerate(rows):
            I[j, KIND + k] = kind
            I[j, FN + k] = offset
            prog = np.asarray(d.programs[k], dtype=np.float64)
            F[j, offset:offset + prog.shape[0]] = prog
            offset += prog.shape[0]
            for m, (h, b, c) in enumerate(pair):
                h, b, c = folded(h, b, c, points, ground)
                base = ROW + ROWLEN * k + FORM * m
                F[j, base + H:base + B] = h.ravel()
                F[j, base + B:base + C] = b
                F[j, base + C] = c
    return I, F


# The weights of a row at time t: (w₁, w₂, w₀) and their rates.
def weights(kind, P, o, t):
    v, dv, _ddv = evaluate(P, o, t)
    if kind == ANGLE:
        c = math.cos(v)
        s = math.sin(v)
        return c, -s, 0.0, -s * dv, -c * dv, 0.0
    return 1.0, 0.0, -v, 0.0, 0.0, -dv


def gradients(I, F, e, b1, l, nl, z, zn, a1, a2):
    """For the row whose forms start at column ``b1`` and local coordinate ``l``: the
    gradients (H₁q̄ + b₁)_l, (H₂q̄ + b₂)_l at the midpoint, (H₁q⁺ + b₁)_l, (H₂q⁺ + b₂)_l at
    the end, and (H̄ v̄)_l with H̄ = a₁H₁ + a₂H₂, v̄ = M⁻¹ρ̄ (what residual, work and kinematics
    share; the Jacobian needs each m on its own)."""
    b2 = b1 + FORM
    g1_bar = F[e, b1 + B + l]
    g2_bar = F[e, b2 + B + l]
    g1 = F[e, b1 + B + l]
    g2 = F[e, b2 + B + l]
    hv_bar = 0.0
    for m in range(nl):
        h1 = F[e, b1 + H + 8 * l + m]
        h2 = F[e, b2 + H + 8 * l + m]
        if h1 != 0.0 or h2 != 0.0:
            xm = I[e, 8 * (m // 4) + m % 4]
            if xm < 0:
                continue
            pm = I[e, 8 * (m // 4) + 4 + m % 4]
            wm = 1.0 / F[e, 2 * (m // 4) + (m % 4) // 2]
            qb = 0.5 * (z[xm] + zn[xm])
            g1_bar += h1 * qb
            g2_bar += h2 * qb
            g1 += h1 * z[xm]
            g2 += h2 * z[xm]
            hv_bar += (a1 * h1 + a2 * h2) * wm * 0.5 * (z[pm] + zn[pm])
    return g1_bar, g2_bar, g1, g2, hv_bar


def residual(e, s, z, zn, t, dt, R):
    """Rows of drive ``e`` (§16): with the weights at t̄ = t + Δt/2 and H̄ = w̄₁H₁ + w̄₂H₂,
    ∇̄ = H̄q̄ + w̄₁b₁ + w̄₂b₂, ∇'̄ = ẇ̄₁(H₁q̄ + b₁) + ẇ̄₂(H₂q̄ + b₂): δξ −= Δt (∇̄ λ + (H̄ v̄ + ∇'̄) μ),
    δρ += Δt M⁻¹∇̄ μ; at t⁺ = t + Δt: f = w₁F₁(q⁺) + w₂F₂(q⁺) + w₀,
    g = ∇⁺·M⁻¹ρ⁺ + ẇ₁F₁(q⁺) + ẇ₂F₂(q⁺) + ẇ₀."""
    I, F = s
    Pr = F[e]  # its time functions' programs, at the end of its row
    nl = 8 if I[e, 8 + X] >= 0 else 4
    tm = t + 0.5 * dt
    tp = t + dt
    for k in range(I[e, NR]):
        kind = I[e, KIND + k]
        o = I[e, FN + k]
        a1, a2, a0, da1, da2, da0 = weights(kind, Pr, o, tm)
        c1, c2, c0, dc1, dc2, dc0 = weights(kind, Pr, o, tp)
        b1 = ROW + ROWLEN * k
        b2 = b1 + FORM
        lam = z[I[e, IL + k]]
        mu = z[I[e, IM + k]]
        f1 = F[e, b1 + C]
        f2 = F[e, b2 + C]
        g = 0.0
        for l in range(nl):
            il = I[e, 8 * (l // 4) + l % 4]
            if il < 0:
                continue
            ip = I[e, 8 * (l // 4) + 4 + l % 4]
            w = 1.0 / F[e, 2 * (l // 4) + (l % 4) // 2]
            g1_bar, g2_bar, g1, g2, hv_bar = gradients(I, F, e, b1, l, nl, z, zn, a1, a2)
            grad_bar = a1 * g1_bar + a2 * g2_bar
            R[il] -= dt * (grad_bar * lam + (hv_bar + da1 * g1_bar + da2 * g2_bar) * mu)
            R[ip] += dt * w * grad_bar * mu
            f1 += (0.5 * (g1 - F[e, b1 + B + l]) + F[e, b1 + B + l]) * z[il]
            f2 += (0.5 * (g2 - F[e, b2 + B + l]) + F[e, b2 + B + l]) * z[il]
            g += (c1 * g1 + c2 * g2) * w * z[ip]
        R[I[e, IL + k]] += c1 * f1 + c2 * f2 + c0
        R[I[e, IM + k]] += g + dc1 * f1 + dc2 * f2 + dc0


def jacobian(e, s, z, zn, t, dt, J):
    """∂/∂z of :func:`residual` (∂q̄/∂q⁺ = ∂ρ̄/∂ρ⁺ = ½): δξ_l on ξ_m −½Δt (H̄_lm λ +
    (ẇ̄₁H₁ + ẇ̄₂H₂)_lm μ), on ρ_m −½Δt H̄_lm w_m μ, on λ −Δt ∇̄_l, on μ −Δt (H̄v̄ + ∇'̄)_l; δρ_l on
    ξ_m ½Δt w_l H̄_lm μ, on μ Δt w_l ∇̄_l; f on ξ_l ∇⁺_l; g on ξ_l (H⁺M⁻¹ρ⁺ + ∇'⁺)_l, on ρ_l
    w_l ∇⁺_l."""
    I, F = s
    Pr = F[e]  # its time functions' programs, at the end of its row
    nl = 8 if I[e, 8 + X] >= 0 else 4
    tm = t + 0.5 * dt
    tp = t + dt
    for k in range(I[e, NR]):
        kind = I[e, KIND + k]
        o = I[e, FN + k]
        a1, a2, a0, da1, da2, da0 = weights(kind, Pr, o, tm)
        c1, c2, c0, dc1, dc2, dc0 = weights(kind, Pr, o, tp)
        b1 = ROW + ROWLEN * k
        b2 = b1 + FORM
        il_ = I[e, IL + k]
        im_ = I[e, IM + k]
        lam = z[il_]
        mu = z[im_]
        for l in range(nl):
            xl = I[e, 8 * (l // 4) + l % 4]
            if xl < 0:
                continue
            pl = I[e, 8 * (l // 4) + 4 + l % 4]
            w = 1.0 / F[e, 2 * (l // 4) + (l % 4) // 2]
            g1_bar = F[e, b1 + B + l]
            g2_bar = F[e, b2 + B + l]
            g1 = F[e, b1 + B + l]
            g2 = F[e, b2 + B + l]
            hv_bar = 0.0
            hv = 0.0
            for m in range(nl):
                h1 = F[e, b1 + H + 8 * l + m]
                h2 = F[e, b2 + H + 8 * l + m]
                if h1 != 0.0 or h2 != 0.0:
                    xm = I[e, 8 * (m // 4) + m % 4]
                    pm = I[e, 8 * (m // 4) + 4 + m % 4]
                    wm = 1.0 / F[e, 2 * (m // 4) + (m % 4) // 2]
                    qb = 0.5 * (z[xm] + zn[xm])
                    g1_bar += h1 * qb
                    g2_bar += h2 * qb
                    g1 += h1 * z[xm]
                    g2 += h2 * z[xm]
                    hbar = a1 * h1 + a2 * h2
                    hplus = c1 * h1 + c2 * h2
                    hv_bar += hbar * wm * 0.5 * (z[pm] + zn[pm])
                    hv += hplus * wm * z[pm]
                    J[xl, xm] -= 0.5 * dt * (hbar * lam + (da1 * h1 + da2 * h2) * mu)
                    J[xl, pm] -= 0.5 * dt * hbar * wm * mu
                    J[pl, xm] += 0.5 * dt * w * hbar * mu
            grad_bar = a1 * g1_bar + a2 * g2_bar
            J[xl, il_] -= dt * grad_bar
            J[xl, im_] -= dt * (hv_bar + da1 * g1_bar + da2 * g2_bar)
            J[pl, im_] += dt * w * grad_bar
            J[il_, xl] += c1 * g1 + c2 * g2
            J[im_, xl] += hv + dc1 * g1 + dc2 * g2
            J[im_, pl] += w * (c1 * g1 + c2 * g2)


def work(e, s, z, zn, t, dt):
    """The work drive ``e`` puts in over the step (J): Δq·(∇̄ λ + (H̄v̄ + ∇'̄) μ) + Δρ·M⁻¹∇̄ μ,
    i.e. (Δρ·r_ρ − Δq·r_ξ)/Δt of what its rows r add to R (§16)."""
    I, F = s
    Pr = F[e]  # its time functions' programs, at the end of its row
    nl = 8 if I[e, 8 + X] >= 0 else 4
    tm = t + 0.5 * dt
    out = 0.0
    for k in range(I[e, NR]):
        kind = I[e, KIND + k]
        o = I[e, FN + k]
        a1, a2, a0, da1, da2, da0 = weights(kind, Pr, o, tm)
        b1 = ROW + ROWLEN * k
        lam = z[I[e, IL + k]]
        mu = z[I[e, IM + k]]
        for l in range(nl):
            il = I[e, 8 * (l // 4) + l % 4]
            if il < 0:
                continue
            ip = I[e, 8 * (l // 4) + 4 + l % 4]
            w = 1.0 / F[e, 2 * (l // 4) + (l % 4) // 2]
            g1_bar, g2_bar, _g1, _g2, hv_bar = gradients(I, F, e, b1, l, nl, z, zn, a1, a2)
            grad_bar = a1 * g1_bar + a2 * g2_bar
            out += (z[il] - zn[il]) * (grad_bar * lam
                                       + (hv_bar + da1 * g1_bar + da2 * g2_bar) * mu)
            out += (z[ip] - zn[ip]) * w * grad_bar * mu
    return out


def pattern(s):
    """Per row, as a slider's (:func:`mbsim.elements.prismatic.form_pattern`), where either
    of its two forms may write."""
    I, F = s[0], s[1]
    for e in range(I.shape[0]):
        nl = 8 if I[e, 8 + X] >= 0 else 4
        for k in range(int(I[e, NR])):
            b1 = ROW + ROWLEN * k
            h = (np.abs(F[e, b1 + H:b1 + B]) + np.abs(F[e, b1 + FORM + H:b1 + FORM + B])
                 ).reshape(8, 8)
            b = np.abs(F[e, b1 + B:b1 + C]) + np.abs(F[e, b1 + FORM + B:b1 + FORM + C])
            yield from form_pattern(I, e, nl, h, b, int(I[e, IL + k]), int(I[e, IM + k]))


def kinematics(e, s, z, zn, t, h, theta_prev, omega_prev, theta, omega):
    """A drive tracks nothing; returns how far its rows are from holding at t + h (m: an
    angle row's |f| = |sin(θ − θ(t))| times the drive's length)."""
    I, F = s
    Pr = F[e]  # its time functions' programs, at the end of its row
    nl = 8 if I[e, 8 + X] >= 0 else 4
    worst = 0.0
    for k in range(I[e, NR]):
        c1, c2, c0, dc1, dc2, dc0 = weights(I[e, KIND + k], Pr, I[e, FN + k], t + h)
        b1 = ROW + ROWLEN * k
        b2 = b1 + FORM
        f = c1 * F[e, b1 + C] + c2 * F[e, b2 + C] + c0
        for l in range(nl):
            xl = I[e, 8 * (l // 4) + l % 4]
            if xl < 0:
                continue
            _a, _b, g1, g2, _hv = gradients(I, F, e, b1, l, nl, z, z, c1, c2)
            q1 = 0.5 * (g1 + F[e, b1 + B + l])  # (½H₁q⁺ + b₁)_l
            q2 = 0.5 * (g2 + F[e, b2 + B + l])
            f += (c1 * q1 + c2 * q2) * z[xl]
        v = abs(f) * (F[e, ELL] if I[e, KIND + k] == ANGLE else 1.0)
        if v > worst:
            worst = v
    return worst


def scales(s, scene, zscale, rscale):
    """An angle row: λ a torque (the child's carried weight and inertia force times ℓ),
    μ an angular momentum m v ℓ, f of size 1 (rad), g a rate v/ℓ; a linear row: λ a force
    m (|g| + v²/ℓ), μ a momentum m v, f a distance ℓ, g a speed v."""
    I, F = s[0], s[1]
    for e in range(I.shape[0]):
        ell = F[e, ELL]
        v = max(scene.speed, F[e, SPEED])
        force = max(scene.carried[I[e, X]], F[e, MC]) * (scene.gravity + v * v / ell)
        for k in range(I[e, NR]):
            il, im = I[e, IL + k], I[e, IM + k]
            if I[e, KIND + k] == ANGLE:
                zscale[il], zscale[im] = force * ell, F[e, MC] * v * ell
                rscale[il], rscale[im] = 1.0, v / ell
            else:
                zscale[il], zscale[im] = force, F[e, MC] * v
                rscale[il], rscale[im] = ell, v


def _name(graph, e):
    return graph.layout.instances[NAME][e]


def rows(graph, s, e):
    """Its rows as ``mbsim graph`` prints them: the constraint and what it drives."""
    d = graph.model.drives[e]
    what = {"angle": f"angle of hinge {d.joint}", "displacement":
            f"displacement of {d.joint}", "path": f"point {d.point} of {d.body}"}[d.kind]
    keys = ("x", "y") if d.kind == "path" else (d.kind,)
    tag = [""] if len(keys) == 1 else ["1", "2"]
    for k, key in enumerate(keys):
        if d.mode == "rate":
            (rate_key, spec), = d.spec.items()
            fn = f"its start + ∫ ({timefn.describe(spec)}) dt"
        else:
            fn = timefn.describe(d.spec[key])
        lhs = {"angle": "sin(φc − φp − θ(t))", "displacement": "u·(Pc − O) − s(t)",
               "path": f"P{key} − {key}(t)"}[d.kind]
        sym = {"angle": "θ", "displacement": "s"}.get(d.kind, key)
        yield f"f{tag[k]}[{d.name}]", f"{lhs}⁺ with {sym}(t) = {fn} ({what})"
        yield f"g{tag[k]}[{d.name}]", f"d/dt of f{tag[k]}: f_q M⁻¹ρ⁺ + f_t"


def timescales(d, masses):
    """The fastest sine of the motion drive ``d`` prescribes: the step must follow it (the dt
    check, ``docs/derivation.md`` §8a); in speed mode its rate's is the angle's."""
    from mbsim.elements.base import Scale

    keys = ("x", "y") if d.kind == "path" else (next(iter(d.spec)),)
    out = []
    for key, program in zip(keys, d.programs):
        omega = abs(timefn.fastest(program))
        if omega > 0.0:
            out.append(Scale("oscillation", omega, f"the motion drive '{d.name}' prescribes "
                             f"({key}: a sine of ω = {omega:.3g} rad/s)", key, ()))
    return out


def force(s, z):
    """The drive's multipliers (…, n, 2): an angle's torque on the child (N m) and 0, a
    displacement's force along the axis (N) and 0, a path's force on the point (N)."""
    I = s[0]
    n = I.shape[0]
    out = np.zeros(z.shape[:-1] + (n, 2))
    for e in range(n):
        for k in range(int(I[e, NR])):
            out[..., e, k] = z[..., int(I[e, IL + k])]
    return out


TYPE = ElementType(
    name=NAME, kind="drive", build=build, residual=residual, jacobian=jacobian,
    pattern=pattern, rows=rows, kinematics=kinematics, work=work, slots=slots,
    scales=scales, derived={"force": force}, schema=SCHEMA, collection="drives",
    inline=False, noun="drives",
    helpers=(weights, gradients), label=_name, timescales=timescales,
    reference="native",  # the DAE of the reference models it (dae_rigid, rigid_forces)
    doc="drive of format 2: a hinge angle, slider displacement or body point prescribed "
    "in time (a rheonomic constraint)")
