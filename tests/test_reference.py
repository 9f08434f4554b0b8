"""The reference marcher (minimum-coordinate tree ODE) against known answers."""
from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from scipy.special import ellipk

from _models import G, run_marcher, section, seed_double_pendulum, single_pendulum, tree_model
from mbsim.errors import MbsimError
from mbsim.kernels.tree_ode import (
    tree_generalized_force_numpy,
    tree_mass_matrix_numpy,
    tree_rhs,
    tree_rhs_numpy,
    tree_samples,
    tree_samples_numpy,
)
from mbsim.model.types import Body
from mbsim.solver.base import FAILED, FINISHED, RUNNING, Chunk
from mbsim.solver.reference import ReferenceMarcher, tree_arrays

RNG = np.random.default_rng(20240601)


def run(marcher: ReferenceMarcher, n: int = 1000):
    """Run to the end; return the concatenated chunk (initial sample first) and crossings."""
    chunk, crossings, status = run_marcher(marcher, n)
    assert status.state == FINISHED, status
    return chunk, crossings


def energy(model, chunk: Chunk) -> np.ndarray:
    """Total energy (n,) from body positions and velocities: T + V, V = −Σ m g·r."""
    m = np.array([b.mass for b in model.bodies])
    kinetic = 0.5 * np.einsum("b,nbx,nbx->n", m, chunk.velocity, chunk.velocity)
    potential = -np.einsum("b,nbx,x->n", m, chunk.position, np.asarray(model.gravity))
    return kinetic + potential


def eq13(y: np.ndarray, m1=2.0, m2=1.0, l1=5.0, l2=2.0, g=G) -> np.ndarray:
    """The seed paper's Eq. (13), written out literally and solved for ω̇."""
    th1, th2, w1, w2 = y
    c, s = np.cos(th1 - th2), np.sin(th1 - th2)
    a = np.array([[(m1 + m2) * l1**2, m2 * l1 * l2 * c],
                  [m2 * l1 * l2 * c, m2 * l2**2]])
    b = np.array([-m2 * l1 * l2 * w2**2 * s - g * (m1 + m2) * l1 * np.sin(th1),
                  m2 * l1 * l2 * w1**2 * s - g * m2 * l2 * np.sin(th2)])
    return np.concatenate([[w1, w2], np.linalg.solve(a, b)])


def branched(**kw):
    """b0 on ground carries b1 and b2; b3 hangs from b1."""
    return tree_model([1.5, 1.0, 0.7, 0.4], [1.0, 0.8, 1.2, 0.5], [-1, 0, 0, 1],
                      [0.9, -0.4, 1.7, 2.5], [0.3, -1.0, 0.5, 2.0], **kw)


# -- the ODE itself ------------------------------------------------------------------------
def test_rhs_is_eq13_for_the_double_pendulum():
    tree = tree_arrays(seed_double_pendulum())
    for _ in range(50):
        y = np.concatenate([RNG.uniform(-np.pi, np.pi, 2), RNG.uniform(-3, 3, 2)])
        np.testing.assert_allclose(tree_rhs(y, *tree.rhs_args()), eq13(y), rtol=1e-12,
                                   atol=1e-12)


@pytest.mark.parametrize("model", [seed_double_pendulum(), branched(gravity=(3.0, -8.0))])
def test_kernels_match_numpy_twins(model):
    tree = tree_arrays(model)
    n = len(model.joints)
    ys = np.concatenate([RNG.uniform(-4, 4, (20, n)), RNG.uniform(-3, 3, (20, n))], axis=1)
    for y in ys:
        np.testing.assert_allclose(tree_rhs(y, *tree.rhs_args()),
                                   tree_rhs_numpy(y, *tree.rhs_args()), rtol=1e-11, atol=1e-11)
    for fast, slow in zip(tree_samples(ys, *tree.sample_args()),
                          tree_samples_numpy(ys, *tree.sample_args())):
        np.testing.assert_allclose(fast, slow, rtol=1e-11, atol=1e-11)


