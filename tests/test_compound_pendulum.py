"""Format 2 end to end: a compound pendulum (a bar pinned at one end) and a two-bar pendulum,
run by `mbsim run` and checked against things mbsim did not produce: the exact period of
θ'' = −(3g/2L) sin θ (an elliptic integral), energy conservation, the constraints."""
from __future__ import annotations

import math

import h5py
import numpy as np
import pytest
from click.testing import CliRunner
from scipy.special import ellipk

from mbsim.cli.main import cli

G = 9.807

COMPOUND = """\
mbsim: 2
name: compound
gravity: [0, -{g}]
bodies:
  bar: {{type: bar, mass: 2, length: {L}}}
joints:
  pivot: {{type: hinge, parent: ground, at: [0, 0], child: bar, child_point: a}}
initial:
  pivot: {{angle: {phi} deg, rate: 0}}
sections:
  bottom: {{joint: pivot, angle: -90 deg, direction: increasing}}
simulation: {{t_end: {t_end}, dt: {dt}, tolerance: 1.0e-12}}
"""


def _run(tmp_path, text, name="m"):
    f = tmp_path / f"{name}.yaml"
    f.write_text(text)
    out = tmp_path / f"{name}.h5"
    result = CliRunner().invoke(cli, ["run", str(f), "-o", str(out), "-q"])
    assert result.exit_code == 0, result.output
    return h5py.File(out, "r")


@pytest.mark.parametrize("theta0", [10.0, 60.0, 150.0])
def test_compound_pendulum_period_is_the_elliptic_integrals(tmp_path, theta0):
    L = 1.2
    exact = 4.0 * math.sqrt(2.0 * L / (3.0 * G)) * ellipk(math.sin(math.radians(theta0) / 2) ** 2)
    text = COMPOUND.format(g=G, L=L, phi=theta0 - 90.0, t_end=2.2 * exact, dt=1e-4)
    with _run(tmp_path, text) as f:
        t = f["sections/bottom/time"][:]
        assert len(t) >= 2
        period = float(np.diff(t).mean())
        assert abs(period / exact - 1.0) <= 1e-6, (period, exact)
        e = f["energy/total"][:]
        assert np.max(np.abs(e - e[0])) / abs(e[0]) <= 1e-12
        assert f["solver/constraint_violation"][:].max() <= 1e-12


TWO_BARS = """\
mbsim: 2
name: two-bars
gravity: [0, -9.807]
bodies:
  upper: {type: bar, mass: 1.5, length: 1.0}
  lower: {type: bar, mass: 1.0, length: 0.8}
joints:
  shoulder: {type: hinge, parent: ground, at: [0, 0], child: upper, child_point: a}
  elbow: {type: hinge, parent: upper, parent_point: b, child: lower, child_point: a}
initial:
  shoulder: {angle: 0 deg, rate: 1}
  elbow: {angle: 45 deg, rate: -2}
simulation: {t_end: 10, dt: 0.001, tolerance: 1.0e-12}
"""


def test_two_bar_pendulum_keeps_energy_and_joints_over_10000_steps(tmp_path):
    with _run(tmp_path, TWO_BARS, "two") as f:
        e = f["energy/total"][:]
        assert len(e) == 10001
        assert np.max(np.abs(e - e[0])) / abs(e[0]) <= 1e-12
        assert f["solver/constraint_violation"][:].max() <= 1e-12
        # the elbow is where the upper bar's end b is: reconstruct it from the outputs
        r1, phi1 = f["bodies/upper/position"][:], f["bodies/upper/angle"][:]
        r2, phi2 = f["bodies/lower/position"][:], f["bodies/lower/angle"][:]
        b1 = r1 + 0.5 * np.stack([np.cos(phi1), np.sin(phi1)], axis=1)
        a2 = r2 - 0.4 * np.stack([np.cos(phi2), np.sin(phi2)], axis=1)
        assert np.max(np.abs(b1 - a2)) <= 1e-12
        np.testing.assert_allclose(f["joints/elbow/angle"][:], phi2 - phi1, atol=1e-12)


def _positions(f):
    return np.stack([f[f"bodies/{b.decode() if isinstance(b, bytes) else b}/position"][:]
                     for b in f.attrs["bodies"]], axis=1)


def test_two_bar_pendulum_agrees_with_the_reference_and_is_second_order(tmp_path):
    """HWP against the minimum-coordinate ODE (mbsim/kernels/tree_rigid.py, DOP853 at rtol
    1e-12), a formulation that shares nothing with the HWP terms but the model: RMS position
    error over 3 s ≤ 1e-6 m at dt 1e-4, and the observed order 2. (Over 10 s this start
    is sensitive enough — the double pendulum's chaos — that the error constant grows
    ~1000-fold; the shipped models/double_bar_pendulum.yaml agrees to 1e-5 m over 10 s at
    dt 1e-3.)"""
    f = tmp_path / "two.yaml"
    f.write_text(TWO_BARS.replace("rate: 1}", "rate: 0.5}").replace("rate: -2}", "rate: 0}"))
    runner = CliRunner()
    ref = tmp_path / "ref.h5"
    r = runner.invoke(cli, ["run", str(f), "-o", str(ref), "-q", "--method", "reference",
                            "--rtol", "1e-12", "--dt", "0.01", "--t-end", "3"])
    assert r.exit_code == 0, r.output
    errors = {}
    for dt in (1e-4, 2e-3, 1e-3):
        out = tmp_path / f"hwp{dt:g}.h5"
        r = runner.invoke(cli, ["run", str(f), "-o", str(out), "-q", "--dt", str(dt),
                                "--every", str(round(0.01 / dt)), "--t-end", "3"])
        assert r.exit_code == 0, r.output
        with h5py.File(out, "r") as a, h5py.File(ref, "r") as b:
            np.testing.assert_allclose(a["time"][:], b["time"][:], atol=1e-12)
            d = _positions(a) - _positions(b)
            errors[dt] = float(np.sqrt(np.mean(np.sum(d * d, axis=-1))))
    assert errors[1e-4] <= 1e-6, errors
    order = math.log(errors[2e-3] / errors[1e-3]) / math.log(2.0)
    assert abs(order - 2.0) < 0.05, errors
