"""Time functions (mbsim.elements.timefn): every kind against its closed form, derivatives
against differences, joins, tables against scipy, integrals against quadrature, the
compiled evaluator against the Python one, check()'s messages, and the schema's conversion
of a file's unit strings."""
from __future__ import annotations

import math

import jsonschema
import numpy as np
import pytest
from scipy.integrate import quad
from scipy.interpolate import CubicSpline

from mbsim.elements import timefn as tf

T = np.linspace(-1.3, 4.7, 61)  # times around every function's features below


def ev(P, t, o=0):
    """evaluate() at each of the times t: (v, dv, ddv) arrays."""
    return np.array([tf.evaluate(P, o, float(x)) for x in np.atleast_1d(t)]).T


def smooth(s):
    return 6 * s ** 5 - 15 * s ** 4 + 10 * s ** 3


SINE = {"sine": {"amplitude": 0.7, "frequency": 1.5, "phase": 0.3, "offset": -0.2}}
RAMP = {"ramp": {"rate": 2.0, "start": 0.5, "blend": 1.2}}
STEP = {"smooth_step": {"from": 1.0, "to": -2.0, "start": 0.4, "end": 2.1}}
POLY = {"polynomial": {"coefficients": [1.0, -2.0, 0.5, 0.25], "start": 1.0}}
TABLE = {"table": {"times": [0.0, 0.5, 1.5, 2.0, 3.5], "values": [0.0, 1.0, -0.5, 0.2, 0.0]}}
LINEAR = {"table": dict(TABLE["table"], interpolation="linear")}
PERIODIC = {"table": dict(TABLE["table"], repeat=True)}
SAW = {"table": {"times": [0.2, 0.7, 1.2], "values": [0.0, 1.0, 3.0],
                 "interpolation": "linear", "repeat": True}}
SUM = [0.5, SINE, RAMP, {"sine": {"amplitude": 2.0, "period": 0.8}}]
ALL = [3.25, SINE, RAMP, {"ramp": {"rate": -1.5, "start": 1.0}}, STEP, POLY, TABLE, LINEAR,
       PERIODIC, SAW, SUM]


# -- every kind against its closed form ------------------------------------------------------
def test_constant():
    v, d, dd = ev(tf.compile(3.25), T)
    assert np.all(v == 3.25) and np.all(d == 0) and np.all(dd == 0)


def test_sine_closed_form_and_its_three_frequency_keys():
    w = 2 * math.pi * 1.5
    x = w * T + 0.3
    v, d, dd = ev(tf.compile(SINE), T)
    np.testing.assert_allclose(v, -0.2 + 0.7 * np.sin(x), rtol=0, atol=1e-15)
    np.testing.assert_allclose(d, 0.7 * w * np.cos(x), rtol=0, atol=1e-14)
    np.testing.assert_allclose(dd, -0.7 * w * w * np.sin(x), rtol=0, atol=1e-13)
    for key, value in (("period", 1 / 1.5), ("angular_frequency", w)):
        other = {"sine": {"amplitude": 0.7, key: value, "phase": 0.3, "offset": -0.2}}
        np.testing.assert_allclose(ev(tf.compile(other), T), ev(tf.compile(SINE), T),
                                   rtol=0, atol=1e-12)


def ramp_closed(t, rate, start, blend):
    u = t - start
    if u < 0:  # at the start itself the pieces are right-continuous: the rate is on
        return 0.0, 0.0, 0.0
    if u < blend:
        s = u / blend
        return (rate * blend * (s ** 6 - 3 * s ** 5 + 2.5 * s ** 4), rate * smooth(s),
                rate * (30 * s ** 4 - 60 * s ** 3 + 30 * s ** 2) / blend)
    return rate * (u - blend / 2), rate, 0.0


