"""Exudyn: the seed's double pendulum two ways.

* Maximum coordinates, the class mbsim belongs to: two ``MassPoint2D`` bodies on
  ``NodePoint2D`` nodes, joined to ground and to each other by ``ConnectorDistance``
  constraints, gravity as a force on each mass; marched by Exudyn's implicit
  generalized-α (index 3, Newton per step) at a fixed step.
* Minimum coordinates: one ``KinematicTree`` with two ``RevoluteZ`` joints (relative angles,
  point masses at the link ends, zero inertia) on a ``NodeGenericODE2``, marched by the
  adaptive explicit DOPRI5.

Exudyn's own plane is x–y with gravity along −y, the scene frame itself. Samples come from
node sensors kept in memory (``storeInternal``), never written to files. The fixed-step runs
store every 0.01 s; the adaptive DOPRI5 runs store every accepted step (q, q̇, q̈), and the
positions are interpolated onto the 0.01 s grid after the clock stops (``peers.hermite5``).
"""
from __future__ import annotations

import contextlib
import math
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import common as C  # noqa: E402

from peers import Run, bobs_from_angles, hermite5, ode  # noqa: E402


def version() -> str:
    import exudyn
    return exudyn.__version__


def _settings(t_end: float, n_steps: int, write_period: float):
    import exudyn as exu
    s = exu.SimulationSettings()
    s.timeIntegration.endTime = t_end
    s.timeIntegration.numberOfSteps = n_steps
    s.timeIntegration.verboseMode = 0
    s.solution.file.write = False
    s.solution.sensors.writePeriod = write_period
    s.show.computationTime = False
    s.show.statistics = False
    return s


def _solve(mbs, settings, solver) -> tuple[float, str]:
    """Run SolveDynamic; (wall s, CPU s, "finished" or why it stopped). Exudyn's own failure
    banner goes to stderr, not to the Markdown printed on stdout."""
    import exudyn as exu
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        with contextlib.redirect_stdout(sys.stderr):
            ok = mbs.SolveDynamic(settings, solverType=solver)
        status = "finished" if ok else "solver returned False"
    except Exception as e:  # exudyn.SolverError and the C++ layer's RuntimeError
        status = f"stopped: {type(e).__name__}: {str(e).strip().splitlines()[0][:120]}"
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    del exu
    return wall, cpu, status


def run_mass_points(deg: float, t_end: float, dt: float, *, spectral_radius: float = 0.9,
                    newmark: bool = False, solver: str = "GeneralizedAlpha",
                    adaptive: bool = True, sample: float = 0.01) -> Run:
    """Two mass points, two distance constraints; generalized-α (or ``solver``) at ``dt``.

    ``spectral_radius`` 0.9 is Exudyn's default; ``newmark=True`` selects its Newmark
    trapezoidal rule (β 1/4, γ 1/2) instead. ``adaptive=False`` turns off Exudyn's step
    reduction after a failed Newton solve, so a run that will stop stops at once (with it,
    the same runs stop at the same time after some 100 s of halving the step).
    """
    import exudyn as exu
    from exudyn.itemInterface import (LoadForceVector, MarkerBodyPosition, MarkerNodePosition,
                                      NodePoint2D, ObjectConnectorDistance, ObjectGround,
                                      ObjectMassPoint2D, SensorNode)
    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    th = math.radians(deg)
    p1 = np.array([C.L1 * math.sin(th), -C.L1 * math.cos(th)])
    p2 = p1 + [C.L2 * math.sin(th), -C.L2 * math.cos(th)]
    ground = mbs.AddObject(ObjectGround())
    m_ground = mbs.AddMarker(MarkerBodyPosition(bodyNumber=ground, localPosition=[0, 0, 0]))
    nodes, markers = [], []
    for p, m in ((p1, C.M1), (p2, C.M2)):
        n = mbs.AddNode(NodePoint2D(referenceCoordinates=list(p), initialCoordinates=[0, 0],
                                    initialVelocities=[0, 0]))
        mbs.AddObject(ObjectMassPoint2D(mass=m, nodeNumber=n))
        mk = mbs.AddMarker(MarkerNodePosition(nodeNumber=n))
        mbs.AddLoad(LoadForceVector(markerNumber=mk, loadVector=[0, -m * C.G, 0]))
        nodes.append(n)
        markers.append(mk)
    mbs.AddObject(ObjectConnectorDistance(markerNumbers=[m_ground, markers[0]], distance=C.L1))
    mbs.AddObject(ObjectConnectorDistance(markerNumbers=[markers[0], markers[1]],
                                          distance=C.L2))
    ov = exu.OutputVariableType
    sens = [mbs.AddSensor(SensorNode(nodeNumber=n, storeInternal=True, writeToFile=False,
                                     outputVariableType=o))
            for n in nodes for o in (ov.Position, ov.Velocity)]
    mbs.Assemble()
    n_steps = int(round(t_end / dt))
    s = _settings(t_end, n_steps, max(sample, dt))
    s.timeIntegration.adaptiveStep = adaptive
    ga = s.timeIntegration.generalizedAlpha
    ga.spectralRadius = spectral_radius
    if newmark:
        ga.useNewmark = True
        ga.newmarkBeta, ga.newmarkGamma = 0.25, 0.5
    wall, cpu, status = _solve(mbs, s, getattr(exu.DynamicSolverType, solver))
    d = [np.asarray(mbs.GetSensorStoredData(k)) for k in sens]
    n = min(len(x) for x in d)
    if n and status == "finished":
        # the last sample is stored twice (Exudyn ends on a sliver step of ~3e-10 s)
        keep = np.r_[True, np.diff(d[0][:n, 0]) > 1e-6]
        d = [x[:n][keep] for x in d]
    t = d[0][:, 0] if n else np.zeros(0)
    up, vup, lo, vlo = (x[:, 1:3] for x in d)
    if n and status != "finished":
        status += f" (at t = {t[-1]:.4g} s)"
    return Run(wall, t, up, lo, vup, vlo, steps=n_steps, status=status, cpu=cpu)


