"""Format 2 (``mbsim: 2``): rigid bodies, bars and hinges at points, loaded to the poses the
hinges' angles give (checked against values computed by hand); every hostile case is one
FILE:LINE:COL: key.path row with a remedy, no traceback; ``mbsim validate`` passes the
examples in tests/data/format2/."""
from __future__ import annotations

import math
import pathlib

import pytest
from click.testing import CliRunner

from mbsim.cli.main import cli
from mbsim.errors import MbsimError
from mbsim.model.loader import load_model
from mbsim.model.types import Body, Revolute, RigidBody

DATA = pathlib.Path(__file__).parent / "data" / "format2"
EXAMPLES = sorted(DATA.glob("*.yaml"))

# lines 1-11; the hostile cases edit it
BASE = """\
mbsim: 2
name: f2
gravity: [0, -9.807]
bodies:
  bar: {type: bar, mass: 2 kg, length: 1.2 m}
  plate: {type: rigid, mass: 3, inertia: 0.2 kg*m^2, points: {pin: [-0.3, 0], tip: [0.3, 0.1]}}
joints:
  pivot: {type: hinge, parent: ground, at: [0, 0], child: bar, child_point: a}
  elbow: {type: hinge, parent: bar, parent_point: b, child: plate, child_point: pin}
initial:
  pivot: {angle: -60 deg, rate: 0}
"""


def edit(old: str, new: str) -> str:
    assert old in BASE, old
    return BASE.replace(old, new, 1)


def close(a, b, tol=1e-12):
    assert a == pytest.approx(b, abs=tol), (a, b)


# -- poses -------------------------------------------------------------------------------
def test_compound_pendulum_pose():
    m = load_model(DATA / "bar_plate_bob.yaml")
    assert m.format_version == 2
    bar, plate, bob = m.bodies
    assert isinstance(bar, RigidBody) and bar.type == "bar"
    close(bar.inertia, 2 * 1.2**2 / 12)
    assert dict(bar.points) == {"a": (-0.6, 0.0), "b": (0.6, 0.0)}
    assert isinstance(plate, RigidBody) and plate.inertia == 0.2
    assert plate.point("tip") == (0.3, 0.1)
    assert isinstance(bob, Body) and bob.type == "point-mass"
    pivot, elbow = m.joints
    assert pivot == Revolute("pivot", "ground", "bar", (0.0, 0.0), (-0.6, 0.0))
    assert elbow == Revolute("elbow", "bar", "plate", (0.6, 0.0), (-0.3, 0.0))
    s = m.initial
    t1, t2 = math.radians(-60), math.radians(10)
    close(s.angle, (t1, t2))
    close(s.rate, (0.0, 1.0))
    # the bar from its end a at the origin, 60 deg below the x axis, at rest
    c, n = math.cos(t1), math.sin(t1)
    close(s.position[0], (0.6 * c, 0.6 * n))
    close(s.velocity[0], (0.0, 0.0))
    # the plate's pin at the bar's end b; the plate turned -50 deg, spinning at 1 rad/s;
    # its centre 0.3 m from the pin along its x axis
    b = (1.2 * c, 1.2 * n)
    phi = t1 + t2
    close(s.position[1], (b[0] + 0.3 * math.cos(phi), b[1] + 0.3 * math.sin(phi)))
    # v = ω × (r − pin) = 1 · (−0.3 sin φ, 0.3 cos φ) (the pin is at rest)
    close(s.velocity[1], (-0.3 * math.sin(phi), 0.3 * math.cos(phi)))
    # the free point mass where the file puts it
    close(s.position[2], (1.0, 0.0))
    close(s.velocity[2], (0.0, 0.5))
    close(s.orientation, (t1, phi, 0.0))
    close(s.spin, (0.0, 1.0, 0.0))


def test_double_bar_pendulum_pose():
    m = load_model(DATA / "double_bar_pendulum.yaml")
    s = m.initial
    assert [j.name for j in m.joints] == ["shoulder", "elbow"]
    close(m.bodies[1].inertia, 0.5 * 0.8**2 / 12)
    # upper: hangs straight down from (0, 2): centre (0, 1.5), φ = −90°, ω = 1 rad/s;
    # v = ω × (0, −0.5) = (0.5, 0); its end b at (0, 1), moving at (1, 0)
    close(s.position[0], (0.0, 1.5))
    close(s.velocity[0], (0.5, 0.0))
    # lower: bent +90° from the upper bar, so along +x from (0, 1): centre (0.4, 1);
    # ω = 1 + 0: v = (1, 0) + 1 × (0.4, 0) = (1, 0.4)
    close(s.position[1], (0.4, 1.0))
    close(s.velocity[1], (1.0, 0.4))
    close(s.orientation, (-math.pi / 2, 0.0))
    close(s.spin, (1.0, 1.0))


