"""Fractional energy change, as in the seed paper's Figs. 10 and 13.

The fractional energy change is |E(t) − E(0)| / |E(0)|, with E the file's
``/energy/total`` = kinetic + potential. The stored potential is zero with every rod
hanging along gravity (the lowest configuration), so E(0) > 0 for every start but rest at
the bottom. (The seed's chaotic case starts with both bobs at the pivot's height, where a
potential measured from the pivot would make E(0) = 0 and the ratio meaningless.)
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mbsim.errors import MbsimError, Problem

REFERENCE = "V = 0 with every rod hanging along gravity"
ZERO_ENERGY = 1e-300  # |E(0)| at or below this is treated as zero (J)


@dataclass(frozen=True)
class EnergyChange:
    """The fractional energy change of one run.

    Attributes
    ----------
    time : (N,) ndarray
        Sample times (s).
    change : (N,) ndarray
        |E(t) − E(0)| / |E(0)|.
    e0 : float
        E(0) (J).
    """

    time: np.ndarray
    change: np.ndarray
    e0: float

    @property
    def maximum(self) -> float:
        return float(np.max(self.change)) if self.change.size else float("nan")

    @property
    def t_max(self) -> float:
        return float(self.time[np.argmax(self.change)]) if self.change.size else float("nan")


def fractional_change(time: np.ndarray, total: np.ndarray, *, source: str = "") -> EnergyChange:
    """|E(t) − E(0)| / |E(0)| of a sampled total energy.

    Raises
    ------
    MbsimError
        When there are no samples, or E(0) = 0 (the ratio is undefined).
    """
    total = np.asarray(total, dtype=float)
    if total.size == 0:
        raise MbsimError(Problem("no samples stored", "run the model again", file=source))
    e0 = float(total[0])
    if abs(e0) <= ZERO_ENERGY:
        raise MbsimError(Problem(
            f"E(0) = 0 J ({REFERENCE}): the mechanism starts at rest hanging along gravity "
            "(or at rest with no gravity), so the "
            "fractional energy change |E − E(0)| / |E(0)| is undefined",
            "start it away from rest, or look at the absolute change with "
            "`mbsim plot FILE energy.total`", file=source))
    return EnergyChange(np.asarray(time, dtype=float), np.abs(total - e0) / abs(e0), e0)


def envelope(time: np.ndarray, values: np.ndarray, bins: int) -> tuple[np.ndarray, np.ndarray]:
    """At most ``bins`` points keeping each bin's largest value (for plotting long series).

    Peaks stay visible where plain decimation would drop them.
    """
    n = values.shape[0]
    if n <= bins:
        return time, values
    edges = np.linspace(0, n, bins + 1).astype(np.int64)
    starts = edges[:-1]
    peak = np.maximum.reduceat(values, starts)
    where = starts + np.array([np.argmax(values[a:b]) for a, b in zip(edges[:-1], edges[1:])])
    return time[where], peak
