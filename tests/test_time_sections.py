"""Time (stroboscopic) Poincaré sections: ``sections: {s: {every: T, phase: P}}``.

The points are at t_k = P + kT, t_start ≤ t_k ≤ t_end (t_start itself from the initial
state), taken inside the steps on the step's cubic Hermite by the marcher, from the dense
output by the reference, from the stored samples by ``mbsim poincare --when 'every T'``.
"""
from __future__ import annotations

import h5py
import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from _cli import fails, ok
from mbsim.errors import MbsimError
from mbsim.model.loader import load_model
from mbsim.post.sections import SectionSpec, parse_spec

DP = """mbsim: 1
name: dp
gravity: [0, -9.807]
bodies: {upper: {mass: 2}, lower: {mass: 1}}
joints:
  shoulder: {parent: ground, at: [0, 0], child: upper, length: 5}
  elbow: {parent: upper, child: lower, length: 2}
initial: {shoulder: {angle: 30 deg}, elbow: {angle: 30 deg}}
simulation: {t_start: T0, t_end: T1, dt: DT}
sections:
SECTIONS
"""


def model_text(sections: str, dt=0.01, t_end=4.0, t_start=0.0) -> str:
    return (DP.replace("T0", str(t_start)).replace("T1", str(t_end)).replace("DT", str(dt))
            .replace("SECTIONS", sections))


def run(tmp_path, sections: str, *extra, name="r", **kw) -> str:
    path = tmp_path / f"{name}.yaml"
    path.write_text(model_text(sections, **kw))
    out = tmp_path / f"{name}.h5"
    ok("run", path, "-o", out, "--force", "-q", *extra)
    return str(out)


def section(path: str, name: str = "s", joint: str = "elbow"):
    with h5py.File(path, "r") as f:
        g = f[f"sections/{name}"]
        return g["time"][:], g[f"{joint}/angle"][:], g[f"{joint}/rate"][:]


def samples(path: str, joint: str = "elbow"):
    with h5py.File(path, "r") as f:
        return f["time"][:], f[f"joints/{joint}/angle"][:], f[f"joints/{joint}/rate"][:]


# -- the file: schema and semantics ---------------------------------------------------------
def problems(text: str) -> list[str]:
    with pytest.raises(MbsimError) as info:
        load_model("m.yaml", text=text)
    return [p.format() for p in info.value.problems]


def one(sections: str, **kw) -> str:
    rows = problems(model_text(sections, **kw))
    assert len(rows) == 1, rows
    return rows[0]


@pytest.mark.parametrize("entry, words", [
    ("{every: 0}", "m.yaml:11:14: sections.s.every: 0 s must be > 0 s"),
    ("{every: -1 s}", "m.yaml:11:14: sections.s.every: -1 s must be > 0 s"),
    ("{every: 3 deg}", "m.yaml:11:14: sections.s.every: 'deg' is a unit of angle, not of time"),
    ("{every: fast}", "m.yaml:11:14: sections.s.every: 'fast' is not a time"),
    ("{every: 1 s, phase: 2 rad}", "m.yaml:11:26: sections.s.phase: 'rad' is a unit of angle"),
    ("{joint: shoulder, every: 3 s}",
     "m.yaml:11:7: sections.s.joint: section 's' has 'joint' and 'every' together"),
    ("{every: 3 s, direction: both}", "m.yaml:11:19: sections.s.direction: section 's' "
                                      "has 'direction' with 'every'"),
    ("{every: 3 s, angle: 0}", "m.yaml:11:19: sections.s.angle: section 's' has 'angle' "
                               "with 'every'"),
    ("{joint: shoulder, phase: 1 s}", "m.yaml:11:24: sections.s.phase: section 's' has a "
                                      "'phase' but no 'every'"),
    ("{record: [elbow]}", "m.yaml:11:3: sections.s.joint: missing required key 'joint'"),
    ("{every: 1 ms, phase: 1e30 s}", "m.yaml:11:14: sections.s.every: every = 0.001 s is "
                                     "too short for times near 1e+30 s"),
])
def test_a_bad_time_section_is_named_at_its_line_and_column_with_a_remedy(entry, words):
    row = one(f"  s: {entry}")
    assert row.startswith(words), row
    assert "(" in row and row.endswith(")"), row  # the remedy, in brackets


