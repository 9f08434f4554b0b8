"""Format-2 models built in code for tests/test_rigid.py: bars hinged at points, with
consistent initial states (the loader's job, done here by hand)."""
from __future__ import annotations

import math

import numpy as np

from mbsim.elements.registry import TYPES
from mbsim.model.types import (GROUND, InitialState, Model, Output, Revolute, RigidBody,
                               Simulation)

G = 9.807


def bar(name: str, mass: float, length: float) -> RigidBody:
    """A uniform bar: J = m L²/12, ends a = (−L/2, 0) and b = (+L/2, 0)."""
    return RigidBody(name, mass, mass * length ** 2 / 12.0,
                     (("a", (-length / 2, 0.0)), ("b", (length / 2, 0.0))), type="bar")


def _rot(p, c, s):
    return np.array([c * p[0] - s * p[1], s * p[0] + c * p[1]])


def chain(masses, lengths, phis, spins=None, *, at=(0.0, 0.0), dt=1e-3, t_end=1.0,
          gravity=(0.0, -G)) -> Model:
    """A chain of bars, each hinged at its end 'a' to the previous bar's end 'b' (the first
    to ground at ``at``); ``phis``, ``spins`` the bars' angles from the scene's x axis (so
    −π/2 hangs) and rates."""
    n = len(masses)
    spins = [0.0] * n if spins is None else list(spins)
    bodies = tuple(bar(f"b{i}", m, L) for i, (m, L) in enumerate(zip(masses, lengths)))
    joints, pos, vel = [], [], []
    pivot, vpivot = np.array(at, dtype=float), np.zeros(2)
    for i, b in enumerate(bodies):
        parent = GROUND if i == 0 else bodies[i - 1].name
        ppoint = tuple(at) if i == 0 else bodies[i - 1].point("b")
        joints.append(Revolute(f"h{i}", parent, b.name, ppoint, b.point("a")))
        c, s = math.cos(phis[i]), math.sin(phis[i])
        arm = _rot(b.point("a"), c, s)  # A d: the point from the centre of mass
        r = pivot - arm
        v = vpivot - spins[i] * np.array([-arm[1], arm[0]])  # d/dt (A d) = ω R A d
        pos.append(tuple(r))
        vel.append(tuple(v))
        tip = _rot(b.point("b"), c, s)
        pivot, vpivot = r + tip, v + spins[i] * np.array([-tip[1], tip[0]])
    rel = [phis[0]] + [phis[i] - phis[i - 1] for i in range(1, n)]
    wrel = [spins[0]] + [spins[i] - spins[i - 1] for i in range(1, n)]
    init = InitialState(tuple(rel), tuple(wrel), tuple(pos), tuple(vel),
                        orientation=tuple(phis), spin=tuple(spins))
    return Model("rigid chain", tuple(gravity), bodies, tuple(joints), init,
                 Simulation(t_end, dt, 1e-12, 20), Output(1), format_version=2)


def residual(g, z, zn, dt):
    """The step residual from the uncompiled element terms (NumPy)."""
    R = np.zeros(g.nz)
    for t, s in zip(TYPES, g.elements):
        for e in range(len(s[0])):
            t.residual(e, s, z, zn, 0.0, dt, R)
    return R


def jacobian(g, z, zn, dt):
    J = np.zeros((g.nz, g.nz))
    for t, s in zip(TYPES, g.elements):
        if t.jacobian is not None:
            for e in range(len(s[0])):
                t.jacobian(e, s, z, zn, 0.0, dt, J)
    return J


def assert_jacobian_and_pattern(g, dt=0.01, seeds=3):
    """The Jacobian of the uncompiled terms against central differences of their residual
    (relative 1e-7) at random states, and no entry outside the elimination's pattern."""
    from _models import central_differences
    from mbsim.assembly.elimination import pattern as jacobian_pattern

    P = jacobian_pattern(g)
    for seed in range(seeds):
        z, zn = random_state(g, seed)
        J = jacobian(g, z, zn, dt)
        fd = central_differences(lambda x: residual(g, x, zn, dt), z)
        assert np.abs(J - fd).max() / np.abs(J).max() < 1e-7
        assert not np.any((J != 0) & ~P), [(g.rows[r], g.unknowns[c])
                                           for r, c in zip(*np.nonzero((J != 0) & ~P))]


def random_state(g, seed):
    rng = np.random.default_rng(seed)
    zn = g.z0 + 0.1 * rng.standard_normal(g.nz)
    z = zn + 0.05 * rng.standard_normal(g.nz)
    return z, zn


def period(t, theta):
    """The mean period from the upward zero crossings of ``theta`` (linear interpolation:
    θ'' vanishes with θ, so its error is of third order)."""
    k = np.nonzero((theta[:-1] < 0) & (theta[1:] >= 0))[0]
    tc = t[k] - theta[k] * (t[k + 1] - t[k]) / (theta[k + 1] - theta[k])
    assert len(tc) >= 2
    return (tc[-1] - tc[0]) / (len(tc) - 1)


def lagrange(poses, mass: dict, inertia: dict, gravity=(0.0, -G)):
    """The equations of motion of a mechanism in minimum coordinates q, written
    independently of the element terms: ``poses(q)`` gives every body's centre of mass r
    and a vector along its x axis, complex-safe (so ∂r/∂q and ∂φ/∂q come by the complex
    step, exact to round-off); M(q) = Σ m J_rᵀJ_r + J J_φᵀJ_φ, and
    M q̈ = −Σ_ij (∂M_ki/∂q_j − ½ ∂M_ij/∂q_k) q̇_i q̇_j + Σ m g·J_r (∂M by central
    differences). Returns ``rhs(t, y)`` for y = (q, q̇)."""
    g = np.asarray(gravity, dtype=float)

    def jacobians(q):
        n = len(q)
        h = 1e-30
        out = {}
        for k in range(n):
            dq = np.zeros(n, dtype=complex)
            dq[k] = 1j * h
            for name, (r, v) in poses(np.asarray(q, dtype=complex) + dq).items():
                re, dv = np.real(v), np.imag(v) / h
                jr, jphi = out.setdefault(name, (np.zeros((2, n)), np.zeros(n)))
                jr[:, k] = np.imag(r) / h
                jphi[k] = (re[0] * dv[1] - re[1] * dv[0]) / (re @ re)
        return out

    def M(q):
        return sum(mass[k] * jr.T @ jr + inertia[k] * np.outer(jp, jp)
                   for k, (jr, jp) in jacobians(q).items())

    def rhs(_t, y):
        n = len(y) // 2
        q, qd = np.asarray(y[:n], dtype=float), np.asarray(y[n:], dtype=float)
        h = 1e-5
        dM = []
        for j in range(n):
            e = np.zeros(n)
            e[j] = h
            dM.append((M(q + e) - M(q - e)) / (2 * h))
        coriolis = sum(dM[j] @ qd * qd[j] for j in range(n)) - 0.5 * np.array(
            [qd @ dM[k] @ qd for k in range(n)])
        force = sum(mass[k] * g @ jr for k, (jr, _jp) in jacobians(q).items())
        return np.concatenate([qd, np.linalg.solve(M(q), force - coriolis)])

    return rhs
