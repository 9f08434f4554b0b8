"""Watt's straight-line linkage (models/watt_linkage.yaml), free under gravity, checked
against things mbsim did not produce: the loop solved by hand (two circles intersected)
from the file's lengths and the left rocker's stored angle, the energy, the hinges, and the
straight-line band of the coupler's midpoint from the linkage's series expansion.

The geometry (read from the YAML, not from mbsim): rockers of length r hinged to ground at
O1 = (-c/2, r) (hanging) and O2 = (c/2, -r) (standing), a coupler of length c between
their free ends P1, P2. With the left rocker turned by alpha from hanging,
P1 = O1 + r (sin alpha, -cos alpha) and P2 is where the circles |P2 - O2| = r and
|P2 - P1| = c meet, on the left of the line from P1 to O2 (the branch of the symmetric
pose, P2 = (c/2, 0)). The midpoint M = (P1 + P2) / 2 expands as

    y_M = r^2 alpha^5 / (4 c) + r^2 alpha^7 / (24 c) - 5 r^3 alpha^8 / (16 c^2) + O(alpha^9)

(the alpha^5 and alpha^7 terms by sympy, series of the loop equation; the alpha^8 one fitted
to the closed form at alpha = ±0.03: -0.3125 r^3 / c^2 to 4 digits for r/c = 1/2, 1, 2),
so it leaves the line y = 0 by 0.63 mm at alpha = 20 deg, 1.30 mm at -22.4 deg, where the
rockers' ends leave it by r (1 - cos alpha) = 30 and 38 mm (r = c = 0.5 m).
"""
from __future__ import annotations

import os

import h5py
import numpy as np
import pytest
import yaml

from _cli import ok

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FILE = os.path.join(ROOT, "models", "watt_linkage.yaml")
T_END = 3.0  # about one period: the left rocker from +20 deg to -22.4 deg and back


@pytest.fixture(scope="module")
def spec():
    with open(FILE) as fh:
        return yaml.safe_load(fh)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("watt") / "watt.h5"
    ok("validate", FILE)
    ok("run", FILE, "-o", out, "-q", "--t-end", T_END)
    with h5py.File(out, "r") as f:
        data = {p: f[p][()] for p in ("time", "energy/total", "energy/kinetic",
                                      "solver/constraint_violation")}
        for b in ("left", "right", "coupler"):
            for k in ("position", "angle"):
                data[b, k] = f[f"bodies/{b}/{k}"][()]
    return data


def geometry(spec):
    """r, c, O1, O2 from the file (the rockers are equal; the pivots as written)."""
    bodies, joints = spec["bodies"], spec["joints"]
    r = bodies["left"]["length"]
    assert bodies["right"]["length"] == r
    c = bodies["coupler"]["length"]
    o1, o2 = (np.array(joints[j]["at"], dtype=float) for j in ("left_pivot", "right_pivot"))
    np.testing.assert_array_equal(o1, [-c / 2, r])  # the symmetric Watt arrangement
    np.testing.assert_array_equal(o2, [c / 2, -r])
    return r, c, o1, o2


def closed_form(alpha, r, c, o1, o2):
    """P1, P2 and the midpoint M (each (N, 2)) for the left rocker turned by ``alpha``."""
    p1 = o1 + r * np.stack([np.sin(alpha), -np.cos(alpha)], axis=-1)
    d_vec = o2 - p1
    d = np.hypot(d_vec[:, 0], d_vec[:, 1])
    e = d_vec / d[:, None]
    n = np.stack([-e[:, 1], e[:, 0]], axis=-1)  # e turned +90 deg: the left of P1 -> O2
    a = (c ** 2 - r ** 2 + d ** 2) / (2 * d)  # along e from P1 to the chord
    h = np.sqrt(c ** 2 - a ** 2)
    p2 = p1 + a[:, None] * e + h[:, None] * n
    return p1, p2, (p1 + p2) / 2


