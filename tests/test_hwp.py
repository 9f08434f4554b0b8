"""The HWP marcher against references it did not produce: the minimum-coordinate ODE
(scipy, tight), closed-form periods and conservation laws."""
from __future__ import annotations

import math
import os
import subprocess
import sys

import numpy as np
import pytest

from _models import run_marcher, seed_double_pendulum, single_pendulum, tree_model
from mbsim.assembly.compact import energy
from mbsim.assembly.graph import build
from mbsim.model.types import Section
from mbsim.solver.base import Chunk
from mbsim.solver.base import step_count
from mbsim.solver.hwp import HWPMarcher
from mbsim.solver.reference import ReferenceMarcher

G = 9.807
SEC = Section("right-to-left", "j0", 0.0, "decreasing", ("j1",))


def run_all(marcher, n=100_000):
    """Concatenate the chunks and crossings of a whole run."""
    cat, crossings, st = run_marcher(marcher, n)
    cr_t = np.concatenate([c.time for c in crossings])
    cr_a = np.concatenate([c.angle for c in crossings])
    cr_w = np.concatenate([c.rate for c in crossings])
    return cat, (cr_t, cr_a, cr_w), st


def rms_position_error(a: Chunk, b: Chunk) -> np.ndarray:
    """RMS over time of |Δr| per body, on a common time grid."""
    np.testing.assert_allclose(a.time, b.time, rtol=0, atol=1e-9)
    return np.sqrt(np.mean(np.sum((a.position - b.position) ** 2, axis=-1), axis=0))


@pytest.fixture(scope="module")
def seed_500():
    """The seed nonlinear case over 500 s: HWP at dt 0.01 and the ODE at rtol 1e-12."""
    model = seed_double_pendulum(t_end=500.0, dt=0.01, sections=(SEC,))
    hwp = run_all(HWPMarcher(model))
    ref = run_all(ReferenceMarcher(model, rtol=1e-12))
    return model, hwp, ref


def test_seed_nonlinear_rms_error_against_ode(seed_500):
    _, (h, _, st), (r, _, _) = seed_500
    assert st.state == "finished"
    err = rms_position_error(h, r)
    # the paper reports L2 norms < 0.004 (upper) and < 0.02 (lower) over 500 s
    assert err[0] <= 0.02 and err[1] <= 0.02, err
    assert err.max() > 1e-6  # a real comparison of two different methods


def test_seed_nonlinear_energy_and_constraints(seed_500):
    model, (h, _, _), _ = seed_500
    g = build(model)
    e = energy(g, h.position, h.velocity)[2]
    assert np.max(np.abs(e - e[0])) / abs(e[0]) <= 1e-11
    assert h.violation.max() <= 1e-11  # m, rods of 5 m and 2 m
    assert np.all(h.iterations[1:] >= 1)


def test_sections_agree_with_ode(seed_500):
    _, (_, (ht, ha, hw), _), (_, (rt, ra, rw), _) = seed_500
    assert len(ht) == len(rt) > 90
    # a crossing time is a property of the trajectory: errors of O(dt²) of the period
    assert np.max(np.abs(ht - rt)) < 0.05
    wrap = lambda a: (a + np.pi) % (2 * np.pi) - np.pi  # noqa: E731
    assert np.max(np.abs(wrap(ha[:, 1] - ra[:, 1]))) < 0.02


def test_multipliers_match_the_continuous_ones(seed_500):
    """λ of a step approximates the continuous multiplier at the step's midpoint; μ → 0."""
    _, (h, _, _), _ = seed_500
    mid = h.time[1:2001] - 0.005
    model = seed_double_pendulum(t_end=20.0, dt=0.005)  # samples at the HWP midpoints
    ref, _, _ = run_all(ReferenceMarcher(model, rtol=1e-12))
    idx = np.searchsorted(ref.time, mid - 1e-9)
    np.testing.assert_allclose(ref.time[idx], mid, atol=1e-9)
    lam_err = np.abs(h.lam[1:2001] - ref.lam[idx])
    assert lam_err.max() < 1e-3 * np.abs(ref.lam).max()
    assert np.abs(h.mu[1:]).max() < 1e-4  # kg; zero in the continuous problem