@pytest.mark.parametrize("blend", [0.0, 1.2])
def test_ramp_closed_form(blend):
    spec = {"ramp": {"rate": 2.0, "start": 0.5, "blend": blend}}
    got = ev(tf.compile(spec), T)
    want = np.array([ramp_closed(t, 2.0, 0.5, blend) for t in T]).T
    np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13)


def test_smooth_step_closed_form():
    s = np.clip((T - 0.4) / 1.7, 0, 1)
    v, d, dd = ev(tf.compile(STEP), T)
    np.testing.assert_allclose(v, 1.0 - 3.0 * smooth(s), rtol=0, atol=1e-14)
    np.testing.assert_allclose(d, -3.0 * 30 * (s ** 4 - 2 * s ** 3 + s ** 2) / 1.7, atol=1e-13)
    np.testing.assert_allclose(dd, -3.0 * 60 * (2 * s ** 3 - 3 * s ** 2 + s) / 1.7 ** 2,
                               atol=1e-12)


def test_polynomial_closed_form():
    c = np.polynomial.Polynomial([1.0, -2.0, 0.5, 0.25])
    got = ev(tf.compile(POLY), T)
    want = np.array([c(T - 1), c.deriv()(T - 1), c.deriv(2)(T - 1)])
    np.testing.assert_allclose(got, want, rtol=1e-14, atol=1e-14)
    assert np.all(ev(tf.compile({"polynomial": {"coefficients": [2.5]}}), T)[0] == 2.5)


# -- derivatives against differences, and the joins --------------------------------------
def _off_knots(spec, t):
    """The times of t not within 1e-3 s of a breakpoint (differences straddle no kink)."""
    P = tf.compile(spec)
    knots = [x for code, p in tf.terms(P) if code == tf.PIECES for x in tf._pieces(p)[1]]
    if not knots:
        return t
    return t[np.min(np.abs(t[:, None] - np.array(knots)[None, :]), axis=1) > 1e-3]


@pytest.mark.parametrize("spec", ALL, ids=range(len(ALL)))
def test_derivatives_are_those_of_the_value(spec):
    P = tf.compile(spec)
    t = _off_knots(spec, T + 0.0123)
    h = 1e-5
    v0, d0, dd0 = ev(P, t)
    vp, dp, _ = ev(P, t + h)
    vm, dm, _ = ev(P, t - h)
    scale = 1 + np.abs(v0).max()
    np.testing.assert_allclose((vp - vm) / (2 * h), d0, rtol=0, atol=1e-7 * scale)
    np.testing.assert_allclose((dp - dm) / (2 * h), dd0, rtol=0,
                               atol=1e-6 * (1 + np.abs(d0).max()))


@pytest.mark.parametrize("spec, joins", [
    (RAMP, [0.5, 1.7]), (STEP, [0.4, 2.1]),
    ({"ramp": {"rate": 3.0, "start": -1.0, "blend": 1e-3}}, [-1.0, -0.999]),
], ids=["ramp", "smooth_step", "short-blend"])
def test_value_rate_and_acceleration_are_continuous_at_the_joins(spec, joins):
    P = tf.compile(spec)
    for x in joins:
        left = np.array(tf.evaluate(P, 0, np.nextafter(x, -np.inf)))
        right = np.array(tf.evaluate(P, 0, x))
        # the sizes of v, dv, ddv near the join: the rounding of the pieces' terms
        scale = 1 + np.abs(ev(P, np.linspace(x - 0.01, x + 0.01, 41))).max(axis=1)
        assert np.all(np.abs(left - right) <= 1e-12 * scale), (x, left, right)


# -- tables ------------------------------------------------------------------------------
def test_linear_table_is_exact_at_the_knots_and_between():
    times, vals = TABLE["table"]["times"], TABLE["table"]["values"]
    P = tf.compile(LINEAR)
    assert list(ev(P, times)[0]) == vals
    inside = np.linspace(0, 3.5, 57)
    np.testing.assert_allclose(ev(P, inside)[0], np.interp(inside, times, vals), atol=1e-15)
    mid = (np.array(times[1:]) + np.array(times[:-1])) / 2
    np.testing.assert_allclose(ev(P, mid)[1], np.diff(vals) / np.diff(times), rtol=1e-15)
    assert np.all(ev(P, mid)[2] == 0)


