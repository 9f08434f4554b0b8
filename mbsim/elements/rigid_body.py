"""Planar rigid body in natural coordinates (format 2; the paper's Table 1, 'Body' column).

Owns eight slots: ξ = (x, y, d_x, d_y), the centre of mass r and a unit director d (the
body's local x axis), and their momenta ρ = (p, q, π_x, π_y) = (m ṙ, J ḋ); one constraint
of its own, the director's length (f = d·d − 1, g = d·π/J: its time derivative over 2); and
one tracked coordinate, its angle φ = atan2(d_y, d_x) (continuous). A body point with
body-frame coordinates (a, b) sits at r + a d + b R d (R the rotation by +90°): linear in ξ,
so a hinge at it is a linear constraint. The kinetic energy ½ m |ṙ|² + ½ J |ḋ|² has the
constant mass matrix diag(m, m, J, J) (|ḋ| = |ω| while |d| = 1): every term of the scheme's
energy proof (docs/derivation.md §4) holds, so energy is conserved exactly (§11).

Terms, arrays and tests: see the functions below.
"""
from __future__ import annotations

import numpy as np  # noqa: F401  (the terms' NumPy twin)

from mbsim.elements.base import ElementType, Slots  # noqa: F401

NAME = "rigid_body"

# Its schema fragments (format 2), placed where schema_base.json says
# ``x-element: rigid_body`` (a body of type rigid or bar).
POINT = {"type": "array", "description": "A point [a, b] in the body frame (m): a along the "
         "body's x axis, b across it, from the centre of mass.", "x-unit": "m",
         "items": {"$ref": "#/$defs/length"}, "minItems": 2, "maxItems": 2}
MASS = {"$ref": "#/$defs/mass", "exclusiveMinimum": 0, "description": "The mass (> 0, finite)."}


def _points(description: str) -> dict:
    return {"type": "object", "default": {}, "propertyNames": {"$ref": "#/$defs/new_name"},
            "additionalProperties": POINT, "description": description}


SCHEMA_RIGID = {
    "type": "object",
    "additionalProperties": False,
    "required": ["type", "mass", "inertia"],
    "description": "A planar rigid body: mass, moment of inertia about its centre of mass and "
                   "named points in its own frame (origin at the centre of mass). Its angle phi "
                   "is its local x axis from the scene's x axis, counter-clockwise; its "
                   "point (a, b) sits at r + R(phi) (a, b), r its centre of mass.",
    "properties": {
        "type": {"type": "string", "const": "rigid", "description": "The body type: 'rigid'."},
        "mass": MASS,
        "inertia": {"$ref": "#/$defs/inertia", "exclusiveMinimum": 0,
                    "description": "The moment of inertia about the centre of mass (> 0)."},
        "points": _points("Named points in the body frame, for joints and forces."),
    },
}
SCHEMA_BAR = {
    "type": "object",
    "additionalProperties": False,
    "required": ["type", "mass", "length"],
    "description": "A uniform slender bar: its mass and length give the inertia m L^2/12; its "
                   "ends are the points 'a' (-L/2, 0) and 'b' (+L/2, 0) of its frame, which "
                   "has x along the bar from a to b (a bar hanging straight down from its "
                   "end 'a' has phi = -90 deg).",
    "properties": {
        "type": {"type": "string", "const": "bar", "description": "The body type: 'bar'."},
        "mass": MASS,
        "length": {"$ref": "#/$defs/length", "exclusiveMinimum": 0,
                   "description": "The length (> 0, finite)."},
        "points": _points("More named points in the body frame ('a' and 'b' are the ends)."),
    },
}

import math  # noqa: E402

from mbsim.elements.base import gather  # noqa: E402
from mbsim.model.types import RigidBody  # noqa: E402

