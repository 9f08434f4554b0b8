"""Hostile mechanism files (issue #10): each is refused with FILE:LINE:COL rows, never a
traceback, a hang or a wrong answer that looks right."""
from __future__ import annotations

import math
import os
import re
import threading
import warnings

import pytest
from click.testing import CliRunner

from mbsim.cli.main import cli
from mbsim.errors import MbsimError
from mbsim.model import yamlsource
from mbsim.model.loader import load_model

BASE = """mbsim: 1
name: p
gravity: [0, -9.807]
bodies:
  a: {mass: 1}
joints:
  j: {parent: ground, child: a, length: 1}
"""


def problems(text: str, file: str = "m.yaml") -> list:
    with pytest.raises(MbsimError) as info:
        load_model(file, text=text)
    return info.value.problems


def one(text: str):
    rows = problems(text)
    assert len(rows) == 1, [p.format() for p in rows]
    return rows[0]


def chain(n: int) -> str:
    """A chain of ``n`` links, written out (no aliases)."""
    lines = ["mbsim: 1", "name: chain", "gravity: [0, -9.807]", "bodies:"]
    lines += [f"  b{i}: {{mass: 1}}" for i in range(n)]
    lines += ["joints:"]
    lines += [f"  j{i}: {{parent: {'ground' if i == 0 else f'b{i - 1}'}, child: b{i}, "
              f"length: 0.1}}" for i in range(n)]
    lines += ["initial:"] + [f"  j{i}: {{angle: 0.1, rate: 0}}" for i in range(n)]
    return "\n".join(lines) + "\n"


# -- 1. deep nesting ----------------------------------------------------------------------
@pytest.mark.parametrize("text", [
    BASE + "description: " + "[" * 600 + "]" * 600 + "\n",
    BASE + "description: " + "{a: " * 600 + "1" + "}" * 600 + "\n",
    BASE + "description:\n" + "".join(" " * i + "-\n" for i in range(0, 400, 2)),
], ids=["flow-lists", "flow-maps", "block-lists"])
def test_deep_nesting_is_refused_with_line_and_column(text):
    p = one(text)
    assert "nested more than 64 levels" in p.message
    assert p.file == "m.yaml" and p.line is not None and p.column is not None


def test_nesting_within_the_limit_is_only_a_schema_problem():
    p = one(BASE + "description: " + "[" * 40 + "]" * 40 + "\n")
    assert p.path == "description" and "expected a string" in p.message


# -- 6. characters and file kinds -----------------------------------------------------------
@pytest.mark.parametrize("char, name", [("\x1b", "ESC"), ("\x07", "BEL"), ("\x7f", "control"),
                                        ("\ufffe", "U+FFFE"), ("\x00", "NUL")])
def test_every_refused_character_has_line_and_column(char, name):
    p = one(BASE + "description: ab" + char + "c\n")
    assert (p.line, p.column) == (8, 16), p.format()
    assert name in p.format()


def test_refused_character_is_found_on_a_later_line_too():
    p = one(BASE + "description: |\n  ok\n  x\x1b\n")
    assert (p.line, p.column) == (10, 4), p.format()


def test_a_fifo_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "m.yaml"
    os.mkfifo(fifo)
    result: dict = {}

    def load():
        try:
            load_model(fifo)
        except MbsimError as exc:
            result["error"] = exc.format()

    thread = threading.Thread(target=load, daemon=True)
    thread.start()
    thread.join(10)
    if thread.is_alive():  # unblock the reader before failing
        with open(fifo, "w"):
            pass
        pytest.fail("load_model blocked on a FIFO")
    assert "is a named pipe (FIFO), not a mechanism file" in result["error"]


@pytest.mark.parametrize("path, kind", [("/dev/null", "character device")])
def test_devices_are_refused(path, kind):
    with pytest.raises(MbsimError, match=kind):
        load_model(path)


def test_a_directory_is_refused(tmp_path):
    with pytest.raises(MbsimError, match="is a directory"):
        load_model(tmp_path)


