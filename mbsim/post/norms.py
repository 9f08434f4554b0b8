"""The difference of two runs: RMS (L2) norm of the position difference per body.

For body b, with r_A and r_B its positions in runs A and B, the norm over a window
[t0, t1] is the RMS over time of the distance between them,

    ‖Δr_b‖ = sqrt( 1/(t1 − t0) ∫_{t0}^{t1} |r_A(t) − r_B(t)|² dt )     (m),

the integral by the trapezoidal rule on A's samples in the window. B is evaluated at A's
times by cubic Hermite interpolation of its stored positions and velocities (4th order),
so the files' time grids may differ. The *running* norm at t is the same over [t0, t];
the *windowed* norm (seed Fig. 11, windows of 4.86 s) is the same over consecutive
windows of a given width.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mbsim.post.sections import hermite


def interpolate_positions(time: np.ndarray, position: np.ndarray, velocity: np.ndarray,
                          at: np.ndarray) -> np.ndarray:
    """(M, 2) positions at times ``at`` (inside ``time``) by cubic Hermite on r and v."""
    i = np.clip(np.searchsorted(time, at, side="right") - 1, 0, time.shape[0] - 2)
    h = (time[i + 1] - time[i])[:, None]
    s = (at - time[i])[:, None]
    return hermite(position[i], position[i + 1], velocity[i], velocity[i + 1], h, s)[0]


def _cumulative_trapezoid(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    out = np.zeros_like(y)
    out[1:] = np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(t))
    return out


@dataclass(frozen=True)
class Difference:
    """|r_A − r_B|² per body on A's samples in the common window.

    Attributes
    ----------
    time : (M,) ndarray
        A's sample times in the window (s).
    squared : dict of str to (M,) ndarray
        Per body, |r_A − r_B|² (m²).
    """

    time: np.ndarray
    squared: dict

    @property
    def span(self) -> tuple[float, float]:
        return float(self.time[0]), float(self.time[-1])

    def rms(self) -> dict:
        """Per body, the RMS of |r_A − r_B| over the whole window (m)."""
        t = self.time
        width = t[-1] - t[0]
        return {b: float(np.sqrt(_cumulative_trapezoid(t, d2)[-1] / width)) if width > 0
                else float(np.sqrt(d2[0])) for b, d2 in self.squared.items()}

    def maximum(self) -> dict:
        """Per body, the largest |r_A − r_B| in the window (m)."""
        return {b: float(np.sqrt(np.max(d2))) for b, d2 in self.squared.items()}

    def running_rms(self) -> dict:
        """Per body, (M,) RMS of |r_A − r_B| over [t0, t] (m); at t0, |Δr(t0)|."""
        t = self.time
        out = {}
        for b, d2 in self.squared.items():
            width = t - t[0]
            integral = _cumulative_trapezoid(t, d2)
            with np.errstate(invalid="ignore", divide="ignore"):
                out[b] = np.sqrt(np.where(width > 0, integral / np.where(width > 0, width, 1),
                                          d2))
        return out

    def windowed_rms(self, width: float) -> tuple[np.ndarray, dict]:
        """RMS over consecutive windows of ``width`` seconds from t0.

        Returns
        -------
        ends : (W,) ndarray
            The end time of each full window (s).
        norms : dict of str to (W,) ndarray
            Per body, the RMS of |r_A − r_B| over each window (m).
        """
        t = self.time
        ends = t[0] + width * np.arange(1, int(np.floor((t[-1] - t[0]) / width + 1e-9)) + 1)
        starts = ends - width
        out = {}
        for b, d2 in self.squared.items():
            integral = _cumulative_trapezoid(t, d2)
            at = np.interp(ends, t, integral) - np.interp(starts, t, integral)
            out[b] = np.sqrt(at / width)
        return ends, out


def position_difference(a, b, *, t_from=None, until=None) -> Difference:
    """|r_A − r_B|² per body shared by two open results files.

    Parameters
    ----------
    a, b : mbsim.results.reader.Results
        The runs; B is interpolated onto A's samples.
    t_from, until : float, optional
        The window (s). Default: the span both files cover.

    Raises
    ------
    ValueError
        When the files share no body or no time.
    """
    bodies = [name for name in a.bodies if name in b.bodies]
    if not bodies:
        raise ValueError(f"the files share no body ({', '.join(a.bodies)} vs "
                         f"{', '.join(b.bodies)})")
    ta, tb = a.time, b.time
    lo = max(ta[0], tb[0]) if t_from is None else max(t_from, ta[0], tb[0])
    hi = min(ta[-1], tb[-1]) if until is None else min(until, ta[-1], tb[-1])
    keep = (ta >= lo - 1e-12) & (ta <= hi + 1e-12)
    if not keep.any() or hi < lo:
        raise ValueError(f"the files share no time in the window (A: {ta[0]:g} … "
                         f"{ta[-1]:g} s, B: {tb[0]:g} … {tb[-1]:g} s)")
    t = ta[keep]
    squared = {}
    for name in bodies:
        ra = a.body(name, "position")[keep]
        rb = interpolate_positions(tb, b.body(name, "position"), b.body(name, "velocity"), t)
        squared[name] = np.sum((ra - rb) ** 2, axis=1)
    return Difference(t, squared)