def test_table2_natural_frequencies():
    """Linearised at θ = 0: the seed paper's 2.94 and 1.29 rad/s."""
    tree = tree_arrays(seed_double_pendulum())
    zero = np.zeros(2)
    mass = tree_mass_matrix_numpy(zero, tree.ancestor, tree.subtree_mass, tree.length)
    h = 1e-6
    stiffness = -np.column_stack([
        (tree_generalized_force_numpy(h * e, tree.subtree_mass, tree.length, tree.gravity)
         - tree_generalized_force_numpy(-h * e, tree.subtree_mass, tree.length, tree.gravity))
        / (2 * h) for e in np.eye(2)])
    omega = np.sqrt(np.sort(np.linalg.eigvals(np.linalg.solve(mass, stiffness)).real))
    np.testing.assert_allclose(omega, [1.29, 2.94], atol=0.01)


# -- known answers -------------------------------------------------------------------------
def periods(model) -> np.ndarray:
    marcher = ReferenceMarcher(model)
    _, found = run(marcher)
    t = np.concatenate([c.time for c in found])
    assert np.all(np.concatenate([c.rate[:, 0] for c in found]) > 0)  # all "increasing"
    return np.diff(t)


def test_small_angle_period_from_sections():
    model = single_pendulum(angle=0.01, t_end=20.5, dt=0.01, every=100,
                            sections=[section(direction="increasing")])
    period = periods(model)
    assert len(period) == 9
    np.testing.assert_allclose(period, 2 * np.pi * np.sqrt(1.0 / G), rtol=1e-4)


def test_large_amplitude_period_is_elliptic():
    theta0 = np.radians(60)
    model = single_pendulum(angle=theta0, length=1.0, t_end=20.0, dt=0.01, every=50,
                            sections=[section(angle=2 * np.pi, direction="increasing")])
    exact = 4 * ellipk(np.sin(theta0 / 2) ** 2) / np.sqrt(G / 1.0)
    period = periods(model)
    assert len(period) >= 6
    np.testing.assert_allclose(period, exact, rtol=1e-8)


def test_energy_of_the_seed_nonlinear_case_is_conserved():
    model = seed_double_pendulum(t_end=100.0, dt=0.01, every=10)
    chunk, _ = run(ReferenceMarcher(model, rtol=1e-12))
    e = energy(model, chunk)
    drift = np.max(np.abs(e - e[0])) / abs(e[0])
    assert drift < 1e-9, drift


def test_branched_tree_runs_and_conserves_energy():
    model = branched(t_end=20.0, dt=0.01, every=5, gravity=(2.0, -9.0))
    chunk, _ = run(ReferenceMarcher(model))
    e = energy(model, chunk)
    assert np.max(np.abs(e - e[0])) / np.max(np.abs(e)) < 1e-9
    for j, joint in enumerate(model.joints):  # the rods keep their lengths
        child = chunk.position[:, model.body_index(joint.child)]
        pivot = (np.asarray(joint.at) if joint.at is not None
                 else chunk.position[:, model.body_index(joint.parent)])
        np.testing.assert_allclose(np.linalg.norm(child - pivot, axis=1), joint.length,
                                   rtol=1e-13)


def test_lambda_hanging_at_rest():
    model = seed_double_pendulum(angles=(0.0, 0.0), t_end=1.0)
    chunk, _ = run(ReferenceMarcher(model))
    np.testing.assert_allclose(chunk.lam, np.broadcast_to(
        [-(2.0 + 1.0) * G / (2 * 5.0), -1.0 * G / (2 * 2.0)], chunk.lam.shape), rtol=1e-12)
    np.testing.assert_allclose(chunk.angle, 0.0, atol=1e-15)


