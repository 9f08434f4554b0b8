"""Cubic Hermite interpolation inside one step: written once, used compiled and not.

Plain Python on purpose (no numba import here): :mod:`mbsim.kernels.hwp` compiles it for
locating sections during a run, and :mod:`mbsim.post` calls it on NumPy arrays for sections
after the fact, so the two locate crossings with the same interpolant (and the same rule and
root finder, :mod:`mbsim.kernels.crossing`).
"""
from __future__ import annotations


def hermite(y0, y1, w0, w1, h, s):
    """Cubic Hermite through (0, y0, slope w0) and (h, y1, slope w1): value and slope at s.

    Scalars or broadcasting arrays; ``s`` runs from 0 to ``h``. Fourth-order accurate in
    ``h`` for the value and third-order for the slope.
    """
    t = s / h
    t2 = t * t
    t3 = t2 * t
    val = ((2 * t3 - 3 * t2 + 1) * y0 + (t3 - 2 * t2 + t) * h * w0
           + (-2 * t3 + 3 * t2) * y1 + (t3 - t2) * h * w1)
    der = ((6 * t2 - 6 * t) * y0 + (3 * t2 - 4 * t + 1) * h * w0
           + (-6 * t2 + 6 * t) * y1 + (3 * t2 - 2 * t) * h * w1) / h
    return val, der
