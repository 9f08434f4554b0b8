"""Sections after the fact against known crossings and against the sections of a run."""
from __future__ import annotations

import os

import numpy as np
import pytest
from click.testing import CliRunner

from mbsim.cli.main import cli
from mbsim.post.sections import (
    SectionSpec,
    find_crossings,
    parse_spec,
    recorded_section,
    section_after_the_fact,
    wrap_angle,
)
from mbsim.results.reader import open_results

MODELS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "models")


def test_wrap_angle_interval():
    x = np.array([-np.pi, np.pi, 3 * np.pi, 0.5, -7.0, 2 * np.pi - 1e-9])
    w = wrap_angle(x)
    assert np.all(w >= -np.pi) and np.all(w < np.pi)
    np.testing.assert_allclose(np.cos(w), np.cos(x), atol=1e-12)
    assert w[1] == -np.pi  # π maps to −π: the interval is [−π, π)


@pytest.mark.parametrize("text, expect", [
    ("shoulder=0:decreasing", SectionSpec("shoulder", 0.0, "decreasing")),
    ("elbow", SectionSpec("elbow", 0.0, "both")),
    ("a=30deg:increasing", SectionSpec("a", np.pi / 6, "increasing")),
    ("a = 0.5 rad", SectionSpec("a", 0.5, "both")),
])
def test_parse_spec(text, expect):
    got = parse_spec(text)
    assert got.joint == expect.joint and got.direction == expect.direction
    assert got.angle == pytest.approx(expect.angle)


@pytest.mark.parametrize("text", ["=0", "a=x", "a=0:up"])
def test_parse_spec_errors(text):
    with pytest.raises(ValueError):
        parse_spec(text)


