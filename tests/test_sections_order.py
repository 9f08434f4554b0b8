"""Section points at the scheme's order: HWP ``--order 4|6`` locates its sections on the
quintic Hermite through the step and the one before it (:func:`mbsim.kernels.hermite.hermite5`,
O(h⁶)), so a section point is as accurate as the trajectory; the cubic's O(h⁴) was not.

(a) the seed's chaotic double pendulum at order 6: its first 20 section points against the
reference ODE (DOP853 at rtol 1e-13, crossings on its dense output); (b) the points converge
at the scheme's order, an angle section and a time section; (c) after the fact, a file stored
every step gives the run's own points to round-off (:mod:`mbsim.post.sections` reads a run of
order 4 or 6 on the same quintic).
"""
from __future__ import annotations

import os

import numpy as np
import pytest

from mbsim.model.loader import load_model
from mbsim.model.types import Section, replace
from mbsim.post import sections as post
from mbsim.post.sections import SectionSpec, recorded_section, section_after_the_fact
from mbsim.results.reader import open_results
from mbsim.results.writer import ResultsWriter
from mbsim.solver.driver import simulate

MODELS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "models")
PERIOD = 2.4572956  # s, models/driven_pendulum.yaml's drive and its section 'strobe'


class Points:
    """A sink keeping the run's section points (every joint's angle and rate)."""

    def __init__(self):
        self.t, self.angle, self.rate = [], [], []

    def append(self, chunk, energy, crossings, checkpoint=None):
        if len(crossings):
            self.t.append(crossings.time)
            self.angle.append(crossings.angle)
            self.rate.append(crossings.rate)

    def arrays(self):
        return np.concatenate(self.t), np.vstack(self.angle), np.vstack(self.rate)


def model(name, t_end, dt=None, sections=None):
    m = load_model(os.path.join(MODELS, name))
    m = m.with_simulation(t_end=t_end, dt=m.simulation.dt if dt is None else dt)
    m = m.with_output(every=1000)  # the points only: they are found in every step
    return m if sections is None else replace(m, sections=sections)


def points(m, method="hwp", **options):
    """(time, angle, rate) of the run's section points; a joint's column as in the model."""
    sink = Points()
    summary = simulate(m, sink, method=method, **options)
    assert summary.status.state == "finished", summary.status
    return sink.arrays()


def reference(m):
    return points(m, "reference", rtol=1e-13)


# -- (a) the chaotic case, point by point ------------------------------------------------------
CHAOTIC = "double_pendulum_chaotic.yaml"
T_CHAOTIC = 110.0  # s: 20 crossings of its section (shoulder decreasing through 0)
DT_CHAOTIC = 0.01  # s: at 0.02 the 20th point is 1.3e-7 rad off (×64 = 2⁶, the chaos)


@pytest.fixture(scope="module")
def chaotic_file(tmp_path_factory):
    """The chaotic case at order 6, dt 0.01 s, every step stored (ResultsWriter), with a
    time section too whose first time (4 ms) falls in the first step."""
    m = model(CHAOTIC, T_CHAOTIC, DT_CHAOTIC).with_output(every=1)
    strobe = Section("strobe", "", 0.0, "both", ("shoulder", "elbow"), every=0.731,
                     phase=0.004)
    m = replace(m, sections=m.sections + (strobe,))
    path = str(tmp_path_factory.mktemp("order") / "chaotic6.h5")
    with ResultsWriter(path, m, method="hwp", settings={"order": "6"}) as w:
        s = simulate(m, w, method="hwp", order="6")
        w.finish("complete", "run complete", s.as_dict())
    return path


