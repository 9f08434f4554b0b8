"""Slider (prismatic joint), pin-slot and weld of format 2: a point of the child body moves
along a line fixed in the parent body (or in ground); a slider also locks the relative
rotation; a weld holds the point at the line's point too, so the two bodies move as one
(the paper's Table 1, 'Joint' column).

In natural coordinates (docs/derivation.md §11, §13) both rows are *quadratic* in the local
coordinates q = (r_c, d_c, r_p, d_p) ∈ R⁸ of the two bodies:

    on the line:      f₁ = n(d_p) · (P_c − O(r_p, d_p))       n = A_n d_p, O = r_p + A_o d_p
    rotation locked:  f₂ = (R R(φ₀) d_p) · d_c               (slider, weld)
    along the line:   f₃ = u(d_p) · (P_c − O(r_p, d_p))       (weld only)

so each row is f = ½ qᵀH q + bᵀq + c with constant H, b, c computed once from the geometry
(a ground parent's coordinates are constants folded into b and c). One set of terms serves
every row: f_ξ = (H q + b)ᵀ, g = f_ξ M⁻¹ ρ (bilinear), g_ξ = (H M⁻¹ρ)ᵀ, g_ρ = M⁻¹(H q + b):
the structure the energy proof of §4 needs, so a mechanism with sliders conserves energy
exactly. Its tracked coordinates: the displacement s = u·(P_c − O) along the axis and the
relative angle φ_c − φ_p, with their rates. The force on the child is λ₁ n (N, normal to
the line), the slider's locking torque λ₂ (N m).

A rod (§15, ``rod_length`` > 0) is one more row kind: f = |P_c − P_p|² − L², H = 2 BᵀB with
P_c − P_p = B q, c = −L²; its tracked slots are its length |P_c − P_p| (constant to
round-off) and its direction from the parent's x axis; its force on the child 2λ(P_c − P_p).

A point mass may be an end (§15): a hinge with a point-mass end is a *pin* (f₁ and f₃, no
lock; ``locked=False, fixed=True``), a pin-slot may carry a point-mass bead. Its director is
folded at d = (1, 0) (:func:`fold`, as a ground parent's coordinates are), its director
slots are −1 and skipped, and its angle is taken as 0.

Terms, arrays and tests: see the functions below.
"""
from __future__ import annotations

import math

import numpy as np

from mbsim.elements.base import ElementType, Slots
from mbsim.model.types import GROUND, Body, Prismatic, RigidBody

NAME = "prismatic"

from mbsim.elements.revolute import POINT_REF  # noqa: E402  (one definition of a point)

_COMMON = {
    "type": {"type": "string", "enum": ["slider", "pin-slot", "weld"], "description": "The "
             "joint type: 'slider' (prismatic: the child slides along the line, its "
             "rotation locked), 'pin-slot' (the child's point slides along the line, "
             "rotation free) or 'weld' (the child's point held at the parent's point, "
             "rotation locked: the two move as one)."},
    "parent": {"type": "string", "description": "'ground' or the name of the body that "
               "carries the line."},
    "child": {"type": "string", "description": "The name of the body that slides."},
    "child_point": dict(POINT_REF, description="The child's point that stays on the line."),
    "parent_point": dict(POINT_REF, description="A point of the line on the parent body "
                         "(not with ground)."),
    "at": {"type": "array", "description": "A point [x, y] of the line fixed in the scene "
           "(a line of ground).", "x-unit": "m", "items": {"$ref": "#/$defs/length"},
           "minItems": 2, "maxItems": 2},
    "axis": {"type": "array", "description": "Slider and pin-slot (required): the line's "
             "direction [ux, uy], in the scene frame for ground, in the parent's frame for "
             "a body (any length but zero; the displacement is measured along it).",
             "items": {"type": "number"}, "minItems": 2, "maxItems": 2},
    "angle": {"$ref": "#/$defs/angle", "description": "Slider and weld: the locked relative "
              "rotation phi_child - phi_parent (default 0). A plain number is in radians: "
              "write '90 deg' for degrees."},
}
SCHEMA = {
    "type": "object",
    "additionalProperties": False,
    "required": ["type", "parent", "child", "child_point"],
    "description": "A slider ('slider': prismatic joint) or a pin in a slot ('pin-slot'): "
                   "the point `child_point` of `child` moves along the line through "
                   "`parent_point` of `parent` (or the fixed point `at` for ground) in the "
                   "direction `axis`. A slider also locks the child's rotation relative to "
                   "the parent at `angle`; a pin-slot leaves it free. Its coordinate is the "
                   "displacement along the axis (m) from the line's point; a pin-slot's "
                   "second is its relative angle phi_child - phi_parent. A weld ('weld') "
                   "holds `child_point` at the parent's point and the rotation at `angle`.",
    "properties": _COMMON,
    "if": {"properties": {"parent": {"const": "ground"}}},
    "then": {"properties": {"at": {"default": [0, 0]}}},
}

