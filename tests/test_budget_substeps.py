"""A step the Newton iteration could not take whole is split into sub-steps (mbsim.kernels.
hwp.recover): its energy budget is then theirs, counted one by one, so the balance
total − input + dissipated = E(0) holds at round-off however long the step."""
from __future__ import annotations

import os

import numpy as np
import pytest

from mbsim.model.loader import load_model
from mbsim.model.types import replace
from mbsim.solver.hwp import HWPMarcher

MODELS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "models")


@pytest.mark.parametrize("name, dt, t_end", [
    ("kapitza.yaml", 0.05, 5.0),          # a drive, 4.5 rad of its shake per step
    ("driven_pendulum.yaml", 0.6, 60.0),  # a torque load and a damper
])
def test_split_steps_keep_the_energy_budget(name, dt, t_end):
    m = load_model(os.path.join(MODELS, name))
    m = replace(m, simulation=replace(m.simulation, dt=dt, t_end=t_end))
    marcher = HWPMarcher(m)
    marcher.prepare()
    chunk, _cr, status = marcher.advance(round(t_end / dt))
    assert status.state == "finished", status
    assert marcher.counters["substepped_steps"] > 0  # the case this is about
    _k, _p, total = marcher.graph.energy(chunk.position, chunk.velocity, chunk.z)
    balance = total - chunk.input + chunk.dissipated
    scale = max(np.abs(total).max(), np.abs(chunk.input).max(), chunk.dissipated.max())
    assert np.abs(balance - balance[0]).max() <= 1e-12 * scale


@pytest.mark.parametrize("name, old, new, where, words", [
    ("kapitza.yaml", "dt: 0.0002", "dt: 0.05", "drives.shaker.y",
     "1.4 steps per period of the motion drive 'shaker' prescribes"),
    ("driven_pendulum.yaml", "dt: 0.0025", "dt: 0.5", "forces.drive.torque",
     "4.9 steps per period of load 'drive'"),
])
def test_a_dt_too_long_for_a_drive_or_a_load_is_warned_at_its_function(
        name, old, new, where, words, tmp_path):
    """The dt check knows the time scales drives and loads set (their fastest sine): a step
    that samples the prescribed motion a few times a period is wrong, however exact its
    energy budget."""
    from mbsim.model.timescale import dt_warnings

    text = open(os.path.join(MODELS, name), encoding="utf-8").read()
    assert old in text
    path = tmp_path / name
    path.write_text(text.replace(old, new), encoding="utf-8")
    rows = [p.format() for p in dt_warnings(load_model(str(path)))]
    assert any(where in r and words in r and f"{name}:" in r for r in rows), rows
    assert not dt_warnings(load_model(os.path.join(MODELS, name)))  # as shipped: none