def test_the_remedies_say_what_to_do():
    assert "remove 'every' (and 'phase') for an angle section, or remove 'joint'" in one(
        "  s: {joint: shoulder, every: 3 s}")
    assert "add 'every: T'" in one("  s: {joint: shoulder, phase: 1 s}")
    assert "or give 'every: T' (a period) for a time section" in one("  s: {record: [elbow]}")


def test_a_time_section_loads_in_both_formats_with_its_defaults():
    m = load_model("m.yaml", text=model_text("  s: {every: 9.42477796 s}\n"
                                             "  p: {every: 3 s, phase: 500 ms, record: [elbow]}"))
    s, p = m.sections
    assert (s.is_time, s.every, s.phase, s.record, s.joint) == (
        True, 9.42477796, 0.0, ("shoulder", "elbow"), "")
    assert (p.every, p.phase, p.record) == (3.0, 0.5, ("elbow",))
    two = load_model("models/compound_pendulum.yaml", text=open(
        "models/compound_pendulum.yaml").read().replace(
        "  bottom: {joint: pivot, angle: -90 deg, direction: increasing}",
        "  bottom: {joint: pivot, angle: -90 deg, direction: increasing}\n"
        "  strobe: {every: 0.5 s}"))
    assert two.sections[1].is_time and two.sections[1].record == ("pivot",)
    assert two.sections[0].joint == "pivot" and not two.sections[0].is_time


def test_format_2_refuses_a_time_section_with_a_joint_too():
    text = open("models/compound_pendulum.yaml").read().replace(
        "  bottom: {joint: pivot, angle: -90 deg, direction: increasing}",
        "  bottom: {joint: pivot, every: 1 s}")
    rows = problems(text)
    assert len(rows) == 1 and "sections.bottom.joint: section 'bottom' has 'joint' and " \
        "'every' together" in rows[0], rows


def test_the_time_spec_of_poincare_when():
    assert parse_spec("every 3.0 s phase 0.5 s") == SectionSpec("", every=3.0, phase=0.5)
    assert parse_spec("every 3") == SectionSpec("", every=3.0)
    assert parse_spec(" every 250ms  phase 1 min ") == SectionSpec("", every=0.25, phase=60.0)
    assert parse_spec("shoulder=0:decreasing") == SectionSpec("shoulder", 0.0, "decreasing")
    for bad, words in (("every 0 s", "must be > 0"), ("every 3 deg", "unit of angle"),
                       ("every -2", "must be > 0"), ("every nan", "not a finite"),
                       ("every 1 s phase x", "phase 'x'")):
        with pytest.raises(ValueError, match=words):
            parse_spec(bad)


# -- in the march ---------------------------------------------------------------------------
def test_a_period_on_the_step_grid_gives_the_stored_samples_exactly(tmp_path):
    # 0.03 s = 3 dt, but 0.03 and 3 * 0.01 are different floats: the times are matched to
    # a few ulps; t = 0 is the initial state
    out = run(tmp_path, "  s: {every: 0.03 s}\n  h: {every: 0.5 s, phase: 0.25 s}")
    t, a, w = samples(out)
    st, sa, sw = section(out)
    assert len(st) == 134 and st[0] == 0.0 and st[-1] == pytest.approx(3.99)
    idx = 3 * np.arange(len(st))
    assert_allclose(st, t[idx], rtol=1e-15, atol=0)
    assert_array_equal(sa, a[idx])
    assert_array_equal(sw, w[idx])
    ht, ha, hw = section(out, "h", "shoulder")
    assert_allclose(ht, 0.25 + 0.5 * np.arange(8), rtol=0, atol=1e-15)  # 0.25 … 3.75
    t, a, w = samples(out, "shoulder")
    assert_array_equal(ha, a[25::50]) and assert_array_equal(hw, w[25::50])