ROD_SCHEMA = {
    "type": "object",
    "additionalProperties": False,
    "required": ["type", "parent", "child", "child_point", "length"],
    "description": "A rod ('rod'): a massless link of `length` between the point "
                   "`child_point` of `child` and `parent_point` of `parent` (or the fixed "
                   "point `at` for ground), free to turn at both ends. Its coordinate is its "
                   "direction: the angle of P_child - P_parent from the parent's x axis (the "
                   "scene's for ground), counter-clockwise; its first tracked value is its "
                   "length.",
    "properties": {
        "type": {"type": "string", "enum": ["rod"], "description": "The joint type."},
        "parent": dict(_COMMON["parent"], description="'ground' or the name of the body "
                       "at the rod's other end."),
        "child": dict(_COMMON["child"], description="The name of the body the rod holds."),
        **{key: dict(_COMMON[key], description=text) for key, text in (
            ("child_point", "The child's end of the rod."),
            ("parent_point", "The parent's end of the rod (not with ground)."),
            ("at", "The rod's fixed end [x, y] in the scene (a rod to ground)."))},
        "length": {"$ref": "#/$defs/length", "description": "The rod's length (m, > 0)."},
    },
    "if": {"properties": {"parent": {"const": "ground"}}},
    "then": {"properties": {"at": {"default": [0, 0]}}},
}

# Struct of arrays ``(I, F)`` (n joints). ``I`` (n, 25) int64: per end (side 0 the child,
# side 1 the parent, columns 8·side + …) the body's ξ slots (x, y, d_x, d_y: X..X+3) and ρ
# slots (p, q, π_x, π_y: P..P+3), −1 for ground; the λ and μ slots of its rows (IL..IL+2,
# IM..IM+2; −1 past its rows: a slider has 2, a pin-slot 1, a weld 3), the tracked slots
# (IA: displacement, IA+1: relative angle), the number of rows (NR) and each row's kind
# (KIND..KIND+2: ON_LINE, LOCK or ALONG; a pin has f₁ and f₃). A point-mass end has no
# director: its slots X+2, X+3, P+2, P+3 are −1 and its inertia a placeholder 1. ``F``
# (n, 13 + 3·ROWLEN) float64: the
# masses and inertias of the ends (MC, JCC, MP, JP; 1 for ground), the line's point (O) and
# unit axis (U) in the parent frame (scene for ground), the child point (CPT), the locked
# angle (PHI0), a length and a speed (ELL, SPEED, for the scales), a rod's length (LEN; 0
# for the others), then per row k at
# ROW + ROWLEN·k its quadratic form: H (8 × 8, row-major), b (8), c.
X, P, IL, IM, IA, NR, KIND = 0, 4, 16, 19, 22, 24, 25  # columns of I (X, P: plus 8·side)
ON_LINE, LOCK, ALONG, ROD = 0, 1, 2, 3  # the kinds of row (I[e, KIND + k]): f₁, f₂, f₃, a rod's
MC, JCC, MP, JP, O, U, CPT, PHI0, ELL, SPEED, LEN, ROW = 0, 1, 2, 3, 4, 6, 8, 10, 11, 12, 13, 14
H, B, C, ROWLEN = 0, 64, 72, 73  # offsets inside a row's block of F


def instances(model):
    """The model's sliders, pin-slots and welds (format 2), in model order."""
    return [jt for jt in model.joints if isinstance(jt, Prismatic)]


def slots(model):
    """Two constraint pairs for a slider (on the line, rotation locked), one for a
    pin-slot, three for a weld (and held along the line); two tracked coordinates each
    (the displacement, the relative angle)."""
    joints = instances(model)
    return Slots(tuple(jt.name for jt in joints),
                 constraints=tuple(len(kinds(jt)) for jt in joints), tracked=2)


def _block(a: float, b: float) -> np.ndarray:
    """A = a I + b R: the map d ↦ a d + b R d (R the rotation by +90°)."""
    return np.array([[a, -b], [b, a]])


ROT = _block(0.0, 1.0)  # R


