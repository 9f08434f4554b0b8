"""The time-scheme registry: every scheme declares everything, the CLI and the study ask it,
and a new scheme is one module plus one registry line (a toy scheme registered here, in the
test, runs through ``mbsim run`` and ``mbsim study`` with no other file edited)."""
from __future__ import annotations

import importlib
import math
import os
import re

import h5py
import numpy as np
import pytest
import scipy.integrate
from click.testing import CliRunner

from _models import seed_double_pendulum
from mbsim.cli.main import cli
from mbsim.errors import MbsimError
from mbsim.schemes import registry
from mbsim.schemes.base import KINDS, Option, Scheme, SchemeOptionError
from mbsim.solver import reference as R
from mbsim.solver import study as S
from mbsim.solver.base import Marcher
from mbsim.solver.driver import make_marcher, simulate

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DP = os.path.join(ROOT, "models", "double_pendulum.yaml")


def invoke(*args):
    result = CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)
    return result, result.output


# -- a toy scheme: classical RK4 at the fixed step dt on the reference ODE --------------------
class _Hermite(scipy.integrate.DenseOutput):
    """Cubic Hermite between the two ends of a step (values and derivatives)."""

    def __init__(self, t0, t1, y0, y1, f0, f1):
        super().__init__(t0, t1)
        self.y0, self.y1, self.f0, self.f1 = y0, y1, f0, f1

    def _call_impl(self, t):
        h = self.t - self.t_old
        s = (np.atleast_1d(t) - self.t_old) / h
        y = (self.y0[:, None] * (2 * s**3 - 3 * s**2 + 1)
             + h * self.f0[:, None] * (s**3 - 2 * s**2 + s)
             + self.y1[:, None] * (-2 * s**3 + 3 * s**2) + h * self.f1[:, None] * (s**3 - s**2))
        return y if np.ndim(t) else y[:, 0]


class RK4(scipy.integrate.OdeSolver):
    """scipy's OdeSolver contract, stepping classical Runge–Kutta at a fixed step ``h``."""

    def __init__(self, fun, t0, y0, t_bound, h):
        super().__init__(fun, t0, y0, t_bound, vectorized=False)
        self.t0, self.h, self.k = t0, h, 0
        self.f = self.fun(self.t, self.y)

    def _step_impl(self):
        t, y = self.t, self.y
        t_new = self.t0 + (self.k + 1) * self.h
        if t_new > self.t_bound or self.t_bound - t_new <= 1e-9 * self.h:
            t_new = self.t_bound
        h = t_new - t
        k1 = self.f
        k2 = self.fun(t + h / 2, y + h / 2 * k1)
        k3 = self.fun(t + h / 2, y + h / 2 * k2)
        k4 = self.fun(t + h, y + h * k3)
        self.y_old, self.f_old = y, k1
        self.y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        self.t, self.k = t_new, self.k + 1
        self.f = self.fun(self.t, self.y)
        return True, None

    def _dense_output_impl(self):
        return _Hermite(self.t_old, self.t, self.y_old, self.y, self.f_old, self.f)


class ToyMarcher(R.ReferenceMarcher):
    """The reference marcher with its integrator replaced by :class:`RK4` at ``dt``."""

    def __init__(self, model):
        super().__init__(model)
        args = self.tree.rhs_args()
        self._scipy = RK4(lambda t, y: R.tree_rhs(y, *args), self.t_start, self.y0,
                          self.t_end, self.dt)
        self.integrator = "RK4"


class Toy(Scheme):
    name = "toy"
    description = "classical Runge–Kutta at the fixed step dt on the reference ODE (a test)."
    label = "RK4"
    options = ()
    predictor = "none: explicit"
    dense_output = "cubic Hermite over each step"
    fixed_step = True
    tolerance = ""
    exact_constraints = True
    checkpoint = "none"
    resume_hint = "run it again"

    def order(self, options=None):
        return 4

    def check_model(self, model):
        R.tree_arrays(model)

    def _marcher(self, model):
        return ToyMarcher(model)


@pytest.fixture
def toy():
    scheme = registry.register(Toy())
    try:
        yield scheme
    finally:
        registry.unregister(scheme.name)


# -- the contract -----------------------------------------------------------------------------
def _resolve(where: str):
    module, _, name = where.partition(":")
    obj = importlib.import_module(module)
    for part in name.split("."):
        obj = getattr(obj, part)
    return obj