# Struct of arrays ``(I, F)`` (n rigid bodies): ``I`` (n, 11) int64 the slots of ξ = (x, y,
# d_x, d_y) (columns X..X+3) and ρ = (p, q, π_x, π_y) (P..P+3), of the director
# constraint's λ and μ (IL, IM) and of the body angle (IA); ``F`` (n, 4) float64 the mass
# (M, kg), the inertia about the centre of mass (JC, kg m²), a length of the body (ELL,
# m: the farthest of its points from the centre of mass, at least its radius of gyration)
# and a speed of its points (SPEED, m/s: its initial spin times ELL, at least ELL per run).
X, P, IL, IM, IA = 0, 4, 8, 9, 10  # columns of I
M, JC, ELL, SPEED = 0, 1, 2, 3  # columns of F


def instances(model):
    """The model's rigid bodies (format 2), in model order."""
    return [b for b in model.bodies if isinstance(b, RigidBody)]


def body_length(b) -> float:
    """A length of body ``b`` (m): the farthest named point, at least sqrt(J/m)."""
    far = max((float(np.hypot(*p)) for _n, p in b.points), default=0.0)
    return max(far, float(np.sqrt(b.inertia / b.mass)))


def point_speed(model, b) -> float:
    """How fast body ``b``'s points move about its centre of mass (m/s), for the scales: its
    initial spin times its length, at least its length over the run (the scene's speed
    counts neither: a body spinning in place, or hinged at its centre without gravity)."""
    ell = body_length(b)
    sim = model.simulation
    spin = abs(float(model.initial.spin[model.body_index(b.name)]))
    return max(spin * ell, ell / max(sim.t_end - sim.t_start, 1e-300))


def slots(model):
    """Four coordinates, one constraint (|d|² = 1) and one tracked coordinate (φ) each."""
    return Slots(tuple(b.name for b in instances(model)), ("x", "y", "dx", "dy"),
                 ("p", "q", "πx", "πy"), constraints=1, tracked=1)


def build(model, layout):
    bodies = instances(model)
    n = len(bodies)
    I = np.full((n, 11), -1, dtype=np.int64)
    F = np.zeros((n, 4))
    for i, b in enumerate(bodies):
        xi, rho = layout.coordinates(b.name)
        I[i, X:X + 4], I[i, P:P + 4] = xi, rho
        lam, mu = layout.constraint_slots(b.name)
        I[i, IL], I[i, IM] = lam[0], mu[0]
        I[i, IA] = layout.tracked(b.name)[0]
        F[i, M], F[i, JC], F[i, ELL] = b.mass, b.inertia, body_length(b)
        F[i, SPEED] = point_speed(model, b)
    return I, F


def residual(e, s, z, zn, t, dt, R):
    """Rows of rigid body ``e``: the centre of mass as a point mass; the director
    δd: π⁺ − π − Δt (2λ d̄ + μ π̄/J), δπ: d⁺ − d − Δt (π̄ − μ d̄)/J; f = |d⁺|² − 1,
    g = d⁺·π⁺/J (docs/derivation.md §11)."""
    I, F = s
    m = F[e, M]
    jc = F[e, JC]
    lam = z[I[e, IL]]
    mu = z[I[e, IM]]
    for k in range(2):  # centre of mass
        ix = I[e, X + k]
        ip = I[e, P + k]
        R[ix] += z[ip] - zn[ip]
        R[ip] += z[ix] - zn[ix] - dt * 0.5 * (z[ip] + zn[ip]) / m
    f = 0.0
    g = 0.0
    for k in range(2):  # director
        ix = I[e, X + 2 + k]
        ip = I[e, P + 2 + k]
        db = 0.5 * (z[ix] + zn[ix])
        pb = 0.5 * (z[ip] + zn[ip])
        R[ix] += z[ip] - zn[ip] - dt * (2.0 * lam * db + mu * pb / jc)
        R[ip] += z[ix] - zn[ix] - dt * (pb - mu * db) / jc
        f += z[ix] * z[ix]
        g += z[ix] * z[ip]
    R[I[e, IL]] += f - 1.0
    R[I[e, IM]] += g / jc


