"""Sliders and pin-slots (format 2, element type 'prismatic'): their quadratic forms against
the geometry they stand for, their Jacobian against finite differences, and three scenes
checked against things mbsim did not produce — the slider-crank (closed-form piston
position, its 1-DOF equation of motion), the cart-pole (its 2-DOF equations, the fixed
centre of mass) and the trammel of Archimedes (ellipses, the compound pendulum's elliptic
period). docs/derivation.md §13."""
from __future__ import annotations

import math
import os

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from _rigid_models import G, assert_jacobian_and_pattern, lagrange, period
from mbsim.assembly.graph import build
from mbsim.cli.main import cli
from mbsim.elements import prismatic
from mbsim.elements.registry import index
from mbsim.errors import MbsimError
from mbsim.model.loader import load_model
from mbsim.model.types import Prismatic

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SLIDER_CRANK = os.path.join(ROOT, "models", "slider_crank.yaml")
CART_POLE = os.path.join(ROOT, "models", "cart_pole.yaml")
TRAMMEL = os.path.join(ROOT, "tests", "data", "format2", "trammel.yaml")
R_CRANK, L_ROD = 0.1, 0.3  # slider_crank.yaml (m)


def run(tmp_path, path, *args):
    out = tmp_path / (os.path.basename(path) + "".join(args).replace(" ", "") + ".h5")
    result = CliRunner().invoke(cli, ["run", path, "-o", str(out), "-q", *args])
    assert result.exit_code == 0, result.output
    return h5py.File(out, "r")


def _rot(phi, p):
    c, s = math.cos(phi), math.sin(phi)
    return np.array([c * p[0] - s * p[1], s * p[0] + c * p[1]])


@pytest.mark.parametrize("locked", [True, False])
def test_the_forms_are_the_distance_from_the_line_and_the_rotation_lock(locked):
    """At any q (directors not of unit length either), row 1 is n(d_p)·(P_c − O) with
    n = R A_u d_p, O = r_p + A_o d_p, and a slider's row 2 is (R R(φ₀) d_p)·d_c."""
    jt = Prismatic("j", "p", "c", parent_point=(0.3, -0.2), axis=(0.6, 0.8),
                   child_point=(-0.1, 0.4), locked=locked, angle=0.7)
    rng = np.random.default_rng(1)
    for _ in range(5):
        q = rng.standard_normal(8)
        rc, dc, rp, dp = q[0:2], q[2:4], q[4:6], q[6:8]
        Rot = np.array([[0.0, -1.0], [1.0, 0.0]])

        def at(r, d, p):
            return r + p[0] * d + p[1] * (Rot @ d)

        n = Rot @ (0.6 * dp + 0.8 * (Rot @ dp))
        want = [n @ (at(rc, dc, jt.child_point) - at(rp, dp, jt.parent_point))]
        if locked:
            c0, s0 = math.cos(0.7), math.sin(0.7)
            want.append((Rot @ (np.array([[c0, -s0], [s0, c0]]) @ dp)) @ dc)
        got = [0.5 * q @ h @ q + b @ q + c for h, b, c in prismatic.forms(jt)]
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-14)
        # ground: the parent held at r_p = 0, d_p = (1, 0)
        q[4:8] = (0.0, 0.0, 1.0, 0.0)
        folded = [prismatic.fold_ground(*f) for f in prismatic.forms(jt)]
        np.testing.assert_allclose([0.5 * q[:4] @ h[:4, :4] @ q[:4] + b[:4] @ q[:4] + c
                                    for h, b, c in folded],
                                   [0.5 * q @ h @ q + b @ q + c
                                    for h, b, c in prismatic.forms(jt)], rtol=0, atol=1e-14)


def _body_slider(path):
    """A slider on a body (not ground) with its line off the body's centre: the slider-crank
    with the piston sliding in a guide carried by the crank's end instead (a
    contrived but complete use of every parent term)."""
    text = open(path).read().replace(
        "guide:     {type: slider, parent: ground, at: [0, 0], axis: [1, 0], child: piston,",
        "guide:     {type: slider, parent: rod, parent_point: [0.05, 0.02], axis: [0.6, 0.8],"
        " angle: 0.3, child: piston,")
    return text


