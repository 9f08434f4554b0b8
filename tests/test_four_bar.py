"""A closed loop: the four-bar linkage of models/four_bar.yaml (crank-rocker, free under
gravity). Checked against things mbsim did not produce: the linkage's closed-form position
analysis (the coupler point C on circles about B and D), energy conservation, the joints."""
from __future__ import annotations

import os

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from mbsim.cli.main import cli
from mbsim.errors import MbsimError
from mbsim.model.loader import load_model

FILE = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "models",
                    "four_bar.yaml")
A, B, C, D = 0.2, 0.7, 0.5, 0.8  # crank, coupler, rocker, ground link (m)


def _point(r, phi, a):
    return r + a * np.stack([np.cos(phi), np.sin(phi)], axis=-1)


def test_the_loop_is_found_and_its_pose_solved():
    m = load_model(FILE)
    assert [j.name for j in m.joints] == ["A", "B", "D", "C"]  # the closing joint last
    assert m.initial.angle[0] == pytest.approx(np.pi / 2, abs=0) and m.initial.rate[0] == 6.0
    r = {b.name: np.array(m.initial.position[i]) for i, b in enumerate(m.bodies)}
    phi = {b.name: m.initial.orientation[i] for i, b in enumerate(m.bodies)}
    w = {b.name: m.initial.spin[i] for i, b in enumerate(m.bodies)}
    v = {b.name: np.array(m.initial.velocity[i]) for i, b in enumerate(m.bodies)}
    coupler_b = _point(r["coupler"], phi["coupler"], B / 2)
    rocker_b = _point(r["rocker"], phi["rocker"], C / 2)
    assert np.max(np.abs(coupler_b - rocker_b)) <= 1e-14  # C closes
    # and its velocity: v + ω × arm at both ends of C agree
    def vel(name, a):
        arm = a * np.array([np.cos(phi[name]), np.sin(phi[name])])
        return v[name] + w[name] * np.array([-arm[1], arm[0]])
    assert np.max(np.abs(vel("coupler", B / 2) - vel("rocker", C / 2))) <= 1e-12


def test_four_bar_follows_the_closed_form_and_keeps_energy_and_joints(tmp_path):
    out = tmp_path / "fb.h5"
    result = CliRunner().invoke(cli, ["run", FILE, "-o", str(out), "-q", "--dt", "1e-4",
                                      "--t-end", "10", "--every", "10"])
    assert result.exit_code == 0, result.output
    with h5py.File(out, "r") as f:
        e = f["energy/total"][:]
        assert np.max(np.abs(e - e[0])) / abs(e[0]) <= 1e-11  # 10^5 steps
        assert f["solver/constraint_violation"][:].max() <= 1e-12
        assert f["joints/A/angle"][-1] - f["joints/A/angle"][0] > 4 * np.pi  # it cranks
        # closed-form position analysis from the crank angle alone: C on the circles of
        # radius B about the crank's end and C about D; the branch nearest mbsim's
        crank = f["bodies/crank/angle"][:]
        tip = _point(np.zeros(2), crank, A)
        rocker_r, rocker_phi = f["bodies/rocker/position"][:], f["bodies/rocker/angle"][:]
        c_mbsim = _point(rocker_r, rocker_phi, C / 2)
        d = np.array([D, 0.0]) - tip
        dist = np.hypot(d[:, 0], d[:, 1])
        along = (B * B - C * C + dist * dist) / (2 * dist)
        across = np.sqrt(B * B - along * along)
        u = d / dist[:, None]
        n = np.stack([-u[:, 1], u[:, 0]], axis=1)
        c1 = tip + along[:, None] * u + across[:, None] * n
        c2 = tip + along[:, None] * u - across[:, None] * n
        gap = np.minimum(np.hypot(*(c1 - c_mbsim).T), np.hypot(*(c2 - c_mbsim).T))
        assert gap.max() <= 1e-12