def test_cubic_table_is_scipys_not_a_knot_spline():
    times, vals = TABLE["table"]["times"], TABLE["table"]["values"]
    spline = CubicSpline(times, vals)  # bc_type="not-a-knot", scipy's default
    inside = np.linspace(0, 3.5, 70, endpoint=False)
    got = ev(tf.compile(TABLE), inside)
    want = np.array([spline(inside), spline(inside, 1), spline(inside, 2)])
    np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13)
    # at t_last itself the hold begins (pieces are right-continuous): its value, no slope
    assert list(ev(tf.compile(TABLE), [3.5])[:, 0]) == [0.0, 0.0, 0.0]
    # two points: the line; three: the parabola (not-a-knot)
    line = {"table": {"times": [1.0, 3.0], "values": [2.0, 6.0]}}
    np.testing.assert_allclose(ev(tf.compile(line), [1.5, 2.5])[:2],
                               [[3.0, 5.0], [2.0, 2.0]], rtol=1e-14)
    par = {"table": {"times": [0.0, 1.0, 2.0], "values": [0.0, 1.0, 4.0]}}
    np.testing.assert_allclose(ev(tf.compile(par), [0.5, 1.5]),
                               [[0.25, 2.25], [1.0, 3.0], [2.0, 2.0]], rtol=1e-13, atol=1e-14)


@pytest.mark.parametrize("spec", [TABLE, LINEAR], ids=["cubic", "linear"])
def test_a_table_holds_its_end_values_outside(spec):
    P = tf.compile(spec)
    before, after = ev(P, [-50.0, -0.01, -1e-12]), ev(P, [3.5 + 1e-12, 3.51, 1e6])
    assert np.all(before[0] == 0.0) and np.all(after[0] == 0.0)
    assert np.all(before[1:] == 0) and np.all(after[1:] == 0)
    held = {"table": dict(spec["table"], values=[1.0, 1.0, -0.5, 0.2, 7.0])}
    v = ev(tf.compile(held), [-3.0, 9.0])
    assert list(v[0]) == [1.0, 7.0] and np.all(v[1:] == 0)


def test_a_repeating_cubic_table_is_the_periodic_spline():
    times, vals = PERIODIC["table"]["times"], PERIODIC["table"]["values"]
    spline = CubicSpline(times, vals, bc_type="periodic")
    P = tf.compile(PERIODIC)
    inside = np.linspace(0, 3.5, 50, endpoint=False)
    want = np.array([spline(inside), spline(inside, 1), spline(inside, 2)])
    for n in (-3, -1, 0, 1, 7, 100):
        np.testing.assert_allclose(ev(P, inside + 3.5 * n), want, rtol=0, atol=2e-12)
    # C² across the period's ends
    a, b = ev(P, [np.nextafter(3.5, -np.inf), 3.5]).T
    np.testing.assert_allclose(a, b, atol=1e-12)


def test_a_repeating_linear_table_is_a_sawtooth():
    P = tf.compile(SAW)
    for n in (-2, 0, 1, 5):
        v = ev(P, np.array([0.2, 0.45, 0.7, 0.95, 1.2 - 1e-9]) + n)[0]
        np.testing.assert_allclose(v, [0.0, 0.5, 1.0, 2.0, 3.0], atol=1e-8)


