"""MuJoCo: an MJCF of the seed's double pendulum, stepped by ``mujoco.rollout``.

MuJoCo's world has z up; the scene's plane (x right, y up) is MuJoCo's x–z plane, and both
hinges turn about −y so that a positive angle swings the bob towards +x, as in mbsim
(child = pivot + L (sin θ, −cos θ)). Each body's frame sits at its hinge and its mass at
the end of the rod, so angle 0 hangs down. MuJoCo's hinge angles are relative to the
parent body: θ1 = q1, θ2 = q1 + q2.

MuJoCo refuses bodies without rotational inertia, so each point mass gets ``INERTIA`` about
every axis: a model error of relative size INERTIA / (m L²) in the link inertias (2.5e-13
here). With 1e-9 that error floors the RK4 position error near 2e-8 m over 500 s; 1e-12
keeps it below the step sizes run here while staying well above MuJoCo's floor.
"""
from __future__ import annotations

import math
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import common as C  # noqa: E402

from peers import Run, bobs_from_angles  # noqa: E402

INERTIA = 1e-12  # kg m², about each axis of each bob (MuJoCo needs it > mjMINVAL = 1e-15)

MJCF = """<mujoco model="double-pendulum (seed Table 2)">
  <option timestep="{dt!r}" integrator="{integrator}" gravity="0 0 {gz!r}">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <body name="upper" pos="0 0 0">
      <joint name="shoulder" type="hinge" axis="0 -1 0" pos="0 0 0"/>
      <inertial pos="0 0 {z1!r}" mass="{m1!r}" diaginertia="{i!r} {i!r} {i!r}"/>
      <body name="lower" pos="0 0 {z1!r}">
        <joint name="elbow" type="hinge" axis="0 -1 0" pos="0 0 0"/>
        <inertial pos="0 0 {z2!r}" mass="{m2!r}" diaginertia="{i!r} {i!r} {i!r}"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def mjcf(integrator: str, dt: float, inertia: float = INERTIA) -> str:
    """The MJCF text: point masses C.M1, C.M2 on massless rods C.L1, C.L2, gravity C.G."""
    return MJCF.format(dt=dt, integrator=integrator, gz=-C.G, z1=-C.L1, z2=-C.L2,
                       m1=C.M1, m2=C.M2, i=inertia)


def version() -> str:
    import mujoco
    return mujoco.__version__


def run(deg: float, t_end: float, integrator: str, dt: float, sample: float = 0.01) -> Run:
    """Roll out ``t_end / dt`` steps; keep every ``sample / dt``-th recorded state."""
    import mujoco
    from mujoco import rollout

    model = mujoco.MjModel.from_xml_string(mjcf(integrator, dt))
    data = mujoco.MjData(model)
    data.qpos[:] = [math.radians(deg), 0.0]  # both links at deg from down: elbow straight
    data.qvel[:] = 0.0
    mujoco.mj_forward(model, data)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    s0 = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, s0, spec)
    nstep = int(round(t_end / dt))
    t0, c0 = time.perf_counter(), time.process_time()
    state, _ = rollout.rollout(model, data, s0[None], nstep=nstep)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    every = max(1, int(round(sample / dt)))
    st = np.concatenate([s0[None], state[0, every - 1::every]])
    # FULLPHYSICS = [time, qpos (2), qvel (2), act (0), …]
    t, q1, q2, v1, v2 = st[:, 0], st[:, 1], st[:, 2], st[:, 3], st[:, 4]
    up, lo, vup, vlo = bobs_from_angles(q1, q1 + q2, v1, v1 + v2, C.L1, C.L2)
    status = "finished" if np.all(np.isfinite(st)) else "non-finite state"
    # MuJoCo's clock accumulates dt (off by ~1e-10 s at 500 s); the dynamics is autonomous,
    # so the sample times are the exact multiples of the step
    t = np.arange(len(st)) * (every * dt)
    return Run(wall, t, up, lo, vup, vlo, steps=nstep, status=status, cpu=cpu)