def test_a_linkage_that_cannot_be_assembled_names_its_joints(tmp_path):
    text = open(FILE).read().replace("coupler: {type: bar, mass: 1.5, length: 0.7}",
                                     "coupler: {type: bar, mass: 1.5, length: 0.05}")
    with pytest.raises(MbsimError) as err:
        load_model(tmp_path / "short.yaml", text=text)
    message = str(err.value)
    assert "short.yaml:" in message and "joints.C" in message
    assert "the loop of joints B, D, C cannot be closed" in message
    assert "can the linkage be assembled" in message


def test_a_loop_without_free_joints_that_does_not_close_says_what_to_do(tmp_path):
    text = open(FILE).read().replace(", solve: true", "")
    with pytest.raises(MbsimError) as err:
        load_model(tmp_path / "held.yaml", text=text)
    assert "the loop does not close at the angles given" in str(err.value)
    assert "solve: true" in str(err.value)


def _one_dof(m):
    """The four-bar as the 1-DOF system it is, written independently of the element terms:
    the crank angle θ, the other bodies from the closed-form position analysis (complex-step
    derivatives, exact to round-off), T = ½ M(θ) θ̇², M θ̈ + ½ M'(θ) θ̇² + V'(θ) = 0."""
    g = 9.807
    mass = {b.name: b.mass for b in m.bodies}
    inertia = {b.name: b.inertia for b in m.bodies}
    # the branch of C the model starts on
    i = [b.name for b in m.bodies].index("rocker")
    c0 = _point(np.array(m.initial.position[i]), m.initial.orientation[i], C / 2)
    tip0 = _point(np.zeros(2), m.initial.orientation[0], A)
    d0 = np.array([D, 0.0]) - tip0
    side = np.sign(d0[0] * (c0 - tip0)[1] - d0[1] * (c0 - tip0)[0])

    def poses(theta):  # complex-safe
        tip = np.array([A * np.cos(theta), A * np.sin(theta)])
        d = np.array([D, 0.0]) - tip
        dist = np.sqrt(d[0] ** 2 + d[1] ** 2)
        along = (B * B - C * C + dist * dist) / (2 * dist)
        across = np.sqrt(B * B - along * along)
        u = d / dist
        c = tip + along * u + side * across * np.array([-u[1], u[0]])
        # each body: its centre of mass and a vector along it (its angle's direction)
        return {"crank": (tip / 2, tip), "coupler": ((tip + c) / 2, c - tip),
                "rocker": ((np.array([D, 0.0]) + c) / 2, c - np.array([D, 0.0]))}

    def rates(theta):  # ∂r/∂θ and ∂φ/∂θ of every body, by the complex step
        h = 1e-30
        p = poses(theta + 1j * h)
        out = {}
        for k, (r, v) in p.items():
            re, dv = np.real(v), np.imag(v) / h
            out[k] = (np.imag(r) / h, (re[0] * dv[1] - re[1] * dv[0]) / (re @ re))
        return out

    def M(theta):
        return sum(mass[k] * (r @ r) + inertia[k] * w * w for k, (r, w) in rates(theta).items())

    def dV(theta):
        return sum(mass[k] * g * r[1] for k, (r, _w) in rates(theta).items())

    def rhs(_t, y):
        theta, w = y
        h = 1e-5
        dM = (M(theta + h) - M(theta - h)) / (2 * h)
        return [w, -(0.5 * dM * w * w + dV(theta)) / M(theta)]

    return poses, rhs


