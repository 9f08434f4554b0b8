"""`mbsim validate` on broken files: exit 1, the right line and key path, no traceback."""
from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from mbsim.cli.main import cli

BASE = """\
mbsim: 1
name: dp
gravity: [0, -9.807]
bodies:
  upper: {mass: 2}
  lower: {mass: 1}
joints:
  shoulder: {parent: ground, child: upper, length: 5}
  elbow: {parent: upper, child: lower, length: 2}
"""  # lines 1-9; text appended below starts at line 10


def edit(old: str, new: str) -> str:
    assert old in BASE, old
    return BASE.replace(old, new, 1)


BILLION_LAUGHS = BASE + "lol:\n  a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"  {c}: &{c} [{', '.join(['*' + p] * 10)}]\n" for p, c in zip("abcdefgh", "bcdefghi"))

# (id, file text, expected line or None, expected key path or None, expected words)
BROKEN = [
    ("missing-mass", edit("lower: {mass: 1}", "lower: {}"), 6, "bodies.lower.mass",
     "missing required key 'mass'"),
    ("negative-length", edit("length: 2}", "length: -2}"), 9, "joints.elbow.length",
     "must be > 0"),
    ("zero-length", edit("length: 2}", "length: 0}"), 9, "joints.elbow.length", "> 0"),
    ("nan-length", edit("length: 2}", "length: .nan}"), 9, "joints.elbow.length",
     "not a finite"),
    ("inf-length", edit("length: 2}", "length: .inf}"), 9, "joints.elbow.length",
     "not a finite"),
    ("negative-length-unit", edit("length: 2}", "length: -2 m}"), 9, "joints.elbow.length",
     "must be > 0"),
    ("unknown-parent", edit("parent: upper", "parent: uper"), 9, "joints.elbow.parent",
     "did you mean 'upper'?"),
    ("joint-loop", edit("  lower: {mass: 1}\n", "  lower: {mass: 1}\n  a: {mass: 1}\n"
                        "  b: {mass: 1}\n") + "  j3: {parent: b, child: a, length: 1}\n"
     "  j4: {parent: a, child: b, length: 1}\n", 12, "joints.j3",
     "joints j3, j4 form a loop that never reaches ground"),
    ("not-connected", edit("  lower: {mass: 1}\n", "  lower: {mass: 1}\n  extra: {mass: 1}\n"),
     7, "bodies.extra", "not connected to ground"),
    ("two-parents", BASE + "  wrist: {parent: ground, child: lower, length: 1}\n", 10,
     "joints.wrist.child", "closed loops are not supported yet in format 1"),
    ("typo-lenght", edit("length: 2}", "lenght: 2}"), 9, "joints.elbow.lenght",
     "did you mean 'length'?"),
    ("unknown-top-key", BASE + "gravty: [0, 1]\n", 10, "gravty", "unknown key 'gravty'"),
    ("mass-heavy", edit("mass: 2}", "mass: heavy}"), 5, "bodies.upper.mass",
     "'heavy' is not a mass"),
    ("gravity-one", edit("[0, -9.807]", "[0]"), 3, "gravity", "expected 2 values"),
    ("bodies-list", edit("  upper: {mass: 2}\n  lower: {mass: 1}\n", "  - upper\n  - lower\n"),
     5, "bodies", "expected a mapping, got a list"),
    ("unit-degs", BASE + "initial:\n  shoulder: {angle: 30 degs}\n", 11,
     "initial.shoulder.angle", "did you mean 'deg'?"),
    ("unit-furlongs", edit("length: 5}", "length: 5 furlongs}"), 8, "joints.shoulder.length",
     "unknown unit 'furlongs'"),
    ("length-in-deg", edit("length: 5}", "length: 5 deg}"), 8, "joints.shoulder.length",
     "'deg' is a unit of angle, not of length"),
    ("duplicate-key", edit("  lower: {mass: 1}\n", "  lower: {mass: 1}\n  upper: {mass: 3}\n"),
     7, "bodies.upper", "duplicate key 'upper' at lines 5 and 7"),
    ("tab", edit("  lower: {mass: 1}", "\tlower: {mass: 1}"), 6, None, "tab"),
    ("empty", "", 1, None, "file is empty"),
    ("comments-only", "# nothing here\n# at all\n", 1, None, "file is empty"),
    ("nul-bytes", "mbsim: 1\nname: x\0\0\n", 2, None, "NUL bytes"),
    ("python-tag", edit("name: dp", "name: !!python/object/apply:os.system ['echo hi']"), 2,
     "name", "unsupported YAML tag !!python/object/apply:os.system"),
    ("billion-laughs", BILLION_LAUGHS, None, "lol.", "expand into too much data"),
    ("t-end-negative", BASE + "simulation: {t_end: -1}\n", 10, "simulation.t_end",
     "must be after t_start"),
    ("t-end-equals-start", BASE + "simulation: {t_start: 5, t_end: 5 s}\n", 10,
     "simulation.t_end", "must be after t_start"),
    ("dt-zero", BASE + "simulation: {dt: 0}\n", 10, "simulation.dt", "must be > 0"),
    ("dt-negative-unit", BASE + "simulation: {dt: -1 ms}\n", 10, "simulation.dt",
     "must be > 0"),
    ("dt-too-long", BASE + "simulation: {t_end: 1, dt: 2}\n", 10, "simulation.dt",
     "longer than the run"),
    ("tolerance-zero", BASE + "simulation: {tolerance: 0}\n", 10, "simulation.tolerance",
     "must be > 0"),
    ("every-zero", BASE + "output: {every: 0}\n", 10, "output.every", "must be >= 1"),
    ("every-float", BASE + "output: {every: 1.5}\n", 10, "output.every",
     "expected a whole number"),
    ("version-3", edit("mbsim: 1", "mbsim: 3"), 1, "mbsim", "format versions 1 and 2"),
    ("spatial", BASE + "space: spatial\n", 10, "space", "'spatial' is not supported yet"),
    ("body-position-off", BASE + "initial:\n  upper: {position: [0, -4.9]}\n", 11,
     "initial.upper.position", "0.1 m off the rod of joint 'shoulder'"),
    ("body-velocity-radial", BASE + "initial:\n  upper: {position: [0, -5], velocity: [0, 1]}\n",
     11, "initial.upper.velocity", "1 m/s along the rod of joint 'shoulder'"),
    ("angle-and-position", BASE + "initial:\n  shoulder: {angle: 0.1}\n"
     "  upper: {position: [0, -5]}\n", 11, "initial.shoulder", "give one or the other"),
    ("angle-on-body", BASE + "initial:\n  upper: {angle: 0.1}\n", 11, "initial.upper.angle",
     "'upper' is a body"),
    ("position-on-joint", BASE + "initial:\n  elbow: {position: [0, 1]}\n", 11,
     "initial.elbow.position", "'elbow' is a joint"),
    ("initial-unknown", BASE + "initial:\n  elbw: {angle: 1}\n", 11, "initial.elbw",
     "did you mean 'elbow'?"),
    ("section-unknown-joint", BASE + "sections:\n  s: {joint: shoulda}\n", 11,
     "sections.s.joint", "unknown joint 'shoulda'"),
    ("record-unknown-joint", BASE + "sections:\n  s: {joint: shoulder, record: [elbo]}\n", 11,
     "sections.s.record[0]", "did you mean 'elbow'?"),
    ("section-direction", BASE + "sections:\n  s: {joint: shoulder, direction: down}\n", 11,
     "sections.s.direction", "allowed: decreasing, increasing, both"),
    ("at-with-body-parent", edit("parent: upper,", "parent: upper, at: [0, 0],"), 9,
     "joints.elbow.at", "only for a joint whose parent is ground"),
    ("ground-body", edit("lower: {mass: 1}", "ground: {mass: 1}"), 6, "bodies.ground",
     "'ground' is reserved"),
    ("bad-name", edit("lower: {mass: 1}", "lower arm: {mass: 1}"), 6, "bodies.lower arm",
     "not a valid name"),
    ("same-name-body-joint", edit("elbow:", "lower:"), 9, "joints.lower",
     "already the name of a body"),
    ("child-is-parent", edit("child: lower", "child: upper"), 9, "joints.elbow.child",
     "already the child"),
    ("top-level-list", "- mbsim: 1\n- name: x\n", 1, None, "the top level is a list"),
    ("no-bodies", edit("  upper: {mass: 2}\n  lower: {mass: 1}\n", "  {}\n"), 5, "bodies",
     "at least one"),
    ("body-type", edit("mass: 2}", "mass: 2, type: rigid}"), 5, "bodies.upper.type",
     "allowed: point-mass"),
    ("missing-name", edit("name: dp\n", ""), 1, "name", "missing required key 'name'"),
    ("yaml-syntax", edit("[0, -9.807]", "[0, -9.807"), 4, None, "expected ',' or ']'"),
]


