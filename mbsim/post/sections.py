"""Poincaré sections after the fact, and angle wrapping.

A section is the set of instants at which a joint's angle θ crosses a level ``a + 2πk``
in a given direction. During a run the marcher locates them inside each step; here the same
is done from the stored samples: the crossing of level L between samples i and i+1 is the
root of the cubic Hermite interpolant built from the stored angles *and* rates at both ends,
and every recorded joint's angle and rate are interpolated there. Which levels an interval
crosses, the interpolant and the root finder are the HWP marcher's own
(:mod:`mbsim.kernels.crossing`, :mod:`mbsim.kernels.hermite`), so on a file stored every
step the two agree to round-off.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from mbsim.kernels.crossing import (DIRECTION, HERMITE_RTOL, hermite_at, level_index,
                                    levels_crossed, locate, section_level)
from mbsim.kernels.hermite import hermite  # noqa: F401  (part of this module's API)

DIRECTIONS = tuple(DIRECTION)


def wrap_angle(theta: np.ndarray) -> np.ndarray:
    """Wrap angles (rad) to [−π, π)."""
    return np.mod(np.asarray(theta, dtype=float) + np.pi, 2.0 * np.pi) - np.pi


@dataclass(frozen=True)
class SectionSpec:
    """A section defined after the fact: ``joint`` (a joint's or a rigid body's name)
    crosses ``angle`` (rad, mod 2π)."""

    joint: str
    angle: float = 0.0
    direction: str = "both"

    def describe(self, degrees: bool = False) -> str:
        level = f"{np.degrees(self.angle):g}°" if degrees else f"{self.angle:g} rad"
        return f"{self.joint} = {level} ({self.direction})"


_SPEC = re.compile(r"^\s*([^=:\s]+)\s*(?:=\s*([^:]+?))?\s*(?::\s*(\w+))?\s*$")


def parse_spec(text: str) -> SectionSpec:
    """Parse ``NAME[=ANGLE][:DIRECTION]`` (NAME a joint or a rigid body); ANGLE in rad, or
    with a ``deg`` suffix.

    Raises
    ------
    ValueError
        With a message saying what is wrong.
    """
    m = _SPEC.match(text)
    if not m:
        raise ValueError(f"'{text}' is not NAME=ANGLE[:DIRECTION], e.g. shoulder=0:decreasing")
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
                   spec: SectionSpec) -> tuple[np.ndarray, np.ndarray]:
    """Locate the crossings of a section in sampled data.

    The levels each sample interval crosses are :func:`mbsim.kernels.crossing.levels_crossed`'s
    (on every interval at once), and each crossing is placed by
    :func:`mbsim.kernels.crossing.locate` on the interval's cubic Hermite: the rule and the
    root finder of the marcher.

    Parameters
    ----------
    time : (N,) ndarray
        Sample times (s), increasing.
    angle, rate : (N,) ndarray
        The section joint's continuous angle (rad) and rate (rad/s).
    spec
        The section.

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
    s = np.array([locate(hermite_at, (y0, y1, w0, w1, hh), 0.0, hh, lv, HERMITE_RTOL * hh)
                  for y0, y1, w0, w1, hh, lv in zip(angle[i].tolist(), angle[i + 1].tolist(),
                                                    rate[i].tolist(), rate[i + 1].tolist(),
                                                    h.tolist(), level.tolist())])
    order = np.argsort(time[i] + s, kind="stable")
    return i[order], s[order]


def interpolate_at(time: np.ndarray, values: np.ndarray, rates: np.ndarray,
                   interval: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cubic Hermite value and slope of a sampled series at ``time[interval] + s``."""
    h = time[interval + 1] - time[interval]
    return hermite(values[interval], values[interval + 1], rates[interval],
                   rates[interval + 1], h, s)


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
    """

    time: np.ndarray
    angle_of: dict
    rate_of: dict
    spec: SectionSpec
    kind: str
    name: str = ""

    @property
    def record(self) -> tuple[str, ...]:
        return tuple(self.angle_of)

    def __len__(self) -> int:
        return int(self.time.shape[0])

    def describe(self, degrees: bool = False) -> str:
        what = f"section '{self.name}'" if self.name else "section"
        how = ("located during the run" if self.kind == "recorded" else
               "defined after the fact from stored samples (cubic Hermite)")
        return f"{what}: {self.spec.describe(degrees)}, {how}"


def recorded_section(results, name=None) -> SectionPoints:
    """The points of a section recorded in a results file (``None``: the first one)."""
    sec = results.section(name)
    return SectionPoints(sec.time, sec.angle_of, sec.rate_of,
                         SectionSpec(sec.joint, sec.angle, sec.direction), "recorded", sec.name)


def section_after_the_fact(results, spec: SectionSpec, record=None) -> SectionPoints:
    """Locate a section in a results file's stored samples.

    Parameters
    ----------
    results : mbsim.results.reader.Results
        The open file.
    spec
        The section's joint (or rigid body: its angle), level and direction.
    record : sequence of str, optional
        Joints or rigid bodies whose angle and rate are interpolated at each crossing.
        Default: every joint.
    """
    t = results.time
    c = results.coordinate(spec.joint)
    for name in [spec.joint, *(record or ())]:  # the keys only: nothing read twice
        if results.coordinate_keys(name)[1] != "angle":
            raise results._problem(
                f"'{name}' is a slider: its coordinate is a displacement (m), and sections "
                "cross and record angles", "name a hinge or a rigid body (its angle)",
                path=f"joints/{name}")
    angle_of, rate_of = {}, {}
    interval, s = find_crossings(t, c.values, c.rate, spec)
    default = [n for n in results.joints if results.coordinate_keys(n)[1] == "angle"]
    for name in (record or default):
        r = results.coordinate(name)
        angle_of[name], rate_of[name] = interpolate_at(t, r.values, r.rate, interval, s)
    return SectionPoints(t[interval] + s, angle_of, rate_of, spec, "after the fact")