def test_second_order_convergence():
    """Error against dt over 4.86 s (the paper's Fig. 6) falls at second order."""
    dts = [0.04, 0.02, 0.01, 0.005]
    errs = []
    for dt in dts:
        model = seed_double_pendulum(t_end=4.86, dt=dt)
        h, _, _ = run_all(HWPMarcher(model))
        r, _, _ = run_all(ReferenceMarcher(model, rtol=1e-13))
        errs.append(rms_position_error(h, r).max())
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all((orders > 1.8) & (orders < 2.2)), (errs, orders)


@pytest.mark.parametrize("angles", [(30.0, 30.0), (90.0, 90.0)], ids=["nonlinear", "chaotic"])
def test_energy_over_a_long_run(angles):
    """Quadratic constraints and constant gravity: energy is conserved to the tolerance."""
    model = seed_double_pendulum(angles=np.radians(angles), t_end=5000.0, dt=0.01, every=100)
    g = build(model)
    h, _, st = run_all(HWPMarcher(model))
    assert st.state == "finished" and h.time[-1] == 5000.0
    e = energy(g, h.position, h.velocity)[2]
    assert np.max(np.abs(e - e[0])) / abs(e[0]) <= 1e-10
    # constraints stay at round-off with no secular growth
    assert h.violation.max() <= 1e-10
    assert h.violation[-50:].max() <= 10 * max(h.violation[1:51].max(), 1e-13)


def test_small_angle_period():
    theta0, L = 0.01, 1.0
    exact = 2 * math.pi * math.sqrt(L / G) * (1 + theta0 ** 2 / 16)
    errors = []
    for dt in (0.02, 0.01):
        model = single_pendulum(length=L, angle=theta0, t_end=30.0, dt=dt,
                                sections=(Section("up", "j0", 0.0, "increasing", ("j0",)),))
        _, (ct, _, _), _ = run_all(HWPMarcher(model))
        period = np.mean(np.diff(ct))
        errors.append(abs(period - exact) / exact)
    # the midpoint-like scheme lengthens the period by (ω dt)²/12
    omega = math.sqrt(G / L)
    assert errors[1] < 2 * (omega * 0.01) ** 2 / 12
    assert 3.5 < errors[0] / errors[1] < 4.5


def test_stored_stride_does_not_change_results():
    base = dict(t_end=200.0, dt=0.01, sections=(SEC,))
    a, (at, aa, aw), _ = run_all(HWPMarcher(seed_double_pendulum(every=1, **base)))
    b, (bt, ba, bw), _ = run_all(HWPMarcher(seed_double_pendulum(every=100, **base)))
    np.testing.assert_array_equal(at, bt)
    np.testing.assert_array_equal(aa, ba)
    np.testing.assert_array_equal(a.position[::100], b.position)
    assert len(b) == 201 and b.time[-1] == 200.0


def test_chunks_are_seamless():
    model = seed_double_pendulum(t_end=10.0, dt=0.01, sections=(SEC,))
    whole, (wt, _, _), _ = run_all(HWPMarcher(model))
    pieces, (pt, _, _), _ = run_all(HWPMarcher(model), n=37)
    np.testing.assert_array_equal(whole.position, pieces.position)
    np.testing.assert_array_equal(wt, pt)


def test_last_step_lands_on_t_end():
    n, last = step_count(0.0, 1.005, 0.01)
    assert n == 101 and abs(last - 0.005) < 1e-12
    assert step_count(0.0, 1.0, 0.01) == (100, pytest.approx(0.01))
    model = seed_double_pendulum(t_end=1.005, dt=0.01, every=10)
    h, _, _ = run_all(HWPMarcher(model))
    assert h.time[-1] == 1.005 and np.allclose(h.time[:-1], np.arange(11) * 0.1)