def test_the_chaotic_case_at_order_6_gives_its_first_20_points_to_1e_8(chaotic_file):
    """The model's own section (right-to-left, recording the elbow) at order 6 and
    dt = 0.01 s: its first 20 points agree with the reference's in time and in the elbow's
    angle to ≤ 1e-8 (measured: angle 2.3e-9 rad, the 20th point, the first 19 ≤ 1.2e-10;
    time 6.7e-10 s; rate 3.0e-9 rad/s). The reference at rtol 1e-13 is itself ~2e-10 rad from
    the one at 2.2e-14 at the 20th point."""
    rt, ra, rw = reference(model(CHAOTIC, T_CHAOTIC))
    elbow = [j.name for j in model(CHAOTIC, 1.0).joints].index("elbow")
    with open_results(chaotic_file) as res:
        assert res.order() == 6
        run = recorded_section(res, "right-to-left")
    assert len(run) >= 20 and len(rt) >= 20
    dt = np.abs(run.time[:20] - rt[:20])
    da = np.abs(run.angle_of["elbow"][:20] - ra[:20, elbow])
    dw = np.abs(run.rate_of["elbow"][:20] - rw[:20, elbow])
    assert dt.max() <= 1e-8 and da.max() <= 1e-8, (dt, da)
    assert dw.max() <= 1e-7, dw
    assert da[:19].max() <= 1e-9, da  # the 20th is where the chaos has grown it most


# -- (c) after the fact on the same file ---------------------------------------------------
def test_after_the_fact_on_a_file_of_order_6_gives_the_runs_points(chaotic_file):
    """Stored every step, the quintic through the samples is the marcher's: every point of
    both sections to round-off (measured: 1.4e-14 s, 1.1e-16 rad, 4.4e-12 rad/s; the
    slope's h·w/h rounds with t_{i+1} − t_i ≠ dt). The cubic, which an order-2 file is read
    on, puts the crossings 2.2e-9 s away. The strobe's first time, in the first step, is
    on the cubic in both."""
    with open_results(chaotic_file) as res:
        assert post.located_on(res) == post.QUINTIC
        run = recorded_section(res, "right-to-left")
        late = section_after_the_fact(res, SectionSpec("shoulder", 0.0, "decreasing"),
                                      ["elbow"])
        strobe = recorded_section(res, "strobe")
        late_strobe = section_after_the_fact(res, SectionSpec("", every=0.731, phase=0.004),
                                             ["shoulder", "elbow"])
        t, c = res.time, res.coordinate("shoulder")
        cubic = post.find_crossings(t, c.values, c.rate, late.spec)  # as for order 2
    assert len(late) == len(run) >= 20 and late.interpolant == post.QUINTIC
    np.testing.assert_allclose(late.time, run.time, rtol=0, atol=1e-12)
    np.testing.assert_allclose(late.angle_of["elbow"], run.angle_of["elbow"], rtol=0,
                               atol=1e-13)
    np.testing.assert_allclose(late.rate_of["elbow"], run.rate_of["elbow"], rtol=0,
                               atol=3e-11)
    assert np.abs(t[cubic[0]] + cubic[1] - run.time).max() > 1e-10  # the cubic is not it
    assert len(late_strobe) == len(strobe) == 151 and late_strobe.time[0] == 0.004
    np.testing.assert_allclose(late_strobe.time, strobe.time, rtol=1e-15, atol=0)
    for j in ("shoulder", "elbow"):
        np.testing.assert_allclose(late_strobe.angle_of[j], strobe.angle_of[j], rtol=0,
                                   atol=1e-12)
        np.testing.assert_allclose(late_strobe.rate_of[j], strobe.rate_of[j], rtol=0,
                                   atol=3e-11)


# -- (b) convergence at the scheme's order -------------------------------------------------
def slopes(make, column, orders_dts):
    """Per order, log2 of the error ratio between dt and dt/2 of the time and the angle
    and rate of joint ``column`` at the section points, against the reference."""
    rt, ra, rw = reference(make(None))
    found = {}
    for order, (dt, half) in orders_dts.items():
        errors = []
        for step in (dt, half):
            t, a, w = points(make(step), order=order)
            assert len(t) == len(rt)
            errors.append([np.abs(t - rt).max(), np.abs(a[:, column] - ra[:, column]).max(),
                           np.abs(w[:, column] - rw[:, column]).max()])
        e = np.array(errors)
        with np.errstate(invalid="ignore"):  # a time section's times: 0/0
            found[order] = (np.log2(e[0] / e[1]), e[1])
    return found


