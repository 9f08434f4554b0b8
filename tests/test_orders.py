"""Orders 4 and 6 (issue 14): symmetric compositions of the exact HWP step, fixed and
adaptive steps.

What is checked here against things mbsim did not produce: the compositions' order
conditions (the coefficients), the order observed against the reference ODE, energy and
constraints at round-off on every kind of element (a non-quadratic spring, a torsional
spring by its discrete gradient, a drive's budget), and resume bit for bit. The study's
observed orders (seed case, triple pendulum, four-bar) are in tests/test_study_orders.py.
"""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import h5py
import numpy as np
import pytest

from _cli import invoke
from _models import run_marcher
from mbsim.model.loader import load_model
from mbsim.schemes import composition as C
from mbsim.schemes import registry
from mbsim.schemes.base import SchemeOptionError
from mbsim.solver.driver import make_marcher, simulate

MODELS = Path(__file__).resolve().parent.parent / "models"


def model(name, t_end, dt, every=1, **sim):
    m = load_model(str(MODELS / name))
    return dataclasses.replace(
        m, simulation=dataclasses.replace(m.simulation, t_end=t_end, dt=dt, **sim),
        output=dataclasses.replace(m.output, every=every))


class Sink:
    def __init__(self):
        self.chunks, self.energy = [], []

    def append(self, chunk, energy, crossings, checkpoint):
        self.chunks.append(chunk)
        self.energy.append(energy)

    def get(self, field):
        return np.concatenate([getattr(c, field) for c in self.chunks])

    def total(self):
        return np.concatenate([e[2] for e in self.energy])


def run(m, **options):
    sink = Sink()
    summary = simulate(m, sink, **options)
    assert summary.status.state == "finished", summary.status
    return sink, summary


# -- the coefficients ------------------------------------------------------------------------
def _order_of(gamma, h_list=(0.2, 0.1, 0.05)):
    """The observed order of the composition ``gamma`` of the implicit midpoint rule on the
    pendulum q'' = −sin q (its own Newton, not mbsim's), against a fine RK4 solution."""
    def midpoint(y, h):
        z = y.copy()
        for _ in range(60):  # fixed point: converges for these h
            m = 0.5 * (y + z)
            z = y + h * np.array([m[1], -math.sin(m[0])])
        return z

    def step(y, h):
        for g in gamma:
            y = midpoint(y, g * h)
        return y

    def rk4(y, T, n=20000):
        h = T / n
        f = lambda u: np.array([u[1], -math.sin(u[0])])  # noqa: E731
        for _ in range(n):
            k1 = f(y); k2 = f(y + h / 2 * k1); k3 = f(y + h / 2 * k2); k4 = f(y + h * k3)  # noqa: E702
            y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return y

    y0, T = np.array([1.2, 0.0]), 2.0
    exact = rk4(y0, T)
    errs = []
    for h in h_list:
        y = y0.copy()
        for _ in range(int(round(T / h))):
            y = step(y, h)
        errs.append(np.abs(y - exact).max())
    return np.polyfit(np.log(h_list), np.log(errs), 1)[0]


@pytest.mark.parametrize("name", list(C.COMPOSITIONS))
def test_each_composition_has_its_order_on_a_midpoint_rule_of_its_own(name):
    c = C.COMPOSITIONS[name]
    assert math.fsum(c.gamma) == pytest.approx(1.0, abs=1e-15)
    assert c.gamma == c.gamma[::-1]
    assert abs(_order_of(c.gamma) - c.order) < 0.25


def test_the_order_option_picks_the_composition():
    hwp = registry.get("hwp")
    assert hwp.order() == 2 and hwp.order({"order": "4"}) == 4 and hwp.order({"order": "6"}) == 6
    assert hwp.order({"composition": "triple-jump"}) == 4
    assert hwp.recorded({}) == {}  # order 2 by default: nothing new in the file
    assert hwp.title({"order": "6"}) == "HWP order 6 (kahan-li)"
    # a composition sets the order over a default one (hwp-adaptive's is 6), not a given one
    adaptive = registry.get("hwp-adaptive")
    assert adaptive.order({"composition": "suzuki"}) == 4 == hwp.order({"composition": "suzuki"})
    assert adaptive.check_options({"composition": "suzuki"})["order"] == "4"
    with pytest.raises(SchemeOptionError, match="'suzuki' is of order 4, not 6"):
        adaptive.check_options({"composition": "suzuki", "order": "6"})


