"""Loads of format 2: a force at a body point and a torque on a body, each a function of
time (``forces: {NAME: {type: load, body, point, x, y, torque, frame}}``; the paper's
Table 1, 'Force' column).

In natural coordinates q_b = (r, d) the point P = r + a d + b R d is linear in q, so a force
F at P does virtual work F·δP = F·δr + (a F + b RᵀF)·δd: generalised forces Q_r = F,
Q_d = a F + b RᵀF (R the rotation by +90°). A torque τ does τ δφ; with δd = R d δφ for a
unit director, Q_d = τ R d / |d|². Over a step both are taken at the midpoint (t̄ = t + Δt/2,
d̄): δξ rows −= Δt Q. A force in the body frame (``frame: body``) has the scene components
F = F_x d̄ + F_y R d̄. The load's work over the step is Δq·Q (its ``work``: what its rows add
to the momentum balance, along the step), summed into ``/energy/input``, so the budget
total − input + dissipated = E(0) stays exact to round-off (``docs/derivation.md`` §16);
the load itself is integrated to second order (the midpoint rule in time).

Struct of arrays ``(I, F)`` (n loads): ``I`` (n, 8) int64: the body's ξ slots (X..X+3;
−1 for a point mass's director), the columns of ``F`` where the x, y and torque functions
start (FX, FY, FT; −1 where none is given) and the frame (FRAME: 0 scene, 1 body); ``F``
the point (A, B: body frame, m), then the time functions (:mod:`mbsim.elements.timefn`
programs).
"""
from __future__ import annotations

import numpy as np

from mbsim.elements import timefn
from mbsim.elements.base import ElementType
from mbsim.elements.revolute import POINT_REF
from mbsim.elements.timefn import evaluate
from mbsim.model.types import RigidBody

NAME = "load"

X, FX, FY, FT, FRAME = 0, 4, 5, 6, 7  # columns of I
A, B, PROG = 0, 1, 2  # columns of F (from PROG: its time functions' programs)

SCHEMA = {
    "type": "object",
    "additionalProperties": False,
    "required": ["type", "body"],
    "description": "A load (format 2): a force [x, y] at a point of `body` and/or a torque "
                   "on it, each a function of time (a number or quantity is a constant; see "
                   "the drives for the functions). The force is in the scene frame, or in "
                   "the body's (`frame: body`: x along the body's x axis). Its work is "
                   "counted in /energy/input.",
    "properties": {
        "type": {"type": "string", "const": "load", "description": "The force type: 'load'."},
        "body": {"type": "string", "description": "The body it acts on."},
        "point": dict(POINT_REF, description="Where the force acts (default the centre of "
                      "mass)."),
        "x": {"$ref": "#/$defs/function_force", "description": "The force's x component (N) "
              "as a function of time."},
        "y": {"$ref": "#/$defs/function_force", "description": "The force's y component (N) "
              "as a function of time."},
        "torque": {"$ref": "#/$defs/function_torque", "description": "A torque on the body "
                   "(N m, counter-clockwise) as a function of time (not on a point mass)."},
        "frame": {"type": "string", "enum": ["scene", "body"], "default": "scene",
                  "description": "The frame of the force's components."},
    },
}


def _entries(model):
    return [f for f in model.forces if f.element == NAME]


def point(model, params) -> tuple:
    """Where the load's force acts, in its body's frame (m): its ``point`` (a name or
    [a, b]) on a rigid body, else the centre."""
    from mbsim.elements.spring_damper import body_point

    body = model.bodies[model.body_index(params["body"])]
    if "point" in params and isinstance(body, RigidBody):
        return body_point(body, params["point"])
    return (0.0, 0.0)


def build(model, layout):
    entries = _entries(model)
    n = len(entries)
    I = np.full((n, 8), -1, dtype=np.int64)
    programs = [[timefn.compile(f.params[key]) for key in ("x", "y", "torque")
                 if key in f.params] for f in entries]
    F = np.zeros((n, PROG + max([sum(p.size for p in ps) for ps in programs], default=0)))
    for i, f in enumerate(entries):
        offset = PROG
        p = f.params
        b = model.bodies[layout.body(p["body"])]
        xi = layout.coordinates(b.name)[0]
        I[i, X:X + len(xi)] = xi
        I[i, FRAME] = 1 if p.get("frame") == "body" else 0
        F[i, A:B + 1] = point(model, p)
        given = iter(programs[i])
        for col, key in ((FX, "x"), (FY, "y"), (FT, "torque")):
            if key in p:
                prog = next(given)
                I[i, col] = offset
                F[i, offset:offset + prog.size] = prog
                offset += prog.size
    return I, F