@pytest.fixture()
def runner() -> CliRunner:
    return CliRunner()


@pytest.mark.parametrize("case", BROKEN, ids=[c[0] for c in BROKEN])
def test_broken_file(case, tmp_path, runner):
    name, text, line, path, words = case
    file = tmp_path / f"{name}.yaml"
    file.write_text(text, encoding="utf-8")
    result = runner.invoke(cli, ["validate", str(file)])
    out = result.output
    assert result.exit_code == 1, out
    words_out = out.replace(str(file), "FILE")
    assert "Traceback" not in out and result.exception is None or \
        isinstance(result.exception, SystemExit), out
    if line is not None:
        assert f"{file}:{line}:" in out, out
    if path is not None:
        assert f": {path}" in out, out
    assert words in words_out, out
    assert "ok (" not in out


def test_broken_table_is_big_enough():
    assert len(BROKEN) >= 35


@pytest.mark.parametrize("data", [b"\x89PNG\r\n\x1a\n\xff\xfe\x00\x00IHDR",
                                  b"mbsim: 1\nname: caf\xe9\n"], ids=["png", "latin-1"])
def test_binary_junk(data, tmp_path, runner):
    file = tmp_path / "junk.yaml"
    file.write_bytes(data)
    result = runner.invoke(cli, ["validate", str(file)])
    assert result.exit_code == 1
    assert ("NUL bytes" in result.output) or ("not UTF-8" in result.output)
    assert "Traceback" not in result.output


