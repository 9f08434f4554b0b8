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


def test_the_fastest_mode_alone_is_the_last_of_all_modes():
    """dt_warnings takes the fastest mode from one eigenpair (timescale.fastest_mode)."""
    rng = np.random.default_rng(15)
    big = [-1] + [int(rng.integers(0, i)) for i in range(1, 90)]  # past DENSE_UP_TO
    for parents in ([-1, 0, 0, 2, 2], [-1, 0, 1, 2, 3, 4, 5, 6], big, [-1] + list(range(79))):
        n = len(parents)
        model = tree_model(list(rng.uniform(0.1, 3, n)), list(rng.uniform(0.2, 2, n)),
                           parents, [0.0] * n)
        every, one = T.modes(model), T.fastest_mode(model)
        assert one.omega == pytest.approx(every[-1].omega, rel=1e-10)
        assert (one.joint, one.number) == (every[-1].joint, every[-1].number) == (
            every[-1].joint, n)
    assert T.fastest_mode(single_pendulum(gravity=(0.0, 0.0))) is None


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


# -- force elements: a spring's oscillation and its damper's decay -----------------------
ELASTIC = os.path.join(MODELS, "elastic_pendulum.yaml")


def scene_file(path, bodies, springs, *, g=0.0, t_end=10.0, dt=0.01) -> str:
    """A model file of free bodies on springs, one line each: ``bodies`` {name: (mass, [x,
    y])}, ``springs`` {name: (ends, parameters)}, e.g. ``("ground, a", "stiffness: 5")``."""
    lines = ["mbsim: 1", "name: springs", f"gravity: [0, {g}]", "bodies:"]
    lines += [f"  {b}: {{mass: {m}}}" for b, (m, _x) in bodies.items()]
    lines += ["forces:"] + [f"  {s}: {{type: spring-damper, between: [{ends}], {params}}}"
                            for s, (ends, params) in springs.items()]
    lines += ["initial:"] + [f"  {b}: {{position: [{x[0]}, {x[1]}]}}"
                             for b, (_m, x) in bodies.items()]
    path.write_text("\n".join(lines + [f"simulation: {{t_end: {t_end}, dt: {dt}}}", ""]))
    return str(path)


def spring_file(tmp_path, *, g=0.0, ma=1.0, mb=1.0, ends="a, b", k=100.0, c=0.0, xa=1.0,
                t_end=10.0, dt=0.01, more=None) -> str:
    """Two free bodies on spring s1 along x (or ``ends="ground, a"``: a from the origin), of
    rest length 1 m, and the springs ``more``."""
    bodies = {"a": (ma, [xa, 0])} | ({"b": (mb, [2.2, 0])} if "b" in ends else {})
    springs = {"s1": (ends, f"stiffness: {k}, rest_length: 1, damping: {c}")} | (more or {})
    return scene_file(tmp_path / "spring.yaml", bodies, springs, g=g, t_end=t_end, dt=dt)


def place(path, text: str) -> str:
    """``LINE:COL`` of what follows the first ``text`` in the file ``path``."""
    for number, line in enumerate(open(path, encoding="utf-8").read().splitlines(), 1):
        if text in line:
            return f"{number}:{line.index(text) + len(text) + 1}"
    raise AssertionError(text)


def test_timescale_names_no_element_type():
    """The rule: only an element's module mentions its type; timescale asks every type."""
    from mbsim.elements.registry import TYPES

    with open(T.__file__, encoding="utf-8") as f:
        text = f.read().lower()
    for t in TYPES:
        if t.collection is not None:  # the tree's own (bodies, hinges, gravity) are native
            assert t.name not in text and not (t.type_name and t.type_name in text)
    assert "spring" not in text and "damper" not in text


@pytest.mark.parametrize("ma, mb, k", [(1.0, 1.0, 100.0), (0.2, 5.0, 3.0), (2.0, 1e9, 40.0)])
def test_spring_frequency_is_sqrt_k_over_the_reduced_mass(tmp_path, ma, mb, k):
    model = load_model(spring_file(tmp_path, ma=ma, mb=mb, k=k, c=0.3))
    (osc, path), (decay, dpath) = T.element_scales(model)
    assert osc.bodies == ("a", "b")
    assert osc.kind == "oscillation" and path == ("forces", "s1", "stiffness")
    assert osc.rate == pytest.approx(math.sqrt(k * (1 / ma + 1 / mb)), rel=1e-14)
    assert decay.kind == "decay" and dpath == ("forces", "s1", "damping")
    assert decay.rate == pytest.approx(0.3 * (1 / ma + 1 / mb), rel=1e-14)
    ground = load_model(spring_file(tmp_path, ma=ma, ends="ground, a", k=k))
    (osc, _path), = T.element_scales(ground)  # no damping, no decay scale
    assert osc.rate == pytest.approx(math.sqrt(k / ma), rel=1e-14)
    assert "'a' against ground" in osc.what and "spring 's1'" in osc.what


