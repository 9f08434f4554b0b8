"""The loader on good files: models/, defaults, SI conversion, initial state, ordering."""
from __future__ import annotations

import math
from pathlib import Path

import pytest

from mbsim.errors import MbsimError
from mbsim.model import schema as sch
from mbsim.model.loader import load_model
from mbsim.model.types import Model

MODELS = sorted((Path(__file__).parents[1] / "models").glob("*.yaml"))
DEG30 = 0.5235987755982988

MINIMAL = """\
mbsim: 1
name: minimal
bodies: {bob: {mass: 1}}
joints: {pivot: {parent: ground, child: bob, length: 1}}
"""


def test_models_exist():
    names = {m.name for m in MODELS}
    assert {"double_pendulum.yaml", "double_pendulum_chaotic.yaml", "single_pendulum.yaml",
            "triple_pendulum.yaml"} <= names


@pytest.mark.parametrize("path", MODELS, ids=[m.stem for m in MODELS])
def test_every_model_loads_and_is_consistent(path):
    model = load_model(path)
    assert isinstance(model, Model)
    assert model.source_text == path.read_text()
    assert model.source_path == str(path)
    assert path.read_text().startswith(
        "# yaml-language-server: $schema=../schemas/mechanism.schema.json\n")
    _assert_consistent(model)


def _assert_consistent(model: Model) -> None:
    """Positions and velocities agree with angles and rates to round-off (a free body, held
    by forces only, is where the file puts it). Format 2's poses: tests/test_format2.py."""
    if model.format_version == 2:
        return
    held = {j.child for j in model.joints}
    pos = {b.name: model.initial.position[i] for i, b in enumerate(model.bodies)
           if b.name not in held}
    vel = {b.name: model.initial.velocity[i] for i, b in enumerate(model.bodies)
           if b.name not in held}
    for k, joint in enumerate(model.joints):
        if joint.parent == "ground":
            pivot, pv = joint.at, (0.0, 0.0)
        else:
            assert joint.parent in pos, "parents come first"
            pivot, pv = pos[joint.parent], vel[joint.parent]
        th, om = model.initial.angle[k], model.initial.rate[k]
        pos[joint.child] = (pivot[0] + joint.length * math.sin(th),
                            pivot[1] - joint.length * math.cos(th))
        vel[joint.child] = (pv[0] + joint.length * om * math.cos(th),
                            pv[1] + joint.length * om * math.sin(th))
    for i, body in enumerate(model.bodies):
        assert model.initial.position[i] == pytest.approx(pos[body.name], abs=1e-15)
        assert model.initial.velocity[i] == pytest.approx(vel[body.name], abs=1e-15)


def test_double_pendulum_numbers():
    m = load_model(Path(__file__).parents[1] / "models" / "double_pendulum.yaml")
    assert m.name == "double-pendulum"
    assert m.gravity == (0.0, -9.807)
    assert [(b.name, b.mass) for b in m.bodies] == [("upper", 2.0), ("lower", 1.0)]
    assert [(j.name, j.parent, j.child, j.length, j.at) for j in m.joints] == [
        ("shoulder", "ground", "upper", 5.0, (0.0, 0.0)), ("elbow", "upper", "lower", 2.0, None)]
    assert m.initial.angle == (DEG30, DEG30)
    assert m.initial.rate == (0.0, 0.0)
    assert m.initial.position[0] == pytest.approx((2.5, -5 * math.sqrt(3) / 2), abs=1e-15)
    assert m.initial.position[1] == pytest.approx((3.5, -7 * math.sqrt(3) / 2), abs=1e-15)
    assert (m.simulation.t_start, m.simulation.t_end, m.simulation.dt) == (0.0, 500.0, 0.01)
    assert (m.simulation.tolerance, m.simulation.max_iterations) == (1e-10, 20)
    assert m.output.every == 1
    (s,) = m.sections
    assert (s.name, s.joint, s.angle, s.direction, s.record) == (
        "right-to-left", "shoulder", 0.0, "decreasing", ("elbow",))


def test_chaotic_differs_only_in_angles():
    root = Path(__file__).parents[1] / "models"
    a = load_model(root / "double_pendulum.yaml")
    b = load_model(root / "double_pendulum_chaotic.yaml")
    assert b.initial.angle == (math.pi / 2, math.pi / 2)
    assert (a.bodies, a.joints, a.simulation, a.sections) == (b.bodies, b.joints,
                                                              b.simulation, b.sections)