def test_four_bar_agrees_with_its_one_dof_equation_and_is_second_order(tmp_path):
    """HWP (maximal coordinates, a loop) against the linkage's own 1-DOF equation of motion
    integrated by DOP853 at rtol 1e-12: RMS position error over 10 s ≤ 1e-6 m at dt 5e-5
    (measured: 4.50e-4, 1.12e-4, 1.12e-6, 2.81e-7 m at dt 2e-3, 1e-3, 1e-4, 5e-5), and the
    observed order 2."""
    from scipy.integrate import solve_ivp

    m = load_model(FILE)
    poses, rhs = _one_dof(m)
    t = np.linspace(0.0, 10.0, 1001)
    sol = solve_ivp(rhs, (0.0, 10.0), [m.initial.orientation[0], m.initial.spin[0]],
                    method="DOP853", rtol=1e-12, atol=1e-12, t_eval=t)
    ref = np.array([[np.real(poses(th)[k][0]) for k in ("crank", "coupler", "rocker")]
                    for th in sol.y[0]])
    errors = {}
    for dt in (5e-5, 2e-3, 1e-3):
        out = tmp_path / f"fb{dt:g}.h5"
        result = CliRunner().invoke(cli, ["run", FILE, "-o", str(out), "-q", "--dt", str(dt),
                                          "--every", str(round(0.01 / dt))])
        assert result.exit_code == 0, result.output
        with h5py.File(out, "r") as f:
            np.testing.assert_allclose(f["time"][:], t, atol=1e-9)
            got = np.stack([f[f"bodies/{k}/position"][:] for k in ("crank", "coupler",
                                                                    "rocker")], axis=1)
        d = got - ref
        errors[dt] = float(np.sqrt(np.mean(np.sum(d * d, axis=-1))))
    assert errors[5e-5] <= 1e-6, errors
    order = np.log(errors[2e-3] / errors[1e-3]) / np.log(2.0)
    assert abs(order - 2.0) < 0.05, errors


def test_a_redundant_hinge_is_named(tmp_path):
    """A second hinge at the same points holds nothing more: the constraint rows are
    dependent, which the loader reports with the joints instead of a singular Jacobian
    later."""
    text = open(FILE).read().replace(
        "  C: {type: hinge, parent: coupler, parent_point: b, child: rocker, child_point: b}",
        "  C: {type: hinge, parent: coupler, parent_point: b, child: rocker, child_point: b}\n"
        "  C2: {type: hinge, parent: coupler, parent_point: b, child: rocker, child_point: b}")
    with pytest.raises(MbsimError) as err:
        load_model(tmp_path / "twice.yaml", text=text)
    message = str(err.value)
    assert "twice.yaml:" in message and "C, C2" in message and "redundant" in message


def test_a_linkage_at_its_dead_point_is_named(tmp_path):
    """A four-bar with the coupler and rocker in line (crank-rocker at a toggle: here the
    rocker's hinge at D, the coupler and rocker collinear, the crank pointing at D)."""
    # crank along +x from A to (0.2, 0); coupler 0.1 then rocker 0.5 in line to D (0.8, 0):
    # 0.2 + 0.1 + 0.5 = 0.8, all on the x axis — a flattened, singular position
    text = open(FILE).read().replace("length: 0.7}", "length: 0.1}").replace(
        "A: {angle: 90 deg, rate: 6 rad/s}", "A: {angle: 0 deg, rate: 0}").replace(
        "B: {angle: -60 deg, rate: 0, solve: true}", "B: {angle: 0 deg, rate: 0}").replace(
        "D: {angle: 100 deg, rate: 0, solve: true}", "D: {angle: 180 deg, rate: 0}")
    with pytest.raises(MbsimError) as err:
        load_model(tmp_path / "dead.yaml", text=text)
    message = str(err.value)
    assert "dead.yaml:" in message and "dead point" in message and "(C)" in message


