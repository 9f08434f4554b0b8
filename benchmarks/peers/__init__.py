"""Peer simulators for ``benchmarks/bench_peers.py``, one module each.

Each ``run_*`` function marches the seed's double pendulum (Table 2) and returns a
:class:`Run`: the wall and CPU time of the solver call alone and the samples it stored, converted to
bob positions and velocities in the scene frame (x right, y up, pivot at the origin). The
conversion is done after the clock stops. A peer that is not installed is reported by
:func:`missing`, never raised. (``exudyn_four_bar`` is the exception: rigid bodies and
hinges for ``benchmarks/bench_four_bar.py``, its samples the bodies' poses and rates.)
"""
from __future__ import annotations

import importlib.util
from dataclasses import dataclass, field

import numpy as np


@dataclass
class Run:
    """One timed run.

    ``t`` (n,) are the sample times; ``up``, ``lo`` (n, 2) the bob positions (m) and
    ``vup``, ``vlo`` (n, 2) their velocities (m/s). ``grid`` is True when ``t`` lies on the
    0.01 s grid; otherwise ``pos_on_grid`` gives (t, up, lo) interpolated onto it.
    ``status`` is ``"finished"`` or a short reason the solver stopped.
    """

    wall: float
    t: np.ndarray
    up: np.ndarray
    lo: np.ndarray
    vup: np.ndarray
    vlo: np.ndarray
    steps: int | None = None
    status: str = "finished"
    info: dict = field(default_factory=dict)
    on_grid: tuple | None = None  # (t, up, lo) on the 0.01 s grid, when t is not
    cpu: float | None = None  # process CPU time (s) of the same call as ``wall``


def missing(module: str) -> str | None:
    """None if ``module`` can be imported, else a one-line note naming the extra."""
    try:
        found = importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):  # a broken install, or sys.modules[module] = None
        found = False
    if not found:
        return f"{module} is not installed (pip install '.[bench]'): skipped"
    return None


def bobs_from_angles(th1, th2, w1, w2, l1: float, l2: float):
    """Bob positions and velocities (n, 2) each from absolute angles (from down) and rates."""
    s1, c1, s2, c2 = np.sin(th1), np.cos(th1), np.sin(th2), np.cos(th2)
    up = np.stack([l1 * s1, -l1 * c1], axis=-1)
    lo = up + np.stack([l2 * s2, -l2 * c2], axis=-1)
    vup = np.stack([l1 * w1 * c1, l1 * w1 * s1], axis=-1)
    vlo = vup + np.stack([l2 * w2 * c2, l2 * w2 * s2], axis=-1)
    return up, lo, vup, vlo


def hermite5(ts, q, qd, qdd, t):
    """Quintic Hermite interpolation of samples (ts, q, q̇, q̈) (n, k) at times t (m,).

    Used for the adaptive peers that store a sample per accepted step, not on a grid: the
    interpolant matches value, first and second derivative at both ends of every step, so
    its error is O(h⁶) and far below the solvers' own at the tolerances run here.
    """
    i = np.clip(np.searchsorted(ts, t, side="right") - 1, 0, len(ts) - 2)
    h = (ts[i + 1] - ts[i])[:, None]
    s = ((t - ts[i]) / h[:, 0])[:, None]
    s2, s3 = s * s, s * s * s
    s4, s5 = s3 * s, s3 * s2
    h0 = 1 - 10 * s3 + 15 * s4 - 6 * s5
    h1 = s - 6 * s3 + 8 * s4 - 3 * s5
    h2 = 0.5 * (s2 - 3 * s3 + 3 * s4 - s5)
    h3 = 0.5 * (s3 - 2 * s4 + s5)
    h4 = -4 * s3 + 7 * s4 - 3 * s5
    h5 = 10 * s3 - 15 * s4 + 6 * s5
    return (h0 * q[i] + h1 * h * qd[i] + h2 * h * h * qdd[i]
            + h3 * h * h * qdd[i + 1] + h4 * h * qd[i + 1] + h5 * q[i + 1])