WELDED = os.path.join(ROOT, "tests", "data", "format2", "welded.yaml")


@pytest.mark.parametrize("path", [SLIDER_CRANK, CART_POLE, TRAMMEL, WELDED, "body"])
def test_jacobian_matches_finite_differences_and_its_pattern(path, tmp_path):
    if path == "body":
        p = tmp_path / "body.yaml"
        p.write_text(_body_slider(SLIDER_CRANK).replace("  wrist_pin:", "  #").replace(
            "              child_point: b}      # closes the loop", ""))
        model = load_model(p)
    else:
        model = load_model(path)
    g = build(model)
    assert len(g.elements[index("prismatic")][0]) >= 1
    assert_jacobian_and_pattern(g)


def _slider_crank_poses(model):
    """The slider-crank's bodies from its crank angle θ alone: the piston at
    x = r cos θ + sqrt(l² − r² sin² θ) on the x axis, the rod between."""
    def poses(q):
        theta = q[0]
        tip = np.array([R_CRANK * np.cos(theta), R_CRANK * np.sin(theta)])
        x = R_CRANK * np.cos(theta) + np.sqrt(L_ROD ** 2 - (R_CRANK * np.sin(theta)) ** 2)
        piston = np.array([x, 0.0 * x])
        return {"crank": (tip / 2, tip), "rod": ((tip + piston) / 2, piston - tip),
                "piston": (piston, np.array([1.0 + 0.0 * x, 0.0 * x]))}
    return poses


def test_slider_crank_follows_its_closed_form_and_keeps_energy_and_joints(tmp_path):
    """10⁵ steps: the piston where the crank angle puts it (closed form) to 1e-12 m, the
    constraints at round-off, energy to 1e-11."""
    with run(tmp_path, SLIDER_CRANK, "--dt", "1e-4", "--t-end", "10", "--every", "10") as f:
        e = f["energy/total"][:]
        assert np.max(np.abs(e - e[0])) / abs(e[0]) <= 1e-11
        assert f["solver/constraint_violation"][:].max() <= 1e-12
        theta = f["joints/crank_pin/angle"][:]
        assert theta[-1] - theta[0] > 8 * np.pi  # it cranks
        x = R_CRANK * np.cos(theta) + np.sqrt(L_ROD ** 2 - (R_CRANK * np.sin(theta)) ** 2)
        assert np.abs(f["joints/guide/displacement"][:] - x).max() <= 1e-12
        assert np.abs(f["bodies/piston/position"][:, 0] - x).max() <= 1e-12
        assert np.abs(f["bodies/piston/position"][:, 1]).max() <= 1e-12
        assert np.abs(f["bodies/piston/angle"][:]).max() <= 1e-12  # locked
        # the guide's force is normal to it (vertical), its rate the piston's speed
        assert np.isnan(f["joints/guide/reaction"][0]).all()  # no step yet: no force
        assert np.abs(f["joints/guide/reaction"][1:, 0]).max() == 0.0
        np.testing.assert_allclose(f["joints/guide/displacement_rate"][:],
                                   f["bodies/piston/velocity"][:, 0], rtol=0, atol=1e-12)