# -- 7. the node bound follows the file's size -------------------------------------------
def test_a_2000_link_chain_validates(tmp_path):
    path = tmp_path / "chain.yaml"
    path.write_text(chain(2000))
    model = load_model(path)
    assert len(model.joints) == 2000 and model.joints[-1].name == "j1999"


def test_an_alias_bomb_is_still_refused_and_says_the_limit():
    text = BASE + "x0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1]\n" + "".join(
        f"x{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]\n" for i in range(1, 9))
    p = one(text)
    assert "expand into too much data" in p.message
    assert re.search(r"4 x the values written in the file \+ 10,000", p.message)
    assert yamlsource.node_limit(100) == 10_400


# -- 2. numbers that do not fit ---------------------------------------------------------------
@pytest.mark.parametrize("text, path", [
    (BASE.replace("mass: 1", "mass: 1" + "0" * 400), "bodies.a.mass"),
    (BASE + "simulation: {tolerance: -1" + "0" * 320 + "}\n", "simulation.tolerance"),
    (BASE + "simulation: {t_end: 1" + "0" * 309 + "}\n", "simulation.t_end"),
], ids=["mass", "tolerance", "t_end"])
def test_an_integer_beyond_float64_is_a_clean_row(text, path):
    p = one(text)
    assert p.path == path and "too large" in p.message and "float64" in p.message
    assert p.line is not None and p.column is not None


@pytest.mark.parametrize("key, value, limit", [
    ("output: {every: %d}", 2 ** 63, "1000000000000"),
    ("simulation: {max_iterations: %d}", 2 ** 63, "1000"),
    ("output: {every: %d}", 10 ** 12 + 1, "1000000000000"),
    ("simulation: {max_iterations: %d}", 1001, "1000"),
])
def test_counts_have_maxima_that_say_why(key, value, limit):
    p = one(BASE + key % value + "\n")
    assert f"must be <= {limit}" in p.message and "give a whole number from 1 to" in p.hint


def test_counts_at_their_maxima_are_accepted():
    model = load_model("m.yaml", text=BASE + "simulation: {max_iterations: 1000}\n"
                       "output: {every: 1000000000000}\n")
    assert model.simulation.max_iterations == 1000 and model.output.every == 10 ** 12


# -- 5. names that collide with the results layout --------------------------------------
TIME_JOINT = """mbsim: 1
name: p
bodies:
  a: {mass: 1}
joints:
  time: {parent: ground, child: a, length: 1}
"""


def test_a_joint_named_time_recorded_by_default_is_refused_at_the_joint():
    p = one(TIME_JOINT + "sections:\n  s: {joint: time}\n")
    assert p.path == "joints.time" and (p.line, p.column) == (6, 3)
    assert "/sections/s/time" in p.message and "record" in p.hint


def test_a_joint_named_time_in_a_record_list_is_refused_at_the_entry():
    p = one(TIME_JOINT + "sections:\n  s: {joint: time, record: [time]}\n")
    assert p.path == "sections.s.record[0]" and "/sections/s/time" in p.message


def test_a_joint_named_time_that_no_section_records_is_fine(tmp_path):
    model = load_model("m.yaml", text=TIME_JOINT)
    assert model.joints[0].name == "time"


def test_the_layout_accepts_every_valid_name_a_section_records(tmp_path):
    """Bodies, joints and sections named like the layout's own groups and datasets run."""
    text = """mbsim: 1
name: p
gravity: [0, -9.807]
bodies:
  angle: {mass: 1}
  _: {mass: 1}
joints:
  rate: {parent: ground, child: angle, length: 1}
  a.b-c: {parent: angle, child: _, length: 1}
initial:
  rate: {angle: 1}
simulation: {t_end: 0.05, dt: 0.01}
sections:
  time: {joint: rate, direction: both}
  energy: {joint: a.b-c}
"""
    path = tmp_path / "m.yaml"
    path.write_text(text)
    out = tmp_path / "r.h5"
    run = CliRunner().invoke(cli, ["run", str(path), "-o", str(out), "-q"])
    assert run.exit_code == 0, run.output
    info = CliRunner().invoke(cli, ["info", str(out)])
    assert info.exit_code == 0 and "complete" in info.output, info.output