def test_crossings_of_a_known_motion():
    # θ = A sin(ω t): decreasing through 0 at t = (2k + 1) π / ω, exactly
    w, amp = 1.3, 0.8
    t = np.arange(0.0, 40.0, 0.05)
    i, s = find_crossings(t, amp * np.sin(w * t), amp * w * np.cos(w * t),
                          SectionSpec("j", 0.0, "decreasing"))
    expect = (2 * np.arange(len(i)) + 1) * np.pi / w
    assert len(i) == int((40.0 * w / np.pi + 1) // 2)
    np.testing.assert_allclose(t[i] + s, expect, atol=2e-6)  # 4th order: h^4 ω^5 A/384


def test_crossings_of_a_spin_every_level_and_both_directions():
    # θ = 3 t spins through 0 (mod 2π) every 2π/3 s; a coarse grid crosses several per step
    t = np.linspace(0.0, 10.0, 6)
    i, s = find_crossings(t, 3.0 * t, np.full_like(t, 3.0), SectionSpec("j", 0.0, "both"))
    np.testing.assert_allclose(t[i] + s, 2 * np.pi / 3 * np.arange(1, 5), atol=1e-12)
    none = find_crossings(t, 3.0 * t, np.full_like(t, 3.0),
                          SectionSpec("j", 0.0, "decreasing"))
    assert len(none[0]) == 0


@pytest.fixture(scope="module")
def dense(tmp_path_factory):
    """50 s of the seed's nonlinear case by HWP, stored every step."""
    out = tmp_path_factory.mktemp("sections") / "dense.h5"
    result = CliRunner().invoke(cli, ["run", os.path.join(MODELS, "double_pendulum.yaml"),
                                      "-o", str(out), "--t-end", "50", "--every", "1", "-q"])
    assert result.exit_code == 0, result.output
    with open_results(out) as res:
        yield recorded_section(res), res.path


@pytest.fixture(scope="module", params=["2", "4", "6"])
def dense_at(request, dense, tmp_path_factory):
    """:func:`dense` at HWP's order 2 (that file) and 4, 6 (``--order``): the recorded
    section, the file and the order."""
    if request.param == "2":
        yield (*dense, "2")
        return
    out = tmp_path_factory.mktemp("sections") / f"dense{request.param}.h5"
    result = CliRunner().invoke(cli, ["run", os.path.join(MODELS, "double_pendulum.yaml"),
                                      "-o", str(out), "--t-end", "50", "--every", "1", "-q",
                                      "--order", request.param])
    assert result.exit_code == 0, result.output
    with open_results(out) as res:
        yield recorded_section(res), res.path, request.param


def test_after_the_fact_agrees_with_the_run(dense_at):
    recorded, path, order = dense_at
    with open_results(path) as res:
        late = section_after_the_fact(res, SectionSpec("shoulder", 0.0, "decreasing"),
                                      ["elbow"])
    assert len(recorded) == len(late) == 10
    # the marcher's interpolant (order 2: the cubic; 4, 6: the quintic through the step
    # before) on the same samples: to round-off (the samples' t_{i+1} − t_i is not dt's
    # float: the slope's h·w/h rounds to ~3e-13 rad/s)
    np.testing.assert_allclose(late.time, recorded.time, rtol=0, atol=1e-13)
    np.testing.assert_allclose(late.angle_of["elbow"], recorded.angle_of["elbow"], rtol=0,
                               atol=1e-14)
    np.testing.assert_allclose(late.rate_of["elbow"], recorded.rate_of["elbow"], rtol=0,
                               atol=1e-12)
    assert late.kind == "after the fact" and "after the fact" in late.describe()
    assert late.interpolant == ("cubic Hermite" if order == "2" else "quintic Hermite")
    assert f"({late.interpolant})" in late.describe()


def test_after_the_fact_on_sparse_samples_is_still_close(dense, tmp_path):
    recorded, _ = dense
    out = tmp_path / "sparse.h5"
    result = CliRunner().invoke(cli, ["run", os.path.join(MODELS, "double_pendulum.yaml"),
                                      "-o", str(out), "--t-end", "50", "--every", "5", "-q"])
    assert result.exit_code == 0, result.output
    with open_results(out) as res:
        late = section_after_the_fact(res, SectionSpec("shoulder", 0.0, "decreasing"))
    assert set(late.record) == {"shoulder", "elbow"}
    # 0.05 s between samples: cubic Hermite error ~ h^4
    np.testing.assert_allclose(late.time, recorded.time, atol=1e-4)
    np.testing.assert_allclose(late.angle_of["elbow"], recorded.angle_of["elbow"], atol=1e-4)
    np.testing.assert_allclose(wrap_angle(late.angle_of["shoulder"]), 0.0, atol=1e-12)


def test_hermite_compiled_agrees_with_plain():
    """The marcher's compiled interpolant is the same function as the one used here."""
    from mbsim.kernels.hwp import _hermite
    from mbsim.post.sections import hermite

    rng = np.random.default_rng(1)
    for y0, y1, w0, w1, h, frac in rng.uniform(-2, 2, (20, 6)):
        h, s = abs(h) + 0.01, abs(frac) / 2 * (abs(h) + 0.01)
        np.testing.assert_allclose(hermite(y0, y1, w0, w1, h, s),
                                   _hermite(y0, y1, w0, w1, h, s),
                                   rtol=1e-14, atol=1e-14)


def test_hermite5_compiled_agrees_with_plain():
    """And the quintic of a step of order 4 or 6 (the step before it of length hm)."""
    from mbsim.kernels.hwp import _hermite5
    from mbsim.post.sections import hermite5

    rng = np.random.default_rng(2)
    for y0, y1, w0, w1, ym, wm, h, hm, frac in rng.uniform(-2, 2, (20, 9)):
        h, hm = abs(h) + 0.01, abs(hm) + 0.01
        s = abs(frac) / 2 * h
        np.testing.assert_allclose(hermite5(y0, y1, w0, w1, h, s, ym, wm, hm),
                                   _hermite5(y0, y1, w0, w1, h, s, ym, wm, hm),
                                   rtol=1e-13, atol=1e-13)
