"""The spring-damper: Jacobian by finite differences, exact energy (conservative) and energy
balance (damped), agreement with an independent ODE solution, observed order 2, resume."""
from __future__ import annotations

import dataclasses
import os

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from mbsim.assembly.graph import build
from mbsim.kernels import hwp as K
from mbsim.model.loader import load_model
from mbsim.solver.driver import simulate
from mbsim.solver.hwp import HWPMarcher

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
G = 9.807

TWO_FREE = """
mbsim: 1
name: springs
gravity: [0.5, -9.0]
bodies:
  a: {mass: 2}
  b: {mass: 0.5}
  c: {mass: 1.5}
joints:
  rod: {parent: ground, child: c, length: 1.2, at: [0.3, 0.1]}
forces:
  s1: {type: spring-damper, between: [ground, a], at: [0.2, -0.1], stiffness: 30, rest_length: 0.8, damping: 0.7}
  s2: {type: spring-damper, between: [a, b], stiffness: 12, rest_length: 0.5, damping: 0.3}
  s3: {type: spring-damper, between: [b, c], stiffness: 5, rest_length: 0.2, damping: 1.1}
initial:
  a: {position: [0.9, -0.7], velocity: [0.3, 0.1]}
  b: {position: [1.2, -1.3], velocity: [-0.2, 0.4]}
  rod: {angle: 0.4, rate: 1.0}
simulation: {t_end: 10, dt: 0.01}
"""


def _model(text, **sim):
    m = load_model("test.yaml", text=text)
    return dataclasses.replace(m, simulation=dataclasses.replace(m.simulation, **sim)) \
        if sim else m


def _elastic(**sim):
    m = load_model(os.path.join(ROOT, "models", "elastic_pendulum.yaml"))
    return dataclasses.replace(m, simulation=dataclasses.replace(m.simulation, **sim))


def test_jacobian_matches_finite_differences():
    """Every block, body–body and body–ground, with damping, by central differences."""
    g = build(_model(TWO_FREE))
    rng = np.random.default_rng(7)
    for _ in range(3):
        zn = g.z0 + 0.2 * rng.standard_normal(g.nz)
        z = zn + 0.05 * rng.standard_normal(g.nz)
        dt = 0.01
        J = np.empty((g.nz, g.nz))
        K.jacobian(z, zn, 0.0, dt, g.elements, J)
        Jfd = np.empty_like(J)
        R1, R2 = np.empty(g.nz), np.empty(g.nz)
        for i in range(g.nz):
            h = 1e-6 * max(1.0, abs(z[i]))
            zp, zm = z.copy(), z.copy()
            zp[i] += h
            zm[i] -= h
            K.residual(zp, zn, 0.0, dt, g.elements, R1)
            K.residual(zm, zn, 0.0, dt, g.elements, R2)
            Jfd[:, i] = (R1 - R2) / (2 * h)
        np.testing.assert_allclose(J, Jfd, rtol=1e-6, atol=1e-8)


def test_the_kernels_write_only_the_declared_pattern():
    from mbsim.assembly.elimination import pattern

    g = build(_model(TWO_FREE))
    rng = np.random.default_rng(1)
    zn = g.z0 + 0.2 * rng.standard_normal(g.nz)
    z = zn + 0.05 * rng.standard_normal(g.nz)
    J = np.empty((g.nz, g.nz))
    K.jacobian(z, zn, 0.0, 0.01, g.elements, J)
    assert not np.any(J[~pattern(g)])


def test_conservative_spring_keeps_energy_to_round_off():
    """The elastic pendulum: 10,000 steps, |E − E(0)| / E(0) ≤ 1e-12; nothing dissipated."""
    s = simulate(_elastic(t_end=50.0, dt=0.005))
    assert s.status.state == "finished" and s.counters["steps"] == 10_000
    assert s.energy_change <= 1e-12
    assert s.dissipated == 0.0 and s.input == 0.0