@pytest.mark.parametrize("where", ["bodies", "joints", "sections"])
def test_names_longer_than_100_characters_are_refused(where):
    long = "n" * 101
    text = {
        "bodies": BASE.replace("  a: {mass: 1}", f"  a: {{mass: 1}}\n  {long}: {{mass: 1}}"),
        "joints": BASE.replace("  j: {", f"  {long}: {{"),
        "sections": BASE + f"sections:\n  {long}: {{joint: j}}\n",
    }[where]
    rows = problems(text)
    p = next(r for r in rows if "101 characters" in r.message)
    assert p.path == f"{where}.{long}" and "at most 100 characters" in p.hint


def test_a_mechanism_name_longer_than_100_characters_is_refused():
    p = one(BASE.replace("name: p", "name: " + "n" * 101))
    assert p.path == "name" and "more than 100" in p.message


# -- 3, 4. the time axis: step counts and resolution --------------------------------------
@pytest.mark.parametrize("sim, key, words", [
    ("{dt: 5.0e-324}", "simulation.dt", "more than the limit of 1e12 steps"),
    ("{t_end: 1.0e308}", "simulation.dt", "more than the limit of 1e12 steps"),
    ("{t_end: 1.0e11, dt: 0.01}", "simulation.dt", "1e13 steps"),
    ("{t_start: 1.0e17, t_end: 1.00000000001e17, dt: 1}", "simulation.t_start",
     "16 s apart"),
    ("{t_start: -1.0e12, t_end: -9.99999999e11, dt: 1.0e-6}", "simulation.t_start",
     "cannot resolve the steps"),
])
def test_time_axes_that_cannot_run_are_refused(sim, key, words):
    p = one(BASE + f"simulation: {sim}\n")
    assert p.path == key and words in p.message, p.format()
    if key == "simulation.t_start":
        assert "shift time to start at 0" in p.hint


def test_the_largest_runs_from_zero_pass_the_resolution_check():
    from mbsim.solver.base import MAX_STEPS, time_axis_problems

    assert time_axis_problems(0.0, MAX_STEPS * 0.01, 0.01) == []
    assert time_axis_problems(0.0, MAX_STEPS * 1e-9, 1e-9) == []
    assert time_axis_problems(0.0, 1.01 * MAX_STEPS * 0.01, 0.01)[0].code == "steps"
    assert time_axis_problems(1e6, 1e6 + 1, 1e-6) == []  # ulp(1e6) = 1.2e-10 s


@pytest.mark.parametrize("args", [(0.0, 10.0, 5e-324), (0.0, 1e308, 0.01), (0, 1, math.nan),
                                  (1e17, 1e17 + 1e6, 1.0), (0.0, math.inf, 1.0)])
def test_step_count_refuses_what_it_cannot_count(args):
    from mbsim.solver.base import step_count

    with pytest.raises(MbsimError):
        step_count(*args)


def test_step_count_keeps_its_one_step_cases():
    from mbsim.solver.base import step_count

    assert step_count(0.0, 1.0, 2.0) == (1, 1.0)
    assert step_count(0.0, 1.0, 0.1) == (10, 0.1)


@pytest.fixture
def model_file(tmp_path):
    path = tmp_path / "m.yaml"
    path.write_text(BASE + "simulation: {t_end: 0.05, dt: 0.01}\n")
    return path


def _cli(*args):
    result = CliRunner().invoke(cli, [str(a) for a in args])
    assert result.exit_code in (1, 2), result.output
    assert not isinstance(result.exception, (OverflowError, ValueError, TypeError)), \
        result.exception
    assert "Traceback" not in result.output
    return result.output