def test_sums_and_concatenated_programs():
    parts = [0.5, SINE, RAMP, {"sine": {"amplitude": 2.0, "period": 0.8}}]
    total = sum(ev(tf.compile(p), T) for p in parts)
    np.testing.assert_allclose(ev(tf.compile(SUM), T), total, rtol=0, atol=1e-13)
    nested = [0.5, [SINE, [RAMP]], {"sine": {"amplitude": 2.0, "period": 0.8}}]
    np.testing.assert_allclose(ev(tf.compile(nested), T), total, rtol=0, atol=1e-13)
    # constants are merged into one term
    codes = [c for c, _ in tf.terms(tf.compile([1.0, SINE, 2.0]))]
    assert codes.count(tf.CONST) == 1
    programs = [tf.compile(s) for s in ALL]
    packed, offsets = tf.pack(programs)
    for P, o in zip(programs, offsets):
        assert packed[o + 1] == P.size
        np.testing.assert_array_equal(ev(packed, T, int(o)), ev(P, T))


@pytest.mark.parametrize("spec", ALL, ids=range(len(ALL)))
def test_the_numpy_twin_agrees(spec):
    P = tf.compile(spec)
    t = np.concatenate((T, [-1e3, 1e3, 0.5, 3.5]))
    np.testing.assert_allclose(np.array(tf.values(P, t)), ev(P, t), rtol=1e-14, atol=1e-14)
    v, d, dd = tf.values(P, t[:64].reshape(4, 16))
    assert v.shape == dd.shape == (4, 16)
    np.testing.assert_array_equal(v.ravel(), tf.values(P, t[:64])[0])


# -- integrate ---------------------------------------------------------------------------
def _quad_cumulative(P, t0, ts):
    """∫_{t0}^{t} f by adaptive quadrature, summed over sorted pieces."""
    import warnings

    from scipy.integrate import IntegrationWarning

    f = lambda s: tf.evaluate(P, 0, s)[0]  # noqa: E731
    knots = []
    for code, p in tf.terms(P):
        if code == tf.PIECES:
            periodic, x, _ = tf._pieces(p)
            shifts = np.arange(-30, 30) * (x[-1] - x[0]) if periodic else [0.0]
            knots += [k + s for k in x for s in shifts]
    out = []
    for t in ts:
        lo, hi = min(t0, t), max(t0, t)
        inner = sorted({lo, hi, *[x for x in knots if lo < x < hi]})
        with warnings.catch_warnings():  # a sawtooth's jump a rounding off a split point
            warnings.simplefilter("ignore", IntegrationWarning)  # (the tolerance judges)
            total = sum(quad(f, a, b, epsabs=1e-13, epsrel=1e-13, limit=200)[0]
                        for a, b in zip(inner[:-1], inner[1:]))
        out.append(total if t >= t0 else -total)
    return np.array(out)