@pytest.mark.parametrize("name", registry.names())
def test_every_scheme_declares_everything(name):
    sc = registry.get(name)
    assert sc.name == name == name.lower() and isinstance(sc, Scheme)
    for text in (sc.description, sc.label, sc.predictor, sc.dense_output, sc.checkpoint):
        assert isinstance(text, str) and text.strip() and "\n" not in text, (name, text)
    assert sc.description.endswith(".")
    for flag in (sc.fixed_step, sc.iterative, sc.exact_constraints, sc.resumable):
        assert isinstance(flag, bool)
    assert sc.resumable or sc.resume_hint
    p = sc.order()
    assert p is None or (isinstance(p, (int, float)) and p >= 1)
    assert sc.tolerance == "tolerance" or sc.tolerance in sc.option_names() + ("",)
    for o in sc.options:
        assert isinstance(o, Option) and o.kind in KINDS and o.help.strip()
        assert o.default is not None or o.default_text
        assert o.kind != "choice" or o.default is None or o.default in o.choices
    assert set(sc.check_options()) == set(sc.option_names())
    for what in ("dense_output", "marcher"):
        assert what in sc.implementation, (name, what)
    for where in sc.implementation.values():
        assert _resolve(where) is not None
    model = seed_double_pendulum(t_end=0.05)
    marcher = sc.marcher(model)
    assert isinstance(marcher, Marcher) and marcher.method == name
    assert isinstance(marcher, _resolve(sc.implementation["marcher"]))
    marcher.prepare()
    assert (marcher.checkpoint() is not None) == sc.resumable
    summary = simulate(model, marcher=marcher)
    assert summary.scheme is sc and summary.status.state == "finished"
    assert all(isinstance(line, str) for line in sc.summary_lines(summary.counters, model))


def test_the_base_class_docstring_is_the_numbered_rules():
    doc = Scheme.__doc__
    numbers = [int(n) for n in re.findall(r"^\s+(\d+)\. ", doc, flags=re.M)]
    assert numbers == list(range(1, len(numbers) + 1)) and len(numbers) >= 8


def test_the_registry_is_one_line_per_module():
    assert registry.names() == tuple(importlib.import_module(m).SCHEME.name
                                     for m in registry.MODULES)
    assert registry.DEFAULT == registry.names()[0] == "hwp"
    with pytest.raises(ValueError, match="already registered"):
        registry.register(registry.get("hwp"))
    with pytest.raises(ValueError, match="unknown method 'rk4': use one of hwp, reference, hwp-adaptive"):
        registry.get("rk4")


def test_method_choices_equal_the_registry(toy):
    from mbsim.cli import run, study

    method = next(p for p in run.command.params if p.name == "method")
    assert tuple(method.type.choices) == registry.names() == ("hwp", "reference",
                                                              "hwp-adaptive", "toy")
    registry.unregister("toy")
    assert tuple(method.type.choices) == ("hwp", "reference", "hwp-adaptive")
    registry.register(toy)
    flags = {p.name for p in run.command.params}
    assert {o.name for sc in registry.schemes() for o in sc.options} <= flags
    smethod = next(p for p in study.command.params if p.name == "methods")
    assert smethod.default == registry.DEFAULT


def test_reference_orders_are_its_integrators():
    sc = registry.get("reference")
    assert set(sc.options[2].choices) == set(R.INTEGRATORS)
    assert {i: sc.order({"integrator": i}) for i in R.INTEGRATORS} == {
        "DOP853": 8, "RK45": 5, "Radau": 5, "LSODA": None}
    assert registry.get("hwp").order() == 2


def test_an_unknown_option_is_refused_by_name():
    model = seed_double_pendulum(t_end=0.05)
    with pytest.raises(SchemeOptionError, match="method 'hwp' has no option 'rtol': it takes "
                                                "order, composition"):
        make_marcher(model, "hwp", rtol=1e-8)  # was silently dropped
    with pytest.raises(SchemeOptionError, match="order: '3' is not one of 2, 4, 6"):
        make_marcher(model, "hwp", order="3")
    with pytest.raises(SchemeOptionError, match="composition 'kahan-li' is of order 6, not 4"):
        make_marcher(model, "hwp", order="4", composition="kahan-li")
    with pytest.raises(SchemeOptionError, match="has no option 'tol': it takes rtol, atol, "
                                                "integrator"):
        make_marcher(model, "reference", tol=1e-8)
    with pytest.raises(SchemeOptionError, match="integrator: 'Euler' is not one of"):
        make_marcher(model, "reference", integrator="Euler")
    result, text = invoke("run", DP, "--t-end", "0.1", "--rtol", "1e-8", "-o", "x.h5")
    assert result.exit_code == 2 and "--rtol" in text and "has no option 'rtol'" in text
    assert not os.path.exists("x.h5")