@pytest.mark.parametrize("extra", [("--t-end", "1e308"), ("--dt", "1e-300"),
                                   ("--t-end", "1e17", "--dt", "1e-3")])
def test_run_refuses_too_many_steps_before_any_work(model_file, tmp_path, extra):
    out = tmp_path / "r.h5"
    text = _cli("run", model_file, "-o", out, *extra)
    assert "more than the limit of 1e12 steps" in text
    assert not out.exists()


def test_resume_refuses_too_many_steps(model_file, tmp_path):
    out = tmp_path / "r.h5"
    assert CliRunner().invoke(cli, ["run", str(model_file), "-o", str(out), "-q"]).exit_code == 0
    before = out.read_bytes()
    text = _cli("run", "--resume", out, "--t-end", "1e308")
    assert "more than the limit of 1e12 steps" in text and "--t-end" in text
    assert out.read_bytes() == before


@pytest.mark.parametrize("extra", [("--t-end", "1e300"), ("--dt", "1e-300"),
                                   ("--dt", "0.01,1e-300")])
def test_study_refuses_too_many_steps(model_file, extra):
    text = _cli("study", model_file, *extra)
    assert "more than the limit of 1e12 steps" in text


# -- 8. the reference method: bounded work, valid tolerances -----------------------------------
def stiff_model(t_end: float = 10.0):
    """The seed double pendulum with a 2e12 kg lower bob: mass ratio 1e12, stiff."""
    from _models import tree_model

    return tree_model([2.0, 2e12], [5.0, 2.0], [-1, 0], [math.radians(30)] * 2,
                      t_end=t_end, dt=0.01)


def test_the_reference_fails_fast_on_a_stiff_mechanism():
    import time

    from mbsim.solver.driver import simulate
    from mbsim.solver.reference import ReferenceMarcher

    model = stiff_model()
    marcher = ReferenceMarcher(model)
    start = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # numpy's invalid-value warnings in scipy's DOP853
        summary = simulate(model, None, marcher=marcher)
    assert time.perf_counter() - start < 20
    st = summary.status
    assert st.state == "failed" and st.code == "stiff", st.message
    assert "mass ratio 1e12" in st.message and "more than the limit of 1e6" in st.message
    assert "--method hwp" in st.remedy and "Radau" in st.remedy


def test_the_reference_work_bound_leaves_ordinary_runs_alone():
    from _models import seed_double_pendulum
    from mbsim.solver.driver import simulate
    from mbsim.solver.reference import MAX_WORK, ReferenceMarcher

    model = seed_double_pendulum(t_end=20.0)
    marcher = ReferenceMarcher(model, rtol=1e-13)
    assert marcher.max_work == max(MAX_WORK, 1000 * 2000)
    assert simulate(model, None, marcher=marcher).status.state == "finished"


@pytest.mark.parametrize("rtol", [math.inf, math.nan, 0.0, -1.0, 1.0, 2.0])
def test_the_reference_refuses_a_bad_rtol(rtol):
    from _models import seed_double_pendulum
    from mbsim.solver.reference import ReferenceMarcher

    with pytest.raises(MbsimError, match="rtol"):
        ReferenceMarcher(seed_double_pendulum(t_end=1.0), rtol=rtol)


@pytest.mark.parametrize("atol", [math.inf, math.nan, 0.0])
def test_the_reference_refuses_a_bad_atol(atol):
    from _models import seed_double_pendulum
    from mbsim.solver.reference import ReferenceMarcher

    with pytest.raises(MbsimError, match="atol"):
        ReferenceMarcher(seed_double_pendulum(t_end=1.0), atol=atol)