def test_lambda_whirling_without_gravity():
    m, length, w = 1.5, 0.7, 3.0
    model = single_pendulum(mass=m, length=length, rate=w, gravity=(0.0, 0.0), t_end=5.0)
    chunk, _ = run(ReferenceMarcher(model))
    np.testing.assert_allclose(chunk.lam, -m * w**2 / 2, rtol=1e-10)
    np.testing.assert_allclose(chunk.angle[:, 0], w * chunk.time, rtol=1e-10, atol=1e-12)
    np.testing.assert_array_equal(chunk.mu, 0.0)


def test_sideways_gravity_hangs_at_plus_half_pi():
    model = single_pendulum(angle=np.pi / 2, gravity=(G, 0.0), t_end=2.0)
    tree = tree_arrays(model)
    y = np.array([np.pi / 2, 0.0])
    assert abs(tree_rhs(y, *tree.rhs_args())[1]) < 1e-15  # Q = 0 there
    chunk, _ = run(ReferenceMarcher(model))
    np.testing.assert_allclose(chunk.angle, np.pi / 2, atol=1e-14)
    np.testing.assert_allclose(chunk.position[:, 0], [[1.0, 0.0]] * len(chunk), atol=1e-14)
    np.testing.assert_allclose(chunk.lam, -G / 2, rtol=1e-12)
    # and it oscillates about +π/2 when displaced
    chunk, _ = run(ReferenceMarcher(single_pendulum(angle=np.pi / 2 + 0.1, gravity=(G, 0.0),
                                                    t_end=3.0)))
    assert np.allclose(chunk.angle.max(), np.pi / 2 + 0.1) and np.allclose(
        chunk.angle.min(), np.pi / 2 - 0.1, atol=1e-6)


@pytest.mark.parametrize("integrator", ["RK45", "Radau", "LSODA"])
def test_other_integrators_agree_with_dop853(integrator):
    model = seed_double_pendulum(t_end=2.0, dt=0.01, every=20)
    ref, _ = run(ReferenceMarcher(model, rtol=1e-10))
    other, _ = run(ReferenceMarcher(model, rtol=1e-8, integrator=integrator))
    np.testing.assert_allclose(other.angle, ref.angle, atol=1e-5)


# -- sections ------------------------------------------------------------------------------
def test_section_directions_and_wrapping():
    """A whirling pendulum crosses angle + 2πk; crossings are located on the dense output."""
    w = 2.0
    sections = [section(angle=0.5, direction="increasing"),
                section(angle=0.5, direction="decreasing"),
                section(angle=0.5 - 4 * np.pi, direction="both")]
    model = single_pendulum(rate=w, gravity=(0.0, 0.0), t_end=20.0, dt=0.01, every=7,
                            sections=sections)
    _, found = run(ReferenceMarcher(model), n=50)
    idx = np.concatenate([c.section for c in found])
    t = np.concatenate([c.time for c in found])
    angle = np.concatenate([c.angle[:, 0] for c in found])
    k = np.arange(7)  # 20 s * 2 rad/s = 40 rad: six full turns and a bit
    np.testing.assert_allclose(t[idx == 0], (0.5 + 2 * np.pi * k) / w, rtol=1e-12)
    np.testing.assert_allclose(t[idx == 2], t[idx == 0], rtol=1e-12)
    assert not np.any(idx == 1)
    np.testing.assert_allclose(np.mod(angle - 0.5 + np.pi, 2 * np.pi) - np.pi, 0.0, atol=1e-11)
    assert np.all(np.diff(t) >= 0)


def test_crossings_come_in_the_chunk_they_occur_in():
    model = seed_double_pendulum(t_end=30.0, dt=0.01, every=3, sections=[section()])
    marcher = ReferenceMarcher(model)
    marcher.initial_sample()
    t_prev = model.simulation.t_start
    total = 0
    while True:
        chunk, found, status = marcher.advance(37)
        assert np.all((found.time > t_prev) & (found.time <= chunk.time[-1]))
        assert found.angle.shape == found.rate.shape == (len(found), 2)
        total += len(found)
        t_prev = chunk.time[-1]
        if status.done:
            break
    assert total > 10 and marcher.counters["crossings"] == total