# -- fixed steps -----------------------------------------------------------------------------
def test_order_2_given_is_the_default_bit_for_bit():
    m = model("double_pendulum.yaml", 2.0, 0.01)
    a, _ = run(m)
    b, _ = run(m, order="2")
    assert np.array_equal(a.get("z"), b.get("z"), equal_nan=True)  # (no multipliers at t0)
    assert np.array_equal(a.get("angle"), b.get("angle"))


@pytest.mark.parametrize("order,dts,low,high", [("4", (0.04, 0.02), 3.9, 4.1),
                                                ("6", (0.08, 0.04), 5.85, 6.15)])
def test_the_seed_case_converges_at_the_order_against_the_reference_ode(order, dts, low, high):
    ref, _ = run(model("double_pendulum.yaml", 20.0, 0.08), method="reference", rtol=1e-13)
    errs = []
    for dt in dts:
        s, summary = run(model("double_pendulum.yaml", 20.0, dt, every=round(0.08 / dt)),
                         order=order)
        errs.append(np.sqrt(np.mean((s.get("position") - ref.get("position")) ** 2)))
        assert np.abs(s.total() / s.total()[0] - 1).max() < 1e-13
        assert summary.max_violation < 1e-13
    slope = math.log(errs[0] / errs[1]) / math.log(dts[0] / dts[1])
    assert low < slope < high, (errs, slope)


@pytest.mark.parametrize("name,t_end,dt", [
    ("four_bar.yaml", 2.0, 0.01),  # a closed loop of rigid bodies
    ("elastic_pendulum.yaml", 5.0, 0.01),  # a spring with a rest length: not quadratic
    ("torsional_pendulum.yaml", 5.0, 0.02),  # a torsional spring by its discrete gradient
    ("slider_crank_driven.yaml", 0.5, 0.002),  # a drive: its work in the budget
    ("driven_pendulum.yaml", 20.0, 0.05),  # a torque load and a damper
])
@pytest.mark.parametrize("order", ["4", "6"])
def test_energy_balance_and_constraints_stay_at_round_off(name, t_end, dt, order):
    s, summary = run(model(name, t_end, dt), order=order)
    e = s.total() - s.get("input") + s.get("dissipated")
    scale = max(abs(s.total()[0]), np.abs(s.get("input")).max(), s.get("dissipated").max())
    assert np.abs(e - e[0]).max() <= 1e-12 * scale, np.abs(e - e[0]).max() / scale
    assert summary.max_violation < 1e-12
    assert summary.counters["stages"] == C.get(order).stages


def test_a_composed_run_resumes_bit_for_bit():
    m = model("double_pendulum_chaotic.yaml", 3.0, 0.02)
    whole, _, _ = run_marcher(make_marcher(m, order="6"), 1000)
    first = make_marcher(m, order="6")
    first.initial_sample()
    first.advance(37)
    floats, ints = first.checkpoint()
    second = make_marcher(m, order="6")
    second.restore(floats, ints)
    rest, _, status = run_marcher(second, 11)
    assert status.state == "finished"
    assert np.array_equal(whole.z[38:], rest.z[1:])
    with pytest.raises(ValueError, match="does not match"):
        make_marcher(m).restore(floats, ints)  # an order-2 marcher refuses it


def test_compensated_summation_keeps_the_energy_at_round_off_where_plain_walks():
    """1,000 s of the chaotic case at order 4, dt 0.02 (250,000 sub-steps): each sub-step's
    rounding of the states walks the energy (plain); Kahan's compensation (the default at
    order 4 and 6, derivation §18.7) keeps it at a few ulps."""
    m = model("double_pendulum_chaotic.yaml", 1000.0, 0.02, every=50)
    drift = {}
    for summation in ("compensated", "plain"):
        s, summary = run(m, order="4", summation=summation)
        assert summary.counters["summation"] == summation
        drift[summation] = np.abs(s.total() / s.total()[0] - 1).max()
        assert summary.max_violation < 1e-12
    assert drift["compensated"] < 1e-14, drift
    assert drift["plain"] > 2 * drift["compensated"], drift  # (what the test would catch)