def test_plate_pendulum_pose():
    m = load_model(DATA / "plate_pendulum.yaml")
    plate = m.bodies[0]
    close(plate.inertia, 0.15)  # 1500 kg*cm^2
    phi = math.radians(30)
    c, n = math.cos(phi), math.sin(phi)
    hole = (-0.1 * c - 0.25 * n, -0.1 * n + 0.25 * c)  # R(φ) (−0.1, 0.25)
    close(m.initial.position[0], (-hole[0], 1.0 - hole[1]))
    close(m.initial.velocity[0], (2.0 * hole[1], -2.0 * hole[0]))  # −ω × R(φ) hole


def test_a_point_given_as_coordinates_and_with_units():
    m = load_model("f.yaml", text=edit("child_point: pin}", "child_point: [-300 mm, 0]}"))
    assert m.joints[1].child_point == (-0.3, 0.0)
    assert m.initial == load_model("g.yaml", text=BASE).initial


def test_a_free_rigid_body_takes_its_pose():
    text = edit("  elbow: {type: hinge, parent: bar, parent_point: b, child: plate, "
                "child_point: pin}\n", "") + \
        "  plate: {position: [1, 2], velocity: [0, 1], angle: 90 deg, rate: 3}\n"
    m = load_model("f.yaml", text=text)
    close(m.initial.position[1], (1.0, 2.0))
    close(m.initial.velocity[1], (0.0, 1.0))
    close(m.initial.orientation[1], math.pi / 2)
    close(m.initial.spin[1], 3.0)


# -- hostile -----------------------------------------------------------------------------
HOSTILE = [
    ("unknown-point", edit("child_point: pin}", "child_point: hole}"), 9,
     "joints.elbow.child_point", "'hole' is not a point of 'plate' (points of 'plate': "
     "pin, tip"),
    ("misspelt-point", edit("child_point: pin}", "child_point: pn}"), 9,
     "joints.elbow.child_point", "did you mean 'pin'?"),
    ("bar-point", edit("parent_point: b,", "parent_point: c,"), 9,
     "joints.elbow.parent_point", "points of 'bar': a, b"),
    ("to-itself", edit("parent: bar, parent_point: b, child: plate",
                       "parent: plate, parent_point: tip, child: plate"), 9,
     "joints.elbow.child", "joins 'plate' to itself"),
    ("unknown-parent", edit("parent: bar,", "parent: bra,"), 9, "joints.elbow.parent",
     "unknown parent 'bra' (did you mean 'bar'?)"),
    ("unknown-child", edit("child: plate,", "child: plat,"), 9, "joints.elbow.child",
     "unknown child 'plat' (did you mean 'plate'?)"),
    ("at-with-body", edit("parent: bar, parent_point: b,", "parent: bar, at: [0, 0],"), 9,
     "joints.elbow.at", "'at' is only for a hinge whose parent is ground (give the hinge "
     "point on 'bar' as 'parent_point'"),
    ("parent-point-with-ground", edit("at: [0, 0], child: bar",
                                      "parent_point: [0, 0], child: bar"), 8,
     "joints.pivot.parent_point", "give the fixed hinge point as 'at: [x, y]'"),
    ("no-parent-point", edit("parent: bar, parent_point: b,", "parent: bar,"), 9,
     "joints.elbow", "missing 'parent_point'"),
    ("loop-not-assembled", edit("  elbow:", "  back: {type: hinge, parent: ground, at: [1, 0], "
                                "child: plate, child_point: tip}\n  elbow:"), 10,
     "joints.elbow", "the loop of joints back, elbow cannot be closed near the angles given"),
    ("cycle", edit("parent: ground, at: [0, 0], child: bar",
                   "parent: plate, parent_point: tip, child: bar"), 8, "joints.pivot",
     "joints pivot, elbow form a loop that never reaches ground"),
    ("bar-with-inertia", edit("length: 1.2 m}", "length: 1.2 m, inertia: 0.1}"), 5,
     "bodies.bar.inertia", "unknown key 'inertia' (allowed keys: type, mass, length, "
     "points)"),
    ("rigid-without-inertia", edit("inertia: 0.2 kg*m^2, ", ""), 6, "bodies.plate.inertia",
     "missing required key 'inertia' (add 'inertia: ...'"),
    ("inertia-unit", edit("0.2 kg*m^2", "0.2 kg"), 6, "bodies.plate.inertia",
     "'kg' is a unit of mass, not of inertia"),
    ("joint-type-misspelt", edit("pivot: {type: hinge, ", "pivot: {tyoe: hinge, "), 8,
     "joints.pivot.type", "'tyoe' is not a key here: did you mean 'type'?"),
    ("joint-without-type", edit("pivot: {type: hinge, ", "pivot: {"), 8,
     "joints.pivot.type", "missing required key 'type' (add 'type: ...': the joint type: 'hinge'"),
    ("rod-without-length", edit("elbow: {type: hinge", "elbow: {type: rod"), 9,
     "joints.elbow.length", "missing required key 'length' (add 'length: ...': the rod's "
     "length"),
    ("body-type", edit("type: bar", "type: beam"), 5, "bodies.bar.type",
     "allowed: point-mass, rigid, bar"),
    ("bar-end-as-point", edit("length: 1.2 m}", "length: 1.2 m, points: {a: [0, 0]}}"),
     5, "bodies.bar.points.a", "a bar's ends are its points 'a' and 'b'"),
    ("hinge-off-a-point-mass", edit("  plate:", "  bob: {mass: 1}\n  plate:").replace(
        "child: plate, child_point: pin", "child: bob, child_point: [0.1, 0]"), 10,
     "joints.elbow.child_point", "'bob' is a point mass: the hinge holds it at its centre"),
    ("slider-on-point-mass", edit("  plate:", "  bob: {mass: 1}\n  plate:").replace(
        "type: hinge, parent: bar, parent_point: b, child: plate, child_point: pin",
        "type: slider, parent: bar, parent_point: b, axis: [1, 0], child: bob, "
        "child_point: [0, 0]"), 10, "joints.elbow.child", "has no rotation for a slider "
     "to lock"),
    ("free-without-position", edit("  plate:", "  bob: {mass: 1}\n  plate:"), 6,
     "bodies.bob", "body 'bob' is free (no joint has it as its child): give its initial "
     "pose (add 'initial.bob: {position: [x, y]}'"),
    ("free-rigid-without-angle", BASE.replace(
        "  elbow: {type: hinge, parent: bar, parent_point: b, child: plate, "
        "child_point: pin}\n", "") + "  plate: {position: [1, 2]}\n", 11, "initial.plate",
     "missing 'angle' for free rigid body 'plate'"),
    ("held-body-in-body-form", BASE + "  plate: {position: [1, 2]}\n", 12, "initial.plate",
     "'plate' is held by joint 'elbow'"),
    ("load-missing-body", BASE + "forces:\n  s: {type: load, body: barr, x: 1}\n", 13,
     "forces.s.body", "load 's' acts on body 'barr', which does not exist"),
    ("forces", BASE + "forces:\n  s: {type: spring-damper, between: [bar, ground], "
     "points: {plate: [0, 0]}, stiffness: 1, rest_length: 1}\n", 13, "forces.s.points.plate",
     "'plate' is not an end of the spring"),
]


