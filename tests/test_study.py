"""`mbsim study` and mbsim.solver.study: convergence order, references, CSV, figure, arguments."""
from __future__ import annotations

import csv
import math
import os
import re

import pytest
from click.testing import CliRunner

from _models import seed_double_pendulum
from mbsim.cli.main import cli
from mbsim.errors import MbsimError
from mbsim.solver import reference as R  # the reference scheme asks it whether a model is a tree
from mbsim.solver import study as S

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DP = os.path.join(ROOT, "models", "double_pendulum.yaml")
PERIOD = 4.86  # s, the seed paper's Fig. 6 window
DTS = (0.04, 0.02, 0.01, 0.005)


def invoke(*args):
    result = CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)
    return result, result.output


def not_a_tree(model):
    raise MbsimError("forced: not an open tree")


@pytest.fixture(scope="module")
def seed_study():
    model = seed_double_pendulum(t_end=PERIOD)
    return S.run_study(model, S.settings_grid(model, DTS, [1e-10]))


def test_observed_order_is_two_on_the_seed_case(seed_study):
    o = seed_study.order
    assert seed_study.reference.kind == "ode"
    assert 1.8 <= o.slope <= 2.2, o
    assert len(o.pairwise) == 3 and all(1.8 <= p <= 2.2 for _, _, p in o.pairwise), o
    rms = [r.rms_error for r in seed_study.runs]
    assert all(a > b for a, b in zip(rms, rms[1:]))
    for r in seed_study.runs:
        assert r.ok and r.compared == round(PERIOD / r.setting.dt) + 1
        assert r.max_error >= r.rms_error > 0
        assert r.energy_change < 1e-12 and r.max_violation < 1e-12
        assert 1.5 <= r.iterations_per_step <= 4 and r.steps == round(PERIOD / r.setting.dt)


def test_observed_order_of_exact_powers():
    slope, pairs = S.observed_order([0.1, 0.05, 0.025], [3e-2, 7.5e-3, 1.875e-3])
    assert slope == pytest.approx(2.0) and [p for *_, p in pairs] == pytest.approx([2, 2])
    with pytest.raises(ValueError):
        S.observed_order([0.1], [1.0])


def test_richardson_estimate_is_close_to_the_ode_error(seed_study, monkeypatch):
    monkeypatch.setattr(R, "tree_arrays", not_a_tree)
    model = seed_double_pendulum(t_end=PERIOD)
    rich = S.run_study(model, S.settings_grid(model, DTS, [1e-10]))
    assert rich.reference.kind == "richardson"
    assert "not an open tree" in rich.reference.description
    for a, b in zip(rich.runs, seed_study.runs):
        assert a.rms_error == pytest.approx(b.rms_error, rel=0.02), a.setting
    assert 1.8 <= rich.order.slope <= 2.2


def test_without_ratio_two_the_finest_run_is_the_reference(monkeypatch):
    monkeypatch.setattr(R, "tree_arrays", not_a_tree)
    model = seed_double_pendulum(t_end=1.2)
    res = S.run_study(model, S.settings_grid(model, [0.03, 0.01], [1e-10]))
    assert res.reference.kind == "finest-hwp" and "not in ratio 2" in res.reference.description
    assert math.isnan(res.runs[1].rms_error) and res.runs[0].rms_error > 0
    with pytest.raises(MbsimError):  # the ODE cannot be forced on a model that is no tree
        S.run_study(model, S.settings_grid(model, [0.01]), reference="ode")


def test_steps_that_share_no_grid_get_a_reference_each():
    model = seed_double_pendulum(t_end=1.2)
    labels = []
    res = S.run_study(model, S.settings_grid(model, [0.03, 0.02]),
                      on_run=lambda i, n, label: labels.append((i, n, label)))
    assert res.reference.grids == [0.02, 0.03]
    assert [n for _, n, _ in labels] == [4] * 4 and "reference ODE" in labels[-1][2]
    for r in res.runs:
        assert r.compared == round(1.2 / r.setting.dt) + 1 and r.rms_error > 0