def _stiff_elastic(tmp_path, factor=1e6) -> str:
    text = open(ELASTIC, encoding="utf-8").read()
    assert "stiffness: 40 " in text
    path = tmp_path / "stiff.yaml"
    path.write_text(text.replace("stiffness: 40 ", f"stiffness: {40 * factor:g} "))
    return str(path)


def test_stiff_spring_at_a_long_dt_warns_and_names_the_spring(tmp_path):
    """elastic_pendulum.yaml with its spring 1e6 × stiffer: ω = √(4e7/1) = 6325 rad/s, a
    period of 0.99 ms against dt = 5 ms; the hanging tree has no joints to warn about."""
    path = _stiff_elastic(tmp_path)
    where = place(path, "stiffness: ")
    result = invoke("validate", path)
    assert result.exit_code == 0
    (row,) = warnings_of(result)
    assert row.startswith(f"{path}:{where}: forces.spring.stiffness: warning: dt = 0.005 s "
                          f"gives 0.2 steps per period of the axial oscillation of spring "
                          f"'spring' ('bob' against ground): period 0.000993 s, ω = 6.32e+03")
    assert row.endswith("(use dt ≤ 2e-05 s)")
    result = invoke("run", path, "--dt", 0.001, "--t-end", 0.01, "-o", tmp_path / "s.h5", "-q")
    assert result.exit_code == 0
    rows = warnings_of(result)
    assert rows[0].startswith(f"{path}:{where}: forces.spring.stiffness: warning: dt = "
                              f"0.001 s (from --dt) gives 0.99 steps per period")
    quiet = _stiff_elastic(tmp_path, factor=1.0)  # the shipped stiffness: 200 steps/period
    assert warnings_of(invoke("validate", quiet)) == []


def test_heavily_damped_spring_at_a_long_dt_warns(tmp_path):
    """c = 50 N s/m on two 1 kg bodies: τ = μ/c = 0.5/50 = 0.01 s, dt = 0.05 s is 5 τ (the
    midpoint factor (1 − 2.5)/(1 + 2.5) = −0.43: the relative speed flips sign each step)."""
    path = spring_file(tmp_path, k=1.0, c=50.0, dt=0.05)
    (row,) = warnings_of(invoke("validate", path))
    assert row.startswith(f"{path}:{place(path, 'damping: ')}: forces.s1.damping: warning: "
                          "dt = 0.05 s is 5 decay times of the damping of spring 's1' ('a' "
                          "and 'b'): τ = 0.01 s")
    assert row.endswith("(use dt ≤ 0.002 s)")
    assert warnings_of(invoke("validate", spring_file(tmp_path, k=1.0, c=50.0, dt=0.002))) == []


def test_a_spring_on_a_hinged_bob_warns_when_faster_than_the_tree(tmp_path):
    """The largest of the tree's modes and the elements' oscillations is the one checked."""
    text = open(os.path.join(MODELS, "damped_spring_pendulum.yaml"), encoding="utf-8").read()
    path = tmp_path / "dsp.yaml"
    path.write_text(text.replace("stiffness: 10 ", "stiffness: 1e6 "))
    (row,) = warnings_of(invoke("validate", path))
    assert "forces.damper.stiffness: warning: dt = 0.005 s gives 1.3 steps per period" in row
    model = load_model(str(path))
    slow = T.dt_warnings(model.with_simulation(dt=2.0))  # dt long for the swing too
    assert len(slow) == 2 and slow[0].path == "forces.damper.stiffness"  # one oscillation row
    assert slow[1].path == "forces.damper.damping"


def measured_period(path, out, centre=1.0) -> float:
    """The period of x − centre of body a in a run of ``path`` (centre: its equilibrium):
    twice the mean spacing of the zero crossings (linearly interpolated, least squares)."""
    assert invoke("run", path, "--every", 1, "-o", out, "-q").exit_code == 0
    with h5py.File(out, "r") as f:
        t = f["time"][:]
        x = f["bodies/a/position"][:, 0] - centre
        assert np.max(np.abs(f["bodies/a/position"][:, 1])) == 0.0  # it stays on the x axis
    k = np.nonzero(np.sign(x[1:]) != np.sign(x[:-1]))[0]
    crossings = t[k] - x[k] * (t[k + 1] - t[k]) / (x[k + 1] - x[k])
    assert len(crossings) >= 10
    return 2 * np.polyfit(np.arange(len(crossings)), crossings, 1)[0]