@pytest.mark.parametrize("spec", ALL, ids=range(len(ALL)))
def test_integrate_against_quadrature(spec):
    t0 = 0.37
    F = tf.integrate(spec, t0)
    P = tf.compile(spec)
    ts = np.linspace(-1.3, 4.7, 13)
    np.testing.assert_allclose(ev(F, ts)[0], _quad_cumulative(P, t0, ts), rtol=1e-10,
                               atol=1e-11)
    assert abs(tf.evaluate(F, 0, t0)[0]) < 1e-14
    np.testing.assert_allclose(ev(F, T)[1], ev(P, T)[0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(ev(F, T)[2], ev(P, T)[1], rtol=1e-11, atol=1e-11)


@pytest.mark.parametrize("spec", [PERIODIC, SAW], ids=["cubic", "sawtooth"])
def test_integral_of_a_repeating_table_grows_by_its_period_integral(spec):
    P = tf.compile(spec)
    times = spec["table"]["times"]
    period = times[-1] - times[0]
    per = _quad_cumulative(P, times[0], [times[-1]])[0]
    F = tf.integrate(spec, times[0])
    s = np.linspace(0, period, 9, endpoint=False)
    one = ev(F, times[0] + s)[0]
    for n in (1, 2, 5, 20, -3):
        np.testing.assert_allclose(ev(F, times[0] + s + n * period)[0], one + n * per,
                                   rtol=1e-11, atol=1e-11)
    ts = times[0] + np.linspace(-2 * period, 12 * period, 7)
    np.testing.assert_allclose(ev(F, ts)[0], _quad_cumulative(P, times[0], ts), rtol=1e-9,
                               atol=1e-10)


def test_integrate_a_program_twice_and_closed_forms():
    speed = {"sine": {"amplitude": 2.0, "angular_frequency": 3.0}}
    angle = tf.integrate(speed)  # −(2/3) cos 3t + 2/3
    t = np.linspace(-2, 5, 15)
    np.testing.assert_allclose(ev(angle, t)[0], (2 - 2 * np.cos(3 * t)) / 3, atol=1e-14)
    twice = tf.integrate(angle, 1.0)  # ∫_1^t: 2 s/3 − (2/9) sin 3s
    g = lambda s: 2 * s / 3 - 2 * np.sin(3 * s) / 9  # noqa: E731
    np.testing.assert_allclose(ev(twice, t)[0], g(t) - g(1.0), atol=1e-13)
    # a held end integrates to a straight line, a constant to c (t − t0)
    hold = tf.integrate({"smooth_step": {"to": 2.0, "start": 0.0, "end": 1.0}})
    np.testing.assert_allclose(ev(hold, [5.0, 9.0])[0], [1.0 + 2 * 4, 1.0 + 2 * 8], rtol=1e-14)
    np.testing.assert_allclose(ev(tf.integrate(1.5, 2.0), [0.0, 4.0])[0], [-3.0, 3.0])
    # of a periodic sum: the mean grows, the rest repeats
    rep = tf.integrate(tf.compile(PERIODIC))
    assert tf.periods(PERIODIC) == 3.5 and isinstance(rep, np.ndarray)


# -- compiled ----------------------------------------------------------------------------
def test_the_compiled_evaluator_equals_the_python_one():
    from mbsim.kernels.timefn import evaluate_many as run  # calls the registered evaluator

    packed, offsets = tf.pack([tf.compile(s) for s in ALL]
                              + [tf.integrate(s, 0.25) for s in ALL])
    ts = np.concatenate((np.linspace(-7, 11, 301), [0.5, 1.7, 3.5, 1e5, -1e5]))
    for o in offsets:
        got = np.empty((ts.size, 3))
        run(packed, int(o), ts, got)
        want = ev(packed, ts, int(o)).T
        ulp = np.spacing(np.maximum(np.abs(got), np.abs(want)))
        assert np.all(np.abs(got - want) <= ulp), o
    nan = np.empty((1, 3))
    run(tf.compile(PERIODIC), 0, np.array([np.nan]), nan)
    assert np.all(np.isnan(nan))


def test_the_module_does_not_import_numba():
    import ast
    import inspect

    tree = ast.parse(inspect.getsource(tf))
    names = [a.name for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))
             for a in n.names] + [n.module for n in ast.walk(tree)
                                  if isinstance(n, ast.ImportFrom)]
    assert not any(n and n.startswith("numba") for n in names)


