"""`mbsim study` over order × dt × tolerance: each HWP order observed against the reference.

The dts of each order were picked by trying: the coarsest pair already in the asymptotic range
(its pairwise order within 0.1 of the declared one), the finest error a hundred times or more
above the floor set by the reference's own error and round-off (1e-14 to 3e-14 m on these
spans: where order 6 stops falling as dt is halved further).
"""
from __future__ import annotations

import csv
import os
import re

import pytest
from click.testing import CliRunner

from mbsim.cli.main import cli
from mbsim.model.loader import load_model
from mbsim.schemes.base import SchemeOptionError
from mbsim.solver import study as S

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MODELS = os.path.join(ROOT, "models")
DP = os.path.join(MODELS, "double_pendulum.yaml")
TOL = 1e-12  # Newton: below every error measured here
FLOOR = 1e-12  # m: the finest error of each order stays above this (the floor is ~1e-14)

# model -> (t_end s, {order: dts}); measured slopes in the comments
CASES = {
    # 1.998, 3.998, 5.980
    "double_pendulum": (5.0, {"2": (0.04, 0.02, 0.01), "4": (0.04, 0.02, 0.01),
                              "6": (0.1, 0.05, 0.025)}),
    # 2.005, 4.010, 5.991
    "triple_pendulum": (2.0, {"2": (0.01, 0.005, 0.0025), "4": (0.02, 0.01, 0.005),
                              "6": (0.04, 0.02, 0.01)}),
    # a closed loop (the reference is its index-1 DAE): 1.999, 3.998, 5.970
    "four_bar": (1.0, {"2": (0.004, 0.002, 0.001), "4": (0.004, 0.002, 0.001),
                       "6": (0.01, 0.005, 0.0025)}),
}


def invoke(*args):
    result = CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)
    return result, result.output


def _model(name: str, t_end: float):
    return load_model(os.path.join(MODELS, f"{name}.yaml")).with_simulation(t_end=t_end)


@pytest.mark.parametrize("name", CASES)
def test_each_order_is_observed_against_the_reference(name):
    t_end, dts = CASES[name]
    model = _model(name, t_end)
    settings = [s for order, d in dts.items()
                for s in S.settings_grid(model, d, [TOL], options={"order": [order]})]
    study = S.run_study(model, settings)
    assert study.reference.kind == "ode"
    assert all(r.ok for r in study.runs)  # (compositions stop some sub-steps at round-off)
    got = {dict(o.options)["order"]: o for o in study.orders}
    assert list(got) == ["2", "4", "6"] and not study.order_notes
    for order, o in got.items():
        p = int(order)
        assert o.declared == p and o.tolerance == TOL and o.method == "hwp"
        assert abs(o.slope - p) <= 0.1, (name, order, o)
        assert all(abs(q - p) <= 0.15 for *_, q in o.pairwise), (name, order, o)
        errors = [r.rms_error for r in study.runs if r.setting.group == ("hwp", o.options)]
        assert len(errors) == 3 and min(errors) > FLOOR, (name, order, errors)
    assert study.order is study.orders[0]


def test_the_command_line_sweeps_order_dt_and_tolerance(tmp_path):
    out, png = tmp_path / "orders.csv", tmp_path / "orders.png"
    result, text = invoke("study", DP, "--t-end", 5, "--dt", "0.04,0.02,0.01", "--tolerance",
                          "1e-6,1e-12", "--orders", "2,4", "--repeats", 1, "-o", out, "--plot",
                          png, "-q")
    assert result.exit_code == 0, text
    assert png.stat().st_size > 0
    lines = text.splitlines()
    assert lines[0] == "double-pendulum: 0 … 5 s, 12 runs"
    assert lines[-2:] == [f"wrote {out}", f"wrote {png}"]
    assert lines[1].split()[:3] == ["method", "order", "dt"]
    rows = [line.split() for line in lines[2:14]]
    assert [r[:5] for r in rows] == [["hwp", f"order={p}", p, dt, tol] for p in "24"
                                     for dt in ("0.04", "0.02", "0.01")
                                     for tol in ("1e-06", "1e-12")]
    slopes = {}
    for p in "24":  # at the tightest tolerance of each order
        m = re.search(rf"^observed order \(HWP order={p}, tol 1e-12\): ([0-9.]+) \(least-squares"
                      rf".*; pairwise 0\.04→0\.02: [0-9.]+, 0\.02→0\.01: [0-9.]+$", text,
                      flags=re.M)
        assert m, text
        slopes[p] = float(m.group(1))
    assert abs(slopes["2"] - 2) <= 0.1 and abs(slopes["4"] - 4) <= 0.1, slopes
    with open(out) as f:
        table = list(csv.DictReader(f))
    assert list(table[0])[:6] == ["method", "options", "order", "dt_s", "tolerance", "rtol"]
    assert [(r["options"], r["order"], r["dt_s"], r["tolerance"]) for r in table] == [
        (f"order={p}", p, dt, tol) for p in "24" for dt in ("0.04", "0.02", "0.01")
        for tol in ("1e-06", "1e-12")]