def test_csv_has_a_row_per_setting(tmp_path):
    out = tmp_path / "study.csv"
    result, text = invoke("study", DP, "--t-end", PERIOD, "--dt", "0.04,0.02,0.01",
                          "--tolerance", "1e-6,1e-10", "--method", "hwp,reference",
                          "--rtol", "1e-6,1e-9", "--repeats", 1, "-o", out, "-q")
    assert result.exit_code == 0, text
    with open(out) as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == [
        "method", "options", "order", "dt_s", "tolerance", "rtol", "status", "wall_s", "steps",
        "iterations_per_step", "rms_error_m", "max_error_m", "rms_error_upper_m",
        "rms_error_lower_m", "energy_change", "max_violation_m", "substepped_steps",
        "roundoff_steps", "reference"]
    assert [(r["method"], r["dt_s"], r["tolerance"], r["rtol"]) for r in rows] == [
        ("hwp", dt, tol, "") for dt in ("0.04", "0.02", "0.01") for tol in ("1e-06", "1e-10")
    ] + [("reference", "", "", "1e-06"), ("reference", "", "", "1e-09")]
    assert all(r["status"] == "complete" and r["reference"].startswith("ode:") for r in rows)
    # no --orders: no options, the declared orders (HWP 2, the ODE's DOP853 8)
    assert [(r["options"], r["order"]) for r in rows] == [("", "2")] * 6 + [("", "8")] * 2
    tight = [float(r["rms_error_m"]) for r in rows if r["tolerance"] == "1e-10"]
    assert tight[0] > tight[1] > tight[2] > 0
    assert float(rows[-1]["rms_error_m"]) < float(rows[-2]["rms_error_m"])
    order = re.search(r"observed order \(HWP, tol 1e-10\): ([0-9.]+)", text)
    assert order and 1.8 <= float(order.group(1)) <= 2.2, text
    assert "reference: minimum-coordinate ODE" in text


def test_table_progress_and_plot(tmp_path):
    from matplotlib.image import imread

    from mbsim.post.figures import pixel_size

    png = tmp_path / "study.png"
    result = CliRunner().invoke(
        cli, ["study", DP, "--t-end", "2", "--dt", "0.02,0.01", "--method", "hwp,reference",
              "--rtol", "1e-6", "--repeats", "1", "--plot", str(png)],
        catch_exceptions=False)
    assert result.exit_code == 0, result.output + result.stderr
    assert "[1/4] hwp dt=0.02 tol=1e-10 …" in result.stderr
    assert "[4/4] reference ODE DOP853 rtol=1e-13" in result.stderr
    lines = result.stdout.splitlines()
    assert lines[1].split()[:4] == ["method", "order", "dt", "(s)"]
    assert lines[2].split()[:3] == ["hwp", "2", "0.02"]
    assert sum(line.startswith(("hwp ", "reference ")) for line in lines) == 3
    w, h = pixel_size("paper")
    assert imread(str(png)).shape[:2] == (h, w)


def test_forced_richardson_from_the_command_line():
    result, text = invoke("study", DP, "--t-end", "2", "--dt", "0.02,0.01", "--repeats", 1,
                          "--reference", "richardson", "-q")
    assert result.exit_code == 0, text
    assert "reference: Richardson estimate from the HWP runs at dt 0.01 and 0.02 s" in text


@pytest.mark.parametrize("args, message", [
    (["--dt", "0.01,abc"], "'abc' is not a number"),
    (["--dt", "-1"], "-1 must be a positive number"),
    (["--dt", "0.01,0.01"], "lists a value twice"),
    (["--tolerance", "0"], "must be a positive number"),
    (["--t-end", "1", "--dt", "2"], "longer than the run"),
    (["--rtol", "1e-6"], "add --method reference"),
    (["--method", "rk4"], "use hwp, reference, hwp-adaptive or hwp,reference,hwp-adaptive"),
    (["--plot", "x.gif"], "must end in .png"),
])
def test_bad_arguments_are_usage_errors(args, message):
    result, text = invoke("study", DP, *args)
    assert result.exit_code == 2 and message in text and "Traceback" not in text, text


def test_the_ode_on_a_model_that_is_no_tree_is_a_clear_error(monkeypatch):
    monkeypatch.setattr(R, "tree_arrays", not_a_tree)
    result, text = invoke("study", DP, "--t-end", "1", "--method", "reference", "-q")
    assert result.exit_code == 1 and "needs an open tree" in text, text
