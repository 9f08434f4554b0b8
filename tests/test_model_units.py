"""Units: the schema's tables, its string patterns, and conversion to SI."""
from __future__ import annotations

import math
import re

import jsonschema
import pytest

from mbsim.model import schema as sch

KINDS = sch.quantity_kinds()
EXPECTED_UNITS = {
    "length": {"m", "cm", "mm", "km"}, "mass": {"kg", "g"},
    "inertia": {"kg*m^2", "kg*cm^2", "kg*mm^2", "g*cm^2", "g*mm^2"}, "angle": {"rad", "deg", "°"},
    "angular_rate": {"rad/s", "deg/s", "°/s", "rpm", "rev/s"}, "time": {"s", "ms", "min", "h"},
    "velocity": {"m/s", "km/h"}, "acceleration": {"m/s^2"},
    "stiffness": {"N/m", "N/mm", "N/cm", "kN/m"}, "damping": {"N*s/m", "N*s/mm", "kg/s"},
    "force": {"N", "kN", "mN"}, "torque": {"N m", "N*m", "kN m", "kN*m", "N mm", "N*mm"},
    "frequency": {"Hz"}, "angular_acceleration": {"rad/s^2", "deg/s^2"},
    "force_rate": {"N/s", "kN/s"}, "torque_rate": {"N m/s", "N*m/s"},
    "torsional_stiffness": {"N*m/rad", "N*mm/rad", "N*m/deg"},
    "torsional_damping": {"N*m*s/rad", "N*mm*s/rad"},
}


def test_unit_tables():
    assert {k: set(q["x-units"]) for k, q in KINDS.items()} == EXPECTED_UNITS
    for q in KINDS.values():
        assert q["x-units"][q["x-unit"]] == 1


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_pattern_agrees_with_table(kind):
    """The string pattern in the schema accepts exactly the units of the table."""
    q = KINDS[kind]
    pattern = q["anyOf"][1]["pattern"]
    alternatives = re.search(r"\(\?:([^()]*)\)\\s\*\$$", pattern).group(1).split("|")
    assert sorted(alternatives) == sorted(re.escape(u) for u in q["x-units"])
    validator = jsonschema.Draft202012Validator(q)
    for unit in q["x-units"]:
        for text in (f"1 {unit}", f"-2.5{unit}", f" 1e3  {unit} "):
            assert validator.is_valid(text), text
            sch.parse_quantity(text, kind)
    for other_kind, other in KINDS.items():
        for unit in set(other["x-units"]) - set(q["x-units"]):
            assert not validator.is_valid(f"1 {unit}"), (kind, unit)
            with pytest.raises(ValueError):
                sch.parse_quantity(f"1 {unit}", kind)


@pytest.mark.parametrize("text, kind, si", [
    ("30 deg", "angle", 0.5235987755982988), ("2 rad", "angle", 2.0),
    ("90 deg/s", "angular_rate", math.pi / 2), ("120 rpm", "angular_rate", 4 * math.pi),
    ("500 mm", "length", 0.5), ("2 km", "length", 2000.0), ("25 cm", "length", 0.25),
    ("2 kg", "mass", 2.0), ("500 g", "mass", 0.5), ("1 min", "time", 60.0),
    ("2 h", "time", 7200.0), ("10 ms", "time", 0.01), ("9.807 m/s^2", "acceleration", 9.807),
    ("36 km/h", "velocity", 10.0), (3, "length", 3.0), (0.5, "angle", 0.5),
    ("100 N/m", "stiffness", 100.0), ("2 N/mm", "stiffness", 2000.0),
    ("1.5 kN/m", "stiffness", 1500.0), ("0.5 N*s/m", "damping", 0.5),
    ("3 kg/s", "damping", 3.0), ("0.2 N*s/mm", "damping", 200.0),
    ("5 kN", "force", 5000.0), ("20 mN", "force", 0.02), ("2 N m", "torque", 2.0),
    ("3 kN*m", "torque", 3000.0), ("500 N mm", "torque", 0.5), ("1.5 Hz", "frequency", 1.5),
    ("90 deg/s^2", "angular_acceleration", math.pi / 2), ("2 kN/s", "force_rate", 2000.0),
    ("4 N m/s", "torque_rate", 4.0),
])
def test_to_si(text, kind, si):
    assert sch.parse_quantity(text, kind) == pytest.approx(si, rel=1e-15)


def test_30_deg_is_exact():
    assert sch.parse_quantity("30 deg", "angle") == math.radians(30)


