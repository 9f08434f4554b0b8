"""Format-2 models built in code for tests/test_rigid.py: bars hinged at points, with
consistent initial states (the loader's job, done here by hand)."""
from __future__ import annotations

import math

import numpy as np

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