def values(I, F, e, t):
    """The load's x, y (its frame's) and torque at time t (0 where not given)."""
    Pr = F[e]
    fx = 0.0
    fy = 0.0
    tau = 0.0
    if I[e, FX] >= 0:
        fx = evaluate(Pr, I[e, FX], t)[0]
    if I[e, FY] >= 0:
        fy = evaluate(Pr, I[e, FY], t)[0]
    if I[e, FT] >= 0:
        tau = evaluate(Pr, I[e, FT], t)[0]
    return fx, fy, tau


def generalised(e, s, z, zn, t, dt):
    """The load's generalised forces at the step's midpoint: on r (Q_x, Q_y) and on d
    (Q_dx, Q_dy); no allocation (the terms run without numba's reference counting)."""
    I, F = s
    fx, fy, tau = values(I, F, e, t + 0.5 * dt)
    dx = 1.0
    dy = 0.0
    if I[e, X + 2] >= 0:
        dx = 0.5 * (z[I[e, X + 2]] + zn[I[e, X + 2]])
        dy = 0.5 * (z[I[e, X + 3]] + zn[I[e, X + 3]])
    if I[e, FRAME] == 1:  # body frame: F = F_x d̄ + F_y R d̄
        gx = fx * dx - fy * dy
        gy = fx * dy + fy * dx
        fx = gx
        fy = gy
    a = F[e, A]
    b = F[e, B]
    # Q_d = a F + b RᵀF, RᵀF = (F_y, −F_x); a torque adds τ R d̄/|d̄|², R d̄ = (−d̄_y, d̄_x)
    qdx = a * fx + b * fy
    qdy = a * fy - b * fx
    if tau != 0.0:
        nn = dx * dx + dy * dy
        qdx -= tau * dy / nn
        qdy += tau * dx / nn
    return fx, fy, qdx, qdy


def residual(e, s, z, zn, t, dt, R):
    I = s[0]
    q0, q1, q2, q3 = generalised(e, s, z, zn, t, dt)
    R[I[e, X]] -= dt * q0
    R[I[e, X + 1]] -= dt * q1
    if I[e, X + 2] >= 0:
        R[I[e, X + 2]] -= dt * q2
        R[I[e, X + 3]] -= dt * q3


def jacobian(e, s, z, zn, t, dt, J):
    """∂/∂d⁺ of the midpoint Q_d (∂d̄/∂d⁺ = ½): a body-frame force is linear in d̄; a torque's
    τ R d̄/|d̄|² has ∂/∂d̄ = τ (R − 2 R d̄ d̄ᵀ/|d̄|²)/|d̄|²."""
    I, F = s
    if I[e, X + 2] < 0 or (I[e, FRAME] != 1 and I[e, FT] < 0):
        return  # a scene-frame force: constant in q
    fx, fy, tau = values(I, F, e, t + 0.5 * dt)
    dx = 0.5 * (z[I[e, X + 2]] + zn[I[e, X + 2]])
    dy = 0.5 * (z[I[e, X + 3]] + zn[I[e, X + 3]])
    # ∂Q/∂d̄: rows r_x, r_y, d_x, d_y; columns d̄_x, d̄_y
    j00 = j01 = j10 = j11 = j20 = j21 = j30 = j31 = 0.0
    if I[e, FRAME] == 1:
        # F = (fx dx − fy dy, fx dy + fy dx): ∂F/∂d̄ = [[fx, −fy], [fy, fx]]
        a = F[e, A]
        b = F[e, B]
        j00 = fx
        j01 = -fy
        j10 = fy
        j11 = fx
        j20 = a * j00 + b * j10  # Q_d = a F + b (F_y, −F_x)
        j21 = a * j01 + b * j11
        j30 = a * j10 - b * j00
        j31 = a * j11 - b * j01
    if I[e, FT] >= 0:
        nn = dx * dx + dy * dy
        n2 = nn * nn
        j20 += 2.0 * tau * dy * dx / n2  # ∂(−τ d̄_y/nn)
        j21 += -tau / nn + 2.0 * tau * dy * dy / n2
        j30 += tau / nn - 2.0 * tau * dx * dx / n2  # ∂(τ d̄_x/nn)
        j31 += -2.0 * tau * dx * dy / n2
    cx = I[e, X + 2]
    cy = I[e, X + 3]
    h = 0.5 * dt
    J[I[e, X], cx] -= h * j00
    J[I[e, X], cy] -= h * j01
    J[I[e, X + 1], cx] -= h * j10
    J[I[e, X + 1], cy] -= h * j11
    J[cx, cx] -= h * j20
    J[cx, cy] -= h * j21
    J[cy, cx] -= h * j30
    J[cy, cy] -= h * j31