def forms(jt) -> list:
    """The rows of joint ``jt`` as quadratic forms (H, b, c) in q = (r_c, d_c, r_p, d_p),
    before a ground parent's coordinates (r_p = 0, d_p = (1, 0)) are folded in.

    f₁ = (A_n d_p)·(r_c + A_c d_c − r_p − A_o d_p), n = R u; f₂ = (R R(φ₀) d_p)·d_c;
    f₃ (a weld) as f₁ with u for n. Each
    term dᵀ B y of two different blocks puts B at (d, y) and Bᵀ at (y, d) of H (f = ½ qᵀHq);
    a term dᵀ C d puts C + Cᵀ at (d, d).
    """
    ua, ub = jt.axis
    a_c = _block(*jt.child_point)
    a_o = _block(*jt.parent_point)
    rc, dc, rp, dp = slice(0, 2), slice(2, 4), slice(4, 6), slice(6, 8)

    def bilinear(h, s1, s2, m):
        h[s1, s2] += m
        h[s2, s1] += m.T

    def on_line(a_n):  # (A_n d_p)·(P_c − O): the offset along the direction A_n d_p
        h = np.zeros((8, 8))
        bilinear(h, dp, rc, a_n.T)
        bilinear(h, dp, dc, a_n.T @ a_c)
        bilinear(h, dp, rp, -a_n.T)
        cc = -a_n.T @ a_o
        h[dp, dp] += cc + cc.T
        return h, np.zeros(8), 0.0

    def lock():  # (R R(φ₀) d_p)·d_c
        c0, s0 = math.cos(jt.angle), math.sin(jt.angle)
        h = np.zeros((8, 8))
        bilinear(h, dp, dc, (ROT @ np.array([[c0, -s0], [s0, c0]])).T)
        return h, np.zeros(8), 0.0

    def rod():  # |P_c − P_p|² − L², P_c − P_p = B q, H = 2 BᵀB
        bq = np.hstack([np.eye(2), a_c, -np.eye(2), -a_o])
        return 2.0 * bq.T @ bq, np.zeros(8), -jt.rod_length ** 2

    make = {ON_LINE: lambda: on_line(_block(-ub, ua)),  # n = R u in the parent frame
            LOCK: lock, ALONG: lambda: on_line(_block(ua, ub)), ROD: rod}
    return [make[kind]() for kind in kinds(jt)]


def fold(h, b, c, idx, qv):
    """The form with the local coordinates ``idx`` held at the values ``qv``:
    b_rest += H_(rest, idx) qv, c += ½ qvᵀ H_(idx, idx) qv + b_idxᵀ qv; their rows and
    columns zeroed (a ground parent's r_p, d_p; a point mass's director, which it has not)."""
    qv = np.asarray(qv, float)
    h, b = h.copy(), b.copy()
    rest = [k for k in range(8) if k not in idx]
    b[rest] += h[np.ix_(rest, idx)] @ qv
    c = c + 0.5 * qv @ h[np.ix_(idx, idx)] @ qv + b[idx] @ qv
    h[:, idx] = 0.0
    h[idx, :] = 0.0
    b[idx] = 0.0
    return h, b, c


def fold_ground(h, b, c):
    """The form in the child's coordinates alone, with the parent's held at r_p = 0,
    d_p = (1, 0): b_c += H_cp q_p, c += ½ q_pᵀ H_pp q_p + b_pᵀ q_p; parent rows zeroed."""
    return fold(h, b, c, [4, 5, 6, 7], (0.0, 0.0, 1.0, 0.0))


def kinds(jt) -> list:
    """The kinds of the rows :func:`forms` gives, in order."""
    if jt.rod_length > 0.0:
        return [ROD]
    return [ON_LINE] + ([LOCK] if jt.locked else []) + ([ALONG] if jt.fixed else [])


def place_ends(model, layout, I, F, j, ends, what: str) -> tuple:
    """Instance ``j``'s ends ``[(side, body name)]`` (side 0 the child, 1 the parent) into a
    two-body struct of arrays: their ξ and ρ slots into ``I`` (columns 8·side + X, + P), mass
    and inertia into ``F`` (columns 2·side, 2·side + 1; 1 for a point mass, which has no
    director). Returns the local coordinates of the point masses' directors (to fold at
    (1, 0)), and the largest body length and point speed (for the scales). The slider's and
    the drive's (:mod:`mbsim.elements.drive`) shared layout."""
    from mbsim.elements.rigid_body import body_length, point_speed

    ell = speed = 0.0
    points = []  # point masses: their director's local coordinates, held at (1, 0)
    for side, name in ends:
        b = model.bodies[layout.body(name)]
        xi, rho = layout.coordinates(name)
        rigid = isinstance(b, RigidBody)
        if not rigid and not isinstance(b, Body):
            raise ValueError(f"{what}: body '{name}' is neither a rigid body nor a point "
                             "mass")
        I[j, 8 * side + X:8 * side + X + len(xi)] = xi
        I[j, 8 * side + P:8 * side + P + len(rho)] = rho
        F[j, 2 * side] = b.mass
        F[j, 2 * side + 1] = b.inertia if rigid else 1.0
        if rigid:
            ell = max(ell, body_length(b))
            speed = max(speed, point_speed(model, b))
        else:
            points += [4 * side + 2, 4 * side + 3]
    return points, ell, speed