# -- 9. a study whose reference fails --------------------------------------------------------
def test_a_study_whose_reference_fails_says_which_run_and_why():
    from mbsim.solver import study as S

    model = stiff_model(t_end=0.2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(S.ReferenceFailed) as info:
            S.run_study(model, S.settings_grid(model, [0.02, 0.01]))
    text = info.value.format()
    assert "the reference run (reference ODE DOP853 rtol=1e-13 sampled every 0.01 s) failed" \
        in text and "too much work" in text and "--reference richardson" in text


def test_mbsim_study_whose_reference_fails_is_a_clean_error(tmp_path):
    path = tmp_path / "stiff.yaml"
    path.write_text(BASE.replace("  a: {mass: 1}", "  a: {mass: 2}\n  b: {mass: 2.0e12}")
                    .replace("length: 1}", "length: 5}\n  k: {parent: a, child: b, length: 2}")
                    + "initial:\n  j: {angle: 30 deg}\n  k: {angle: 30 deg}\n")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = CliRunner().invoke(cli, ["study", str(path), "--t-end", "0.2",
                                          "--dt", "0.02,0.01", "-q"])
    assert result.exit_code == 1 and isinstance(result.exception, SystemExit), result.exception
    assert "the reference run" in result.output and "failed" in result.output
    assert "needs an open tree" not in result.output


def test_a_study_of_a_mechanism_at_rest_says_why_there_is_no_order():
    """Every error is zero: no division by it, and the report says why there is no order."""
    from _models import seed_double_pendulum
    from mbsim.solver import study as S

    model = seed_double_pendulum(angles=(0.0, 0.0), t_end=0.2)
    result = S.run_study(model, S.settings_grid(model, [0.02, 0.01]))
    assert all(r.rms_error == 0 for r in result.runs)
    assert result.order is None and "every HWP error is zero" in result.order_note


def test_a_study_with_one_dt_and_richardson_has_no_order_and_no_error():
    from _models import seed_double_pendulum
    from mbsim.solver import study as S

    model = seed_double_pendulum(t_end=0.2)
    result = S.run_study(model, S.settings_grid(model, [0.01]), reference="richardson")
    assert result.reference.kind == "finest-hwp" and result.order is None
    assert "two dts" in result.order_note


def test_run_study_checks_the_time_axis_of_every_setting():
    from _models import seed_double_pendulum
    from mbsim.solver import study as S

    model = seed_double_pendulum(t_end=1.0)
    with pytest.raises(MbsimError, match="1e12 steps"):
        S.run_study(model, S.settings_grid(model, [0.01, 1e-300]))


def test_run_every_beyond_the_step_limit_is_a_usage_error(model_file, tmp_path):
    out = tmp_path / "r.h5"
    text = _cli("run", model_file, "-o", out, "--every", str(2 ** 63))
    assert "1<=x<=1000000000000" in text and not out.exists()


MODEL_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "models")


def _joint_ends():
    """(model, joint, end) for every joint end of every model file: the end to misname."""
    import yaml

    out = []
    for name in sorted(n for n in os.listdir(MODEL_DIR) if n.endswith(".yaml")):
        data = yaml.safe_load(open(os.path.join(MODEL_DIR, name), encoding="utf-8"))
        for joint, spec in (data.get("joints") or {}).items():
            for end in ("parent", "child"):
                if spec.get(end) not in (None, "ground"):
                    out.append((name, joint, end))
    return out


@pytest.mark.parametrize("name,joint,end", _joint_ends())
def test_a_joint_end_naming_no_body_is_one_clear_error(tmp_path, name, joint, end):
    """A joint's parent or child misspelt, in every model: the joint's check reports it; the
    force elements on that joint (an axial spring on a slider, a torsional spring on a
    hinge) must not look the name up themselves (a fuzzed file found a KeyError there)."""
    import yaml

    data = yaml.safe_load(open(os.path.join(MODEL_DIR, name), encoding="utf-8"))
    data["joints"][joint][end] = "no_such_body"
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    result = CliRunner().invoke(cli, ["validate", str(path)])
    assert result.exit_code == 1, result.output
    assert result.exception is None or isinstance(result.exception, SystemExit), \
        repr(result.exception)
    assert f"joints.{joint}.{end}: unknown {end} 'no_such_body'" in result.output
    assert "Traceback" not in result.output