def test_the_points_do_not_depend_on_the_output_stride(tmp_path):
    sections = "  s: {every: 0.0123 s, phase: 0.001 s}\n  g: {every: 0.5 s}"
    one, ten = run(tmp_path, sections, name="one"), run(tmp_path, sections, "--every", "10",
                                                        name="ten")
    for name in ("s", "g"):
        for a, b in zip(section(one, name), section(ten, name)):
            assert_array_equal(a, b)


def test_t_start_on_a_section_time_is_recorded_from_the_initial_state(tmp_path):
    out = run(tmp_path, "  s: {every: 0.5 s}\n  p: {every: 0.5 s, phase: 0.2 s}",
              t_start=1.0, t_end=3.0)
    t, a, w = samples(out)
    st, sa, sw = section(out)
    assert_array_equal(st, [1.0, 1.5, 2.0, 2.5, 3.0])  # t_start and t_end both count
    assert sa[0] == a[0] == np.radians(30) and sw[0] == w[0] == 0.0
    assert_array_equal(sa, a[::50])
    pt = section(out, "p")[0]
    assert_allclose(pt, [1.2, 1.7, 2.2, 2.7], rtol=1e-15)


@pytest.mark.parametrize("order", ["2", "4", "6"])
def test_off_the_grid_the_points_are_the_samples_hermite(tmp_path, order):
    # order 2: the cubic Hermite of the samples; 4, 6: the quintic through the interval
    # before too, the marcher's (the first point, at 1 ms in the first step: the cubic)
    out = run(tmp_path, "  s: {every: 0.0123 s, phase: 0.001 s}", "--order", order)
    st, sa, sw = section(out)
    assert len(st) == 326 and st[0] == pytest.approx(0.001)
    res = ok("poincare", out, "--when", "every 0.0123 s phase 1 ms", "--record", "elbow",
             "-o", tmp_path / "p.png", "--csv", tmp_path / "p.csv")
    assert "326 points" in res
    assert ("cubic Hermite" if order == "2" else "quintic Hermite") in res
    rows = np.loadtxt(tmp_path / "p.csv", delimiter=",", skiprows=1)
    assert_allclose(rows[:, 0], st, rtol=1e-15)
    assert_allclose(rows[:, 1], sa, rtol=0, atol=1e-13)
    assert_allclose(rows[:, 2], sw, rtol=0, atol=1e-12)


def test_the_points_converge_to_the_reference_at_second_order(tmp_path):
    sections = "  s: {every: 0.0123 s, phase: 0.001 s}\n  g: {every: 0.25 s}"
    ref = run(tmp_path, sections, "--method", "reference", "--rtol", "1e-12", name="ref")
    errors = []
    for dt in (0.004, 0.002):
        out = run(tmp_path, sections, name=f"hwp{dt}", dt=dt)
        for name in ("s", "g"):
            t, a, w = section(out, name)
            rt, ra, rw = section(ref, name)
            assert_allclose(t, rt, rtol=1e-15, atol=0)
            err = max(np.abs(a - ra).max(), np.abs(w - rw).max())
            assert err < 1e-4
            if name == "s":
                errors.append(err)
    assert 3.5 < errors[0] / errors[1] < 4.5  # HWP's second order, not the section's


def test_the_reference_takes_its_points_at_the_exact_times(tmp_path):
    ref = run(tmp_path, "  g: {every: 0.25 s}", "--method", "reference", name="ref")
    t, a, w = samples(ref)
    gt, ga, gw = section(ref, "g")
    assert_array_equal(gt, 0.25 * np.arange(17))
    assert_allclose(ga, a[::25], rtol=0, atol=1e-12)  # the dense output at the samples
    assert_allclose(gw, w[::25], rtol=0, atol=1e-11)


