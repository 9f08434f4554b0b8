"""The reference ODE with spring-dampers (Q = Jᵀ F) and free bodies (two Cartesian minimum
coordinates): it runs the spring models, agrees with an independent Cartesian solution and
with the hinge-only ODE, keeps its energy balance, and HWP converges to it at order 2."""
from __future__ import annotations

import dataclasses
import os

import numpy as np
import pytest
from click.testing import CliRunner

from _models import run_marcher
from mbsim.assembly.compact import energy
from mbsim.assembly.graph import build
from mbsim.model.loader import load_model
from mbsim.solver.hwp import HWPMarcher
from mbsim.solver.reference import ReferenceMarcher

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MODELS = os.path.join(ROOT, "models")
SAMPLE = 0.01  # s between compared samples

# two free bodies, a hinge, springs body–ground, body–body and free body–hinged body
from test_spring import TWO_FREE as SPRINGS  # noqa: E402 - one model, two test files


def _model(name_or_text, t_end=10.0, dt=SAMPLE, every=1):
    m = load_model(os.path.join(MODELS, name_or_text)) if name_or_text.endswith(".yaml") \
        else load_model("test.yaml", text=name_or_text)
    return m.with_simulation(t_end=t_end, dt=dt).with_output(every=every)


_REFERENCE: dict = {}


def _reference(name):
    """The reference run sampled every SAMPLE s over 10 s (cached per model)."""
    if name not in _REFERENCE:
        chunk, _c, status = run_marcher(ReferenceMarcher(_model(name)), 100_000)
        assert status.state == "finished"
        _REFERENCE[name] = chunk
    return _REFERENCE[name]


def _rms(name, dt):
    """RMS over samples and bodies of |r_HWP − r_ref| (m), HWP at step dt, over 10 s."""
    every = int(round(SAMPLE / dt))
    chunk, _c, status = run_marcher(HWPMarcher(_model(name, dt=dt, every=every)), 100_000)
    ref = _reference(name)
    assert status.state == "finished"
    np.testing.assert_allclose(chunk.time, ref.time, rtol=0, atol=1e-9)
    err = chunk.position - ref.position
    return float(np.sqrt(np.mean(np.sum(err ** 2, axis=-1))))


@pytest.mark.parametrize("name", ["elastic_pendulum.yaml", "damped_spring_pendulum.yaml"])
def test_hwp_converges_to_the_reference_at_order_two(name):
    """RMS ≤ 1e-6 m over 10 s at dt = 1e-4 s; the observed order from 4e-4, 2e-4, 1e-4 is 2."""
    coarse, fine, finer = _rms(name, 4e-4), _rms(name, 2e-4), _rms(name, 1e-4)
    assert finer <= 1e-6
    for a, b in ((coarse, fine), (fine, finer)):
        assert 1.9 < np.log2(a / b) < 2.1


def test_springs_between_free_and_hinged_bodies_agree_with_hwp():
    """Body–body springs (Jᵀ F on both ends, one end hinged) and two free bodies."""
    a, b = _rms(SPRINGS, 2e-4), _rms(SPRINGS, 1e-4)
    assert b <= 1e-6 and 1.9 < np.log2(a / b) < 2.1


def _cartesian_elastic(model, t):
    """The elastic pendulum as m r̈ = m g − k (|d| − L₀) e, by DOP853 (no mbsim code)."""
    from scipy.integrate import solve_ivp

    p = model.forces[0].params
    k, L0, m, at = p["stiffness"], p["rest_length"], model.bodies[0].mass, np.array(p["at"])
    g = np.array(model.gravity)

    def rhs(_t, y):
        d = y[:2] - at
        return np.concatenate([y[2:], g - (k / m) * (1.0 - L0 / np.hypot(*d)) * d])

    y0 = np.concatenate([model.initial.position[0], model.initial.velocity[0]])
    sol = solve_ivp(rhs, (t[0], t[-1]), y0, method="DOP853", rtol=1e-13, atol=1e-14, t_eval=t)
    return sol.y[:2].T


def test_the_free_body_reference_matches_a_cartesian_solution():
    ref = _reference("elastic_pendulum.yaml")
    exact = _cartesian_elastic(_model("elastic_pendulum.yaml"), ref.time)
    assert np.max(np.abs(ref.position[:, 0] - exact)) < 1e-9