def test_branched_tree_against_ode():
    model = tree_model([2.0, 0.5, 3.0], [1.5, 0.7, 2.0], [-1, 0, 0], [0.3, -1.2, 2.0],
                       [0.5, -1.0, 0.2], gravity=(1.0, -9.0), pivot=(0.7, -0.4),
                       t_end=3.0, dt=0.001)
    h, _, _ = run_all(HWPMarcher(model))
    r, _, _ = run_all(ReferenceMarcher(model, rtol=1e-12))
    assert rms_position_error(h, r).max() < 1e-4
    g = build(model)
    e = energy(g, h.position, h.velocity)[2]
    assert np.max(np.abs(e - e[0])) / abs(e[0]) < 1e-11


def test_newton_failure_is_reported_with_time_and_remedy():
    model = seed_double_pendulum(t_end=1.0, dt=0.01).with_simulation(max_iterations=1)
    m = HWPMarcher(model)
    ch, _, st = m.advance(1000)
    assert st.state == "failed" and st.code == "newton-maxiter"
    assert "t = 0 s" in st.message and "step 1 of 100" in st.message
    assert "simulation.dt" in st.remedy
    assert len(ch) == 0


def test_tolerance_below_roundoff_stops_cleanly():
    model = seed_double_pendulum(t_end=1.0, dt=0.01).with_simulation(tolerance=1e-18)
    m = HWPMarcher(model)
    _, _, st = m.advance(1000)
    assert st.state == "finished"
    assert m.counters["roundoff_steps"] > 0
    assert m.counters["max_iterations"] < model.simulation.max_iterations


def test_runs_without_jit():
    """NUMBA_DISABLE_JIT=1 still runs everything, and the compiled kernels agree with it."""
    code = ("import sys, numpy as np; sys.path.insert(0, 'tests');"
            "from _models import seed_double_pendulum;"
            "from mbsim.solver.hwp import HWPMarcher;"
            "ch, cr, st = HWPMarcher(seed_double_pendulum(t_end=0.2, dt=0.01)).advance(100);"
            "np.save(sys.argv[1], ch.position)")
    out = {}
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    for jit in ("0", "1"):
        path = os.path.join(os.environ.get("TMPDIR", "/tmp"), f"mbsim_jit{jit}_{os.getpid()}.npy")
        env = dict(os.environ, NUMBA_DISABLE_JIT=jit)
        subprocess.run([sys.executable, "-c", code, path], check=True, env=env, cwd=root)
        out[jit] = np.load(path)
        os.remove(path)
    np.testing.assert_allclose(out["0"], out["1"], rtol=0, atol=1e-12)


def test_substepping_rescues_steps_newton_cannot_take():
    """At dt = 0.5 the chaotic case's Newton fails on many steps; halving rescues them."""
    model = seed_double_pendulum(angles=np.radians([90.0, 90.0]), t_end=20.0, dt=0.5)
    m = HWPMarcher(model)
    h, _, st = run_all(m)
    assert st.state == "finished", st.message
    assert m.counters["substepped_steps"] > 0
    assert m.counters["substeps"] >= 2 * m.counters["substepped_steps"]
    assert np.allclose(np.diff(h.time), 0.5)  # it carries on at the user's dt
    e = energy(build(model), h.position, h.velocity)[2]
    assert np.max(np.abs(e - e[0])) / abs(e[0]) < 1e-8


def test_failure_after_substepping_says_so():
    model = seed_double_pendulum(t_end=1.0, dt=0.01).with_simulation(max_iterations=1)
    m = HWPMarcher(model)
    _, _, st = m.advance(10)
    assert st.state == "failed" and "64 sub-steps" in st.message
    assert m.counters["substepped_steps"] == 1