def test_triple_pendulum_body_form():
    m = load_model(Path(__file__).parents[1] / "models" / "triple_pendulum.yaml")
    assert m.initial.angle[0] == pytest.approx(math.pi / 2, abs=1e-15)
    assert m.initial.position == ((1.0, 2.0), (1.0, 1.0), (1.0, 0.0))
    assert m.initial.rate[1] == pytest.approx(math.pi / 3)
    assert [b.mass for b in m.bodies] == [1.0, 0.5, 0.25]
    assert m.output.every == 2


def test_defaults_step_fills_every_documented_default():
    m = load_model("minimal.yaml", text=MINIMAL)
    assert m.description == "" and m.space == "planar" and m.gravity == (0.0, 0.0)
    assert m.bodies[0].type == "point-mass" and m.joints[0].type == "hinge"
    assert m.joints[0].at == (0.0, 0.0)
    assert m.initial.angle == (0.0,) and m.initial.rate == (0.0,)
    assert m.initial.position == ((0.0, -1.0),) and m.initial.velocity == ((0.0, 0.0),)
    assert m.simulation.t_start == 0.0 and m.simulation.t_end == 10.0
    assert m.simulation.dt == 0.01 and m.simulation.tolerance == 1e-10
    assert m.simulation.max_iterations == 20 and m.output.every == 1
    assert m.sections == ()


def test_apply_defaults_is_the_schema_defaults():
    """Every `default` the schema declares appears after apply_defaults on a bare file."""
    data = {"mbsim": 1, "name": "x", "bodies": {"b": {"mass": 1}},
            "joints": {"j": {"parent": "ground", "child": "b", "length": 1}},
            "initial": {"j": {}, "b2": {"position": [0, 1]}},
            "sections": {"s": {"joint": "j"}}}
    out = sch.apply_defaults(data)
    assert out["simulation"] == {"t_start": 0, "t_end": 10, "dt": 0.01, "tolerance": 1e-10,
                                 "max_iterations": 20}
    assert out["output"] == {"every": 1}
    assert out["gravity"] == [0, 0] and out["space"] == "planar"
    assert out["joints"]["j"] == {"parent": "ground", "child": "b", "length": 1,
                                  "type": "hinge", "at": [0, 0]}
    assert out["initial"] == {"j": {"angle": 0, "rate": 0},
                              "b2": {"position": [0, 1], "velocity": [0, 0]}}
    assert out["sections"]["s"] == {"joint": "j", "angle": 0, "direction": "both"}
    assert data["initial"]["j"] == {}, "the input is not changed"


def test_section_record_defaults_to_all_joints_in_model_order():
    text = """\
mbsim: 1
name: two
bodies: {a: {mass: 1}, b: {mass: 1}}
joints:
  lower: {parent: a, child: b, length: 1}
  upper: {parent: ground, child: a, length: 1}
sections: {s: {joint: upper}}
"""
    m = load_model("two.yaml", text=text)
    assert [j.name for j in m.joints] == ["upper", "lower"]  # parents first
    assert m.sections[0].record == ("upper", "lower")
    assert [b.name for b in m.bodies] == ["a", "b"]  # file order


def test_joint_order_is_stable_in_file_order():
    text = """\
mbsim: 1
name: tree
bodies: {a: {mass: 1}, b: {mass: 1}, c: {mass: 1}, d: {mass: 1}}
joints:
  jc: {parent: a, child: c, length: 1}
  jb: {parent: ground, at: [3, 0], child: b, length: 1}
  ja: {parent: ground, child: a, length: 1}
  jd: {parent: b, child: d, length: 1}
"""
    m = load_model("tree.yaml", text=text)
    assert [j.name for j in m.joints] == ["jb", "ja", "jc", "jd"]
    _assert_consistent(m)