def test_ten_megabyte_file_refused(tmp_path, runner):
    file = tmp_path / "huge.yaml"
    with open(file, "w") as f:
        f.write(BASE)
        f.write(("# " + "x" * 98 + "\n") * 100_000)
    result = runner.invoke(cli, ["validate", str(file)])
    assert result.exit_code == 1
    assert "too big" in result.output and "Traceback" not in result.output


def test_missing_file_and_directory(tmp_path, runner):
    result = runner.invoke(cli, ["validate", str(tmp_path / "nope.yaml"), str(tmp_path)])
    assert result.exit_code == 1
    assert "no such file" in result.output and "is a directory" in result.output


def test_several_errors_reported_at_once(tmp_path, runner):
    text = edit("mass: 2}", "mass: heavy}").replace("length: 2}", "lenght: 2}")
    text += "output: {every: 0}\n"
    file = tmp_path / "many.yaml"
    file.write_text(text)
    out = runner.invoke(cli, ["validate", str(file)]).output
    assert f"{file}:5:" in out and "bodies.upper.mass" in out
    assert f"{file}:9:" in out and "joints.elbow.lenght" in out
    assert f"{file}:10:" in out and "output.every" in out
    # the misspelt key is reported once, as unknown with 'did you mean', not also as missing
    assert len(out.strip().splitlines()) == 3
    assert "missing required key 'length'" not in out


