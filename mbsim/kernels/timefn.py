"""Time functions in compiled code: :func:`mbsim.elements.timefn.evaluate` registered with
numba.

The evaluator is written once, plain Python, in :mod:`mbsim.elements.timefn` (which does not
import numba). Importing this module registers it with ``register_jitable``: a compiled
kernel that calls ``timefn.evaluate(P, o, t)`` then compiles it in (as :mod:`mbsim.kernels.hwp`
does for :func:`mbsim.kernels.hermite.hermite`), while Python callers keep the plain
function. A kernel module that calls it imports this module first::

    import mbsim.kernels.timefn  # noqa: F401  (registers timefn.evaluate)
    from mbsim.elements import timefn

    @njit
    def drive(P, o, t):
        v, dv, ddv = timefn.evaluate(P, o, t)
"""
from __future__ import annotations

from numba import njit
from numba.extending import register_jitable

from mbsim.elements import timefn

register_jitable(error_model="numpy")(timefn.horner)  # evaluate's, for its polynomials
register_jitable(error_model="numpy")(timefn.evaluate)


@njit(cache=True, error_model="numpy")
def evaluate_many(P, o, t, out):
    """``out[i] = (f, f', f'')(t[i])`` of the program at ``P[o]``, compiled (``out`` of shape
    (len(t), 3)): a compiled caller of the registered evaluator, for long time series and
    for the tests that compare it with the Python one."""
    for i in range(t.size):
        v, d, dd = timefn.evaluate(P, o, t[i])
        out[i, 0] = v
        out[i, 1] = d
        out[i, 2] = dd