# -- check -------------------------------------------------------------------------------
@pytest.mark.parametrize("spec, where, words", [
    ({"table": {"times": [0, 1, 1, 2], "values": [0, 1, 2, 3]}}, ("f", "table", "times", 2),
     "times[2] = 1 s is not after times[1] = 1 s"),
    ({"table": {"times": [0, 2, 1], "values": [0, 1, 2]}}, ("f", "table", "times", 2),
     "strictly increasing"),
    ({"table": {"times": [0, 1, 2], "values": [0, 1]}}, ("f", "table", "values"),
     "2 values for 3 times"),
    ({"table": {"times": [0], "values": [0]}}, ("f", "table", "times"), "at least 2 times"),
    ({"table": {"times": [0, 1, 2], "values": [0, 1, 0.5], "repeat": True}},
     ("f", "table", "values", 2), "a repeating cubic table must end where it starts"),
    ({"smooth_step": {"to": 1, "start": 2, "end": 2}}, ("f", "smooth_step", "end"),
     "ends at 2 s, not after its start 2 s"),
    ({"smooth_step": {"to": 1, "start": 2, "end": 1}}, ("f", "smooth_step", "end"),
     "not after its start"),
    ({"sine": {"amplitude": 1}}, ("f", "sine"), "none of frequency, period, angular_frequency"),
    ({"sine": {"amplitude": 1, "frequency": 1, "period": 2}}, ("f", "sine", "period"),
     "frequency and period are given"),
    ({"sine": {"amplitude": 1, "frequency": 0}}, ("f", "sine", "frequency"),
     "the frequency 0 Hz of a sine must be > 0"),
    ({"sine": {"amplitude": 1, "period": -2}}, ("f", "sine", "period"),
     "the period -2 s of a sine must be > 0"),
    ({"sine": {"amplitude": 1, "angular_frequency": 0}}, ("f", "sine", "angular_frequency"),
     "must be > 0"),
    ({"ramp": {"rate": 1, "blend": -0.1}}, ("f", "ramp", "blend"), "is negative"),
    ([], ("f",), "an empty list"),
    ([1, []], ("f", 1), "an empty list"),
    ({"polynomial": {"coefficients": []}}, ("f", "polynomial", "coefficients"),
     "at least one coefficient"),
    ({"sine": {"amplitude": 1, "period": 1}, "ramp": {"rate": 1}}, ("f",),
     "this mapping has 2 keys"),
    ({"sinus": {"amplitude": 1}}, ("f", "sinus"), "unknown kind of time function 'sinus'"),
    ({"ramp": {"rate": 1, "rat": 1}}, ("f", "ramp", "rat"), "unknown key 'rat' of a ramp"),
    ({"ramp": {}}, ("f", "ramp"), "missing required key 'rate'"),
    ("30 deg", ("f",), "expected a time function, got the string '30 deg'"),
    ({"ramp": {"rate": "2 rad/s"}}, ("f", "ramp", "rate"), "is a number (SI)"),
    (float("nan"), ("f",), "not a finite number"),
    ({"table": {"times": [0, 1], "values": [0, float("inf")]}}, ("f", "table", "values", 1),
     "not a finite number"),
], ids=lambda x: None)
def test_check_names_the_problem_and_its_place(spec, where, words):
    problems = tf.check(spec, ("f",))
    assert len(problems) == 1, problems
    (path, message, hint), = problems
    assert path == where and words in message, (path, message)
    assert hint
    with pytest.raises(ValueError):
        tf.compile(spec)


def test_check_accepts_the_valid_ones():
    for spec in ALL + [{"sine": {"amplitude": 1, "period": 2}},
                       {"table": {"times": [0, 1], "values": [1, 2], "repeat": True,
                                  "interpolation": "linear"}},
                       {"table": {"times": [0, 1], "values": [3, 3], "repeat": True}}]:
        assert tf.check(spec, ("x",)) == [], spec


# -- describe, periods ---------------------------------------------------------------------
def test_describe():
    assert tf.describe({"sine": {"amplitude": 0.1745, "frequency": 1.5}}, "rad") == \
        "0.1745 rad·sin(2π·1.5 Hz·t)"
    assert tf.describe(SUM, "rad").startswith("0.5 rad + 0.7 rad·sin(2π·1.5 Hz·t + 0.3 rad) − ")
    assert tf.describe(RAMP, "m") == "ramp 2 m/s from t = 0.5 s (blend 1.2 s)"
    assert tf.describe(STEP) == "smooth step 1 → -2 over [0.4, 2.1] s"
    assert tf.describe(POLY, "N") == \
        "polynomial 1 + -2·(t − 1 s) + 0.5·(t − 1 s)^2 + 0.25·(t − 1 s)^3 N"
    assert tf.describe(PERIODIC) == "table of 5 points over [0, 3.5] s, cubic, repeating"