def run_tree(deg: float, t_end: float, rtol: float, *, atol_per_rtol: float = 1e-2,
             max_step: float = 1.0, sample: float = 0.01) -> Run:
    """KinematicTree (minimum coordinates), DOPRI5 with automatic step size."""
    import exudyn as exu
    from exudyn.itemInterface import NodeGenericODE2, ObjectKinematicTree, SensorNode
    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    th = math.radians(deg)
    node = mbs.AddNode(NodeGenericODE2(referenceCoordinates=[0, 0], initialCoordinates=[th, 0],
                                       initialCoordinates_t=[0, 0], numberOfODE2Coordinates=2))
    zero = np.zeros((3, 3))
    mbs.AddObject(ObjectKinematicTree(
        nodeNumber=node, jointTypes=[exu.JointType.RevoluteZ] * 2, linkParents=[-1, 0],
        jointTransformations=exu.Matrix3DList([np.eye(3)] * 2),
        jointOffsets=exu.Vector3DList([[0, 0, 0], [0, -C.L1, 0]]),
        linkInertiasCOM=exu.Matrix3DList([zero, zero]),
        linkCOMs=exu.Vector3DList([[0, -C.L1, 0], [0, -C.L2, 0]]),
        linkMasses=[C.M1, C.M2], gravity=[0, -C.G, 0]))
    ov = exu.OutputVariableType
    sens = [mbs.AddSensor(SensorNode(nodeNumber=node, storeInternal=True, writeToFile=False,
                                     outputVariableType=o))
            for o in (ov.Coordinates, ov.Coordinates_t, ov.Coordinates_tt)]
    mbs.Assemble()
    s = _settings(t_end, max(1, int(round(t_end / max_step))), 0.0)  # a sample per step
    s.timeIntegration.automaticStepSize = True
    s.timeIntegration.relativeTolerance = rtol
    s.timeIntegration.absoluteTolerance = atol_per_rtol * rtol
    wall, cpu, status = _solve(mbs, s, exu.DynamicSolverType.DOPRI5)
    q, qd, qdd = (np.asarray(mbs.GetSensorStoredData(k)) for k in sens)
    keep = np.r_[True, np.diff(q[:, 0]) > 1e-9]  # drop repeated times and slivers
    q, qd, qdd = q[keep], qd[keep], qdd[keep]
    t = q[:, 0]
    a = np.column_stack([q[:, 1], q[:, 1] + q[:, 2]])  # absolute angles
    w = np.column_stack([qd[:, 1], qd[:, 1] + qd[:, 2]])
    al = np.column_stack([qdd[:, 1], qdd[:, 1] + qdd[:, 2]])
    if len(t) and not np.any(al[0]):
        # Exudyn stores q̈ = 0 at t = 0 (nothing is evaluated before the first step): give
        # the interpolant Eq. (13)'s value there, or the first step's positions are off
        al[0] = ode.rhs(0.0, np.r_[a[0], w[0]])[2:]
    up, lo, vup, vlo = bobs_from_angles(a[:, 0], a[:, 1], w[:, 0], w[:, 1], C.L1, C.L2)
    grid = np.arange(int(round(t[-1] / sample)) + 1) * sample
    ag = hermite5(t, a, w, al, grid)
    gu, gl, _, _ = bobs_from_angles(ag[:, 0], ag[:, 1], 0 * ag[:, 0], 0 * ag[:, 0],
                                    C.L1, C.L2)
    return Run(wall, t, up, lo, vup, vlo, steps=len(t) - 1, status=status, cpu=cpu,
               on_grid=(grid, gu, gl))
