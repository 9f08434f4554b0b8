"""Poincaré sections inside one interval: which levels it crosses, and where. Written once.

A section is "joint j's continuous angle θ passes ``angle + 2πk``" for any integer k, in a
direction (``DIRECTION``: −1 decreasing, +1 increasing, 0 both), or a *time* section: the
instants ``t_k = phase + k·period`` (a stroboscopic map of a driven scene), for which
:func:`time_slack` and :func:`time_first` are the one rule of which interval holds which
t_k. For an interval from θ0
to θ1 (a step of the marcher, a pair of stored samples, a piece of the reference's step)
:func:`level_index` and :func:`levels_crossed` are the one rule for which levels it crosses,
:func:`section_level` the one value of a level, and :func:`locate` the one root finder that
places the crossing inside the interval on an interpolant of θ.

Plain Python on purpose (no numba import here), as :mod:`mbsim.kernels.hermite`:

* :mod:`mbsim.kernels.hwp` compiles it (``njit(inline="always")``) and locates on the cubic
  Hermite interpolant of the step (:func:`hermite_at`);
* :mod:`mbsim.post.sections` calls the rule on NumPy arrays (every sample interval at once)
  and the locator on the same Hermite interpolant, so on a file stored every step the two
  agree to round-off;
* :mod:`mbsim.solver.reference` calls both on scalars, the locator on a Python callable:
  DOP853's dense output (7th order), which it must keep.
"""
from __future__ import annotations

import numpy as np

from mbsim.kernels.hermite import hermite, hermite5

DECREASING, BOTH, INCREASING = -1, 0, 1
# The one mapping of a section's direction (model, results file, --when) to its code.
DIRECTION = {"decreasing": DECREASING, "increasing": INCREASING, "both": BOTH}
TWO_PI = 2.0 * np.pi
HALVINGS = 100  # most halvings of a bracket in locate()
HERMITE_RTOL = 1e-15  # locate() on a Hermite interval of length h stops at a bracket ≤ this * h


def level_index(theta, angle):
    """k with ``angle + 2πk ≤ θ < angle + 2π(k+1)`` (as a float); scalars or arrays."""
    return np.floor((theta - angle) / TWO_PI)


def levels_crossed(k0, k1, direction):
    """The levels an interval crosses from level index ``k0`` to ``k1`` (:func:`level_index`
    of its ends) that count in ``direction`` (a ``DIRECTION`` code): ``(first, count)``, the
    levels ``first, first + 1, …, first + count − 1`` (floats; ``count`` 0: none).

    A step up from k0 to k1 crosses k0+1 … k1, a step down k1+1 … k0 (a fast spin crosses
    several); decreasing counts only steps down, increasing only steps up. Scalars or
    broadcasting arrays (no branches).
    """
    step = k1 - k0
    return np.minimum(k0, k1) + 1.0, abs(step) * (direction * step >= 0)


def section_level(angle, k):
    """The angle of level ``k`` of a section at ``angle``: ``angle + 2πk``."""
    return angle + TWO_PI * k


# A section time within TIME_ULPS float64 spacings (2.2e-16 |t|) of an interval's end is at
# that end: phase + k·period and t_start + n·dt reach the same instant by different roundings.
TIME_ULPS = 8.0
EPS = 2.220446049250313e-16


def time_slack(t):
    """How close (s) a section time must be to ``t`` to count as ``t`` (a few ulps of t)."""
    return TIME_ULPS * EPS * abs(t)


def time_first(t0, phase, period):
    """The least k (a float) with ``phase + k·period > t0 + time_slack(t0)``.

    The rule of time sections: interval (t0, t1] holds the section times t_k with
    ``t0 + slack(t0) < t_k ≤ t1 + slack(t1)``, so consecutive intervals that share their end
    (computed by the same arithmetic) hold every t_k exactly once, however a run is cut
    into chunks; a t_k within the slack of t1 is taken at t1 itself. Scalars (compiled in
    the marcher) or plain floats.
    """
    b = t0 + TIME_ULPS * EPS * abs(t0)  # time_slack(t0), written out: compiled inline
    k = np.floor((b - phase) / period)
    while phase + k * period > b:
        k -= 1.0
    while phase + k * period <= b:
        k += 1.0
    return k


def hermite_at(s, args):
    """The value at ``s`` of the cubic Hermite of ``args = (y0, y1, w0, w1, h)``: the
    interpolant :func:`locate` places a crossing on in the marcher and after the fact."""
    y0, y1, w0, w1, h = args
    return hermite(y0, y1, w0, w1, h, s)[0]


def hermite5_at(s, args):
    """The value at ``s`` of the quintic Hermite of ``args = (y0, y1, w0, w1, h, ym, wm,
    hm)`` (:func:`mbsim.kernels.hermite.hermite5`: the step with the one before it), where
    :func:`locate` places a crossing in a step of order 4 or 6."""
    y0, y1, w0, w1, h, ym, wm, hm = args
    return hermite5(y0, y1, w0, w1, h, s, ym, wm, hm)[0]


def locate(f, args, lo, hi, level, tol):
    """The crossing of ``level`` by ``f(s, args)`` in the bracket [lo, hi]: bisection.

    Halves the bracket (at most ``HALVINGS`` times) until it is at most ``tol`` wide and
    returns its middle. Where rounding puts the crossing at an end (``f(lo)`` is the level,
    or ``f`` does not change sign over the bracket) that end is returned: ``lo``, or the end
    nearer the level. ``f`` is a compiled function in the kernel (its arguments in the tuple
    ``args``: numba refuses ``f(s, *args)`` in an inlined function) or any Python callable.
    """
    flo = f(lo, args) - level
    if flo == 0.0:
        return lo
    fhi = f(hi, args) - level
    if (fhi > 0.0) == (flo > 0.0) and fhi != 0.0:
        return lo if abs(flo) < abs(fhi) else hi
    for _ in range(HALVINGS):
        mid = 0.5 * (lo + hi)
        fm = f(mid, args) - level
        if (fm > 0.0) == (flo > 0.0):
            lo = mid
            flo = fm
        else:
            hi = mid
        if hi - lo <= tol:
            break
    return 0.5 * (lo + hi)
