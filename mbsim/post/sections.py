"""Poincaré sections after the fact, and angle wrapping.

A section is the set of instants at which a joint's angle θ crosses a level ``a + 2πk``
in a given direction, or (a time section, a stroboscopic map) the instants
``phase + k·every``. During a run the marcher locates them inside each step; here the same
is done from the stored samples: the crossing of level L between samples i and i+1 is the
root of the cubic Hermite interpolant built from the stored angles *and* rates at both ends,
and every recorded joint's angle and rate are interpolated there. Which levels an interval
crosses, the interpolant and the root finder are the HWP marcher's own
(:mod:`mbsim.kernels.crossing`, :mod:`mbsim.kernels.hermite`), so on a file stored every
step the two agree to round-off. A time section's points are taken on the same Hermite at
its times, by the marcher's rule of which interval holds which time
(:func:`mbsim.kernels.crossing.time_first`); a time at a stored sample takes the sample.

A file written by a fixed-step scheme of order 4 or more (HWP ``--order 4|6``; the scheme
says, :meth:`mbsim.results.reader.Results.order`) is read as its marcher locates: on the
quintic Hermite through the interval and the one before it
(:func:`mbsim.kernels.hermite.hermite5`; the first interval, which has none before it, on the
cubic), O(h⁶) where the cubic's O(h⁴) would spoil the run's accuracy (:func:`located_on`).
"""
from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from mbsim.kernels.crossing import (DIRECTION, HERMITE_RTOL, hermite5_at, hermite_at,
                                    level_index, levels_crossed, locate, section_level,
                                    time_first, time_slack)
from mbsim.kernels.hermite import hermite, hermite5  # noqa: F401  (part of this module's API)

DIRECTIONS = tuple(DIRECTION)
# what a section after the fact is located on (:func:`located_on`): SectionPoints.interpolant
CUBIC, QUINTIC = "cubic Hermite", "quintic Hermite"
# the smallest order of a fixed-step scheme whose samples are read on the quintic
QUINTIC_ORDER = 4


def located_on(results) -> str:
    """What a section after the fact is located on in ``results``: :data:`QUINTIC` when its
    run's scheme steps at a fixed dt (its samples are step ends) with an order of at least
    :data:`QUINTIC_ORDER` (HWP ``--order 4|6``: its marcher locates its sections on that
    quintic, so the two agree), else :data:`CUBIC` (HWP of order 2, the reference, a scheme
    not registered), as the scheme says (:meth:`mbsim.results.reader.Results.order`)."""
    scheme, _ = results.scheme_options()
    order = results.order()
    if scheme is not None and scheme.fixed_step and order is not None \
            and order >= QUINTIC_ORDER:
        return QUINTIC
    return CUBIC


def wrap_angle(theta: np.ndarray) -> np.ndarray:
    """Wrap angles (rad) to [−π, π)."""
    return np.mod(np.asarray(theta, dtype=float) + np.pi, 2.0 * np.pi) - np.pi


@dataclass(frozen=True)
class SectionSpec:
    """A section defined after the fact: ``joint`` (a joint's or a rigid body's name)
    crosses ``angle`` (rad, mod 2π); or, with ``every`` > 0 (s), a time section: the
    instants ``phase + k·every`` (``joint`` "")."""

    joint: str
    angle: float = 0.0
    direction: str = "both"
    every: float = 0.0
    phase: float = 0.0

    @property
    def is_time(self) -> bool:
        return self.every > 0.0

    def describe(self, degrees: bool = False) -> str:
        if self.is_time:
            return f"every {self.every:g} s (phase {self.phase:g} s)"
        level = f"{np.degrees(self.angle):g}°" if degrees else f"{self.angle:g} rad"
        return f"{self.joint} = {level} ({self.direction})"


_SPEC = re.compile(r"^\s*([^=:\s]+)\s*(?:=\s*([^:]+?))?\s*(?::\s*(\w+))?\s*$")
_TIME_SPEC = re.compile(r"^\s*every\s+(.+?)(?:\s+phase\s+(.+?))?\s*$")