def test_periods():
    assert tf.periods(SINE) == pytest.approx(1 / 1.5, rel=1e-15)
    assert tf.periods(PERIODIC) == 3.5
    assert tf.periods([1.0, {"sine": {"amplitude": 1, "period": 0.5}},
                       {"sine": {"amplitude": 1, "period": 1.5}}]) == 1.5
    assert tf.periods([{"sine": {"amplitude": 1, "period": 1}},
                       {"sine": {"amplitude": 1, "period": 1.5}}]) is None  # refused
    for spec in (3.0, RAMP, STEP, POLY, TABLE, SUM):
        assert tf.periods(spec) is None, spec
    assert tf.periods([SINE, {"polynomial": {"coefficients": [2.0]}}]) == tf.periods(SINE)


# -- the schema: a file's snippets through validation, defaults and to_si -------------------
def _through_schema(kind, text):
    """A YAML snippet as the value of key f, validated against #/$defs/function_<kind>,
    defaulted and converted to SI; returns (SI value, problems)."""
    from mbsim.model import schema as sch
    from mbsim.model import validation
    from mbsim.model.yamlsource import parse

    node = {"type": "object", "additionalProperties": False,
            "properties": {"f": {"$ref": f"#/$defs/function_{kind}"}}}
    validator = jsonschema.Draft202012Validator({"$defs": sch.load_schema()["$defs"], **node})
    source = parse("f.yaml", "f:\n  " + text + "\n")
    problems = [p.format() for e in validator.iter_errors(source.data)
                for p in validation._translate(e, source)]
    if problems:
        return None, problems
    found: list = []
    data = sch.to_si(sch.apply_defaults(source.data, node),
                     lambda *a: found.append(source.problem(*a).format()), node)
    return data["f"], found


DEG = math.pi / 180


@pytest.mark.parametrize("kind, text, si", [
    ("angle", "sine: {amplitude: 10 deg, period: 500 ms}",
     {"sine": {"amplitude": 10 * DEG, "period": 0.5, "phase": 0.0, "offset": 0.0}}),
    ("angle", "30 deg", 30 * DEG),
    ("angle", "0.5", 0.5),
    ("angle", "[30 deg, {ramp: {rate: 90 deg/s, blend: 200 ms}}]",
     [30 * DEG, {"ramp": {"rate": 90 * DEG, "blend": 0.2, "start": 0.0}}]),
    ("length", "table: {times: [0, 500 ms, 1 s], values: [1 mm, 2 cm, 0.1 cm], repeat: true}",
     {"table": {"times": [0.0, 0.5, 1.0], "values": [0.001, 0.02, 0.001], "repeat": True,
                "interpolation": "cubic"}}),
    ("length", "smooth_step: {to: 20 mm, start: 0, end: 2 s}",
     {"smooth_step": {"to": 0.02, "start": 0.0, "end": 2.0, "from": 0.0}}),
    ("force", "[5 N, {ramp: {rate: 2 kN/s, start: 1 min}}]",
     [5.0, {"ramp": {"rate": 2000.0, "start": 60.0, "blend": 0.0}}]),
    ("torque", "sine: {amplitude: 2 N m, frequency: 1.5 Hz, offset: 3 kN*m, phase: 90 deg}",
     {"sine": {"amplitude": 2.0, "frequency": 1.5, "offset": 3000.0, "phase": 90 * DEG}}),
    ("torque", "ramp: {rate: 4 N m/s}", {"ramp": {"rate": 4.0, "start": 0.0, "blend": 0.0}}),
    ("angular_rate", "[120 rpm, {ramp: {rate: 90 deg/s^2}}]",
     [4 * math.pi, {"ramp": {"rate": 90 * DEG, "start": 0.0, "blend": 0.0}}]),
    ("angular_rate", "sine: {amplitude: 1 rev/s, angular_frequency: 60 rpm}",
     {"sine": {"amplitude": 2 * math.pi, "angular_frequency": 2 * math.pi, "phase": 0.0,
               "offset": 0.0}}),
    ("velocity", "polynomial: {coefficients: [0, 1.5], start: 10 ms}",
     {"polynomial": {"coefficients": [0, 1.5], "start": 0.01}}),
    ("velocity", "ramp: {rate: 9.807 m/s^2}",
     {"ramp": {"rate": 9.807, "start": 0.0, "blend": 0.0}}),
])
def test_unit_strings_convert_to_si(kind, text, si):
    got, problems = _through_schema(kind, text)
    assert problems == []
    assert got == pytest.approx(si, rel=1e-15) if not isinstance(si, (dict, list)) else \
        _close(got, si)
    assert tf.check(got, ("f",)) == []
    tf.compile(got)