def test_slider_crank_agrees_with_its_one_dof_equation_and_is_second_order(tmp_path):
    """HWP against the crank's own equation of motion (Lagrange in θ, DOP853 at rtol
    1e-12): RMS body-position error over 10 s ≤ 1e-6 m at small dt, order 2 (measured:
    6.85e-3, 1.72e-3, 1.73e-5, 1.08e-6 m at dt 2e-3, 1e-3, 1e-4, 2.5e-5: the crank turns
    at ~20 rad/s)."""
    from scipy.integrate import solve_ivp

    m = load_model(SLIDER_CRANK)
    poses = _slider_crank_poses(m)
    mass = {b.name: b.mass for b in m.bodies}
    inertia = {b.name: b.inertia for b in m.bodies}
    r, l = R_CRANK, L_ROD

    def M(theta):  # T = ½ M(θ) θ̇², from the closed-form positions (complex-safe)
        s, c = np.sin(theta), np.cos(theta)
        w = np.sqrt(l * l - r * r * s * s)
        dx = -r * s - r * r * s * c / w  # the piston's x'(θ)
        dpsi = -r * c / w  # the rod's angle ψ = −asin(r s / l)
        return (mass["crank"] * r * r / 4 + inertia["crank"] + inertia["rod"] * dpsi ** 2
                + mass["rod"] * (((dx - r * s) / 2) ** 2 + (r * c / 2) ** 2)
                + mass["piston"] * dx * dx)

    def rhs(_t, y):
        theta, w = y
        dM = np.imag(M(theta + 1e-30j)) / 1e-30
        dV = G * (mass["crank"] + mass["rod"]) * r * np.cos(theta) / 2
        return [w, -(0.5 * dM * w * w + dV) / M(theta)]

    t = np.linspace(0.0, 10.0, 1001)
    sol = solve_ivp(rhs, (0.0, 10.0), [m.initial.orientation[0], m.initial.spin[0]],
                    method="DOP853", rtol=1e-12, atol=1e-12, t_eval=t)
    ref = np.array([[np.real(poses([th])[k][0]) for k in ("crank", "rod", "piston")]
                    for th in sol.y[0]])
    errors = {}
    for dt in (2e-5, 2e-3, 1e-3):
        with run(tmp_path, SLIDER_CRANK, "--dt", str(dt), "--t-end", "10",
                 "--every", str(round(0.01 / dt))) as f:
            np.testing.assert_allclose(f["time"][:], t, atol=1e-9)
            got = np.stack([f[f"bodies/{k}/position"][:] for k in ("crank", "rod", "piston")],
                           axis=1)
        d = got - ref
        errors[dt] = float(np.sqrt(np.mean(np.sum(d * d, axis=-1))))
    assert errors[2e-5] <= 1e-6, errors
    order = np.log(errors[2e-3] / errors[1e-3]) / np.log(2.0)
    assert abs(order - 2.0) < 0.05, errors


def test_cart_pole_agrees_with_its_two_dof_equations(tmp_path):
    """The cart x and the pole angle θ as the minimum coordinates (Lagrange, DOP853): RMS
    ≤ 1e-6 m at dt 1e-4; no horizontal force acts, so the centre of mass stays put."""
    from scipy.integrate import solve_ivp

    m = load_model(CART_POLE)
    top = dict(m.bodies[0].points)["top"]
    half = 0.4

    def poses(q):
        x, th = q
        cart = np.array([x, 0.0 * x])
        pole = cart + np.array([top[0], top[1]]) + half * np.array([np.cos(th), np.sin(th)])
        return {"cart": (cart, np.array([1.0 + 0.0 * x, 0.0 * x])),
                "pole": (pole, np.array([np.cos(th), np.sin(th)]))}

    mass = {b.name: b.mass for b in m.bodies}
    inertia = {b.name: b.inertia for b in m.bodies}
    t = np.linspace(0.0, 5.0, 501)
    sol = solve_ivp(lagrange(poses, mass, inertia), (0.0, 5.0),
                    [0.0, m.initial.angle[1], 0.0, 0.0], method="DOP853", rtol=1e-12,
                    atol=1e-12, t_eval=t)
    ref = np.array([[np.real(poses(q)[k][0]) for k in ("cart", "pole")] for q in sol.y[:2].T])
    with run(tmp_path, CART_POLE, "--dt", "1e-4", "--every", "100") as f:
        got = np.stack([f[f"bodies/{k}/position"][:] for k in ("cart", "pole")], axis=1)
        np.testing.assert_allclose(f["joints/rail/displacement"][:], got[:, 0, 0], atol=1e-15)
        cm = (mass["cart"] * got[:, 0, 0] + mass["pole"] * got[:, 1, 0]) / sum(mass.values())
        assert np.abs(cm - cm[0]).max() <= 1e-13
        e = f["energy/total"][:]
        assert np.max(np.abs(e - e[0])) / abs(e[0]) <= 1e-11
    d = got - ref
    assert float(np.sqrt(np.mean(np.sum(d * d, axis=-1)))) <= 1e-6