def test_several_semantic_errors_at_once(tmp_path, runner):
    text = edit("parent: upper", "parent: uper") + "sections:\n  s: {joint: nope}\n"
    text += "simulation: {t_end: -1}\n"
    file = tmp_path / "sem.yaml"
    file.write_text(text)
    out = runner.invoke(cli, ["validate", str(file)]).output
    for where in ("joints.elbow.parent", "sections.s.joint", "simulation.t_end"):
        assert where in out, out


def test_every_problem_row_has_line_and_path(tmp_path, runner):
    file = tmp_path / "rows.yaml"
    file.write_text(edit("mass: 2}", "mass: -1, colour: red}"))
    out = runner.invoke(cli, ["validate", str(file)]).output
    for row in out.strip().splitlines():
        assert row.startswith(f"{file}:5:") and ": bodies.upper." in row, row


def test_validate_ok_and_mixed(tmp_path, runner):
    good = tmp_path / "good.yaml"
    good.write_text(BASE)
    bad = tmp_path / "bad.yaml"
    bad.write_text(edit("mass: 2}", "mass: 0}"))
    result = runner.invoke(cli, ["validate", str(good)])
    assert result.exit_code == 0
    assert result.output == f"{good}: ok (2 bodies, 2 joints, 0 sections)\n"
    result = runner.invoke(cli, ["validate", str(good), str(bad)])
    assert result.exit_code == 1
    assert f"{good}: ok" in result.output and f"{bad}:5:" in result.output


def test_schema_command_prints_the_schema(runner):
    result = runner.invoke(cli, ["schema"])
    assert result.exit_code == 0
    schema = json.loads(result.output)
    assert schema["$schema"].endswith("2020-12/schema")


@pytest.mark.parametrize("links", [1, 2, 5])
def test_new_writes_a_valid_file(links, tmp_path, runner):
    out = tmp_path / "starter.yaml"
    result = runner.invoke(cli, ["new", "chain", "--links", str(links), "-o", str(out)])
    assert result.exit_code == 0, result.output
    check = runner.invoke(cli, ["validate", str(out)])
    assert check.exit_code == 0, check.output
    assert f"ok ({links} bod" in check.output


def test_new_options_and_stdout(tmp_path, runner):
    from mbsim.model.loader import load_model

    result = runner.invoke(cli, ["new", "--links", "3", "--mass", "500 g", "--length",
                                 "50 cm", "--angle", "90 deg"])
    assert result.exit_code == 0
    model = load_model("stdin.yaml", text=result.output)
    assert [b.mass for b in model.bodies] == [0.5] * 3
    assert model.joints[0].length == 0.5
    assert model.initial.angle[0] == pytest.approx(1.5707963267948966)


def test_new_refuses_to_overwrite(tmp_path, runner):
    out = tmp_path / "mine.yaml"
    out.write_text("precious")
    result = runner.invoke(cli, ["new", "-o", str(out)])
    assert result.exit_code != 0 and "--force" in result.output
    assert out.read_text() == "precious"
    assert runner.invoke(cli, ["new", "-o", str(out), "--force"]).exit_code == 0
    assert out.read_text().startswith("# A chain")


def test_new_bad_option_is_a_usage_error(runner):
    result = runner.invoke(cli, ["new", "--mass", "5 furlongs"])
    assert result.exit_code == 2 and "--mass" in result.output
    result = runner.invoke(cli, ["new", "--length", "0"])
    assert result.exit_code == 2 and "> 0" in result.output


@pytest.mark.parametrize("command", ["validate", "schema", "new"])
def test_help(command, runner):
    result = runner.invoke(cli, [command, "--help"])
    assert result.exit_code == 0
    assert "Examples:" in result.output


def test_commands_registered(runner):
    out = runner.invoke(cli, ["--help"]).output
    for command in ("validate", "schema", "new"):
        assert command in out