def test_body_form_round_trip():
    """Body form from a known joint state reproduces that state to round-off."""
    th1, om1, th2, om2 = 2.0, -0.3, -1.1, 0.7
    p1 = (5 * math.sin(th1), -5 * math.cos(th1))
    v1 = (5 * om1 * math.cos(th1), 5 * om1 * math.sin(th1))
    p2 = (p1[0] + 2 * math.sin(th2), p1[1] - 2 * math.cos(th2))
    v2 = (v1[0] + 2 * om2 * math.cos(th2), v1[1] + 2 * om2 * math.sin(th2))
    text = f"""\
mbsim: 1
name: rt
bodies: {{upper: {{mass: 2}}, lower: {{mass: 1}}}}
joints:
  shoulder: {{parent: ground, child: upper, length: 5}}
  elbow: {{parent: upper, child: lower, length: 2}}
initial:
  upper: {{position: [{p1[0]!r}, {p1[1]!r}], velocity: [{v1[0]!r}, {v1[1]!r}]}}
  lower: {{position: [{p2[0]!r}, {p2[1]!r}], velocity: [{v2[0]!r}, {v2[1]!r}]}}
"""
    m = load_model("rt.yaml", text=text)
    assert m.initial.angle == pytest.approx((th1, th2), abs=1e-14)
    assert m.initial.rate == pytest.approx((om1, om2), abs=1e-14)
    _assert_consistent(m)


def test_body_form_within_tolerance_is_accepted():
    text = MINIMAL + "initial: {bob: {position: [0, -1.0000005]}}\n"
    m = load_model("t.yaml", text=text)
    assert m.initial.position == ((0.0, -1.0),)


def test_text_argument_and_errors_are_mbsim_errors():
    with pytest.raises(MbsimError) as info:
        load_model("x.yaml", text="mbsim: 1\n")
    assert all(p.file == "x.yaml" and p.line == 1 for p in info.value.problems)


def test_merge_keys_within_bounds_are_fine():
    text = MINIMAL.replace("bodies: {bob: {mass: 1}}",
                           "defaults: &d {mass: 1}\nbodies: {bob: {<<: *d}}")
    with pytest.raises(MbsimError, match="unknown key 'defaults'"):
        load_model("m.yaml", text=text)
    text = MINIMAL.replace("bodies: {bob: {mass: 1}}", "bodies: {bob: &d {mass: 3}}") \
        .replace("length: 1}}", "length: 1}}\nsimulation: {<<: {t_end: 2}}")
    assert load_model("m.yaml", text=text).simulation.t_end == 2.0


def test_yaml_keys_stay_text():
    text = MINIMAL.replace("bob:", "no:").replace("child: bob", "child: 'no'")
    assert load_model("k.yaml", text=text).bodies[0].name == "no"  # not False (YAML 1.1)


def test_an_angle_beyond_a_turn_without_unit_warns(tmp_path):
    from click.testing import CliRunner

    from mbsim.cli.main import cli

    f = tmp_path / "deg.yaml"
    f.write_text("mbsim: 1\nname: d\ngravity: [0, -9.807]\nbodies: {a: {mass: 1}}\n"
                 "joints: {j: {parent: ground, child: a, length: 1}}\n"
                 "initial: {j: {angle: 120}}\n")
    result = CliRunner().invoke(cli, ["validate", str(f)])
    assert result.exit_code == 0  # valid: 120 rad is an angle
    assert f"{f}:6:" in result.output and "initial.j.angle" in result.output
    assert "write '120 deg'" in result.output
    f.write_text(f.read_text().replace("angle: 120", "angle: 2"))
    result = CliRunner().invoke(cli, ["validate", str(f)])
    assert "warning" not in result.output


def test_libyaml_and_the_pure_python_composer_give_the_same_source(monkeypatch):
    """parse() composes with libyaml when it can (a 1000-link chain: 0.05 s, not 0.25-0.9);
    the data, every mark and every error are those of the pure-Python composer."""
    import yaml

    from hostile_corpus import BAD_TEXTS, BOMB, GOOD_TEXTS
    from mbsim.model.starter import chain_text
    from mbsim.model.yamlsource import parse

    if not getattr(yaml, "__with_libyaml__", False):
        pytest.skip("PyYAML without libyaml")

    def parsed(text, fast):
        monkeypatch.setattr(yaml, "__with_libyaml__", fast)
        try:
            s = parse("x.yaml", text)
            return s.data, s.values, s.keys
        except MbsimError as exc:
            return exc.format()

    texts = [p.read_text() for p in MODELS] + [chain_text(40), BOMB, "a: [" * 70 + "]" * 70]
    texts += [t[2] for t in BAD_TEXTS + GOOD_TEXTS if isinstance(t[2], str)]
    for text in texts:
        assert parsed(text, True) == parsed(text, False), text[:80]