def test_the_trammel_draws_ellipses_and_swings_as_a_compound_pendulum(tmp_path):
    """Two pin-slots (one closes the loop): each point of the bar on its ellipse
    x²/(L−s)² + y²/s² = 1 (s its distance from end a), and the period that of a bar
    pinned at its end, 4 sqrt(2L/3g) K(sin²(θ₀/2)), θ₀ = 60°."""
    from scipy.special import ellipk

    L, dt = 1.0, 1e-4
    exact = 4 * math.sqrt(2 * L / (3 * G)) * ellipk(math.sin(math.pi / 6) ** 2)
    with run(tmp_path, TRAMMEL, "--dt", str(dt), "--t-end", str(2.3 * exact)) as f:
        t = f["time"][:]
        r, phi = f["bodies/bar/position"][:], f["bodies/bar/angle"][:]
        xa = f["joints/floor/displacement"][:]
        assert f["solver/constraint_violation"][:].max() <= 1e-12
        e = f["energy/total"][:]
        assert np.max(np.abs(e - e[0])) / abs(e[0]) <= 1e-11
    d = np.stack([np.cos(phi), np.sin(phi)], axis=1)
    for s in (0.0, 0.25, 0.5, 1.0):  # distance from end a along the bar
        p = r + (s - L / 2) * d
        if 0 < s < L:
            assert np.abs((p[:, 0] / (L - s)) ** 2 + (p[:, 1] / s) ** 2 - 1).max() < 1e-12
        elif s == 0:
            assert np.abs(p[:, 1]).max() < 1e-13 and np.abs(p[:, 0] - xa).max() < 1e-13
        else:
            assert np.abs(p[:, 0]).max() < 1e-13
    T = period(t, xa)  # x_a = L sin θ crosses zero as θ does
    assert abs(T / exact - 1) < 1e-6, T / exact - 1


HOSTILE = [
    ("unknown-point", ("child_point: [0, 0]}", "child_point: centre}"), "joints.guide.child_point",
     "'centre' is not a point of 'piston'"),
    ("zero-axis", ("axis: [1, 0]", "axis: [0, 0]"), "joints.guide.axis", "is zero"),
    ("pin-slot-angle", ("type: slider, parent: ground, at: [0, 0], axis: [1, 0]",
                        "type: pin-slot, angle: 1, parent: ground, at: [0, 0], axis: [1, 0]"),
     "joints.guide.angle", "a pin-slot's rotation is free"),
    ("slider-initial-angle", ("guide:     {displacement: 0.3 m, solve: true}",
                              "guide:     {displacement: 0.3 m, angle: 1, solve: true}"),
     "initial.guide.angle", "a slider's rotation is locked"),
    ("hinge-displacement", ("crank_pin: {angle: 60 deg, rate: 20 rad/s}",
                            "crank_pin: {angle: 60 deg, rate: 20 rad/s, displacement: 1}"),
     "initial.crank_pin.displacement", "'crank_pin' is a hinge: it has no 'displacement'"),
    ("weld-axis", ("guide:     {type: slider, parent: ground, at: [0, 0], axis: [1, 0],",
                   "guide:     {type: weld, parent: ground, at: [0, 0], axis: [1, 0],"),
     "joints.guide.axis", "a weld has no axis"),
    ("slider-without-axis", ("at: [0, 0], axis: [1, 0], child: piston", "at: [0, 0], child: piston"),
     "joints.guide", "missing 'axis'"),
    ("slider-at-and-point", ("axis: [1, 0], child: piston,",
                             "axis: [1, 0], parent_point: [0, 0], child: piston,"),
     "joints.guide.parent_point", "'parent_point' is only for a slider whose parent is a"),
]


@pytest.mark.parametrize("name,edit,where,message", HOSTILE, ids=[h[0] for h in HOSTILE])
def test_hostile_slider_files_say_where_and_what(name, edit, where, message, tmp_path):
    text = open(SLIDER_CRANK).read()
    assert edit[0] in text
    p = tmp_path / f"{name}.yaml"
    p.write_text(text.replace(edit[0], edit[1]))
    result = CliRunner().invoke(cli, ["validate", str(p)])
    assert result.exit_code != 0
    assert "Traceback" not in result.output
    assert f"{name}.yaml:" in result.output and where in result.output, result.output
    assert message in result.output, result.output


