"""A step far longer than the motion's time scale is warned about, before and after a run.

HWP conserves energy and rod lengths at any dt, so such a run "succeeds" with a wrong answer
that looks right; `validate` and `run` estimate the fastest time scale from the model
(mbsim.model.timescale) and `run` measures the largest turn of a joint in one step (the
compiled loop's C_MAXTURN counter).
"""
from __future__ import annotations

import glob
import math
import os

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from _models import G, seed_double_pendulum, single_pendulum, tree_model
from mbsim.cli.main import cli
from mbsim.kernels.tree_ode import tree_rhs_numpy
from mbsim.model import timescale as T
from mbsim.model.loader import load_model
from mbsim.solver.reference import tree_arrays

MODELS = os.path.join(os.path.dirname(__file__), "..", "models")
MODEL_FILES = sorted(glob.glob(os.path.join(MODELS, "*.yaml")))
SEED = os.path.join(MODELS, "double_pendulum.yaml")

PENDULUM = """\
mbsim: 1
name: pendulum
gravity: [0, {g}]
bodies:
  bob: {{mass: 1}}
joints:
  pivot: {{parent: ground, child: bob, length: 1}}
initial:
  pivot: {{angle: 60 deg, rate: {rate}}}
simulation: {{t_end: {t_end}, dt: {dt}}}
"""


def pendulum_file(tmp_path, *, g=-9.807, rate=0.0, t_end=50.0, dt=0.01) -> str:
    path = tmp_path / "pendulum.yaml"
    path.write_text(PENDULUM.format(g=g, rate=rate, t_end=t_end, dt=dt))
    return str(path)


def invoke(*args):
    result = CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)
    return result


def warnings_of(result) -> list[str]:
    return [line for line in result.stderr.splitlines() if "warning:" in line]


# -- the linearised frequencies ------------------------------------------------------------
@pytest.mark.parametrize("length, gravity", [(1.0, (0.0, -G)), (0.3, (0.0, -G)),
                                             (2.5, (3.0, 4.0))])
def test_single_pendulum_frequency_is_sqrt_g_over_l(length, gravity):
    (mode,) = T.modes(single_pendulum(mass=3.0, length=length, gravity=gravity))
    assert mode.omega == pytest.approx(math.sqrt(math.hypot(*gravity) / length), rel=1e-12)
    assert mode.joint == "j0"


@pytest.mark.parametrize("m1, m2, l1, l2", [(2.0, 1.0, 5.0, 2.0), (1.0, 1.0, 1.0, 1.0),
                                            (0.1, 10.0, 0.5, 3.0), (7.0, 0.01, 2.0, 0.2)])
def test_double_pendulum_frequencies_closed_form(m1, m2, l1, l2):
    """det(K − ω² M) = 0 for the textbook M = [[(m1+m2) l1², m2 l1 l2], [m2 l1 l2, m2 l2²]],
    K = diag((m1+m2) g l1, m2 g l2): m1 l1 l2 ω⁴ − (m1+m2)(l1+l2) g ω² + (m1+m2) g² = 0."""
    model = tree_model([m1, m2], [l1, l2], [-1, 0], [0.0, 0.0])
    got = [m.omega ** 2 for m in T.modes(model)]
    a, b, c = m1 * l1 * l2, -(m1 + m2) * (l1 + l2) * G, (m1 + m2) * G ** 2
    root = math.sqrt(b * b - 4 * a * c)
    closed = sorted([(-b - root) / (2 * a), (-b + root) / (2 * a)])
    assert got == pytest.approx(closed, rel=1e-10)
    M = np.array([[(m1 + m2) * l1 ** 2, m2 * l1 * l2], [m2 * l1 * l2, m2 * l2 ** 2]])
    K = np.diag([(m1 + m2) * G * l1, m2 * G * l2])
    eig = np.sort(np.linalg.eigvals(np.linalg.solve(M, K)).real)
    assert got == pytest.approx(eig, rel=1e-10)