# -- the output contract -------------------------------------------------------------------
@pytest.mark.parametrize("t_end, every", [(3.0, 7), (3.0, 10), (2.995, 1)])
def test_chunks_times_and_counters(t_end, every):
    model = seed_double_pendulum(t_end=t_end, dt=0.01, every=every, t_start=0.5,
                                 sections=[section()])
    marcher = ReferenceMarcher(model)
    first = marcher.initial_sample()
    assert len(first) == 1 and first.time[0] == 0.5
    np.testing.assert_allclose(first.position, [model.initial.position], rtol=1e-14)
    sizes, times = [], []
    while True:
        chunk, _, status = marcher.advance(100)
        sizes.append(len(chunk))
        times.append(chunk.time)
        assert chunk.iterations.dtype == np.int64 and not chunk.violation.any()
        if status.done:
            break
        assert status.state == RUNNING
    t = np.concatenate(times)
    assert all(s == 100 for s in sizes[:-1]) and 0 < sizes[-1] <= 100
    assert t[-1] == t_end
    i = np.arange(1, len(t) + 1)
    np.testing.assert_array_equal(t[:-1], 0.5 + (i[:-1] * every) * 0.01)
    assert t[-1] - t[-2] <= every * 0.01 + 1e-12
    c = marcher.counters
    assert c["steps"] > 0 and c["nfev"] > c["steps"]
    assert c["iterations"] == c["max_iterations"] == 0 and c["max_violation"] == 0.0
    again = marcher.advance(100)  # after the end: nothing more, still finished
    assert len(again[0]) == 0 and again[2].state == FINISHED


def test_small_chunks_equal_one_big_chunk():
    model = seed_double_pendulum(t_end=10.0, dt=0.01, every=1, sections=[section()])
    small, found_small = run(ReferenceMarcher(model), n=100)
    big, found_big = run(ReferenceMarcher(model), n=10**6)
    for f in Chunk.__annotations__:
        np.testing.assert_array_equal(getattr(small, f), getattr(big, f))
    for f in ("section", "time", "angle", "rate"):
        np.testing.assert_array_equal(np.concatenate([getattr(c, f) for c in found_small]),
                                      np.concatenate([getattr(c, f) for c in found_big]))


def test_integrator_failure_is_reported():
    marcher = ReferenceMarcher(seed_double_pendulum(t_end=5.0))
    good, _, status = marcher.advance(10)
    assert status.state == RUNNING

    def fail():
        marcher._solver.status = "failed"
        return "step size too small"

    marcher._solver.step = fail
    chunk, _, status = marcher.advance(10)
    assert status.state == FAILED and status.code == "integrator-failed"
    assert "step size too small" in status.message and "t = " in status.message
    assert status.remedy
    assert len(chunk) <= 10 and np.all(chunk.time > good.time[-1])


def test_not_a_tree_is_a_user_error():
    model = seed_double_pendulum()
    loose = type(model)(**{**model.__dict__, "bodies": model.bodies + (Body("free", 1.0),)})
    with pytest.raises(MbsimError, match="hangs from no joint"):
        ReferenceMarcher(loose)
    with pytest.raises(ValueError, match="integrator"):
        ReferenceMarcher(model, integrator="Euler")


def test_runs_without_jit():
    code = ("import sys; sys.path.insert(0, 'tests'); from _models import seed_double_pendulum;"
            "from mbsim.solver.reference import ReferenceMarcher;"
            "m = ReferenceMarcher(seed_double_pendulum(t_end=0.2), rtol=1e-8);"
            "c, x, s = m.advance(100); print(s.state, len(c))")
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd=root, capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["finished", "20"]