def jacobian(e, s, z, zn, t, dt, J):
    """∂/∂z of :func:`residual` (∂ξ̄/∂ξ_{n+1} = ∂ρ̄/∂ρ_{n+1} = 1/2)."""
    I, F = s
    m = F[e, M]
    jc = F[e, JC]
    il = I[e, IL]
    im = I[e, IM]
    lam = z[il]
    mu = z[im]
    for k in range(2):
        ix = I[e, X + k]
        ip = I[e, P + k]
        J[ix, ip] += 1.0
        J[ip, ix] += 1.0
        J[ip, ip] -= 0.5 * dt / m
    for k in range(2):
        ix = I[e, X + 2 + k]
        ip = I[e, P + 2 + k]
        db = 0.5 * (z[ix] + zn[ix])
        pb = 0.5 * (z[ip] + zn[ip])
        J[ix, ix] -= dt * lam
        J[ix, ip] += 1.0 - 0.5 * dt * mu / jc
        J[ix, il] -= 2.0 * dt * db
        J[ix, im] -= dt * pb / jc
        J[ip, ix] += 1.0 + 0.5 * dt * mu / jc
        J[ip, ip] -= 0.5 * dt / jc
        J[ip, im] += dt * db / jc
        J[il, ix] += 2.0 * z[ix]
        J[im, ix] += z[ip] / jc
        J[im, ip] += z[ix] / jc


def pattern(s):
    """Centre of mass: δξ on ρ, δρ on ξ and ρ (component by component). Director: δd on d,
    π, λ, μ and δπ on d, π, μ (component by component); f on d; g on d and π."""
    I = s[0]
    for e in range(I.shape[0]):
        il, im = int(I[e, IL]), int(I[e, IM])
        for k in range(2):
            ix, ip = int(I[e, X + k]), int(I[e, P + k])
            yield ix, ip
            yield ip, ix
            yield ip, ip
        for k in range(2):
            ix, ip = int(I[e, X + 2 + k]), int(I[e, P + 2 + k])
            for c in (ix, ip, il, im):
                yield ix, c
            for c in (ix, ip, im):
                yield ip, c
            yield il, ix
            yield im, ix
            yield im, ip


def kinematics(e, s, z, zn, t, h, theta_prev, omega_prev, theta, omega):
    """The body angle φ = atan2(d_y, d_x), continuous (the multiple of 2π nearest
    θ_prev + h (ω_prev + ω)/2, as a hinge's), and its rate ω = d × π / (J |d|²), into the
    body's tracked slot. Returns the director's error as a distance: ℓ | |d| − 1 | (m), ℓ
    the body's length (how far its farthest point is off)."""
    I, F = s
    j = I[e, IA]
    dx = z[I[e, X + 2]]
    dy = z[I[e, X + 3]]
    d2 = dx * dx + dy * dy
    omega[j] = (dx * z[I[e, P + 3]] - dy * z[I[e, P + 2]]) / (F[e, JC] * d2)
    guess = theta_prev[j] + 0.5 * h * (omega_prev[j] + omega[j])
    a = math.atan2(dy, dx)
    theta[j] = a + 2.0 * math.pi * math.floor((guess - a) / (2.0 * math.pi) + 0.5)
    return abs(math.sqrt(d2) - 1.0) * F[e, ELL]


def violation(s, z):
    """ℓ | |d| − 1 | per body (m), from unknowns z (…, nz)."""
    I, F = s
    d = z[..., I[:, X + 2:X + 4]]
    return np.abs(np.hypot(d[..., 0], d[..., 1]) - 1.0) * F[:, ELL]


def angles(s, z):
    """Body angles φ = atan2(d_y, d_x) (…, n), wrapped to (−π, π], and rates (…, n), from
    unknowns z (…, nz) (the compiled :func:`kinematics` unwraps them step by step)."""
    I, F = s
    d = z[..., I[:, X + 2:X + 4]]
    pi = z[..., I[:, P + 2:P + 4]]
    d2 = np.sum(d * d, axis=-1)
    rate = (d[..., 0] * pi[..., 1] - d[..., 1] * pi[..., 0]) / (F[:, JC] * d2)
    return np.arctan2(d[..., 1], d[..., 0]), rate


