"""The damped driven pendulum (models/driven_pendulum.yaml): a torque load and a hinge damper
in the chaotic regime, sampled once per drive period by a time section. HWP against the
reference (the DAE) point by point while the chaos allows it, as sets beyond, and the energy
budget with both work in and work out."""
from __future__ import annotations

import math
import os

import numpy as np
import pytest

from mbsim.model.loader import load_model
from mbsim.model.types import replace
from mbsim.solver.driver import simulate

HERE = os.path.dirname(os.path.abspath(__file__))
MODEL = os.path.join(os.path.dirname(HERE), "models", "driven_pendulum.yaml")
PERIOD = 2.4572956  # s, the drive's (and the section's)


class Points:
    """Collects the section's points and the samples' energy budget."""

    def __init__(self):
        self.t, self.angle, self.rate = [], [], []
        self.total, self.input, self.dissipated = [], [], []

    def append(self, chunk, energy, crossings, checkpoint=None):
        if len(crossings):
            self.t += list(crossings.time)
            self.angle += list(crossings.angle[:, 0])
            self.rate += list(crossings.rate[:, 0])
        if len(chunk):
            self.total += list(energy[2])
            self.dissipated += list(energy[3])
            self.input += list(energy[4])


def strobe(periods: float, method="hwp", dt=None, **options):
    m = load_model(MODEL)
    sim = replace(m.simulation, t_end=periods * PERIOD,
                  dt=dt if dt is not None else m.simulation.dt)
    m = replace(m, simulation=sim, output=replace(m.output, every=100))
    sink = Points()
    summary = simulate(m, sink, method=method, **options)
    assert summary.status.state == "finished", summary.status
    return sink, summary


def test_the_energy_budget_holds_with_work_in_and_out():
    sink, summary = strobe(20)
    total, inp, out = (np.array(v) for v in (sink.total, sink.input, sink.dissipated))
    assert inp[-1] > 10.0 and out[-1] > 10.0  # the torque put work in, the damper took it
    balance = total - inp + out
    assert np.abs(balance - balance[0]).max() <= 1e-12 * max(np.abs(total).max(), inp.max(),
                                                             out.max())


def _reference(periods):
    return strobe(periods, method="reference", rtol=1e-12)[0]


def test_the_first_points_converge_to_the_reference_at_order_two():
    """Point by point, while the chaos allows: the difference at each of the first 8 drive
    periods shrinks as Δt². A difference grows about 2× a period here (×130 from the first
    point to the eighth at any Δt), so "the first 20 points within 1e-6 rad" would take both
    solutions to 1e-12 rad at the first: beyond a second-order scheme at any affordable Δt
    (Δt = T/40,000 gives 4e-8 rad there); the first 6 are within 1e-6 rad."""
    ref = np.array(_reference(8).angle)
    errors = []
    for n in (20000, 40000):
        hwp = np.array(strobe(8, dt=PERIOD / n)[0].angle)
        assert len(hwp) == len(ref) == 9
        errors.append(np.abs(hwp - ref)[1:])
    orders = np.log2(errors[0] / errors[1])
    assert np.all(np.abs(orders - 2.0) < 0.2), (errors, orders)
    assert errors[1][:6].max() <= 1e-6, errors[1]