def test_tree_frequencies_match_the_reference_ode_linearised():
    """A branched tree: ω² are the eigenvalues of −∂θ̈/∂θ of the reference ODE at rest."""
    model = tree_model([1.0, 0.5, 2.0, 0.3, 0.7], [1.0, 0.4, 0.8, 1.5, 0.2],
                       [-1, 0, 0, 2, 2], [0.0] * 5)
    a = tree_arrays(model)
    n, h = 5, 1e-6
    jac = np.empty((n, n))
    for k in range(n):
        y = np.zeros(2 * n)
        y[k] = h
        up = tree_rhs_numpy(y, a.ancestor, a.subtree_mass, a.length, a.gravity)[n:]
        y[k] = -h
        down = tree_rhs_numpy(y, a.ancestor, a.subtree_mass, a.length, a.gravity)[n:]
        jac[:, k] = (up - down) / (2 * h)
    expected = np.sort(np.linalg.eigvals(-jac).real)
    assert [m.omega ** 2 for m in T.modes(model)] == pytest.approx(expected, rel=1e-6)


def test_no_gravity_no_modes_and_the_energy_bound_is_the_rate():
    model = single_pendulum(rate=3.0, gravity=(0.0, 0.0))
    assert T.modes(model) == []
    assert T.rate_bounds(model) == pytest.approx([3.0], rel=1e-12)


def test_energy_bound_of_a_pendulum_is_its_speed_at_the_bottom():
    model = single_pendulum(length=2.0, angle=math.radians(120), rate=0.5)
    top = 0.5 * (2.0 * 0.5) ** 2 + G * 2.0 * (1 - math.cos(math.radians(120)))
    assert T.rate_bounds(model) == pytest.approx([math.sqrt(2 * top) / 2.0], rel=1e-12)


def test_nice_dt():
    assert [T.nice_dt(x) for x in (0.1003, 0.099, 1.0, 0.00063, 7.3, 3e-7)] == \
        [0.1, 0.05, 1.0, 0.0005, 5.0, 2e-7]


# -- the four cases that used to look right ------------------------------------------------
def test_pendulum_at_dt_5s_warns_in_validate(tmp_path):
    result = invoke("validate", pendulum_file(tmp_path, dt=5.0))
    assert result.exit_code == 0
    (line,) = warnings_of(result)
    assert line.startswith(f"{tmp_path / 'pendulum.yaml'}:10:")
    assert "simulation.dt: warning: dt = 5 s gives 0.4 steps per period" in line
    assert "joint 'pivot'" in line and "period 2.01 s" in line and "dt ≤ 0.1 s" in line


def test_pendulum_at_dt_5s_warns_in_run(tmp_path):
    result = invoke("run", pendulum_file(tmp_path, dt=5.0), "-o", tmp_path / "p.h5", "-q")
    assert result.exit_code == 0
    lines = warnings_of(result)
    assert any("steps per period" in w for w in lines)
    assert any("turned" in w and "in one step of dt = 5 s" in w for w in lines)
    assert result.stdout == ""  # -q: no summary, but the warnings


def test_double_pendulum_at_dt_7s_warns(tmp_path):
    result = invoke("run", SEED, "--dt", 7, "--t-end", 70, "-o", tmp_path / "dp.h5", "-q")
    assert result.exit_code == 0
    lines = warnings_of(result)
    assert lines[0].startswith(f"{SEED}: warning: dt = 7 s (from --dt) gives 0.31 steps")
    assert "mode 2 of 2" in lines[0] and "dt ≤ 0.1 s" in lines[0]


