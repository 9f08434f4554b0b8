"""Symmetric compositions of the HWP step: the coefficients that raise its order to 4 and 6.

The paper's step Φ_h (:mod:`mbsim.kernels.hwp`) is symmetric: on the constraint manifold
Φ_{−h} is its inverse (derivation §18). A composition Φ_{γ_s h} ∘ … ∘ Φ_{γ_1 h} of a
symmetric step with symmetric coefficients (γ_i = γ_{s+1−i}) whose order conditions hold is
of the higher order (Yoshida 1990; Hairer, Lubich and Wanner, *Geometric Numerical
Integration*, §II.4 and §V.3). Every sub-step is the exact step itself, so energy (a
discrete gradient for the non-quadratic potentials), every constraint and the energy budget
are kept exactly, sub-step by sub-step, for every element type.

Plain Python (no numba): the scheme reads it, the marcher passes ``gamma`` to the kernel.
"""
from __future__ import annotations

import math

__all__ = ["COMPOSITIONS", "DEFAULT_FOR_ORDER", "Composition", "get"]


class Composition:
    """A named symmetric composition: its order and its sub-step coefficients (sum 1)."""

    def __init__(self, name: str, order: int, gamma: tuple, reference: str):
        self.name, self.order, self.gamma, self.reference = name, order, tuple(gamma), reference
        assert abs(sum(self.gamma) - 1.0) < 1e-14, name
        assert all(abs(a - b) < 1e-15 for a, b in zip(self.gamma, self.gamma[::-1])), name

    @property
    def stages(self) -> int:
        return len(self.gamma)

    def __repr__(self) -> str:
        return f"<composition {self.name}: order {self.order}, {self.stages} sub-steps>"


_c = 2.0 ** (1.0 / 3.0)
_s = 4.0 ** (1.0 / 3.0)
_SUZUKI = 1.0 / (4.0 - _s)
# Kahan and Li (1997), s9odr6a, the 9-sub-step method of order 6 (GNI eq. V.3.11)
_KL = (0.39216144400731413927925056, 0.33259913678935943859974864,
       -0.70624617255763935980996482, 0.08221359629355080023149045)
_KL5 = 1.0 - 2.0 * math.fsum(_KL)

COMPOSITIONS = {c.name: c for c in (
    Composition("midpoint", 2, (1.0,), "the paper's step"),
    Composition("triple-jump", 4, (1.0 / (2.0 - _c), -_c / (2.0 - _c), 1.0 / (2.0 - _c)),
                "Yoshida 1990; Suzuki 1990 (3 sub-steps, the middle one backwards)"),
    Composition("suzuki", 4, (_SUZUKI, _SUZUKI, 1.0 - 4.0 * _SUZUKI, _SUZUKI, _SUZUKI),
                "Suzuki 1990 (5 sub-steps; its error constant is far below the "
                "triple jump's)"),
    Composition("kahan-li", 6, _KL + (_KL5,) + _KL[::-1],
                "Kahan and Li 1997, s9odr6a (9 sub-steps)"),
)}

# what --order picks (measured in benchmarks/bench_orders.py: the cheapest for an error)
DEFAULT_FOR_ORDER = {2: "midpoint", 4: "suzuki", 6: "kahan-li"}


def get(order=None, name=None) -> Composition:
    """The composition ``name``, or the default of ``order`` (2, 4, 6; None: 2)."""
    if name is not None:
        return COMPOSITIONS[name]
    return COMPOSITIONS[DEFAULT_FOR_ORDER[2 if order is None else int(order)]]