def _time(text: str, what: str) -> float:
    """A time (s) from ``3``, ``3.0 s``, ``500ms``: a number in s or with a time unit."""
    from mbsim.model.schema import parse_quantity

    try:
        value = float(text)
    except ValueError:
        try:
            value = parse_quantity(text.strip(), "time")
        except ValueError as exc:
            raise ValueError(f"{what} '{text.strip()}': {exc}") from None
    if not np.isfinite(value):
        raise ValueError(f"{what} '{text.strip()}' is not a finite time")
    return value


def parse_spec(text: str) -> SectionSpec:
    """Parse ``NAME[=ANGLE][:DIRECTION]`` (NAME a joint or a rigid body; ANGLE in rad, or
    with a ``deg`` suffix), or a time section ``every T [phase P]`` (T > 0 and P times: a
    number in s, or with a unit: ``every 3.0 s phase 0.5 s``).

    Raises
    ------
    ValueError
        With a message saying what is wrong.
    """
    m = _TIME_SPEC.match(text)
    if m:
        every = _time(m.group(1), "period")
        if not every > 0:
            raise ValueError(f"the period of '{text}' must be > 0 s, e.g. 'every 3 s'")
        phase = _time(m.group(2), "phase") if m.group(2) is not None else 0.0
        return SectionSpec("", every=every, phase=phase)
    m = _SPEC.match(text)
    if not m:
        raise ValueError(f"'{text}' is not NAME=ANGLE[:DIRECTION], e.g. shoulder=0:decreasing, "
                         "nor 'every T [phase P]', e.g. 'every 3 s phase 0.5 s'")
    joint, angle_text, direction = m.group(1), m.group(2) or "0", m.group(3) or "both"
    a = angle_text.strip().lower()
    scale = 1.0
    for suffix, factor in (("deg", np.pi / 180), ("°", np.pi / 180), ("rad", 1.0)):
        if a.endswith(suffix):
            a, scale = a[: -len(suffix)].strip(), factor
            break
    try:
        angle = float(a) * scale
    except ValueError:
        raise ValueError(f"angle '{angle_text}' is not a number (rad, or e.g. '30deg')") \
            from None
    if direction not in DIRECTIONS:
        raise ValueError(f"direction '{direction}' is not one of {', '.join(DIRECTIONS)}")
    return SectionSpec(joint, angle, direction)