def test_measured_period_of_a_mass_on_a_spring_is_2pi_sqrt_m_over_k(tmp_path):
    """An independent check of the formula and of the element: 0.25 kg on 100 N/m from a
    fixed point, no gravity, released 0.1 m stretched: the zero crossings of the stretch in
    the results file give a period of 2π/√(k/m) = 0.314159 s to 1e-4 relative (the scheme's
    own error, (ω Δt)²/12 = 1.3e-6 at Δt = 2e-4 s, is far below it; measured: 0.314159684 s
    against 0.314159265 s, 1.33e-6 longer, the midpoint rule's lag to 4e-12)."""
    path = spring_file(tmp_path, ma=0.25, ends="ground, a", k=100.0, xa=1.1, t_end=3.2,
                       dt=2e-4)
    model = load_model(path)
    assert T.dt_warnings(model) == []
    period = measured_period(path, tmp_path / "s.h5")
    expected = 2 * math.pi / math.sqrt(100.0 / 0.25)
    assert period == pytest.approx(expected, rel=1e-4)
    w = 20.0 * 2e-4  # and it is the midpoint rule's: ω Δt / (2·atan(ω Δt/2)) periods
    assert period == pytest.approx(expected * w / (2 * math.atan(w / 2)), rel=1e-9)
    assert 2 * math.pi / T.element_estimate(model, "oscillation").rate == \
        pytest.approx(expected, rel=1e-14)


def test_springs_on_one_body_add_up_and_the_run_agrees(tmp_path):
    """a between two walls, 100 and 300 N/m, 1 kg: ω² = (k₁ + k₂)/m = 400, the per-body sum
    (each alone would say 10 or 17.3 rad/s); the run's period about the equilibrium
    x = 1.15 m is 2π/20 to 1e-4."""
    path = spring_file(tmp_path, ends="ground, a", xa=1.1, k=100.0, t_end=3.2, dt=2e-4,
                       more={"s2": ("a, ground", "at: [2.2, 0], stiffness: 300, "
                                                 "rest_length: 1")})
    model = load_model(path)
    est = T.element_estimate(model, "oscillation")
    assert est.rate == pytest.approx(20.0, rel=1e-14) and est.count == 2 and est.body == "a"
    assert est.path == ("forces", "s2", "stiffness")  # the stiffer one
    assert measured_period(path, tmp_path / "w.h5", centre=1.15) == \
        pytest.approx(2 * math.pi / 20.0, rel=1e-4)
    (row,) = T.dt_warnings(model.with_simulation(dt=0.05))
    assert row.path == "forces.s2.stiffness" and "the 2 elements' oscillations on body 'a' " \
        "together (an upper bound), the fastest the axial oscillation of spring 's2'" in \
        row.message and "ω = 20 rad/s" in row.message


def test_the_per_body_sum_bounds_a_linear_scene(tmp_path):
    """Zero-rest-length springs are exactly linear, K = (graph Laplacian) ⊗ I: the largest
    ω of M⁻¹K is at most the estimate, and not far below it (here within √2)."""
    masses = {"a": 1.0, "b": 0.3, "c": 2.5, "d": 0.7}
    springs = [("ground", "a", 50.0), ("a", "b", 20.0), ("b", "c", 80.0), ("c", "d", 5.0),
               ("a", "c", 30.0), ("ground", "d", 10.0)]
    path = scene_file(tmp_path / "scene.yaml",
                      {b: (m, [i, 0.5]) for i, (b, m) in enumerate(masses.items())},
                      {f"s{i}": (f"{a}, {b}", f"stiffness: {k}")
                       for i, (a, b, k) in enumerate(springs)}, t_end=1.0, dt=0.001)
    est = T.element_estimate(load_model(path), "oscillation")
    index = {b: i for i, b in enumerate(masses)}
    K = np.zeros((4, 4))
    for a, b, k in springs:
        for x, y in ((a, b), (b, a)):
            if x != "ground":
                K[index[x], index[x]] += k
                if y != "ground":
                    K[index[x], index[y]] -= k
    omega = math.sqrt(max(np.linalg.eigvals(np.linalg.solve(np.diag(list(masses.values())),
                                                            K)).real))
    assert omega <= est.rate * (1 + 1e-12) and est.rate <= math.sqrt(2) * omega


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