def test_chunks_buffers_and_a_resume_give_identical_points(tmp_path, monkeypatch):
    # a period of 0.37 s with 37-sample chunks puts section times on the chunk boundaries;
    # a period under dt (several points a step) with a crossing buffer of 5 fills it
    sections = "  s: {every: 0.37 s}\n  f: {every: 0.0031 s, phase: 0.0005 s}"
    whole = run(tmp_path, sections, name="whole")
    from mbsim.solver import driver, hwp

    monkeypatch.setattr(driver, "CHUNK_MAX_SAMPLES", 37)
    monkeypatch.setattr(hwp, "CROSSING_BUFFER", 5)
    chunked = run(tmp_path, sections, name="chunked")
    path = tmp_path / "resumed.yaml"
    path.write_text(model_text(sections))
    from _models import interrupted_run

    resumed = str(tmp_path / "resumed.h5")
    interrupted_run(resumed, load_model(path))
    with h5py.File(resumed, "r") as f:
        assert f.attrs["status"] == "interrupted" and f["time"].shape[0] == 38
    ok("run", "--resume", resumed, "-q")
    for other in (chunked, resumed):
        for name, joint in (("s", "elbow"), ("s", "shoulder"), ("f", "elbow")):
            for a, b in zip(section(whole, name, joint), section(other, name, joint)):
                assert_array_equal(a, b)
    assert len(section(whole, "s")[0]) == 11 and len(section(whole, "f")[0]) == 1291


# -- after the run ----------------------------------------------------------------------------
def test_poincare_plots_a_recorded_time_section_and_info_describes_it(tmp_path):
    out = run(tmp_path, "  s: {every: 0.5 s, phase: 0.25 s, record: [elbow]}")
    text = ok("poincare", out, "-o", tmp_path / "map.png", "--csv", tmp_path / "map.csv")
    assert "8 points (section 's': every 0.5 s (phase 0.25 s), located during the run)" in text
    assert (tmp_path / "map.png").stat().st_size > 1000
    rows = np.loadtxt(tmp_path / "map.csv", delimiter=",", skiprows=1)
    assert rows.shape == (8, 3)
    info = ok("info", out)
    assert "section  s: every 0.5 s (phase 0.25 s), records elbow: 8 points" in info
    import json

    facts = json.loads(ok("info", out, "--json"))
    assert facts["sections"]["s"] == dict(every=0.5, phase=0.25, record=["elbow"], points=8)


def test_after_the_fact_refuses_samples_further_apart_than_the_period(tmp_path):
    out = run(tmp_path, "  s: {every: 0.5 s}", "--every", "60")  # samples 0.6 s apart
    fails("poincare", out, "--when", "every 0.5 s", "-o", tmp_path / "x.png",
          words=("up to 0.6 s apart", "more than the period 0.5 s", "--every 50 or less"))
    assert not (tmp_path / "x.png").exists()
    ok("poincare", out, "--when", "every 0.6 s", "-o", tmp_path / "y.png")  # one per period
    ok("poincare", out, "-o", tmp_path / "z.png")  # the recorded one: exact at any stride


def test_a_period_under_dt_warns_and_one_of_too_many_points_a_step_is_refused(tmp_path):
    m = load_model("m.yaml", text=model_text("  s: {every: 0.004 s}"))
    (w,) = [p.format() for p in m.warnings]
    assert w.startswith("m.yaml:11:14: sections.s.every: warning: every = 0.004 s is "
                        "shorter than dt = 0.01 s"), w
    from mbsim.solver.hwp import HWPMarcher

    with pytest.raises(MbsimError, match=r"sections.s.every: section 's' \(every 1e-08 s\) "
                                         r"would put about 1,000,001 points in each step"):
        HWPMarcher(load_model("m.yaml", text=model_text("  s: {every: 1e-8 s}")))