def test_summation_defaults_and_refusals():
    m = model("double_pendulum.yaml", 0.1, 0.01)
    assert make_marcher(m, order="6").summation == "compensated"
    assert make_marcher(m).summation == "plain"  # order 2: the paper's step as it was
    with pytest.raises(SchemeOptionError, match="compensated summation is for orders 4 and 6"):
        make_marcher(m, order="2", summation="compensated")
    # a checkpoint written before the compensation (without it) still resumes
    first = make_marcher(m, order="4")
    first.initial_sample()
    first.advance(3)
    floats, ints = first.checkpoint()
    second = make_marcher(m, order="4")
    second.restore(floats[:-second._comp.size], ints)
    assert not second._comp.any() and second.step == first.step


def test_a_sub_step_too_long_for_newton_is_split_and_stays_exact():
    # dt 0.5 s on the chaotic case: sub-steps of up to 0.4 s, some retried in pieces
    s, summary = run(model("double_pendulum_chaotic.yaml", 20.0, 0.5), order="6")
    assert summary.counters["substepped_steps"] > 0
    assert np.abs(s.total() / s.total()[0] - 1).max() < 1e-12


def test_the_cli_runs_an_order_and_records_it(tmp_path):
    out = tmp_path / "o6.h5"
    result = invoke("run", MODELS / "double_pendulum.yaml", "--t-end", "2", "--order", "6",
                    "-o", out)
    assert result.exit_code == 0, result.output
    assert "order 6: each step the kahan-li composition of 9 exact sub-steps" in result.output
    with h5py.File(out, "r") as f:
        assert str(f.attrs["order"]) == "6"
        assert "energy balance" in f.attrs["exact"] and "every order" in f.attrs["exact"]
    result = invoke("run", MODELS / "double_pendulum.yaml", "--order", "5", "-o",
                    tmp_path / "x.h5")
    assert result.exit_code == 2 and "'5' is not one of '2', '4', '6'" in result.output


# -- adaptive steps --------------------------------------------------------------------------
@pytest.mark.parametrize("order", ["4", "6"])
def test_adaptive_steps_reach_what_was_asked(order):
    """RMS position error over 20 s of the seed case, relative to its length scale, within
    10× of rtol (and not far below it: the steps do follow the tolerance)."""
    m = model("double_pendulum.yaml", 20.0, 1.0)
    ref, _ = run(m, method="reference", rtol=1e-13)
    scale = 7.0  # m: the two rods' length, the positions' natural size
    for rtol in (1e-4, 1e-6, 1e-8):
        s, summary = run(m, method="hwp-adaptive", order=order, rtol=rtol)
        rel = np.sqrt(np.mean((s.get("position") - ref.get("position")) ** 2)) / scale
        assert rtol / 1000 < rel < 10 * rtol, (rtol, rel)
        assert np.abs(s.total() / s.total()[0] - 1).max() < 1e-12
        assert summary.max_violation < 1e-12
        assert summary.counters["min_step"] <= summary.counters["max_step"] <= 1.0
    assert summary.counters["min_step"] < 0.5 * summary.counters["max_step"]  # rtol 1e-8


def test_an_adaptive_run_resumes_bit_for_bit():
    m = model("double_pendulum_chaotic.yaml", 10.0, 0.5)
    whole, _, _ = run_marcher(make_marcher(m, "hwp-adaptive", rtol=1e-8), 1000)
    first = make_marcher(m, "hwp-adaptive", rtol=1e-8)
    first.initial_sample()
    first.advance(7)
    floats, ints = first.checkpoint()
    second = make_marcher(m, "hwp-adaptive", rtol=1e-8)
    second.restore(floats, ints)
    rest, _, status = run_marcher(second, 3)
    assert status.state == "finished"
    assert np.array_equal(whole.z[8:], rest.z[1:]) and np.array_equal(whole.time[8:],
                                                                       rest.time[1:])


def test_steps_held_back_by_a_fine_output_grid_are_warned_about(tmp_path):
    held = invoke("run", MODELS / "four_bar.yaml", "--method", "hwp-adaptive", "--rtol", "1e-6",
                  "--t-end", "0.2", "-o", tmp_path / "a.h5")  # samples every 1e-3 s
    assert held.exit_code == 0 and "held to the sample spacing" in held.output, held.output
    free = invoke("run", MODELS / "double_pendulum.yaml", "--method", "hwp-adaptive", "--rtol",
                  "1e-8", "--dt", "1", "--t-end", "10", "-o", tmp_path / "b.h5")
    assert free.exit_code == 0 and "held to" not in free.output, free.output