@pytest.mark.parametrize("case", HOSTILE, ids=[c[0] for c in HOSTILE])
def test_hostile(case, tmp_path):
    name, text, line, path, words = case
    file = tmp_path / f"{name}.yaml"
    file.write_text(text, encoding="utf-8")
    result = CliRunner().invoke(cli, ["validate", str(file)])
    out = result.output
    assert result.exit_code == 1, out
    assert result.exception is None or isinstance(result.exception, SystemExit), out
    assert "Traceback" not in out
    rows = [r for r in out.splitlines() if f": {path}:" in r]
    assert rows, out
    assert any(r.startswith(f"{file}:{line}:") for r in rows), out
    assert any(words in r for r in rows), out
    assert all(r.rstrip().endswith(")") for r in rows), out  # each with a remedy


def test_hostile_rows_are_one_per_problem():
    with pytest.raises(MbsimError) as err:
        load_model("f.yaml", text=edit("child_point: pin}", "child_point: hole}"))
    assert len(err.value.problems) == 1


# -- the CLI -----------------------------------------------------------------------------
def test_validate_passes_the_examples():
    assert len(EXAMPLES) >= 6
    result = CliRunner().invoke(cli, ["validate", *map(str, EXAMPLES)])
    assert result.exit_code == 0, result.output
    assert result.output.count(": ok (") == len(EXAMPLES)


def test_validate_warns_of_a_fast_initial_rate(tmp_path):
    file = tmp_path / "fast.yaml"
    file.write_text(BASE.replace("rate: 0}", "rate: 1000 rad/s}") + "simulation: {dt: 0.01}\n")
    result = CliRunner().invoke(cli, ["validate", str(file)])
    assert result.exit_code == 0, result.output
    assert "warning: joint 'pivot' starts at 1e+03 rad/s" in result.output


@pytest.mark.parametrize("command", [["graph"], ["run", "-o", "x.h5", "--t-end", "0.1"]])
def test_commands_assemble_and_run_format_2(command, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = CliRunner().invoke(cli, [command[0], str(DATA / "double_bar_pendulum.yaml"),
                                      *command[1:]])
    assert result.exit_code == 0, result.output
    assert ("rigid bodies" in result.output) if command[0] == "graph" else \
        (tmp_path / "x.h5").exists()


def test_format_1_is_refused_format_2_keys():
    text = BASE.replace("mbsim: 2", "mbsim: 1")
    with pytest.raises(MbsimError) as err:
        load_model("f.yaml", text=text)
    assert "bodies.bar.type: 'bar' is not allowed here; allowed: point-mass" in str(err.value)


@pytest.mark.parametrize("file", sorted((DATA.parents[2] / "models").glob("*.yaml")),
                         ids=lambda p: p.name)
def test_format_1_models_stay_format_1(file):
    m = load_model(file)
    if "mbsim: 2" in file.read_text():  # the shipped format-2 models
        assert m.format_version == 2
        return
    assert m.format_version == 1 and m.initial.orientation == () == m.initial.spin
    assert all(type(b) is Body for b in m.bodies)
