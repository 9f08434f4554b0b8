"""Exudyn: a planar mechanism of rigid bodies and hinges (the four-bar of
``models/four_bar.yaml``), for ``benchmarks/bench_four_bar.py``.

Each body is an ``ObjectRigidBody2D`` on a ``NodeRigidBody2D`` (coordinates x, y, φ of its
centre of mass, the node's reference coordinates set to the start pose, its initial
velocities to the start velocity and spin); each hinge an ``ObjectJointRevolute2D``
between two ``MarkerBodyPosition`` markers at the hinge's points (a ground hinge: a marker
on an ``ObjectGround``); gravity a ``LoadForceVector`` of m g on each body's centre of mass.
Marched by Exudyn's implicit generalized-α (``DynamicSolverType.GeneralizedAlpha``:
index-3 constraints, Lagrange multipliers, modified Newton per step) at a fixed step, the
same class of formulation as mbsim (maximum coordinates, constraints). Nothing here imports
mbsim: the mechanism comes in as plain numbers (:class:`Mechanism`).

Samples come from node sensors kept in memory (``storeInternal``), never files, every
``sample`` s (or every step if coarser). The conventions (settings, timing of
``SolveDynamic`` alone, the failure banner on stderr) are exudyn_pendulum's.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from peers.exudyn_pendulum import _settings, _solve, version  # noqa: F401  (version: re-export)


@dataclass
class Mechanism:
    """A planar mechanism of rigid bodies (nb) and hinges (nj), scene frame x right, y up.

    ``mass``, ``inertia`` (nb,): kg and kg m² about the centre of mass. ``hinges``: per hinge
    (parent, parent_point, child, child_point) with parent −1 for ground (its point then in
    the scene frame) and the points in the bodies' own frames (m). Start state (nb, 2) and
    (nb,): ``position`` of the centres of mass, ``orientation`` φ, ``velocity``, ``spin``.
    """

    mass: np.ndarray
    inertia: np.ndarray
    hinges: list
    position: np.ndarray
    orientation: np.ndarray
    velocity: np.ndarray
    spin: np.ndarray
    gravity: tuple = (0.0, -9.807)


@dataclass
class BodiesRun:
    """One timed run: ``wall`` the solve alone (s), ``setup`` building and assembling the
    system (s); samples ``t`` (n,), ``position``, ``velocity`` (n, nb, 2), ``orientation``,
    ``spin`` (n, nb)."""

    wall: float
    setup: float
    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    orientation: np.ndarray
    spin: np.ndarray
    steps: int
    status: str = "finished"
    info: dict = field(default_factory=dict)


def run(mech: Mechanism, t_end: float, dt: float, *, spectral_radius: float = 0.9,
        sample: float = 0.01) -> BodiesRun:
    """The mechanism over ``t_end`` s at the fixed step ``dt`` with generalized-α."""
    import exudyn as exu
    from exudyn.itemInterface import (LoadForceVector, MarkerBodyPosition, NodeRigidBody2D,
                                      ObjectGround, ObjectJointRevolute2D, ObjectRigidBody2D,
                                      SensorNode)
    t0 = time.perf_counter()
    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    ground = mbs.AddObject(ObjectGround())
    g = np.asarray(mech.gravity, dtype=float)
    nodes, bodies = [], []
    for i in range(len(mech.mass)):
        p, phi = mech.position[i], float(mech.orientation[i])
        v, w = mech.velocity[i], float(mech.spin[i])
        n = mbs.AddNode(NodeRigidBody2D(referenceCoordinates=[float(p[0]), float(p[1]), phi],
                                        initialCoordinates=[0, 0, 0],
                                        initialVelocities=[float(v[0]), float(v[1]), w]))
        b = mbs.AddObject(ObjectRigidBody2D(nodeNumber=n, mass=float(mech.mass[i]),
                                            inertia=float(mech.inertia[i])))
        com = mbs.AddMarker(MarkerBodyPosition(bodyNumber=b, localPosition=[0, 0, 0]))
        m = float(mech.mass[i])
        mbs.AddLoad(LoadForceVector(markerNumber=com, loadVector=[m * g[0], m * g[1], 0]))
        nodes.append(n)
        bodies.append(b)
    for parent, ppoint, child, cpoint in mech.hinges:
        on = ground if parent < 0 else bodies[parent]
        mp = mbs.AddMarker(MarkerBodyPosition(bodyNumber=on,
                                              localPosition=[ppoint[0], ppoint[1], 0]))
        mc = mbs.AddMarker(MarkerBodyPosition(bodyNumber=bodies[child],
                                              localPosition=[cpoint[0], cpoint[1], 0]))
        mbs.AddObject(ObjectJointRevolute2D(markerNumbers=[mp, mc]))
    ov = exu.OutputVariableType
    sens = [[mbs.AddSensor(SensorNode(nodeNumber=n, storeInternal=True, writeToFile=False,
                                      outputVariableType=o))
             for o in (ov.Position, ov.Velocity, ov.Rotation, ov.AngularVelocity)]
            for n in nodes]
    mbs.Assemble()
    n_steps = int(round(t_end / dt))
    s = _settings(t_end, n_steps, max(sample, dt))
    s.timeIntegration.adaptiveStep = False  # a fixed step, as mbsim's
    s.timeIntegration.generalizedAlpha.spectralRadius = spectral_radius
    setup = time.perf_counter() - t0
    wall, status = _solve(mbs, s, exu.DynamicSolverType.GeneralizedAlpha)
    data = [[np.asarray(mbs.GetSensorStoredData(k)) for k in row] for row in sens]
    n = min(len(x) for row in data for x in row)
    data = [[x[:n] for x in row] for row in data]
    t = data[0][0][:, 0]
    keep = np.r_[True, np.diff(t) > 1e-6] if n else np.zeros(0, bool)
    # the last sample is stored twice (Exudyn ends on a sliver step), as in the pendulum
    pos = np.stack([row[0][keep, 1:3] for row in data], axis=1)
    vel = np.stack([row[1][keep, 1:3] for row in data], axis=1)
    phi = np.stack([row[2][keep, -1] for row in data], axis=1)
    spin = np.stack([row[3][keep, -1] for row in data], axis=1)
    if n and status != "finished":
        status += f" (at t = {t[keep][-1]:.4g} s)"
    return BodiesRun(wall, setup, t[keep], pos, vel, phi, spin, n_steps, status)
