"""The seed's Eq. (13) compiled with numba: a right-hand side for scipy, and a hand-written
fixed-step RK4 loop, the floor a code specialised to this 2-DOF problem reaches.

The same equation as ``common.eq13_rhs`` (plain Python), operation for operation.
"""
from __future__ import annotations

import os
import sys
import time

import numba
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import common as C  # noqa: E402

from peers import Run, bobs_from_angles  # noqa: E402

M1, M2, L1, L2, G = C.M1, C.M2, C.L1, C.L2, C.G


_accel = numba.njit(cache=True)(C.eq13_accel)  # the same Eq. (13), compiled


@numba.njit(cache=True)
def rhs(t, y):
    """Eq. (13) for scipy: y = [θ1, θ2, ω1, ω2] → ẏ (a new array, as scipy expects)."""
    out = np.empty(4)
    a1, a2 = _accel(y[0], y[1], y[2], y[3])
    out[0] = y[2]
    out[1] = y[3]
    out[2] = a1
    out[3] = a2
    return out


@numba.njit(cache=True)
def _rk4(y0, dt, n_steps, every, out):
    """Classical RK4, ``n_steps`` of ``dt``; stores y every ``every`` steps into ``out``."""
    y = y0.copy()
    out[0] = y
    k = 1
    for i in range(1, n_steps + 1):
        a1, a2 = _accel(y[0], y[1], y[2], y[3])
        k1 = (y[2], y[3], a1, a2)
        b1, b2 = _accel(y[0] + 0.5 * dt * k1[0], y[1] + 0.5 * dt * k1[1],
                        y[2] + 0.5 * dt * k1[2], y[3] + 0.5 * dt * k1[3])
        k2 = (y[2] + 0.5 * dt * k1[2], y[3] + 0.5 * dt * k1[3], b1, b2)
        c1, c2 = _accel(y[0] + 0.5 * dt * k2[0], y[1] + 0.5 * dt * k2[1],
                        y[2] + 0.5 * dt * k2[2], y[3] + 0.5 * dt * k2[3])
        k3 = (y[2] + 0.5 * dt * k2[2], y[3] + 0.5 * dt * k2[3], c1, c2)
        d1, d2 = _accel(y[0] + dt * k3[0], y[1] + dt * k3[1],
                        y[2] + dt * k3[2], y[3] + dt * k3[3])
        k4 = (y[2] + dt * k3[2], y[3] + dt * k3[3], d1, d2)
        for j in range(4):
            y[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
        if i % every == 0:
            out[k] = y
            k += 1
    return k


def warm_up() -> None:
    """Compile (or load from the cache) both kernels, outside any timing."""
    rhs(0.0, np.zeros(4))
    # scipy's finite-difference Jacobian (Radau, LSODA) passes columns of a 2-D array:
    # a non-contiguous layout, which numba compiles separately on first sight
    rhs(0.0, np.zeros((4, 2))[:, 0])
    _rk4(np.zeros(4), 0.01, 1, 1, np.empty((2, 4)))


def run_rk4(y0: np.ndarray, t_end: float, dt: float, sample: float = 0.01) -> Run:
    """Hand-written RK4 at ``dt``, sampled every ``sample`` s (a multiple of dt)."""
    n = int(round(t_end / dt))
    every = max(1, int(round(sample / dt)))
    out = np.empty((n // every + 1, 4))
    t0, c0 = time.perf_counter(), time.process_time()
    got = _rk4(np.asarray(y0, dtype=float), dt, n, every, out)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    y = out[:got]
    t = np.arange(got) * (every * dt)
    up, lo, vup, vlo = bobs_from_angles(y[:, 0], y[:, 1], y[:, 2], y[:, 3], L1, L2)
    return Run(wall, t, up, lo, vup, vlo, steps=n, cpu=cpu)