def initial(model, layout, s, z0):
    """r and ṙ from the initial position and velocity (centre of mass), φ and φ̇ from the
    orientation and spin, by body index: d = (cos φ, sin φ), ρ = (m ṙ, J φ̇ R d)."""
    I, F = s
    if not I.shape[0]:
        return
    init = model.initial
    nb = len(model.bodies)
    pos0 = np.asarray(init.position, dtype=np.float64).reshape(nb, 2)
    vel0 = np.asarray(init.velocity, dtype=np.float64).reshape(nb, 2)
    for e, b in enumerate(instances(model)):
        i = layout.body(b.name)
        phi, w = float(init.orientation[i]), float(init.spin[i])
        d = np.array([math.cos(phi), math.sin(phi)])
        z0[I[e, X:X + 2]] = pos0[i]
        z0[I[e, X + 2:X + 4]] = d
        z0[I[e, P:P + 2]] = F[e, M] * vel0[i]
        z0[I[e, P + 2:P + 4]] = F[e, JC] * w * np.array([-d[1], d[0]])


def tracked_initial(model, layout, s, theta, omega):
    """The bodies' tracked angle and rate at t_start, their orientation and spin, into
    ``theta``, ``omega`` (n_tracked,) at their tracked slots: what the marcher's tracked
    arrays start from (``ElementType.tracked_initial``)."""
    for b in instances(model):
        i = layout.body(b.name)
        (k,) = layout.tracked(b.name)
        theta[k], omega[k] = model.initial.orientation[i], model.initial.spin[i]


def scales(s, scene, zscale, rscale):
    """r, p and their rows as a point mass's (the length from ground, at least ℓ; m times
    a speed v: the scene's, at least the body's point speed). The director is of size 1,
    its rows (kinematics) too; π = J ḋ is J v/ℓ (an angular rate v/ℓ, ℓ the body's
    length), as are the δd rows (a momentum balance). λ (2λ d is a generalized force on
    d, a torque's size): (J (v/ℓ)² + m_c (|g| + v²/ℓ) ℓ)/2, the centripetal term plus the
    moment of what the body carries; μ as π; f of size 1 (a distance over ℓ), g a rate
    v/ℓ."""
    I, F = s
    for e in range(I.shape[0]):
        m, jc, ell = F[e, M], F[e, JC], F[e, ELL]
        v = max(scene.speed, F[e, SPEED])
        for k in range(2):
            ix, ip = I[e, X + k], I[e, P + k]
            length = max(scene.length[ix], ell)  # a body hinged at its centre: 0 from ground
            zscale[ix] = length
            zscale[ip] = m * v
            rscale[ix] = m * v
            rscale[ip] = length
        w = v / ell
        for k in range(2):
            ix, ip = I[e, X + 2 + k], I[e, P + 2 + k]
            zscale[ix] = 1.0
            zscale[ip] = jc * w
            rscale[ix] = jc * w
            rscale[ip] = 1.0
        carried = scene.carried[I[e, X]]
        zscale[I[e, IL]] = 0.5 * (jc * w * w + carried * (scene.gravity + v * w) * ell)
        zscale[I[e, IM]] = jc * w
        rscale[I[e, IL]] = 1.0
        rscale[I[e, IM]] = w


def state(s, z):
    """Centre-of-mass position r and velocity p/m (…, n, 2) from unknowns z (…, nz)."""
    I, F = s
    return gather(z, I[:, X:X + 2]), gather(z, I[:, P:P + 2]) / F[:, M][:, None]


def kinetic(s, x, v):
    """½ m |ṙ|² + ½ J |ḋ|², summed over the rigid bodies, per sample; ``x``, ``v`` (…, n_ξ)
    the coordinates and their rates by ξ slot (a rigid body's four: ṙ and ḋ = π/J)."""
    I, F = s
    vr = gather(v, I[:, X:X + 2])
    vd = gather(v, I[:, X + 2:X + 4])
    return (0.5 * np.sum(vr ** 2, axis=-1) @ np.ascontiguousarray(F[:, M])
            + 0.5 * np.sum(vd ** 2, axis=-1) @ np.ascontiguousarray(F[:, JC]))