def test_fast_initial_rate_warns_before_and_after(tmp_path):
    path = pendulum_file(tmp_path, rate=1000.0, t_end=1.0)
    (line,) = warnings_of(invoke("validate", path))
    assert "initial.pivot: warning: joint 'pivot' starts at 1e+03 rad/s, 10 rad per step" in line
    assert "dt ≤ 0.0005 s" in line
    result = invoke("run", path, "-o", tmp_path / "p.h5", "-q")
    assert result.exit_code == 0
    lines = warnings_of(result)
    (turned,) = [w for w in lines if "joint 'pivot' turned" in w]
    assert float(turned.split("turned ")[1].split()[0]) > 5  # rad in one step
    assert "(run again with --dt 0.0002 or shorter)" in turned
    (retried,) = [w for w in lines if "were retried in" in w]
    assert "(run again with --dt 0.0002 or shorter)" in retried  # one suggestion for all


def test_large_gravity_warns(tmp_path):
    (line,) = warnings_of(invoke("validate", pendulum_file(tmp_path, g=-1e6)))
    assert "0.63 steps per period" in line and "ω = 1e+03 rad/s" in line
    assert "dt ≤ 0.0002 s" in line


# -- and what should stay quiet ------------------------------------------------------------
def test_no_warning_on_the_model_files():
    result = invoke("validate", *MODEL_FILES)
    assert result.exit_code == 0 and warnings_of(result) == []


@pytest.mark.parametrize("name", [os.path.basename(f) for f in MODEL_FILES])
def test_no_warning_running_the_model_files(tmp_path, name):
    """Every model in models/ (the seed cases among them) at its own dt and t_end."""
    result = invoke("run", os.path.join(MODELS, name), "--every", 1000, "-o",
                    tmp_path / "r.h5")
    assert result.exit_code == 0 and warnings_of(result) == []
    with h5py.File(tmp_path / "r.h5", "r") as f:
        turn = f["summary"].attrs["max_turn"]
        assert (0 < turn if len(f.attrs["joints"]) else turn == 0) and \
            turn < T.MAX_TURN_PER_STEP / 2


@pytest.mark.parametrize("model", [
    single_pendulum(), single_pendulum(angle=3.0), seed_double_pendulum(),
    seed_double_pendulum(angles=(math.pi / 2, math.pi / 2)),
    tree_model([1.0, 0.5, 0.25], [1.0, 1.0, 1.0], [-1, 0, 1], [1.0, 0.0, 0.0],
               [0.0, 1.0, 0.0], dt=0.005),
    tree_model([1.0] * 3, [0.5] * 3, [-1, 0, 0], [0.2, -0.3, 0.4]),
], ids=["single", "single-near-top", "seed", "seed-chaotic", "triple", "tree"])
def test_no_warning_on_the_test_models(model):
    assert T.dt_warnings(model) == []


# -- the compiled counter ----------------------------------------------------------------------
@pytest.mark.parametrize("extra", [
    [os.path.join(MODELS, "double_pendulum_chaotic.yaml"), "--t-end", 20],
    [os.path.join(MODELS, "triple_pendulum.yaml"), "--t-end", 5],
    ["{pendulum}", "--dt", 0.05, "--t-end", 2],  # whirling at 30 rad/s: 1.5 rad per step
], ids=["chaotic", "triple", "whirl"])
def test_max_turn_counter_matches_the_stored_angles(tmp_path, extra):
    extra = [pendulum_file(tmp_path, rate=30.0, t_end=2.0) if e == "{pendulum}" else e
             for e in extra]
    out = tmp_path / "r.h5"
    result = invoke("run", *extra, "--every", 1, "-o", out, "-q")
    assert result.exit_code == 0
    with h5py.File(out, "r") as f:
        names = list(f["joints"])
        angles = np.stack([f["joints"][n]["angle"][:] for n in names])
        attrs = dict(f["summary"].attrs)
        model = load_model(extra[0])
    turn = np.abs(np.diff(angles, axis=1)).max(axis=1)
    assert attrs["max_turn"] == pytest.approx(turn.max(), rel=1e-12, abs=1e-15)
    assert model.joints[int(attrs["max_turn_joint"])].name == names[int(np.argmax(turn))]