def test_a_slider_crank_that_cannot_be_assembled_and_redundant_guides_are_named(tmp_path):
    text = open(SLIDER_CRANK).read()
    # the piston's guide 0.5 m above the crank: a rod of 0.3 m cannot reach it
    far = tmp_path / "far.yaml"
    far.write_text(text.replace("guide:     {type: slider, parent: ground, at: [0, 0],",
                                "guide:     {type: slider, parent: ground, at: [0, 0.5],"))
    with pytest.raises(MbsimError) as err:
        load_model(far)
    message = str(err.value)
    assert "far.yaml:" in message and "joints.wrist_pin" in message
    assert "cannot be closed" in message and "can the linkage be assembled" in message
    # a second guide along the same line: it holds nothing more
    twice = tmp_path / "twice.yaml"
    twice.write_text(text.replace(
        "  wrist_pin:", "  guide2:    {type: slider, parent: ground, at: [0.1, 0], axis: [-1, 0],"
        " child: piston, child_point: [0, 0]}\n  wrist_pin:"))
    with pytest.raises(MbsimError) as err:
        load_model(twice)
    message = str(err.value)
    assert "twice.yaml:" in message and "redundant" in message and "guide2" in message
    # a slider whose child is its parent
    itself = tmp_path / "itself.yaml"
    itself.write_text(text.replace("guide:     {type: slider, parent: ground,",
                                   "guide:     {type: slider, parent: piston,").replace(
        "at: [0, 0], axis: [1, 0], child: piston", "parent_point: [0, 0], axis: [1, 0], "
        "child: piston"))
    result = CliRunner().invoke(cli, ["validate", str(itself)])
    assert result.exit_code != 0 and "Traceback" not in result.output
    assert "itself.yaml:" in result.output and "joints.guide" in result.output, result.output


def test_sections_on_a_slider_are_refused(tmp_path):
    p = tmp_path / "sec.yaml"
    p.write_text(open(SLIDER_CRANK).read() + "\nsections:\n  s: {joint: guide, angle: 0}\n")
    result = CliRunner().invoke(cli, ["validate", str(p)])
    assert result.exit_code != 0 and "sections.s.joint" in result.output
    assert "'guide' is a slider" in result.output, result.output


def test_mbsim_graph_prints_the_slider_rows():
    result = CliRunner().invoke(cli, ["graph", SLIDER_CRANK])
    assert result.exit_code == 0, result.output
    assert "f1[guide]" in result.output and "f2[guide]" in result.output
    assert "rotation locked" in result.output


def test_a_welded_pair_swings_as_one_physical_pendulum(tmp_path):
    """Bar and plate welded: the weld holds the point and the 30° to round-off, and the
    pair's period is that of one rigid body with their combined centre of mass c and
    inertia J_O about the hinge: 4 sqrt(J_O/(m g h)) K(sin²(θ₀/2)), h = |c|."""
    from scipy.special import ellipk

    path = WELDED
    m = load_model(path)
    bar, plate = m.bodies
    phi0 = math.radians(30)
    # in the bar's frame with the hinge at the origin and the bar along x
    c_bar = np.array([0.5, 0.0])
    c_plate = np.array([1.0, 0.0]) - _rot(phi0, plate.point("corner"))
    mass = bar.mass + plate.mass
    c = (bar.mass * c_bar + plate.mass * c_plate) / mass
    J_O = bar.inertia + bar.mass * c_bar @ c_bar + plate.inertia + plate.mass * c_plate @ c_plate
    h = float(np.hypot(*c))
    start = m.initial.orientation[0] + math.atan2(c[1], c[0])  # c's angle in the scene
    theta0 = start + math.pi / 2  # from hanging
    exact = 4 * math.sqrt(J_O / (mass * G * h)) * ellipk(math.sin(theta0 / 2) ** 2)
    with run(tmp_path, path, "--dt", "1e-4", "--t-end", str(2.3 * exact)) as f:
        t = f["time"][:]
        rb, rp = f["bodies/bar/position"][:], f["bodies/plate/position"][:]
        rel = f["bodies/plate/angle"][:] - f["bodies/bar/angle"][:]
        assert f["solver/constraint_violation"][:].max() <= 1e-12
        assert np.abs(f["joints/glue/displacement"][:]).max() <= 1e-12
        e = f["energy/total"][:]
        assert np.max(np.abs(e - e[0])) / abs(e[0]) <= 1e-11
    assert np.abs(rel - phi0).max() <= 1e-12
    cm = (bar.mass * rb + plate.mass * rp) / mass
    assert np.abs(np.hypot(cm[:, 0], cm[:, 1]) - h).max() <= 1e-12  # on its circle
    T = period(t, np.arctan2(cm[:, 1], cm[:, 0]) + math.pi / 2)
    assert abs(T / exact - 1) < 1e-6, T / exact - 1