def test_animate_draws_the_bars_where_the_joints_are(tmp_path):
    """The movie's segments for rigid bodies: each bar from end a to end b, from its stored
    position and angle; the crank's segment starts at the ground hinge A."""
    from mbsim.post.frames import sample_frames
    from mbsim.results.reader import open_results

    out = tmp_path / "fb.h5"
    runner = CliRunner()
    assert runner.invoke(cli, ["run", FILE, "-o", str(out), "-q", "--t-end", "0.5"]).exit_code == 0
    movie = tmp_path / "fb.gif"
    result = runner.invoke(cli, ["animate", str(out), "-o", str(movie), "--max-frames", "5"])
    assert result.exit_code == 0, result.output
    assert movie.stat().st_size > 0
    with open_results(str(out)) as res:
        frames = sample_frames(res, np.array([0.0, 0.25]))
        segments = frames.ends(1)
    assert len(segments) == 3  # three bars, no rods
    crank = segments[0]
    np.testing.assert_allclose(crank[0], [0.0, 0.0], atol=1e-9)  # end a at the hinge A
    np.testing.assert_allclose(np.hypot(*(crank[1] - crank[0])), A, rtol=1e-12)


def test_validate_reports_what_closing_the_loop_moved():
    """Each guessed coordinate: the guess, what it was solved to and the change (the
    crank's angle and rate, given exactly, are not listed)."""
    m = load_model(FILE)
    result = CliRunner().invoke(cli, ["validate", FILE])
    assert result.exit_code == 0, result.output
    lines = [ln for ln in result.output.splitlines() if "closing the loop" in ln]
    assert [ln.split(": ")[1].split(" ")[0] for ln in lines] == ["B.angle", "D.angle"]
    solved = {jt.name: np.degrees(m.initial.angle[i]) for i, jt in enumerate(m.joints)}
    for line, guess in zip(lines, (-60.0, 100.0)):
        name = line.split(": ")[1].split(".")[0]
        assert f"{guess:g}° → {solved[name]:.6g}°" in line
        assert f"moved {'+' if solved[name] > guess else '−'}{abs(solved[name] - guess):.6g}°" \
            in line
    assert [a[:2] for a in m.assembled] == [("B", "angle"), ("D", "angle")]


def test_four_bar_takes_few_newton_iterations_and_stays_exact():
    """Format 2's Newton stops on its contraction once the residual is at round-off, from a
    quartic predictor (mbsim.kernels.hwp): the four-bar at dt = 1e-3 took 2.47 iterations a
    step with the update test and the cubic, 1.23 with them; energy and joints stay at
    round-off."""
    from mbsim.solver.hwp import HWPMarcher

    m = load_model(FILE)
    marcher = HWPMarcher(m)
    chunk, _c, status = marcher.advance(marcher.n_total)
    assert status.state == "finished"
    c = marcher.counters
    assert c["iterations"] / c["steps"] < 1.4
    assert c["roundoff_steps"] == 0
    g = marcher.graph
    e = g.energy(chunk.position, chunk.velocity, chunk.z)[2]
    assert np.max(np.abs(e - e[0])) / abs(e[0]) < 2e-14
    assert chunk.violation.max() < 1e-15


def test_a_checkpoint_with_the_four_row_history_restores():
    """A checkpoint written before format 2's predictor kept five solutions (four rows of
    history) restores: the fifth row fills as the run goes on."""
    from mbsim.solver.hwp import HWPMarcher

    m = load_model(FILE)
    whole = HWPMarcher(m)
    assert whole.hist.shape[0] == 5
    whole.advance(400)
    first = HWPMarcher(m)
    first.advance(200)
    floats, ints = first.checkpoint()
    nz = first.hist.shape[1]
    old = np.concatenate([floats[:4 * nz], floats[5 * nz:]])  # the four-row layout
    second = HWPMarcher(m)
    second.restore(old, np.array([ints[0], min(int(ints[1]), 4)]))
    assert second.step == 200 and second.n_hist == 4
    np.testing.assert_array_equal(second.hist[:4], first.hist[:4])
    chunk, _c, _s = second.advance(200)
    assert second.step == 400 and second.n_hist == 5
    np.testing.assert_allclose(second.hist[0], whole.hist[0], rtol=0, atol=1e-9)
