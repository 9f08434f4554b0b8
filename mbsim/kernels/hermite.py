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


def hermite5(y0, y1, w0, w1, h, s, ym, wm, hm):
    """Quintic Hermite through the values and slopes at −hm (``ym``, ``wm``), 0 (``y0``,
    ``w0``) and h (``y1``, ``w1``): value and slope at ``s`` (in [0, h]).

    The dense output of a step of order 4 or 6 (a composition, :mod:`mbsim.schemes.hwp`):
    the step [0, h] with the one before it, [−hm, 0]. Its error is
    s²(s − h)²(s + hm)² y⁽⁶⁾/720, O(h⁶) in the value and O(h⁵) in the slope, so a section point
    is as accurate as the trajectory at order 4 and, up to a constant, at order 6 (the cubic
    :func:`hermite`'s O(h⁴) was not). Written in Newton's form about the nodes 0, 0, h, h, −hm,
    −hm: the cubic Hermite of the step plus two terms, c₄ s²(s − h)² and
    c₅ s²(s − h)²(s + hm), that vanish with their slopes at both ends of the step.
    """
    a = (y1 - y0) / h  # divided differences [0, h], [h, -hm]
    b = (y1 - ym) / (h + hm)
    d00h = (a - w0) / h  # second: [0,0,h], [0,h,h], [h,h,-hm], [h,-hm,-hm]
    d0hh = (w1 - a) / h
    dhhm = (w1 - b) / (h + hm)
    dhmm = (b - wm) / (h + hm)
    c3 = (d0hh - d00h) / h  # third: [0,0,h,h], [0,h,h,-hm], [h,h,-hm,-hm]
    e1 = (d0hh - dhhm) / hm
    e2 = (dhhm - dhmm) / (h + hm)
    c4 = (c3 - e1) / hm  # fourth: [0,0,h,h,-hm], [0,h,h,-hm,-hm]
    f1 = (e1 - e2) / hm
    c5 = (c4 - f1) / hm  # fifth
    q = s * s * (s - h)  # the Newton basis s², s²(s − h), s²(s − h)², s²(s − h)²(s + hm)
    r = q * (s - h)
    dq = s * (3.0 * s - 2.0 * h)
    dr = 2.0 * s * (s - h) * (2.0 * s - h)
    val = y0 + s * (w0 + s * d00h) + c3 * q + c4 * r + c5 * r * (s + hm)
    der = w0 + 2.0 * s * d00h + c3 * dq + c4 * dr + c5 * (dr * (s + hm) + r)
    return val, der