def find_crossings(time: np.ndarray, angle: np.ndarray, rate: np.ndarray,
                   spec: SectionSpec, quintic: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Locate the crossings of a section in sampled data.

    The levels each sample interval crosses are :func:`mbsim.kernels.crossing.levels_crossed`'s
    (on every interval at once), and each crossing is placed by
    :func:`mbsim.kernels.crossing.locate` on the interval's cubic Hermite, or with
    ``quintic`` on the quintic through it and the interval before (the first interval: the
    cubic): the rule, the interpolant and the root finder of the marcher.

    Parameters
    ----------
    time : (N,) ndarray
        Sample times (s), increasing.
    angle, rate : (N,) ndarray
        The section joint's continuous angle (rad) and rate (rad/s).
    spec
        The section.
    quintic
        Locate on :func:`mbsim.kernels.hermite.hermite5` (:func:`located_on`).

    Returns
    -------
    interval : (K,) int ndarray
        Index i of the sample interval [t_i, t_{i+1}] of each crossing.
    s : (K,) ndarray
        Time of each crossing after ``time[interval]`` (s).
    """
    k = level_index(angle, spec.angle)
    first, count = levels_crossed(k[:-1], k[1:], DIRECTION[spec.direction])
    count = count.astype(np.int64)
    # an interval may cross several levels (a fast spin): one entry per level crossed
    i = np.repeat(np.arange(len(count)), count)
    if not len(i):
        return np.zeros(0, dtype=np.int64), np.zeros(0)
    nth = np.arange(len(i)) - np.repeat(np.cumsum(count) - count, count)
    level = section_level(spec.angle, first[i] + nth)
    h = time[i + 1] - time[i]
    # with the quintic, the interval before each (the marcher's step before; hm 0: none)
    b = np.maximum(i - 1, 0)
    hm = time[i] - time[b] if quintic else np.zeros(len(i))
    s = np.array([_locate(*args) for args in zip(
        angle[i].tolist(), angle[i + 1].tolist(), rate[i].tolist(), rate[i + 1].tolist(),
        h.tolist(), angle[b].tolist(), rate[b].tolist(), hm.tolist(), level.tolist())])
    order = np.argsort(time[i] + s, kind="stable")
    return i[order], s[order]


def _locate(y0, y1, w0, w1, h, ym, wm, hm, level):
    """The crossing of ``level`` in [0, h], by the marcher's rule: on the quintic through
    the interval before (``ym``, ``wm`` at −hm) when ``hm`` > 0, else on the cubic."""
    if hm > 0.0:
        return locate(hermite5_at, (y0, y1, w0, w1, h, ym, wm, hm), 0.0, h, level,
                      HERMITE_RTOL * h)
    return locate(hermite_at, (y0, y1, w0, w1, h), 0.0, h, level, HERMITE_RTOL * h)


def find_times(time: np.ndarray, spec: SectionSpec
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The times of a time section in sampled data, and where each falls.

    The times are t_k = phase + k·every with time[0] ≤ t_k ≤ time[-1] (to the slack of
    :func:`mbsim.kernels.crossing.time_first`); interval i holds those with
    time[i] + slack < t_k ≤ time[i+1] + slack, the marcher's rule.

    Returns
    -------
    t : (K,) ndarray
        The section times (s).
    interval, s : (K,) ndarray
        The sample interval of each, and the time after its start (s).
    at : (K,) int ndarray
        The index of the sample a time falls on (within the slack), else −1.
    """
    ph, T = spec.phase, spec.every
    t_lo, t_hi = float(time[0]), float(time[-1])
    k0 = time_first(t_lo, ph, T) - 1.0  # the last k at or before t_lo (+ slack)
    if ph + k0 * T < t_lo - time_slack(t_lo):
        k0 += 1.0
    k1 = time_first(t_hi, ph, T) - 1.0  # the last k at or before t_hi (+ slack)
    t = ph + np.arange(k0, k1 + 1.0) * T if k1 >= k0 else np.zeros(0)
    ends = time + TIME_SLACK_FACTOR * np.abs(time)
    interval = np.clip(np.searchsorted(ends, t, side="left") - 1, 0, len(time) - 2)
    at = np.full(len(t), -1, dtype=np.int64)
    for j in (interval, interval + 1):  # a time on a sample: the sample itself
        on = np.abs(t - time[j]) <= TIME_SLACK_FACTOR * np.abs(time[j])
        at[on] = j[on]
    return t, interval, t - time[interval], at


TIME_SLACK_FACTOR = time_slack(1.0)  # crossing.time_slack(t) = this · |t|


def interpolate_at(time: np.ndarray, values: np.ndarray, rates: np.ndarray,
                   interval: np.ndarray, s: np.ndarray, quintic: bool = False
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Cubic Hermite value and slope of a sampled series at ``time[interval] + s``; with
    ``quintic``, past the first interval, the quintic through the interval before too
    (:func:`find_crossings`)."""
    i = np.asarray(interval)
    h = time[i + 1] - time[i]
    val, der = hermite(values[i], values[i + 1], rates[i], rates[i + 1], h, s)
    if quintic:
        q = i >= 1
        if np.any(q):
            val, der = np.array(val, dtype=float), np.array(der, dtype=float)
            j = i[q]
            val[q], der[q] = hermite5(values[j], values[j + 1], rates[j], rates[j + 1], h[q],
                                      np.asarray(s)[q], values[j - 1], rates[j - 1],
                                      time[j] - time[j - 1])
    return val, der


@dataclass(frozen=True)
class SectionPoints:
    """The points of a Poincaré section, ready to plot or write.

    Attributes
    ----------
    time : (K,) ndarray
        Crossing times (s).
    angle_of, rate_of : dict of str to (K,) ndarray
        Per recorded joint, its continuous angle (rad) and rate (rad/s).
    spec : SectionSpec
        Which crossing defines the section.
    kind : str
        ``"recorded"`` (located during the run) or ``"after the fact"`` (from samples).
    name : str
        The section's name in the file, or ``""`` after the fact.
    interpolant : str
        After the fact, what the points were located on (:func:`located_on`).
    """

    time: np.ndarray
    angle_of: dict
    rate_of: dict
    spec: SectionSpec
    kind: str
    name: str = ""
    interpolant: str = CUBIC

    @property
    def record(self) -> tuple[str, ...]:
        return tuple(self.angle_of)

    def __len__(self) -> int:
        return int(self.time.shape[0])

    def describe(self, degrees: bool = False) -> str:
        what = f"section '{self.name}'" if self.name else "section"
        how = ("located during the run" if self.kind == "recorded" else
               f"defined after the fact from stored samples ({self.interpolant})")
        return f"{what}: {self.spec.describe(degrees)}, {how}"


def recorded_section(results, name=None) -> SectionPoints:
    """The points of a section recorded in a results file (``None``: the first one)."""
    sec = results.section(name)
    return SectionPoints(sec.time, sec.angle_of, sec.rate_of,
                         SectionSpec(sec.joint, sec.angle, sec.direction, sec.every, sec.phase),
                         "recorded", sec.name)


def section_after_the_fact(results, spec: SectionSpec, record=None) -> SectionPoints:
    """Locate a section in a results file's stored samples.

    Parameters
    ----------
    results : mbsim.results.reader.Results
        The open file.
    spec
        The section's joint (or rigid body: its angle), level and direction; or a time
        section's period and phase (:func:`find_times`). A time section is refused when
        the file stores samples further apart than the period and not every step: its
        points would come from a cubic (or quintic) between samples more than a period
        apart. (With every step stored the interpolant is the run's own, at any period.)
        The points are located on :func:`located_on`'s interpolant.
    record : sequence of str, optional
        Joints or rigid bodies whose angle and rate are interpolated at each crossing.
        Default: every joint.
    """
    t = results.time
    # the keys only: nothing read twice
    for name in [spec.joint] * (not spec.is_time) + [*(record or ())]:
        if results.coordinate_keys(name)[1] != "angle":
            raise results._problem(
                f"'{name}' is a slider: its coordinate is a displacement (m), and sections "
                "cross and record angles", "name a hinge or a rigid body (its angle)",
                path=f"joints/{name}")
    default = [n for n in results.joints if results.coordinate_keys(n)[1] == "angle"]
    on = located_on(results)
    if spec.is_time:
        return _times_after_the_fact(results, t, spec, record or default, on)
    quintic = on == QUINTIC
    c = results.coordinate(spec.joint)
    angle_of, rate_of = {}, {}
    interval, s = find_crossings(t, c.values, c.rate, spec, quintic)
    for name in (record or default):
        r = results.coordinate(name)
        angle_of[name], rate_of[name] = interpolate_at(t, r.values, r.rate, interval, s,
                                                       quintic)
    return SectionPoints(t[interval] + s, angle_of, rate_of, spec, "after the fact",
                         interpolant=on)


def _times_after_the_fact(results, t: np.ndarray, spec: SectionSpec, record,
                          on: str = CUBIC) -> SectionPoints:
    """A time section from the stored samples (:func:`find_times`); refused when the file
    stores fewer than one sample per period and not every step (see
    :func:`section_after_the_fact`)."""
    gaps = np.diff(t)
    widest = float(gaps.max()) if len(gaps) else 0.0
    if results.every > 1 and widest > spec.every * (1 + 1e-9):
        raise results._problem(
            f"the stored samples are up to {widest:.6g} s apart (every {results.every} steps "
            f"of {results.dt:g} s), more than the period {spec.every:g} s: a section point "
            f"would come from a {on.split()[0]} between samples more than a period apart, not "
            "from the motion", "run again storing at least one sample per period (--every "
            f"{max(1, int(spec.every / results.dt + 1e-9))} or less), or give the section "
            "in the model's 'sections:' (every: T), which the run takes inside its steps at "
            "any --every")
    tk, interval, s, at = find_times(t, spec)
    angle_of, rate_of = {}, {}
    for name in record:
        r = results.coordinate(name)
        a, w = interpolate_at(t, r.values, r.rate, interval, s, on == QUINTIC)
        sample = at >= 0
        a[sample], w[sample] = r.values[at[sample]], r.rate[at[sample]]
        angle_of[name], rate_of[name] = a, w
    return SectionPoints(tk, angle_of, rate_of, spec, "after the fact", interpolant=on)