def kinetic_z(s, z):
    """½ |p|²/m + ½ |π|²/J summed over the rigid bodies, from unknowns z (…, nz): the form
    the energy proof conserves (the proposed interface for ``Graph.energy``)."""
    I, F = s
    p = gather(z, I[:, P:P + 2])
    pi = gather(z, I[:, P + 2:P + 4])
    return (0.5 * np.sum(p ** 2, axis=-1) @ (1.0 / F[:, M])
            + 0.5 * np.sum(pi ** 2, axis=-1) @ (1.0 / F[:, JC]))


def rates(s, z):
    """The rates of the rigid bodies' coordinates by their ξ slots: ṙ = p/m, ḋ = π/J
    (…, n, 4), from unknowns z (…, nz) (what :func:`kinetic` reads as ``v``)."""
    I, F = s
    return gather(z, I[:, P:P + 4]) / F[:, [M, M, JC, JC]]


def _num(v: float) -> str:
    return f"{v:.6g}"


def _name(graph, e):
    return graph.layout.instances[NAME][e]


def rows(graph, s, e):
    name = _name(graph, e)
    I, F = s
    m, jc = _num(F[e, M]), _num(F[e, JC])
    lam, mu = f"λ[{name}]", f"μ[{name}]"
    for c, mom in (("x", "p"), ("y", "q")):
        yield f"δ{c}[{name}]", f"{mom}⁺[{name}] − {mom}[{name}]"
        yield f"δ{mom}[{name}]", f"{c}⁺[{name}] − {c}[{name}] − Δt {mom}̄[{name}]/{m}"
    for c, mom in (("dx", "πx"), ("dy", "πy")):
        yield (f"δ{c}[{name}]", f"{mom}⁺[{name}] − {mom}[{name}] − Δt (2{lam} {c}̄[{name}]"
               f" + {mu} {mom}̄[{name}]/{jc})")
        yield (f"δ{mom}[{name}]", f"{c}⁺[{name}] − {c}[{name}] − Δt ({mom}̄[{name}]"
               f" − {mu} {c}̄[{name}])/{jc}")
    yield f"f[{name}]", f"dx⁺[{name}]² + dy⁺[{name}]² − 1"
    yield f"g[{name}]", f"(dx⁺[{name}] πx⁺[{name}] + dy⁺[{name}] πy⁺[{name}])/{jc}"


OUTPUTS = (
    ("position", "m", "position of the centre of mass of {name} in the scene frame (x right, "
     "y up)", ("time", "component"), "position"),
    ("velocity", "m/s", "velocity of the centre of mass of {name} in the scene frame",
     ("time", "component"), "velocity"),
)
# datasets only a rigid body has (its tracked angle and rate)
OUTPUTS_OWN = (
    ("angle", "rad", "angle of {name}: its x axis from the scene's x axis, counter-clockwise "
     "(continuous)", ("time",), "tracked"),
    ("angular_rate", "rad/s", "angular rate of {name}", ("time",), "tracked_rate"),
)

TYPE = ElementType(
    name=NAME, kind="body", build=build, residual=residual, jacobian=jacobian,
    pattern=pattern, rows=rows, kinematics=kinematics,
    tracked_initial=tracked_initial, slots=slots, initial=initial,
    scales=scales, state=state, kinetic=kinetic, kinetic_z=kinetic_z, violation=violation,
    outputs=OUTPUTS + OUTPUTS_OWN,
    reference="the reference solver does not model rigid bodies yet", schema=None,
    inline=True,  # inlined: drives' and loads' arrays and the time
    # argument made the four-bar 8-10 % slower called (0.0601 s vs 0.0545 s a 10 s run,
    # CPU best of 20); inlined 0.0558 s, for 2.5 s more of a cold compile (29.7 → 32.2 s)
    noun="rigid bodies", label=_name,
    doc="planar rigid body in natural coordinates: x, y, d_x, d_y, p, q, π_x, π_y")