def check(found, time_section):
    for order, (slope, err) in found.items():
        p = int(order)
        if not time_section:  # a time section's times are exact
            assert abs(slope[0] - p) <= 0.3, (order, slope, err)
        assert abs(slope[1] - p) <= 0.3, (order, slope, err)
        # the quintic's slope is O(h⁵): the rate at a point between step ends, order 5
        assert min(p, 5) - 0.5 <= slope[2] <= p + 0.3, (order, slope, err)


def test_an_angle_section_converges_at_the_schemes_order():
    """The double pendulum's section over 30 s (6 points), dt 0.04 and 0.02 s: slopes 4.00
    (time, angle), 3.98 (rate) at order 4; at order 6 6.09 (time), 6.03 (angle), 5.17
    (rate); errors at 0.02 s: 1.1e-7 rad (order 4), 4.0e-11 rad (order 6)."""
    def make(dt):
        return model("double_pendulum.yaml", 30.0, dt)

    check(slopes(make, 1, {"4": (0.04, 0.02), "6": (0.04, 0.02)}), False)


def test_a_time_section_converges_at_the_schemes_order():
    """The driven pendulum's stroboscopic section over four drive periods (dt 0.04 and
    0.02 s, off the period: the points are between step ends): the angle's slope 4.00 at
    order 4, 5.95 at order 6 (the rate's 3.99, 5.06); errors at 0.02 s: 1.1e-5 rad (order 4),
    2.5e-8 rad (order 6)."""
    def make(dt):
        return model("driven_pendulum.yaml", 4 * PERIOD + 0.1, dt)

    check(slopes(make, 0, {"4": (0.04, 0.02), "6": (0.04, 0.02)}), True)


def test_after_the_fact_on_sparse_samples_of_order_6_is_at_the_runs_accuracy(tmp_path):
    """Stored every 4th step (dt 0.01 s), the quintic through two sample intervals 0.04 s
    long puts the double pendulum's section points within 1e-9 of the reference (measured
    5.1e-11 s, 1.9e-10 rad: the elbow's angle); the cubic of the same samples, as read for
    order 2, is 90× further and more (1.8e-8 s, 7.7e-8 rad)."""
    m = model("double_pendulum.yaml", 30.0, 0.01).with_output(every=4)
    path = str(tmp_path / "sparse6.h5")
    with ResultsWriter(path, m, method="hwp", settings={"order": "6"}) as w:
        s = simulate(m, w, method="hwp", order="6")
        w.finish("complete", "run complete", s.as_dict())
    rt, ra, _ = reference(model("double_pendulum.yaml", 30.0))
    spec = SectionSpec("shoulder", 0.0, "decreasing")
    with open_results(path) as res:
        late = section_after_the_fact(res, spec, ["elbow"])
        t, c, e = res.time, res.coordinate("shoulder"), res.coordinate("elbow")
        i, si = post.find_crossings(t, c.values, c.rate, spec)  # the cubic
        cubic = post.interpolate_at(t, e.values, e.rate, i, si)[0]
    assert len(late) == len(rt) == len(i) == 6
    errors = (np.abs(late.time - rt).max(), np.abs(late.angle_of["elbow"] - ra[:, 1]).max())
    assert max(errors) <= 1e-9, errors
    cubic_errors = (np.abs(t[i] + si - rt).max(), np.abs(cubic - ra[:, 1]).max())
    assert min(cubic_errors) >= 30 * max(errors), (errors, cubic_errors)