def test_study_takes_the_order_from_the_scheme(monkeypatch):
    model = seed_double_pendulum(t_end=1.0)
    settings = S.settings_grid(model, [0.02, 0.01], [1e-10])
    two = S.run_study(model, settings, reference="richardson")
    assert "order 2" in two.reference.description
    monkeypatch.setattr(type(registry.get("hwp")), "order", lambda self, options=None: 3)
    three = S.run_study(model, settings, reference="richardson")
    assert "order 3" in three.reference.description
    # the coarse run's error against x_h + (x_h − x_2h)/(2^p − 1): |x_h − x_2h| 2^p/(2^p − 1)
    coarse = [r for r in two.runs if r.setting.dt == 0.02][0], \
        [r for r in three.runs if r.setting.dt == 0.02][0]
    assert coarse[1].rms_error / coarse[0].rms_error == pytest.approx((8 / 7) / (4 / 3),
                                                                      rel=1e-9)
    monkeypatch.setattr(type(registry.get("hwp")), "order", lambda self, options=None: None)
    none = S.run_study(model, settings, reference="richardson")
    assert none.reference.kind == S.REF_FINEST and "declares no fixed order" in \
        none.reference.description


def test_resume_is_refused_by_the_scheme(tmp_path):
    out = tmp_path / "ode.h5"
    result, _ = invoke("run", DP, "-o", out, "--t-end", "0.2", "--method", "reference", "-q")
    assert result.exit_code == 0
    result, text = invoke("run", "--resume", out)
    assert result.exit_code == 1 and "cannot be resumed" in text
    assert registry.get("reference").resume_hint in text.replace("\n", " ")


def test_no_code_branches_on_a_method_name():
    names = "|".join(registry.names())
    branch = re.compile(rf"""(==|!=|\bin)\s*\(?\s*["']({names})["']"""
                        rf"""|["']({names})["']\s*(==|!=|\bin\b)""")
    found = []
    for d, _, files in os.walk(os.path.join(ROOT, "mbsim")):
        for f in files:
            if f.endswith(".py"):
                path = os.path.join(d, f)
                for k, line in enumerate(open(path, encoding="utf-8"), 1):
                    if branch.search(line):
                        found.append(f"{os.path.relpath(path, ROOT)}:{k}: {line.strip()}")
    assert not found, "\n".join(found)


# -- the toy scheme, through the registry alone -------------------------------------------------
def test_a_toy_scheme_runs_through_mbsim_run(toy, tmp_path):
    out = tmp_path / "toy.h5"
    result, text = invoke("run", DP, "-o", out, "--t-end", "1", "--method", "toy")
    assert result.exit_code == 0, text
    assert "method toy" in text
    ref = tmp_path / "ode.h5"
    assert invoke("run", DP, "-o", ref, "--t-end", "1", "--method", "reference", "-q")[0] \
        .exit_code == 0
    with h5py.File(out) as a, h5py.File(ref) as b:
        assert a.attrs["method"] == "toy" and a.attrs["status"] == "complete"
        assert "rtol" not in a.attrs and "checkpoint" not in a
        np.testing.assert_array_equal(a["time"][()], b["time"][()])
        err = np.abs(a["bodies/lower/position"][()] - b["bodies/lower/position"][()]).max()
        assert err < 1e-6, err  # RK4 at dt = 0.01 over 1 s
    result, text = invoke("info", out, "--json")
    assert result.exit_code == 0 and '"order": 4' in text and "Runge" in text
    result, text = invoke("run", "--resume", out)
    assert result.exit_code == 1 and "cannot be resumed" in text and "run it again" in text
    result, text = invoke("run", DP, "-o", tmp_path / "x.h5", "--method", "toy", "--rtol",
                          "1e-8")
    assert result.exit_code == 2 and "method 'toy' has no option 'rtol'" in text


def test_a_toy_scheme_runs_through_mbsim_study(toy, tmp_path):
    csv_path = tmp_path / "s.csv"
    result, text = invoke("study", DP, "--t-end", "1", "--dt", "0.04,0.02,0.01", "--method",
                          "toy,reference", "--rtol", "1e-8", "--repeats", "1", "-q",
                          "-o", csv_path, "--plot", tmp_path / "s.png")
    assert result.exit_code == 0, text
    slope = float(re.search(r"observed order \(RK4\): ([0-9.]+)", text).group(1))
    assert 3.6 < slope < 4.4, text  # the toy's own order, observed against the ODE
    assert re.search(r"^toy\s+4\s+0\.01\s+—", text, flags=re.M), text  # declared order 4
    rows = open(csv_path).read().splitlines()
    assert rows[1].startswith("toy,,4,0.04,,,complete")
    assert rows[-1].startswith("reference,,8,,,1e-08,complete")
    result, text = invoke("study", DP, "--t-end", "1", "--dt", "0.02,0.01", "--method", "toy",
                          "--reference", "richardson", "--repeats", "1", "-q")
    assert result.exit_code == 0, text
    assert "Richardson estimate from the RK4 runs at dt 0.01 and 0.02 s (order 4)" in text
    result, text = invoke("study", DP, "--method", "rk4")
    assert result.exit_code == 2 and "use hwp, reference, hwp-adaptive, toy or hwp,reference,hwp-adaptive,toy" in text
