"""Files written the way a newcomer would, from the format description alone."""
from __future__ import annotations

import math

import pytest

from mbsim.errors import MbsimError
from mbsim.model.loader import load_model

ALL_DEFAULTS = """\
mbsim: 1
name: my_first_pendulum
bodies:
  ball:
    mass: 1
joints:
  rod:
    parent: ground
    child: ball
    length: 1
"""

BODY_FORM = """\
# a pendulum that starts horizontal, moving down
mbsim: 1
name: horizontal-start
gravity: [0, -9.81]
bodies:
  ball: {mass: 0.5}
joints:
  rod: {type: hinge, parent: ground, child: ball, length: 2}
initial:
  ball:
    position: [2, 0]
    velocity: [0, -3]
simulation:
  t_end: 5
  dt: 1e-3
  tolerance: 1e-10
"""

UNITS_EVERYWHERE = """\
mbsim: 1
name: units
description: every quantity with a unit
gravity: [0 m/s^2, -9.807 m/s^2]
bodies:
  a: {mass: 500 g}
  b: {mass: 2 kg}
joints:
  j1: {parent: ground, at: [10 cm, 0 mm], child: a, length: 50 cm}
  j2: {parent: a, child: b, length: 0.3 m}
initial:
  j1: {angle: 45 deg, rate: 120 rpm}
  j2: {angle: -0.5 rad, rate: 90 deg/s}
simulation: {t_start: 0 s, t_end: 1 min, dt: 10 ms}
sections:
  s: {joint: j1, angle: 180 deg, direction: both}
"""

FOUR_LINKS = """\
mbsim: 1
name: chain4
gravity: [0, -9.807]
bodies:
  m1: {mass: 1}
  m2: {mass: 1}
  m3: {mass: 1}
  m4: {mass: 1}
joints:
  j1: {parent: ground, at: [1, 2], child: m1, length: 0.5}
  j2: {parent: m1, child: m2, length: 0.5}
  j3: {parent: m2, child: m3, length: 0.5}
  j4: {parent: m3, child: m4, length: 0.5}
initial:
  j1: {angle: 90 deg}
sections:
  crossing:
    joint: j4
    direction: increasing
    record: [j1, j2, j3]
"""


def test_all_defaults():
    m = load_model("a.yaml", text=ALL_DEFAULTS)
    assert m.initial.position == ((0.0, -1.0),) and m.gravity == (0.0, 0.0)


def test_body_form():
    m = load_model("b.yaml", text=BODY_FORM)
    assert m.initial.angle[0] == pytest.approx(math.pi / 2)
    assert m.initial.rate[0] == pytest.approx(-1.5)  # (2, 0) x (0, -3) / 2^2
    assert m.simulation.dt == 1e-3 and m.simulation.tolerance == 1e-10


def test_units_everywhere():
    m = load_model("u.yaml", text=UNITS_EVERYWHERE)
    assert [b.mass for b in m.bodies] == [0.5, 2.0]
    assert m.joints[0].at == (0.1, 0.0) and m.joints[0].length == 0.5
    assert m.initial.angle == pytest.approx((math.pi / 4, -0.5))
    assert m.initial.rate == pytest.approx((4 * math.pi, math.pi / 2))
    assert (m.simulation.t_end, m.simulation.dt) == (60.0, 0.01)
    assert m.sections[0].angle == pytest.approx(math.pi)


def test_four_links_off_a_pivot():
    m = load_model("c.yaml", text=FOUR_LINKS)
    assert m.initial.position[0] == pytest.approx((1.5, 2.0))
    assert m.initial.position[3] == pytest.approx((1.5, 0.5))
    assert m.sections[0].record == ("j1", "j2", "j3")


@pytest.mark.parametrize("old, new, words", [
    ("gravity: [0, -9.807]", "gravity: -9.807", "expected a list, got the number -9.807"),
    ("j1: {angle: 90 deg}", "j1: {angle: 90 grad}", "units: rad, deg, °"),
    ("m1: {mass: 1}", "m1: {mass: 1, shape: sphere}", "unknown key 'shape'"),
    ("at: [1, 2]", "pivot: [1, 2]", "allowed keys: type, parent, child, length, at"),
    ("parent: m3", "parent: m5", "use 'ground' or a body: m1, m2, m3, m4"),
    ("parent: m3", "parent: m33", "did you mean 'm3'?"),
])
def test_newcomer_mistakes_say_what_to_change(old, new, words):
    with pytest.raises(MbsimError) as info:
        load_model("c.yaml", text=FOUR_LINKS.replace(old, new))
    assert words in info.value.format()


@pytest.mark.parametrize("links", [3, 40, 300])
def test_a_new_chain_has_a_dt_its_own_check_accepts(links):
    """`mbsim new chain` gives a long chain the dt its dt check asks for (its top rods'
    transverse waves are fast), not 0.01 s whatever the length."""
    from mbsim.model.loader import load_model
    from mbsim.model.starter import chain_text
    from mbsim.model.timescale import dt_warnings

    model = load_model("chain.yaml", text=chain_text(links))
    assert not dt_warnings(model)
    assert model.simulation.dt == (0.01 if links == 3 else 0.005 if links == 40 else 0.002)