def work(e, s, z, zn, t, dt):
    """Δq·Q: the work of the load over the step (J)."""
    I = s[0]
    q0, q1, q2, q3 = generalised(e, s, z, zn, t, dt)
    w = (z[I[e, X]] - zn[I[e, X]]) * q0 + (z[I[e, X + 1]] - zn[I[e, X + 1]]) * q1
    if I[e, X + 2] >= 0:
        w += (z[I[e, X + 2]] - zn[I[e, X + 2]]) * q2 + (z[I[e, X + 3]] - zn[I[e, X + 3]]) * q3
    return w


def pattern(s):
    """A rigid body's δξ rows on its director (a body-frame force, a torque)."""
    I = s[0]
    for e in range(I.shape[0]):
        if I[e, X + 2] >= 0 and (I[e, FRAME] == 1 or I[e, FT] >= 0):
            for r in range(4):
                for c in (2, 3):
                    yield int(I[e, X + r]), int(I[e, X + c])


def rows(graph, s, e):
    f = _entries(graph.model)[e]
    p = f.params
    b = p["body"]
    frame = " (body frame)" if p.get("frame") == "body" else ""
    for key, row in (("x", "x"), ("y", "y")):
        if key in p:
            yield f"δ{row}[{b}]", f"− Δt F{key}(t̄){frame}, F{key}(t) = {timefn.describe(p[key])}"
    if "torque" in p:
        yield f"δdx[{b}]", f"+ Δt τ(t̄) d̄y/|d̄|², τ(t) = {timefn.describe(p['torque'])}"
        yield f"δdy[{b}]", "− Δt τ(t̄) d̄x/|d̄|²"


def check(checker, name, entry):
    """The body exists; a torque only on a rigid body; something is given; the functions
    are valid."""
    path = ("forces", name)
    if checker.data.get("mbsim") != 2:
        checker.add(path + ("type",), "loads (forces and torques in time) need format 2",
                    "write 'mbsim: 2' and the mechanism in format 2")
        return
    body = entry["body"]
    if body not in checker.bodies:
        from mbsim.model.validation import suggest

        checker.add(path + ("body",), f"load '{name}' acts on body '{body}', which does not "
                    "exist", suggest(body, list(checker.bodies)) or "name one of the bodies")
        return
    if not any(k in entry for k in ("x", "y", "torque")):
        checker.add(path, f"load '{name}' gives no force and no torque", "give 'x' and/or "
                    "'y' (a force, N) or 'torque' (N m), each a function of time", key=True)
    if checker.is_point_mass(body):
        for key in ("torque",):
            if key in entry:
                checker.add(path + (key,), f"'{body}' is a point mass: a torque does not "
                            "turn it", "apply it to a rigid body or a bar", key=True)
        if entry.get("frame") == "body":
            checker.add(path + ("frame",), f"'{body}' is a point mass: it has no body frame",
                        "remove 'frame: body' (the scene frame)", key=True)
    for key in ("x", "y", "torque"):
        if key in entry:
            for where, message, hint in timefn.check(entry[key], path + (key,)):
                checker.add(where, message, hint)
    if "point" in entry and not checker.is_point_mass(body):
        try:
            checker._point(body, entry["point"])
        except KeyError:
            checker.add(path + ("point",), f"body '{body}' has no point '{entry['point']}'",
                        f"name one of its points ({checker._points_of(body)}) or give "
                        "[a, b]")


def bodies(entry):
    return [entry["body"]]


def timescales(entry, masses):
    """The fastest sine of each of its functions: the load changes at that rate, and a step
    must follow it (the dt check, ``docs/derivation.md`` §8a)."""
    from mbsim.elements.base import Scale

    out = []
    for key in ("x", "y", "torque"):
        if key in entry.params:
            omega = abs(timefn.fastest(timefn.compile(entry.params[key])))
            if omega > 0.0:
                out.append(Scale("oscillation", omega, f"load '{entry.name}' ({key}: a sine of "
                                 f"ω = {omega:.3g} rad/s)", key, ()))
    return out


TYPE = ElementType(
    name=NAME, kind="force", build=build, residual=residual, jacobian=jacobian,
    pattern=pattern, rows=rows, work=work, check=check, bodies=bodies, schema=SCHEMA,
    timescales=timescales,
    collection="forces", type_name="load", inline=False,
    helpers=(values, generalised),
    label=lambda graph, e: _entries(graph.model)[e].name,
    reference="native",  # the DAE of the reference models it (dae_rigid, rigid_forces)
    doc="load of format 2: a force at a body point and a torque, functions of time")