def test_damped_springs_keep_the_energy_balance_to_round_off():
    """Three damped springs, a free pair and a hinge: total − input + dissipated = E(0) to
    1e-12 over 10,000 steps, dissipated non-decreasing and a real fraction of E(0)."""
    m = _model(TWO_FREE, t_end=100.0, dt=0.01)
    g = build(m)
    marcher = HWPMarcher(m)
    from _models import run_marcher
    from mbsim.assembly.compact import energy

    chunk, _c, status = run_marcher(marcher, 997)
    assert status.state == "finished" and marcher.counters["steps"] == 10_000
    kin, pot, tot = energy(g, chunk.position, chunk.velocity)
    balance = tot - chunk.input + chunk.dissipated
    e0 = tot[0]
    assert np.max(np.abs(balance - e0)) <= 1e-12 * abs(e0)
    assert np.all(np.diff(chunk.dissipated) >= 0.0)
    assert chunk.dissipated[-1] > 0.5 * abs(e0)


def _exact_elastic(model, t):
    """The elastic pendulum's Cartesian ODE by DOP853 at rtol 1e-13 (independent of mbsim)."""
    f = model.forces[0].params
    k, L0, m = f["stiffness"], f["rest_length"], model.bodies[0].mass
    at = np.array(f["at"])
    gvec = np.array(model.gravity)

    def rhs(_t, y):
        d = y[:2] - at
        r = np.hypot(*d)
        acc = gvec - (k / m) * (1.0 - L0 / r) * d
        return np.concatenate([y[2:], acc])

    y0 = np.concatenate([model.initial.position[0], model.initial.velocity[0]])
    sol = solve_ivp(rhs, (t[0], t[-1]), y0, method="DOP853", rtol=1e-13, atol=1e-14, t_eval=t)
    return sol.y[:2].T


def _rms(dt, every):
    from _models import run_marcher

    m = _elastic(t_end=10.0, dt=dt)
    m = dataclasses.replace(m, output=dataclasses.replace(m.output, every=every))
    chunk, _c, _s = run_marcher(HWPMarcher(m), 100_000)
    exact = _exact_elastic(m, chunk.time)
    err = chunk.position[:, 0] - exact
    return float(np.sqrt(np.mean(np.sum(err ** 2, axis=-1))))


def test_agrees_with_an_independent_ode_solution_and_has_order_two():
    """RMS position error over 10 s ≤ 1e-6 m at dt = 1e-4 s; halving dt quarters it."""
    coarse, fine, finer = _rms(4e-4, 25), _rms(2e-4, 50), _rms(1e-4, 100)
    assert finer <= 1e-6
    for a, b in ((coarse, fine), (fine, finer)):
        assert 1.9 < np.log2(a / b) < 2.1


def test_resume_carries_the_dissipated_work():
    """A checkpoint taken halfway restores the accumulated budget bit for bit."""
    m = _model(TWO_FREE, t_end=4.0)
    whole = HWPMarcher(m)
    whole.advance(10_000)
    first = HWPMarcher(m)
    first.advance(150)
    state = first.checkpoint()
    second = HWPMarcher(m)
    second.restore(*state)
    chunk, _c, status = second.advance(10_000)
    assert status.state == "finished"
    assert whole._budget[0] > 0.0
    np.testing.assert_array_equal(second._budget, whole._budget)
    assert chunk.dissipated[-1] == whole._budget[0]


def test_reference_refuses_a_type_that_declares_no_reference(monkeypatch):
    """The refusal comes from the type's declaration (the spring itself is now a generalised
    force in the reference: tests/test_reference_spring.py)."""
    from mbsim.elements import registry
    from mbsim.errors import MbsimError
    from mbsim.solver.reference import ReferenceMarcher

    t = registry.BY_NAME["spring_damper"]
    monkeypatch.setitem(registry.BY_NAME, "spring_damper", dataclasses.replace(
        t, reference="no reference for a wobbly spring-damper", reference_force=None))
    with pytest.raises(MbsimError, match="wobbly spring-damper"):
        ReferenceMarcher(_elastic())