def test_a_richardson_reference_extrapolates_the_highest_order_with_that_order():
    model = _model("double_pendulum", 5.0)
    settings = (S.settings_grid(model, [0.04, 0.02], [TOL], options={"order": ["4"]})
                + S.settings_grid(model, [0.02, 0.01], [TOL], options={"order": ["6"]}))
    ode = S.run_study(model, settings)
    rich = S.run_study(model, settings, reference="richardson")
    assert rich.reference.kind == "richardson"
    assert rich.reference.description.startswith(
        "Richardson estimate from the HWP order=6 runs at dt 0.01 and 0.02 s (tol 1e-12, "
        "order 6)")
    # the order 4 runs' samples are all on the estimate's (dt 0.02) grid: the same errors
    for a, b in zip(rich.runs[:2], ode.runs[:2]):
        assert a.setting == b.setting and a.compared == b.compared
        assert a.rms_error == pytest.approx(b.rms_error, rel=1e-3), a.setting
    assert abs(rich.orders[0].slope - 4) <= 0.1


def test_a_setting_carries_its_options():
    a = S.Setting("hwp", 0.01, 1e-10, {"order": "4"})
    assert a == S.Setting("hwp", 0.01, 1e-10, (("order", "4"),)) and hash(a) == hash(
        S.Setting("hwp", 0.01, 1e-10, {"order": "4", "composition": None}))
    assert a.label() == "hwp order=4 dt=0.01 tol=1e-10" and a.declared_order() == 4
    assert a.group == ("hwp", (("order", "4"),))
    plain = S.Setting("hwp", 0.01, 1e-10)
    assert plain.label() == "hwp dt=0.01 tol=1e-10" and plain.declared_order() == 2
    assert plain.group != S.Setting("hwp", 0.01, 1e-10, {"order": "2"}).group
    other = S.Setting("hwp", 0.01, 1e-10, {"composition": "triple-jump"})  # any option
    assert other.label() == "hwp composition=triple-jump dt=0.01 tol=1e-10"
    assert other.declared_order() == 4 and other.group != a.group


def test_option_axes_apply_to_the_schemes_that_take_them():
    model = _model("double_pendulum", 1.0)
    grid = S.settings_grid(model, [0.02, 0.01], [1e-8, 1e-10], rtols=[1e-8],
                           methods=["hwp", "reference"], options={"order": ["4", "6"]})
    assert [(s.method, dict(s.options).get("order"), s.dt, s.tolerance) for s in grid] == [
        ("hwp", p, dt, tol) for p in ("4", "6") for dt in (0.02, 0.01) for tol in (1e-8, 1e-10)
    ] + [("reference", None, 0.01, 1e-8)]
    with pytest.raises(SchemeOptionError, match="order: '3' is not one of 2, 4, 6"):
        S.settings_grid(model, [0.01], options={"order": ["3"]})
    with pytest.raises(ValueError, match="'order' lists no value"):
        S.settings_grid(model, [0.01], options={"order": []})
    with pytest.raises(ValueError, match="'order' lists a value twice"):
        S.settings_grid(model, [0.01], options={"order": ["4", "4"]})
    with pytest.raises(ValueError, match="no scheme of reference takes option 'order'"):
        S.settings_grid(model, [0.01], rtols=[1e-8], methods=["reference"],
                        options={"order": ["4"]})
    with pytest.raises(ValueError, match="option 'rtol' is the setting's tolerance"):
        S.run_study(model, [S.Setting("reference", 0.01, 1e-8, {"rtol": 1e-6})])
    with pytest.raises(SchemeOptionError, match="order: '5' is not one of"):
        S.run_study(model, [S.Setting("hwp", 0.01, 1e-8, {"order": "5"})])


@pytest.mark.parametrize("args, message", [
    (["--orders", "3"], "order: '3' is not one of 2, 4, 6"),
    (["--orders", "4,8"], "order: '8' is not one of 2, 4, 6"),
    (["--orders", ""], "give comma-separated values, e.g. 4,6"),
    (["--orders", ","], "give comma-separated values, e.g. 4,6"),
    (["--orders", "4,"], "give comma-separated values, e.g. 4,6"),
    (["--orders", "4,4"], "lists a value twice"),
    (["--method", "reference", "--orders", "4"], "add --method hwp,reference"),
])
def test_bad_orders_are_usage_errors(args, message):
    result, text = invoke("study", DP, *args)
    assert result.exit_code == 2 and message in text and "--orders" in text, text
    assert "Traceback" not in text