@pytest.mark.parametrize("bad, words", [
    ("30 degs", "did you mean 'deg'?"), ("5 furlongs", "unknown unit 'furlongs'"),
    ("5 m", "'m' is a unit of length, not of angle"), ("thirty deg", "is not an angle"),
    ("30", "is a string, not a number"), (True, "not valid"), ([1, 2], "not valid"),
])
def test_bad_quantity_messages(bad, words):
    with pytest.raises(ValueError) as info:
        sch.parse_quantity(bad, "angle")
    assert words in str(info.value)
    assert "units: rad, deg" in str(info.value)


def test_schema_is_valid_2020_12_and_strict():
    schema = sch.load_schema()
    jsonschema.Draft202012Validator.check_schema(schema)

    def objects(node):
        if isinstance(node, dict):
            if node.get("type") == "object":
                yield node
            for v in node.values():
                yield from objects(v)
        elif isinstance(node, list):
            for v in node:
                yield from objects(v)

    # bodies, joints and initial entries are chosen by the format version: the root's
    # then (format 2) and else (format 1) give their additionalProperties
    by_version = {k: schema["properties"][k] for k in ("bodies", "joints", "initial")}
    for branch in ("then", "else"):
        for key in by_version:
            assert "additionalProperties" in schema[branch]["properties"][key], (branch, key)
    for obj in objects(schema):
        assert obj.get("additionalProperties") is not True
        if any(obj is v for v in by_version.values()):
            continue
        if "x-by-type" in obj:  # an entry chosen by its type: each fragment is strict
            for ref in obj["x-by-type"]["refs"].values():
                assert "additionalProperties" in sch.resolve({"$ref": ref}), ref
            continue
        assert "additionalProperties" in obj, obj.get("description")
        for key, prop in obj.get("properties", {}).items():
            assert "description" in sch.resolve(prop), key
            assert "type" in sch.resolve(prop) or "anyOf" in sch.resolve(prop), key


def test_schema_resource_loads():
    from importlib import resources

    text = sch.schema_text()
    assert '"x-units"' in text
    try:
        shipped = resources.files("mbsim.schemas").joinpath("mechanism.schema.json")
    except ModuleNotFoundError:
        pytest.skip("mbsim.schemas is not mapped in this install (see pyproject)")
    assert shipped.read_text(encoding="utf-8") == text


def test_degree_sign_and_revolutions():
    from mbsim.model.schema import parse_quantity

    assert parse_quantity("30°", "angle") == pytest.approx(math.radians(30))
    assert parse_quantity("90 °/s", "angular_rate") == pytest.approx(math.radians(90))
    assert parse_quantity("1 rev/s", "angular_rate") == pytest.approx(2 * math.pi)


SPRING = """\
mbsim: 1
name: units
bodies:
  bob: {mass: 1}
forces:
  s:
    type: spring-damper
    between: [ground, bob]
    stiffness: STIFFNESS
    rest_length: 20 cm
    damping: DAMPING
initial:
  bob: {position: [0.3, 0]}
"""


def test_spring_parameters_take_units():
    from mbsim.model.loader import load_model

    text = SPRING.replace("STIFFNESS", "1.5 N/mm").replace("DAMPING", "0.5 N*s/m")
    (spring,) = load_model("units.yaml", text=text).forces
    assert spring.params["stiffness"] == pytest.approx(1500.0, rel=1e-15)
    assert spring.params["rest_length"] == pytest.approx(0.2, rel=1e-15)
    assert spring.params["damping"] == 0.5
    plain = SPRING.replace("STIFFNESS", "1500").replace("DAMPING", "0.5")
    assert load_model("units.yaml", text=plain).forces[0].params == spring.params


@pytest.mark.parametrize("stiffness, damping, where, words", [
    ("100 N*s/m", "0", "9:16: forces.s.stiffness",
     "'N*s/m' is a unit of damping coefficient, not of stiffness"),
    ("100 N/m", "0.5 Ns/m", "11:14: forces.s.damping", "unknown unit 'Ns/m'"),
    ("-3 N/m", "0", "9:16: forces.s.stiffness", "-3 N/m must be >= 0 N/m"),
], ids=["damping-unit-for-stiffness", "unknown-unit", "negative"])
def test_a_wrong_spring_unit_is_an_error_at_its_place(stiffness, damping, where, words):
    from mbsim.errors import MbsimError
    from mbsim.model.loader import load_model

    text = SPRING.replace("STIFFNESS", stiffness).replace("DAMPING", damping)
    with pytest.raises(MbsimError) as info:
        load_model("units.yaml", text=text)
    (problem,) = info.value.problems
    assert problem.format().startswith(f"units.yaml:{where}: ")
    assert words in problem.format()