@pytest.mark.parametrize("dt", [0.01, 0.1])
def test_whirling_start_keeps_every_turn(dt):
    """No gravity, 50 rad/s: a uniform discrete rotation, even at 5 rad per step."""
    model = single_pendulum(rate=50.0, gravity=(0.0, 0.0), t_end=2.0, dt=dt)
    h, _, st = run_all(HWPMarcher(model))
    assert st.state == "finished"
    inc = np.diff(h.angle[:, 0])
    assert np.all(inc > 0) and np.ptp(inc) < 1e-9
    np.testing.assert_allclose(h.rate[:, 0], 50.0, rtol=1e-9)
    # the midpoint-type scheme turns by 2 atan(ω dt / 2) per step
    np.testing.assert_allclose(inc, 2 * np.arctan(50.0 * dt / 2), rtol=1e-9)


def test_extreme_mass_ratio_completes_and_matches_the_ode():
    """A 2e6 kg bob under a 2 kg one: the attainable accuracy is set by conditioning."""
    model = tree_model([2.0, 2e6], [5.0, 2.0], [-1, 0], np.radians([30.0, 30.0]),
                       t_end=10.0, dt=0.002)
    m = HWPMarcher(model)
    h, _, st = run_all(m)
    assert st.state == "finished", st.message
    assert m.counters["roundoff_steps"] > 0  # stopped at the floor, counted, not looped
    r, _, _ = run_all(ReferenceMarcher(model, rtol=1e-11))
    assert rms_position_error(h, r).max() < 1e-4
    e = energy(build(model), h.position, h.velocity)[2]
    assert np.max(np.abs(e - e[0])) / abs(e[0]) < 1e-11


@pytest.mark.parametrize("compact", [False, True])
def test_a_step_the_elimination_plan_fails_on_is_retried_with_the_pivoting_lu(compact):
    """A plan whose first pivot is a structural zero fails on every step; each step is then
    solved with the dense pivoting LU, counted, and the run is the same (also with the
    factors kept compact, as for a large model, whose steps need the array cleared after
    each fallback)."""
    from dataclasses import replace

    from mbsim.assembly import elimination

    model = seed_double_pendulum(t_end=0.5)
    ref, _, _ = run_all(HWPMarcher(model))
    m = HWPMarcher(model)
    g = m.graph
    p = elimination.plan(g)
    bad = p.pcol.copy()
    k = int(np.flatnonzero(p.pcol == g.lam(1))[0])
    bad[0], bad[k] = bad[k], bad[0]  # δρ of the lower bob on λ of its hinge: always 0
    p = replace(p, pcol=bad, zrow=np.append(p.zrow, p.prow[0]),
                zcol=np.append(p.zcol, bad[0]))
    m.plan = (elimination.compacted(p) if compact else p).arrays()
    assert (m.plan[12].shape[0] > 0) == compact
    h, _, st = run_all(m)
    assert st.state == "finished", st.message
    assert m.counters["pivoted_steps"] == m.counters["steps"] == 50
    assert m.counters["substepped_steps"] == 0
    np.testing.assert_allclose(h.position, ref.position, rtol=0, atol=1e-12)


def test_a_200_link_chain_keeps_its_newton_work_per_step(tmp_path):
    """Issue 15's measure, kept from growing: the 200-link chain of `mbsim new chain` at
    dt 0.01 (tension waves at the top near ωΔt ≈ 1, where the polynomial predictor starts
    ~1e-2 off, derivation §19) takes 5.24 Newton iterations and 1.86 Jacobians a step over its
    first 50 steps, with the rods at round-off."""
    from mbsim.model.loader import load_model
    from mbsim.model.starter import chain_text

    path = tmp_path / "chain200.yaml"
    path.write_text(chain_text(200))
    mk = HWPMarcher(load_model(str(path)).with_simulation(dt=0.01, t_end=0.5))
    mk.initial_sample()
    _, _, st = mk.advance(1000)
    c = mk.counters
    assert st.done and c["steps"] == 50
    assert c["iterations"] / c["steps"] <= 5.5
    assert c["jacobians"] / c["steps"] <= 2.0
    assert c["max_violation"] < 1e-12