def test_results_files_hold_the_energy_budget(tmp_path):
    """Both datasets in every file: zero for a conservative scene, > 0 with a damper."""
    import h5py

    from mbsim.results.writer import ResultsWriter

    for name, positive in (("double_pendulum.yaml", False), ("damped_spring_pendulum.yaml",
                                                             True)):
        m = load_model(os.path.join(ROOT, "models", name)).with_simulation(t_end=2.0)
        path = str(tmp_path / f"{name}.h5")
        with ResultsWriter(path, m, method="hwp") as w:
            s = simulate(m, w)
            w.finish("complete", "run complete", s.as_dict())
        with h5py.File(path, "r") as f:
            d, i = f["energy/dissipated"][()], f["energy/input"][()]
            assert f["energy/dissipated"].attrs["units"] == "J"
        assert np.all(i == 0.0)
        assert (d[-1] > 0.0) if positive else np.all(d == 0.0)


BAD = """
mbsim: 1
name: bad
bodies:
  bob: {mass: 1}
forces:
  s: {type: spring-damper, between: BETWEEN, stiffness: 10EXTRA}
INITIAL
"""


@pytest.mark.parametrize("between, extra, initial, message", [
    ("[ground, nope]", "", "", "unknown body 'nope'"),
    ("[bob, bob]", "", "initial: {bob: {position: [1, 0]}}", "joins 'bob' to itself"),
    ("[ground, bob]", "", "", "body 'bob' is free"),
    ("[ground, bob]", ", stiffness: -1", "", "stiffness"),
    ("[ground, bob]", ", damping: .nan", "initial: {bob: {position: [1, 0]}}", "finite"),
    ("[ground, bob]", ", wobble: 1", "", "wobble"),
], ids=["unknown", "itself", "free-no-position", "negative", "nan", "unknown-key"])
def test_a_bad_spring_is_a_user_error(between, extra, initial, message):
    from mbsim.errors import MbsimError

    text = BAD.replace("BETWEEN", between).replace("INITIAL", initial)
    if "stiffness: -1" in extra:
        text, extra = text.replace("stiffness: 10", "stiffness: -1"), ""
    text = text.replace("EXTRA", extra)
    with pytest.raises(MbsimError, match=message):
        load_model("bad.yaml", text=text)


def test_a_body_no_joint_and_no_force_holds_is_still_refused():
    from mbsim.errors import MbsimError

    text = "mbsim: 1\nname: x\nbodies:\n  bob: {mass: 1}\n"
    with pytest.raises(MbsimError, match="not connected to ground"):
        load_model("x.yaml", text=text)


def test_a_file_without_the_energy_budget_still_reads(tmp_path):
    """A results file written before /energy/dissipated and /input existed opens; both read
    as zeros; mbsim energy plots the balance of a damped file, which stays flat."""
    import h5py
    from click.testing import CliRunner

    from mbsim.cli.main import cli
    from mbsim.results.reader import open_results
    from mbsim.results.writer import ResultsWriter

    for name in ("double_pendulum.yaml", "damped_spring_pendulum.yaml"):
        m = load_model(os.path.join(ROOT, "models", name)).with_simulation(t_end=1.0)
        path = str(tmp_path / f"{name}.h5")
        with ResultsWriter(path, m, method="hwp") as w:
            s = simulate(m, w)
            w.finish("complete", "run complete", s.as_dict())
        result = CliRunner().invoke(cli, ["energy", path, "-o", str(tmp_path / f"{name}.png")])
        assert result.exit_code == 0, result.output
        assert float(result.output.split("= ")[2].split()[0]) < 1e-12
    with h5py.File(path, "a") as f:
        del f["energy/dissipated"], f["energy/input"]
    res = open_results(path)
    assert np.all(res.energy("dissipated") == 0.0) and len(res.energy("input")) == res.n
    res.close()