def _close(a, b) -> bool:
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_close(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return len(a) == len(b) and all(_close(x, y) for x, y in zip(a, b))
    if isinstance(a, (int, float)) and not isinstance(a, bool):
        assert a == pytest.approx(b, rel=1e-15), (a, b)
        return True
    return a == b


@pytest.mark.parametrize("kind, text, words", [
    ("angle", "sine: {amplitud: 10 deg, period: 1 s}",
     "2:10: f.sine.amplitud: unknown key 'amplitud' (did you mean 'amplitude'?)"),
    ("angle", "30 degs", "2:3: f: unknown unit 'degs' in '30 degs' (did you mean 'deg'?)"),
    ("angle", "sine: {amplitude: 10 m, period: 1 s}",
     "f.sine.amplitude: 'm' is a unit of length, not of angle"),
    ("force", "ramp: {rate: 5 N}", "f.ramp.rate: 'N' is a unit of force, not of force rate"),
    ("angle", "sine: {amplitude: 1, frequency: 60 rpm}",
     "f.sine.frequency: 'rpm' is a unit of angular rate, not of frequency"),
    ("angle", "{sinus: {amplitude: 1}}", "f.sinus: unknown key 'sinus' (did you mean 'sine'?)"),
    ("angle", "ramp: {rate: 1, blend: -1 s}", "f.ramp.blend: -1 s must be >= 0 s"),
    ("angle", "sine: {amplitude: 1, period: -5 ms}",
     "f.sine.period: -5 ms = -0.005 s must be > 0 s"),
    ("angle", "true", "f: expected a number or a string or a mapping or a list, got true/false"),
    ("angle", "table: {times: [0, 1], values: [0, 1], interpolation: quadratic}",
     "f.table.interpolation: 'quadratic' is not allowed here; allowed: cubic, linear"),
    ("angle", "{sine: {amplitude: 1, period: 1}, ramp: {rate: 1}}", "f: has 2 entries, at most 1 allowed here"),
    ("angle", "polynomial: {coefficients: [1, 2 m]}",
     "f.polynomial.coefficients[1]: expected a number, got the string '2 m'"),
    ("angle", "[1, {ramp: {rate: 1 m/s}}]", "f[1].ramp.rate: 'm/s' is a unit of velocity"),
])
def test_a_bad_function_is_reported_at_its_place(kind, text, words):
    got, problems = _through_schema(kind, text)
    assert len(problems) == 1 and words in problems[0], problems


def test_the_function_definitions_are_in_the_schema():
    from mbsim.model import schema as sch

    defs = sch.load_schema()["$defs"]
    for kind in tf.VALUE_KINDS:
        assert defs[f"function_{kind}"] == tf.schema(kind)
        assert tf.RATE_KIND[kind] in sch.quantity_kinds()
    with pytest.raises(ValueError, match="no time functions of 'mass'"):
        tf.schema("mass")


def test_a_property_that_refers_to_a_function_renders_in_the_format_reference():
    from mbsim.model import docs

    node = {"properties": {"angle": {"$ref": "#/$defs/function_angle",
                                     "description": "The prescribed angle."}}}
    row = docs._table(node, "joints.<name>")[-1]
    assert row == ("| `joints.<name>.angle` | time function (angle) | — | rad |  "
                   "| The prescribed angle. |")