def test_without_forces_the_extended_ode_is_the_tree_ode():
    """A hinged chain with a spring of zero stiffness and damping: ForcedTree.rhs equals
    tree_rhs; its λ equals tree_samples' λ."""
    from mbsim.kernels.tree_ode import tree_rhs, tree_samples

    text = """
mbsim: 1
name: chain
gravity: [0.3, -9.8]
bodies: {a: {mass: 1.5}, b: {mass: 0.7}, c: {mass: 1.1}}
joints:
  j1: {parent: ground, child: a, length: 1.0, at: [0.1, 0.2]}
  j2: {parent: a, child: b, length: 0.8}
  j3: {parent: a, child: c, length: 0.6}
forces:
  s: {type: spring-damper, between: [b, c], stiffness: 0, damping: 0}
initial: {j1: {angle: 0.3, rate: 0.2}, j2: {angle: -0.5, rate: 1.0}, j3: {angle: 1.2, rate: -0.4}}
simulation: {t_end: 1, dt: 0.01}
"""
    r = ReferenceMarcher(_model(text))
    assert r.forced is not None
    rng = np.random.default_rng(3)
    ys = rng.standard_normal((5, 6))
    for y in ys:
        np.testing.assert_allclose(r.forced.rhs(np.append(y, 0.0))[:6],
                                   tree_rhs(y, *r.tree.rhs_args()), rtol=1e-12, atol=1e-12)
    pos, vel, lam = tree_samples(ys, *r.tree.sample_args())
    fpos, fvel, flam, _w = r.forced.samples(np.hstack([ys, np.zeros((5, 1))]))
    for a, b in ((pos, fpos), (vel, fvel), (lam, flam)):
        np.testing.assert_allclose(b, a, rtol=1e-12, atol=1e-12)


def _hwp(name, dt):
    return run_marcher(HWPMarcher(_model(name, dt=dt, every=int(round(SAMPLE / dt)))),
                       100_000)[0]


def test_the_multiplier_with_a_spring_agrees_with_hwp():
    """λ of the hinge the damped spring pulls on (the rod force includes the spring's): within
    1e-3 of its range (as tests/test_hwp.py for a hinged chain; HWP's λ is a step's
    multiplier) and closing in as dt shrinks."""
    ref = _reference("damped_spring_pendulum.yaml")
    scale = np.max(np.abs(ref.lam))
    err = [np.max(np.abs(_hwp("damped_spring_pendulum.yaml", dt).lam[1:] - ref.lam[1:]))
           for dt in (2e-4, 1e-4)]
    assert err[1] < 1e-3 * scale and err[0] / err[1] > 1.8


@pytest.mark.parametrize("name", ["elastic_pendulum.yaml", "damped_spring_pendulum.yaml",
                                  SPRINGS], ids=["elastic", "damped", "springs"])
def test_the_reference_keeps_its_energy_balance(name):
    """total − input + dissipated = E(0) to the integrator's tolerance (measured at rtol
    1e-12: 3e-11 elastic, 1e-12 damped, 3e-12 springs); dissipated grows (zero without
    damping). The energy is the driver's: kinetic + potential with the spring's."""
    m = _model(name)
    ref = _reference(name)
    kin, pot, tot = energy(build(m), ref.position, ref.velocity)
    balance = tot - ref.input + ref.dissipated
    if "elastic" in name:
        assert np.all(ref.dissipated == 0.0)
    else:
        assert ref.dissipated[-1] > 0.3 * tot[0] and np.all(np.diff(ref.dissipated) >= -1e-12)
    assert np.max(np.abs(balance - balance[0])) <= 1e-10 * abs(balance[0])


def test_the_reference_dissipated_work_agrees_with_hwp():
    ref = _reference("damped_spring_pendulum.yaml")
    chunk = _hwp("damped_spring_pendulum.yaml", 1e-4)
    assert abs(chunk.dissipated[-1] - ref.dissipated[-1]) < 1e-6 * ref.dissipated[-1]


def test_run_and_study_from_the_command_line(tmp_path):
    import h5py

    from mbsim.cli.main import cli

    for name in ("elastic_pendulum.yaml", "damped_spring_pendulum.yaml"):
        out = tmp_path / f"{name}.h5"
        result = CliRunner().invoke(cli, ["run", os.path.join(MODELS, name), "--method",
                                          "reference", "--t-end", "3", "-o", str(out)],
                                    catch_exceptions=False)
        assert result.exit_code == 0, result.output
        with h5py.File(out, "r") as f:
            d = f["energy/dissipated"][()]
            assert (d[-1] > 0.0) == ("damped" in name)
    result = CliRunner().invoke(
        cli, ["study", os.path.join(MODELS, "elastic_pendulum.yaml"), "--t-end", "2", "--dt",
              "0.004,0.002,0.001", "--method", "hwp,reference", "--repeats", "1", "-q"],
        catch_exceptions=False)
    assert result.exit_code == 0, result.output
    order = float(result.output.split("observed order")[1].split(":")[1].split()[0])
    assert 1.9 < order < 2.1
    assert sum(line.startswith("reference ") for line in result.output.splitlines()) >= 1


def test_a_joint_hanging_from_a_free_body_is_refused_clearly():
    from mbsim.errors import MbsimError

    text = SPRINGS.replace("rod: {parent: ground, child: c, length: 1.2, at: [0.3, 0.1]}",
                           "rod: {parent: a, child: c, length: 1.2}").replace(
        "  rod: {angle: 0.4, rate: 1.0}", "  rod: {angle: 0.4, rate: 1.0}")
    try:
        m = _model(text)
    except MbsimError:
        pytest.skip("the loader wants another initial state for this topology")
    with pytest.raises(MbsimError, match="free body"):
        ReferenceMarcher(m)