def folded(h, b, c, points, ground: bool):
    """A form with the point masses' directors (``points``, :func:`place_ends`) and a
    ground parent's coordinates folded in."""
    if points:
        h, b, c = fold(h, b, c, points, [1.0, 0.0] * (len(points) // 2))
    if ground:
        h, b, c = fold_ground(h, b, c)
    return h, b, c


def build(model, layout):
    joints = instances(model)
    n = len(joints)
    I = np.full((n, KIND + 3), -1, dtype=np.int64)
    F = np.zeros((n, ROW + 3 * ROWLEN))
    for j, jt in enumerate(joints):
        ground = jt.parent == GROUND
        ends = [(0, jt.child)] + ([] if ground else [(1, jt.parent)])
        F[j, MP] = F[j, JP] = 1.0
        points, ell, speed = place_ends(model, layout, I, F, j, ends, f"slider '{jt.name}'")
        if not ell:  # two point masses (or one on ground): the arm, else a metre
            ell = math.hypot(*jt.child_point) + (0.0 if ground
                                                 else math.hypot(*jt.parent_point)) or 1.0
        lam, mu = layout.constraint_slots(jt.name)
        I[j, IL:IL + len(lam)], I[j, IM:IM + len(mu)] = lam, mu
        I[j, IA:IA + 2] = layout.tracked(jt.name)
        I[j, NR] = len(lam)
        I[j, KIND:KIND + len(lam)] = kinds(jt)
        F[j, O:O + 2], F[j, U:U + 2] = jt.parent_point, jt.axis
        F[j, CPT:CPT + 2] = jt.child_point
        F[j, PHI0] = jt.angle
        F[j, ELL], F[j, SPEED] = max(ell, jt.rod_length), speed
        F[j, LEN] = jt.rod_length
        for k, (h, b, c) in enumerate(forms(jt)):
            h, b, c = folded(h, b, c, points, ground)
            base = ROW + ROWLEN * k
            F[j, base + H:base + B] = h.ravel()
            F[j, base + B:base + C] = b
            F[j, base + C] = c
    return I, F


# Local coordinate l (0–7: r_c, d_c, r_p, d_p) lives at I[e, 8 (l // 4) + l % 4] (ξ) and
# I[e, 8 (l // 4) + 4 + l % 4] (ρ); its M⁻¹ is 1/F[e, 2 (l // 4) + (l % 4) // 2] (1/m for r,
# 1/J for d). Written out inline below: the compiled terms may call no helper.


def residual(e, s, z, zn, t, dt, R):
    """Rows of joint ``e``, per row k with its form (H, b, c) and multipliers λ, μ
    (docs/derivation.md §13): with q̄, ρ̄ the midpoint coordinates and momenta and
    v̄ = M⁻¹ρ̄, δξ −= Δt ((H q̄ + b) λ + H v̄ μ), δρ += Δt M⁻¹(H q̄ + b) μ;
    f = ½ q⁺ᵀH q⁺ + bᵀq⁺ + c, g = (H q⁺ + b)ᵀ M⁻¹ρ⁺. Coordinates of a ground parent are
    skipped (their slots are −1 and their columns of H zero), and so is a point mass's
    director, which it has not (its slots −1, its H and b folded at d = (1, 0))."""
    I, F = s
    nl = 8 if I[e, 8 + X] >= 0 else 4
    for k in range(I[e, NR]):
        base = ROW + ROWLEN * k
        lam = z[I[e, IL + k]]
        mu = z[I[e, IM + k]]
        f = F[e, base + C]
        g = 0.0
        for l in range(nl):
            il = I[e, 8 * (l // 4) + l % 4]
            if il < 0:  # a point mass's director: it has none
                continue
            ip = I[e, 8 * (l // 4) + 4 + l % 4]
            w = 1.0 / F[e, 2 * (l // 4) + (l % 4) // 2]
            grad_bar = F[e, base + B + l]  # (H q̄ + b)_l
            grad = F[e, base + B + l]  # (H q⁺ + b)_l
            hv_bar = 0.0  # (H v̄)_l
            for m in range(nl):
                hlm = F[e, base + H + 8 * l + m]
                if hlm != 0.0:
                    xm = I[e, 8 * (m // 4) + m % 4]
                    pm = I[e, 8 * (m // 4) + 4 + m % 4]
                    wm = 1.0 / F[e, 2 * (m // 4) + (m % 4) // 2]
                    grad_bar += hlm * 0.5 * (z[xm] + zn[xm])
                    grad += hlm * z[xm]
                    hv_bar += hlm * wm * 0.5 * (z[pm] + zn[pm])
            R[il] -= dt * (grad_bar * lam + hv_bar * mu)
            R[ip] += dt * w * grad_bar * mu
            f += (0.5 * (grad - F[e, base + B + l]) + F[e, base + B + l]) * z[il]
            g += grad * w * z[ip]
        R[I[e, IL + k]] += f
        R[I[e, IM + k]] += g


def jacobian(e, s, z, zn, t, dt, J):
    """∂/∂z of :func:`residual` (∂q̄/∂q⁺ = ∂ρ̄/∂ρ⁺ = ½): δξ_l on ξ_m −½Δt H_lm λ, on ρ_m
    −½Δt H_lm w_m μ, on λ −Δt (H q̄ + b)_l, on μ −Δt (H v̄)_l; δρ_l on ξ_m ½Δt w_l H_lm μ,
    on μ Δt w_l (H q̄ + b)_l; f on ξ_l (H q⁺ + b)_l; g on ξ_l (H M⁻¹ρ⁺)_l, on ρ_l
    w_l (H q⁺ + b)_l."""
    I, F = s
    nl = 8 if I[e, 8 + X] >= 0 else 4
    for k in range(I[e, NR]):
        base = ROW + ROWLEN * k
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
            grad_bar = F[e, base + B + l]
            grad = F[e, base + B + l]
            hv_bar = 0.0
            hv = 0.0
            for m in range(nl):
                hlm = F[e, base + H + 8 * l + m]
                if hlm != 0.0:
                    xm = I[e, 8 * (m // 4) + m % 4]
                    pm = I[e, 8 * (m // 4) + 4 + m % 4]
                    wm = 1.0 / F[e, 2 * (m // 4) + (m % 4) // 2]
                    grad_bar += hlm * 0.5 * (z[xm] + zn[xm])
                    grad += hlm * z[xm]
                    hv_bar += hlm * wm * 0.5 * (z[pm] + zn[pm])
                    hv += hlm * wm * z[pm]
                    J[xl, xm] -= 0.5 * dt * hlm * lam
                    J[xl, pm] -= 0.5 * dt * hlm * wm * mu
                    J[pl, xm] += 0.5 * dt * w * hlm * mu
            J[xl, il_] -= dt * grad_bar
            J[xl, im_] -= dt * hv_bar
            J[pl, im_] += dt * w * grad_bar
            J[il_, xl] += grad
            J[im_, xl] += hv
            J[im_, pl] += w * grad


def _local(I, e, l) -> tuple[int, int]:
    """The ξ and ρ slots of local coordinate ``l`` of instance ``e`` (NumPy side)."""
    return int(I[e, 8 * (l // 4) + l % 4]), int(I[e, 8 * (l // 4) + 4 + l % 4])


def pattern(s):
    """Per row: δξ_l on ξ_m and ρ_m and δρ_l on ξ_m where H_lm ≠ 0; δξ on λ and μ, δρ on
    μ, f on ξ, g on ξ and ρ wherever the row's gradient H q + b can be nonzero."""
    I, F = s
    for e in range(I.shape[0]):
        nl = 8 if I[e, 8 + X] >= 0 else 4
        for k in range(int(I[e, NR])):
            base = ROW + ROWLEN * k
            yield from form_pattern(I, e, nl, F[e, base + H:base + B].reshape(8, 8),
                                    F[e, base + B:base + C], int(I[e, IL + k]),
                                    int(I[e, IM + k]))


def form_pattern(I, e, nl, h, b, il_, im_):
    """The entries one row of a two-body struct may write, from its form's H (symmetric)
    and b: δξ_l on ξ_m and ρ_m and δρ_l on ξ_m where H_lm ≠ 0; δξ on λ and μ, δρ on μ, f on
    ξ, g on ξ and ρ wherever the gradient H q + b can be nonzero (a drive's: where either
    of its forms' can)."""
    for l in range(nl):
        xl, pl = _local(I, e, l)
        if xl < 0:
            continue
        for m in range(nl):
            if h[l, m] != 0.0:
                xm, pm = _local(I, e, m)
                yield xl, xm
                yield xl, pm
                yield pl, xm
        if b[l] != 0.0 or np.any(h[l, :nl] != 0.0):
            yield xl, il_
            yield xl, im_
            yield pl, im_
            yield il_, xl
            yield im_, xl
            yield im_, pl


def kinematics(e, s, z, zn, t, h, theta_prev, omega_prev, theta, omega):
    """The displacement s = u·(P_c − O) and its rate u̇·(P_c − O) + u·(Ṗ_c − Ȯ) into the
    first tracked slot; the relative angle φ_c − φ_p = atan2(d_p × d_c, d_p·d_c),
    continuous as a hinge's, and its rate into the second. Returns the distance of the
    child's point from the line (m), plus ℓ |sin(φ_c − φ_p − φ₀)| for a slider."""
    I, F = s
    # the line in the scene now: its point O, its axis u = A_u d_p (|u| = |d_p|), their
    # rates (ḋ_p = π_p/J_p), the parent's director and rate; ground: fixed
    o_x, o_y = F[e, O], F[e, O + 1]
    u_x, u_y = F[e, U], F[e, U + 1]
    vo_x = vo_y = vu_x = vu_y = wp = 0.0
    px = 1.0
    py = 0.0
    if I[e, 8 + X] >= 0 and I[e, 8 + X + 2] < 0:  # a point-mass parent: it only moves
        o_x += z[I[e, 8 + X]]
        o_y += z[I[e, 8 + X + 1]]
        vo_x = z[I[e, 8 + P]] / F[e, MP]
        vo_y = z[I[e, 8 + P + 1]] / F[e, MP]
    elif I[e, 8 + X] >= 0:
        ua, ub, oa, ob = u_x, u_y, o_x, o_y
        px = z[I[e, 8 + X + 2]]
        py = z[I[e, 8 + X + 3]]
        vx = z[I[e, 8 + P + 2]] / F[e, JP]
        vy = z[I[e, 8 + P + 3]] / F[e, JP]
        o_x = z[I[e, 8 + X]] + oa * px - ob * py
        o_y = z[I[e, 8 + X + 1]] + ob * px + oa * py
        vo_x = z[I[e, 8 + P]] / F[e, MP] + oa * vx - ob * vy
        vo_y = z[I[e, 8 + P + 1]] / F[e, MP] + ob * vx + oa * vy
        u_x = ua * px - ub * py
        u_y = ub * px + ua * py
        vu_x = ua * vx - ub * vy
        vu_y = ub * vx + ua * vy
        wp = (px * vy - py * vx) / (px * px + py * py)
    cx = 1.0  # a point-mass child: its angle is 0 (it has no director), as ground's
    cy = vdx = vdy = 0.0
    if I[e, X + 2] >= 0:
        cx = z[I[e, X + 2]]
        cy = z[I[e, X + 3]]
        vdx = z[I[e, P + 2]] / F[e, JCC]
        vdy = z[I[e, P + 3]] / F[e, JCC]
    mc = F[e, MC]
    a, b = F[e, CPT], F[e, CPT + 1]
    gx = z[I[e, X]] + a * cx - b * cy - o_x
    gy = z[I[e, X + 1]] + b * cx + a * cy - o_y
    vgx = z[I[e, P]] / mc + a * vdx - b * vdy - vo_x
    vgy = z[I[e, P + 1]] / mc + b * vdx + a * vdy - vo_y
    j0 = I[e, IA]
    j1 = I[e, IA + 1]
    if I[e, KIND] == ROD:  # its length and rate; its direction from the parent's x axis
        ln = math.sqrt(gx * gx + gy * gy)
        theta[j0] = ln
        omega[j0] = (gx * vgx + gy * vgy) / ln
        omega[j1] = (gx * vgy - gy * vgx) / (ln * ln) - wp
        guess = theta_prev[j1] + 0.5 * h * (omega_prev[j1] + omega[j1])
        rel = math.atan2(px * gy - py * gx, px * gx + py * gy)
        theta[j1] = rel + 2.0 * math.pi * math.floor((guess - rel) / (2.0 * math.pi) + 0.5)
        return abs(ln - F[e, LEN])
    theta[j0] = u_x * gx + u_y * gy
    omega[j0] = vu_x * gx + vu_y * gy + u_x * vgx + u_y * vgy
    wc = (cx * vdy - cy * vdx) / (cx * cx + cy * cy)
    omega[j1] = wc - wp
    guess = theta_prev[j1] + 0.5 * h * (omega_prev[j1] + omega[j1])
    rel = math.atan2(px * cy - py * cx, px * cx + py * cy)
    theta[j1] = rel + 2.0 * math.pi * math.floor((guess - rel) / (2.0 * math.pi) + 0.5)
    off = abs(u_x * gy - u_y * gx)  # |n·(P_c − O)|, n = R u
    for k in range(1, I[e, NR]):
        if I[e, KIND + k] == LOCK:
            off += F[e, ELL] * abs(math.sin(rel - F[e, PHI0]))
        else:  # a weld or a pin: held at the line's point too
            off += abs(theta[j0])
    return off


def _quadratic(s, z):
    """Every row's value f(q) (…, n, 3) from unknowns z (…, nz) (zeros past an instance's
    rows)."""
    I, F = s
    n = I.shape[0]
    out = np.zeros(z.shape[:-1] + (n, 3))
    for e in range(n):
        nl = 8 if I[e, 8 + X] >= 0 else 4
        slot = np.array([_local(I, e, l)[0] for l in range(nl)])
        q = np.where(slot >= 0, z[..., np.maximum(slot, 0)], 0.0)  # a point mass: no d
        for k in range(int(I[e, NR])):
            base = ROW + ROWLEN * k
            h = F[e, base + H:base + B].reshape(8, 8)[:nl, :nl]
            b = F[e, base + B:base + B + nl]
            out[..., e, k] = (0.5 * np.einsum("...l,lm,...m->...", q, h, q)
                              + q @ b + F[e, base + C])
    return out


def _by_kind(I, kind, column=IL):
    """Per instance the slot (column IL: λ, IM: μ) of its row of ``kind``, −1 if none; and
    the row's index k (−1 if none)."""
    k = np.full(I.shape[0], -1, dtype=np.int64)
    for r in range(3):
        k = np.where(I[:, KIND + r] == kind, r, k)
    slot = np.where(k >= 0, I[np.arange(I.shape[0]), column + np.maximum(k, 0)], -1)
    return slot, k


def _take(z, slot):
    """z at per-instance ``slot`` (…, n), 0 where the slot is −1."""
    return np.where(slot >= 0, z[..., np.maximum(slot, 0)], 0.0)


def _row_value(f, k):
    """f (…, n, 3) at per-instance row ``k`` (…, n), 0 where k is −1."""
    n = f.shape[-2]
    return np.where(k >= 0, f[..., np.arange(n), np.maximum(k, 0)], 0.0)


def violation(s, z):
    """The child point's distance from the line, plus ℓ |f₂| for a slider, plus |f₃| for a
    weld or a pin (m), (…, n)."""
    I, F = s
    f = _quadratic(s, z)
    lock, along = _by_kind(I, LOCK)[1], _by_kind(I, ALONG)[1]
    rod = I[:, KIND] == ROD  # |P_c − P_p|² − L² = (|e| − L)(|e| + L): over 2L, in m
    first = np.abs(f[..., 0]) / np.where(rod, 2.0 * np.where(rod, F[:, LEN], 1.0), 1.0)
    return first + F[:, ELL] * np.abs(_row_value(f, lock)) + np.abs(_row_value(f, along))


def _child_gradient(s, z, e):
    """∂f₁/∂r_c = (H q + b) at r_c (…, 2) of instance ``e``'s first row."""
    I, F = s
    nl = 8 if I[e, 8 + X] >= 0 else 4
    slot = np.array([_local(I, e, l)[0] for l in range(nl)])
    q = np.where(slot >= 0, z[..., np.maximum(slot, 0)], 0.0)
    h = F[e, ROW + H:ROW + B].reshape(8, 8)[:2, :nl]
    return q @ h.T + F[e, ROW + B:ROW + B + 2]


def reaction(s, z):
    """The force the joint applies to its child (…, n, 2) (N; the parent gets its
    opposite), at the child's point: λ₁ n, n the line's normal R u, plus a weld's or a
    pin's λ₃ u (docs/derivation.md §13); the moment of the lock is :func:`torque`."""
    I, F = s
    lam = z[..., I[:, IL]]
    lam3 = _take(z, _by_kind(I, ALONG)[0])
    ua, ub = F[:, U], F[:, U + 1]
    px = np.ones(z.shape[:-1] + (I.shape[0],))
    py = np.zeros_like(px)
    body = I[:, 8 + X + 2] >= 0  # a parent with a director (not ground, not a point mass)
    if np.any(body):
        px[..., body] = z[..., I[body, 8 + X + 2]]
        py[..., body] = z[..., I[body, 8 + X + 3]]
    # in the parent frame the force is λ₁ n + λ₃ u, n = (−u_b, u_a); turned by d_p
    fa, fb = -lam * ub + lam3 * ua, lam * ua + lam3 * ub
    out = np.stack([fa * px - fb * py, fb * px + fa * py], axis=-1)  # λ₁ ∂f₁/∂r_c + …
    for e in np.nonzero(I[:, KIND] == ROD)[0]:  # a rod: λ ∂f/∂r_c = 2 λ (P_c − P_p)
        out[..., e, :] = lam[..., e, None] * _child_gradient(s, z, e)
    return out


def torque(s, z):
    """The moment the slider's lock applies to its child (…, n) (N m; the parent gets its
    opposite): λ₂ (zero for a pin-slot or a pin, which have no lock)."""
    return _take(z, _by_kind(s[0], LOCK)[0])


def tracked_initial(model, layout, s, theta, omega):
    """The joints' displacement and rate and relative angle and rate at t_start
    (``model.initial.slide``, ``slide_rate``, ``angle``, ``rate``, by joint) into ``theta``,
    ``omega`` at their two tracked slots."""
    for jt in instances(model):
        j = model.joint_index(jt.name)
        k0, k1 = layout.tracked(jt.name)
        init = model.initial
        theta[k0], omega[k0] = init.slide[j], init.slide_rate[j]
        theta[k1], omega[k1] = init.angle[j], init.rate[j]


def scales(s, scene, zscale, rscale):
    """λ₁: a force, what the child carries at the scene's speed (m_c (|g| + v²/ℓ)); λ₂ a
    torque, that force times ℓ; μ₁ a momentum m_c v, μ₂ an angular momentum's size
    J_c v/ℓ; f₁ a distance ℓ, g₁ a speed v; f₂ of size 1, g₂ a rate v/ℓ."""
    I, F = s
    for e in range(I.shape[0]):
        ell = F[e, ELL]
        v = max(scene.speed, F[e, SPEED])
        force = scene.carried[I[e, X]] * (scene.gravity + v * v / ell)
        zscale[I[e, IL]] = force
        zscale[I[e, IM]] = F[e, MC] * v
        rscale[I[e, IL]] = ell
        rscale[I[e, IM]] = v
        if I[e, KIND] == ROD:  # f of size ℓ², g = 2 e·v of 2 ℓ v: λ, μ per 2ℓ
            zscale[I[e, IL]] = force / (2.0 * ell)
            zscale[I[e, IM]] = F[e, MC] * v / (2.0 * ell)
            rscale[I[e, IL]] = ell * ell
            rscale[I[e, IM]] = 2.0 * ell * v
        for k in range(1, I[e, NR]):
            if I[e, KIND + k] == LOCK:
                zscale[I[e, IL + k]] = force * ell
                zscale[I[e, IM + k]] = F[e, JCC] * v / ell
                rscale[I[e, IL + k]] = 1.0
                rscale[I[e, IM + k]] = v / ell
            else:  # held along the line (a weld, a pin): as f₁
                zscale[I[e, IL + k]] = force
                zscale[I[e, IM + k]] = F[e, MC] * v
                rscale[I[e, IL + k]] = ell
                rscale[I[e, IM + k]] = v


def _name(graph, e):
    return graph.layout.instances[NAME][e]


def rows(graph, s, e):
    """The terms, symbolically: each row's quadratic form over the local coordinates."""
    I, F = s
    name = _name(graph, e)
    jt = [j for j in graph.model.joints if j.name == name][0]
    ground = I[e, 8 + X] < 0
    local = [f"{c}[{jt.child}]" for c in ("x", "y", "dx", "dy")]
    if not ground:
        local += [f"{c}[{jt.parent}]" for c in ("x", "y", "dx", "dy")]
    nrows = int(I[e, NR])
    tag = [""] if nrows == 1 else ["1", "2", "3"]
    for k in range(nrows):
        base = ROW + ROWLEN * k
        h = F[e, base + H:base + B].reshape(8, 8)
        b = F[e, base + B:base + C]
        terms = []
        for i in range(len(local)):
            for m in range(i, len(local)):
                coef = h[i, m] * (0.5 if i == m else 1.0)
                if coef:
                    terms.append(f"{coef:+.6g} {local[i]}⁺ {local[m]}⁺"
                                 if i != m else f"{coef:+.6g} {local[i]}⁺²")
            if b[i]:
                terms.append(f"{b[i]:+.6g} {local[i]}⁺")
        if F[e, base + C]:
            terms.append(f"{F[e, base + C]:+.6g}")
        what = ("on the line", "rotation locked", "held along the line",
                "rod: |P_c − P_p|² − L²")[int(I[e, KIND + k])]
        yield f"f{tag[k]}[{name}]", " ".join(terms) + f"   ({what}: ½ qᵀHq + bᵀq + c)"
        yield f"g{tag[k]}[{name}]", (f"(H q⁺ + b)ᵀ M⁻¹ ρ⁺ of f{tag[k]}   (δξ −= Δt ((H q̄ + b)"
                                     f" λ{tag[k]} + H M⁻¹ρ̄ μ{tag[k]}), δρ += Δt M⁻¹(H q̄ + b)"
                                     f" μ{tag[k]})")


OUTPUTS = (
    ("displacement", "m", "displacement of {name} along its axis, from the line's point (a "
     "rod: its length)",
     ("time",), "tracked"),
    ("displacement_rate", "m/s", "rate of the displacement of {name}", ("time",),
     "tracked_rate"),
    ("angle", "rad", "angle of {name}: the child's rotation relative to the parent's "
     "(continuous; a slider's is fixed; a point mass's rotation is 0; a rod's: its direction "
     "from the parent's x axis)", ("time",), "tracked@1"),
    ("rate", "rad/s", "angular rate of {name} (relative)", ("time",), "tracked_rate@1"),
    ("reaction", "N", "force of {name} on its child, normal to its line, at the child's "
     "point (= λ₁ n, plus a weld's or pin's λ₃ u; a rod's 2 λ (P_c − P_p); the parent gets "
     "its opposite)", ("time", "component"), "reaction"),
    ("torque", "N*m", "moment of the rotation lock of {name} on its child (= λ₂; zero for "
     "a pin-slot)", ("time",), "torque"),
)

TYPE = ElementType(
    name=NAME, kind="joint", build=build, residual=residual, jacobian=jacobian,
    pattern=pattern, rows=rows, kinematics=kinematics, slots=slots, scales=scales,
    violation=violation, outputs=OUTPUTS,
    derived={"reaction": reaction, "torque": torque}, tracked_initial=tracked_initial,
    schema=None, inline=False, noun="sliders, pin-slots, welds, pins and rods",
    reference="the reference solver does not model sliders yet",
    label=_name, doc="slider / pin-slot / weld / pin / rod of format 2: a child point on a "
    "parent's line, at its point, or at a distance")