def end(data, body, x):
    """The scene position of the point (x, 0) of a bar (from its stored centre and angle)."""
    phi = data[body, "angle"]
    return data[body, "position"] + x * np.stack([np.cos(phi), np.sin(phi)], axis=-1)


def test_the_midpoint_is_where_the_loop_solved_by_hand_puts_it(spec, run):
    r, c, o1, o2 = geometry(spec)
    alpha = run["left", "angle"] + np.pi / 2  # the left rocker from hanging
    assert np.degrees(alpha[0]) == pytest.approx(20.0, abs=1e-12)
    p1, p2, mid = closed_form(alpha, r, c, o1, o2)
    # the coupler is a uniform bar: its centre of mass is its point 'mid' = (0, 0)
    assert spec["bodies"]["coupler"]["points"] == {"mid": [0, 0]}
    got = run["coupler", "position"]
    assert np.max(np.abs(got - mid)) <= 1e-12
    # its deviation from the straight line y = 0 over the motion, sample by sample
    assert np.max(np.abs(got[:, 1] - mid[:, 1])) <= 1e-12
    assert np.max(np.abs(end(run, "coupler", -c / 2) - p1)) <= 1e-12
    assert np.max(np.abs(end(run, "coupler", c / 2) - p2)) <= 1e-12
    assert np.max(np.abs(end(run, "right", r / 2) - p2)) <= 1e-12
    # and the motion sweeps the straight-line range both ways
    assert np.degrees(alpha.min()) < -22 and got[:, 0].min() < -0.19
    assert got[:, 0].max() == pytest.approx(0.1693, abs=1e-4)


def test_energy_and_hinges_hold(spec, run):
    r, c, o1, o2 = geometry(spec)
    e = run["energy/total"]
    assert np.max(np.abs(e - e[0])) <= 1e-11 * np.max(run["energy/kinetic"])
    assert np.max(run["energy/kinetic"]) > 0.05  # it moves (J)
    assert abs(e[0]) > 0.1 * np.max(run["energy/kinetic"])  # so relative to E(0) too:
    assert np.max(np.abs(e - e[0])) <= 1e-11 * abs(e[0])
    gaps = [end(run, "left", -r / 2) - o1, end(run, "right", -r / 2) - o2,
            end(run, "left", r / 2) - end(run, "coupler", -c / 2),
            end(run, "coupler", c / 2) - end(run, "right", r / 2)]
    assert max(np.max(np.hypot(g[:, 0], g[:, 1])) for g in gaps) <= 1e-12
    assert np.max(run["solver/constraint_violation"]) <= 1e-12


def test_the_midpoint_stays_in_the_straight_line_band(spec, run):
    """|y_M| against the series to alpha^8 (module docstring): within 2.5% over the run (the
    alpha^9 remainder at 22 deg); 1.30 mm at most while x sweeps 0.36 m."""
    r, c, *_ = geometry(spec)
    alpha = run["left", "angle"] + np.pi / 2
    y = run["coupler", "position"][:, 1]
    series = (r ** 2 * alpha ** 5 / (4 * c) + r ** 2 * alpha ** 7 / (24 * c)
              - 5 * r ** 3 * alpha ** 8 / (16 * c ** 2))
    big = np.abs(alpha) > 0.05  # where y is well above round-off
    ratio = y[big] / series[big]
    assert 1 - 1e-5 <= ratio.min() and ratio.max() <= 1.025
    assert np.max(np.abs(y)) == pytest.approx(1.2996e-3, abs=1e-7)  # at alpha = -22.4 deg
    assert np.max(np.abs(y[alpha >= 0])) == pytest.approx(6.294e-4, abs=1e-7)  # at +20 deg
    # the rockers' ends leave the line by r (1 - cos alpha): 29 times more
    tip = np.abs(end(run, "left", r / 2)[:, 1])
    assert np.max(tip) >= 29 * np.max(np.abs(y))