@pytest.mark.parametrize("path", [SLIDER_CRANK, CART_POLE, TRAMMEL, WELDED],
                         ids=["slider-crank", "cart-pole", "trammel", "welded"])
def test_hwp_agrees_with_the_dae_reference_at_second_order(path, tmp_path):
    """The independent reference (``--method reference``: the index-1 DAE in x, y, φ,
    derivation §14) against HWP over 1 s: every body's position at order 2 (measured
    2.000 for all four; RMS 1.2e-6, 9.4e-9, 6.6e-9, 9.0e-9 m at dt 1e-4), and the joints'
    reactions the same forces (λ is a step's midpoint value stored at its end: they differ
    by O(dt), under 2 % here)."""
    with run(tmp_path, path, "--method", "reference", "--t-end", "1") as ref:
        bodies = list(ref["bodies"])
        want = np.concatenate([ref[f"bodies/{k}/position"][:] for k in bodies], axis=1)
        joints = [k for k in ref["joints"] if "reaction" in ref[f"joints/{k}"]]
        forces = {k: ref[f"joints/{k}/reaction"][2:] for k in joints}
        assert ref["solver/constraint_violation"][:].max() <= 1e-10  # its drift
    errors = []
    for dt in (2e-4, 1e-4):
        with run(tmp_path, path, "--t-end", "1", "--dt", str(dt),
                 "--every", str(round(1e-3 / dt))) as f:
            got = np.concatenate([f[f"bodies/{k}/position"][:] for k in bodies], axis=1)
            for k in joints:
                scale = np.abs(forces[k]).max()
                assert np.abs(f[f"joints/{k}/reaction"][2:] - forces[k]).max() <= 0.05 * scale
        errors.append(float(np.sqrt(np.mean((got - want) ** 2))))
    assert errors[1] <= 2e-6, errors
    assert abs(np.log2(errors[0] / errors[1]) - 2.0) < 0.05, errors


def test_phase_takes_a_slider_and_sections_refuse_one(tmp_path):
    """A slider's phase plane is its displacement (m) against its rate (m/s), the file's
    datasets; a section crosses angles, so it refuses a slider by name, and its default
    record (every joint) leaves sliders out."""
    import csv

    out = tmp_path / "sc.h5"
    result = CliRunner().invoke(cli, ["run", SLIDER_CRANK, "-o", str(out), "-q",
                                      "--t-end", "1"])
    assert result.exit_code == 0, result.output
    table = tmp_path / "p.csv"
    result = CliRunner().invoke(cli, ["phase", str(out), "--joint", "guide", "-o",
                                      str(tmp_path / "p.png"), "--csv", str(table)])
    assert result.exit_code == 0, result.output
    assert "guide displacement 0.2" in result.output and " m," in result.output
    rows = list(csv.reader(open(table)))
    assert rows[0] == ["time (s)", "guide displacement (m)", "guide displacement rate (m/s)"]
    data = np.array(rows[1:], dtype=float)
    with h5py.File(out, "r") as f:
        np.testing.assert_array_equal(data[:, 1], f["joints/guide/displacement"][:])
        np.testing.assert_array_equal(data[:, 2], f["joints/guide/displacement_rate"][:])
    result = CliRunner().invoke(cli, ["poincare", str(out), "--when", "guide=0", "-o",
                                      str(tmp_path / "q.png")])
    assert result.exit_code != 0 and "'guide' is a slider" in result.output, result.output
    assert "Traceback" not in result.output
    result = CliRunner().invoke(cli, ["poincare", str(out), "--when", "crank_pin=0",
                                      "-o", str(tmp_path / "q.png"), "--csv",
                                      str(tmp_path / "q.csv")])
    assert result.exit_code == 0, result.output
    header = open(tmp_path / "q.csv").readline()
    assert "crank_pin" in header and "guide" not in header
