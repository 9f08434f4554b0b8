"""The reference for closed loops and prismatic joints: the index-1 DAE in absolute
coordinates (mbsim/kernels/dae_rigid.py, docs/derivation.md §14). Its Jacobian and γ against
finite differences, row by row; against the open-tree reference (tree_rigid) on the same
trees; the four-bar by the command line against HWP (second order); a slider-crank and a
cart-pole built in code (energy, drift, the cart-pole's own two-coordinate equations)."""
from __future__ import annotations

import math

import h5py
import numpy as np
import pytest
from click.testing import CliRunner
from scipy.integrate import solve_ivp

from _models import G, run_marcher, section
from mbsim.cli.main import cli
from mbsim.errors import MbsimError
from mbsim.kernels import dae_rigid
from mbsim.kernels.dae_rigid import rigid_dae
from mbsim.model.types import (GROUND, Body, InitialState, Model, Output, Prismatic,
                               Revolute, RigidBody, Simulation)
from mbsim.solver.reference import ReferenceMarcher
from test_four_bar import FILE as FOUR_BAR
from test_reference_rigid import one_bar, three_bars, two_bars


def bar(name: str, length: float, mass: float = 1.0, **points) -> RigidBody:
    pts = {"a": (-length / 2, 0.0), "b": (length / 2, 0.0), **points}
    return RigidBody(name, mass, mass * length ** 2 / 12, tuple(pts.items()), type="bar")


def block(name: str, mass: float = 2.0, inertia: float = 0.05) -> RigidBody:
    return RigidBody(name, mass, inertia, (("c", (0.0, 0.0)),), type="rigid")


def _rot(phi, p):
    c, s = math.cos(phi), math.sin(phi)
    return np.array([c * p[0] - s * p[1], s * p[0] + c * p[1]])


def scene(bodies, joints, q, qdot, *, gravity=(0.0, -G), t_end=1.0, dt=0.01,
          sections=()) -> Model:
    """A format-2 model whose initial state is the bodies' absolute coordinates q, q̇
    (n_b, 3): (x, y, φ) and rates; a joint's angle its relative angle, a prismatic joint's
    slide its displacement along the axis."""
    q, qdot = np.asarray(q, float), np.asarray(qdot, float)
    index = {b.name: i for i, b in enumerate(bodies)}
    angle, rate, slide, slide_rate = [], [], [], []
    for jt in joints:
        c = index[jt.child]
        p = None if jt.parent == GROUND else index[jt.parent]
        angle.append(q[c, 2] - (0.0 if p is None else q[p, 2]))
        rate.append(qdot[c, 2] - (0.0 if p is None else qdot[p, 2]))
        s = v = 0.0
        if isinstance(jt, Prismatic):
            phi_p = 0.0 if p is None else q[p, 2]
            o = np.asarray(jt.parent_point) if p is None else q[p, :2] + _rot(phi_p,
                                                                             jt.parent_point)
            s = float(_rot(phi_p, jt.axis) @ (q[c, :2] + _rot(q[c, 2], jt.child_point) - o))
        slide.append(s)
        slide_rate.append(v)
    initial = InitialState(tuple(angle), tuple(rate), tuple(map(tuple, q[:, :2].tolist())),
                           tuple(map(tuple, qdot[:, :2].tolist())), tuple(q[:, 2].tolist()),
                           tuple(qdot[:, 2].tolist()), tuple(slide), tuple(slide_rate))
    return Model(name="dae", gravity=tuple(map(float, gravity)), bodies=tuple(bodies),
                 joints=tuple(joints), initial=initial,
                 simulation=Simulation(t_end=t_end, dt=dt, tolerance=1e-10, max_iterations=20),
                 output=Output(every=1), sections=tuple(sections), format_version=2)


def body_states(model, chunk):
    """The DAE's states y = [q, q̇] (m, 6 n_b) back from a chunk: positions, velocities and
    the bodies' tracked φ, φ̇."""
    from mbsim.assembly.graph import Layout

    layout = Layout(model)
    slot = [layout.tracked(b.name)[0] for b in model.bodies]
    q = np.concatenate([chunk.position, chunk.tracked[:, slot, None]], axis=-1)
    v = np.concatenate([chunk.velocity, chunk.tracked_rate[:, slot, None]], axis=-1)
    return np.concatenate([q.reshape(len(chunk), -1), v.reshape(len(chunk), -1)], axis=1)


# -- the rows against finite differences -----------------------------------------------------
def every_row_scene() -> Model:
    """Every kind of row, with ground and with a body as the parent: hinges to ground and
    between bodies, a slider, a pin-slot, a weld and a rod on ground and on a body.
    The state is not consistent (the check is bypassed: the rows are checked anywhere)."""
    b = [bar("b0", 1.0), bar("b1", 0.8, side=(0.1, 0.2)), block("s0"), block("s1"),
         block("p0"), bar("p1", 0.5), block("w0"), block("w1")]
    joints = [Revolute("h0", GROUND, "b0", (0.3, -0.2), b[0].point("a")),
              Revolute("h1", "b0", "b1", b[0].point("b"), b[1].point("side")),
              Prismatic("s0", GROUND, "s0", (0.5, 0.1), (0.6, 0.8), (0.05, -0.02), True, 0.3),
              Prismatic("s1", "b1", "s1", (0.2, 0.1), (1.0, 0.0), (-0.1, 0.07), True, -0.4),
              Prismatic("p0", GROUND, "p0", (-0.4, 0.3), (0.0, 1.0), (0.1, 0.0), False),
              Prismatic("p1", "b0", "p1", (0.1, -0.05), (0.8, -0.6), b[5].point("a"), False),
              Prismatic("w0", GROUND, "w0", (0.2, -0.3), (1.0, 0.0), (0.1, 0.05), True, 0.2,
                        fixed=True),
              Prismatic("w1", "b1", "w1", (-0.1, 0.2), (1.0, 0.0), (0.0, 0.1), True, -0.5,
                        fixed=True),
              Prismatic("r0", GROUND, "p0", (0.1, 0.2), (1.0, 0.0), (0.05, 0.02), False,
                        rod_length=0.7),
              Prismatic("r1", "b0", "b1", (0.2, 0.0), (1.0, 0.0), (-0.1, 0.05), False,
                        rod_length=0.6)]
    return scene(b, joints, np.zeros((8, 3)), np.zeros((8, 3)))


def test_jacobian_and_gamma_are_the_derivatives_of_the_rows(monkeypatch):
    """G = ∂Φ/∂q and γ = −Ġ q̇ = −d/dt(G q̇) along q + t q̇, and a prismatic joint's
    displacement rate ṡ = ds/dt, against central differences at random states, row by row
    (relative 1e-8)."""
    monkeypatch.setattr(dae_rigid, "_checked", lambda dae, model: dae)
    m = every_row_scene()
    dae = rigid_dae(m)
    assert dae.n_rows == 2 + 2 + 2 + 2 + 1 + 1 + 3 + 3 + 1 + 1
    rng = np.random.default_rng(5)
    h = 1e-6
    nq = dae.nq
    for _ in range(4):
        y = np.concatenate([rng.uniform(-2, 2, nq), rng.uniform(-3, 3, nq)])
        res, G, gamma = dae.constraints(y)
        fd = np.empty_like(G)
        for k in range(nq):
            e = np.zeros_like(y)
            e[k] = h
            fd[:, k] = (dae.constraints(y + e)[0] - dae.constraints(y - e)[0]) / (2 * h)
        np.testing.assert_allclose(G, fd, rtol=0, atol=1e-8 * np.abs(G).max())
        move = np.concatenate([y[nq:], np.zeros(nq)])
        Gp, Gm = dae.constraints(y + h * move)[1], dae.constraints(y - h * move)[1]
        np.testing.assert_allclose(gamma, -(Gp - Gm) @ y[nq:] / (2 * h), rtol=0,
                                   atol=1e-8 * np.abs(gamma).max())
        coord, rate = dae.coordinates(y)
        cp, cm = dae.coordinates(y + h * move)[0], dae.coordinates(y - h * move)[0]
        np.testing.assert_allclose(rate, (cp - cm) / (2 * h), rtol=0, atol=1e-8)


# -- against the open-tree reference ---------------------------------------------------------
@pytest.mark.parametrize("make", [two_bars, three_bars])
def test_the_dae_agrees_with_the_open_tree_reference(make):
    """The same tree of hinges by both references (joint angles by tree_rigid, absolute
    coordinates by the DAE, forced with dae=True), 3 s at rtol 1e-12: positions and joint
    angles agree to 1e-9 (measured 8.0e-12 m and 2.0e-11 rad for two bars, 6.3e-12 m and
    2.6e-11 rad for three), the DAE's drift stays below 1e-10 m (3.9e-12, 1.6e-12 m)."""
    m = make(t_end=3.0, dt=0.01)
    tree, _c, st1 = run_marcher(ReferenceMarcher(m), 10_000)
    marcher = ReferenceMarcher(m, dae=True)
    dae, _c, st2 = run_marcher(marcher, 10_000)
    assert st1.state == st2.state == "finished" and marcher.dae is not None
    np.testing.assert_allclose(dae.position, tree.position, rtol=0, atol=1e-9)
    np.testing.assert_allclose(dae.angle, tree.angle, rtol=0, atol=1e-9)
    np.testing.assert_allclose(dae.rate, tree.rate, rtol=0, atol=1e-8)
    assert tree.violation.max() == 0.0 and 0.0 < dae.violation.max() <= 1e-10
    assert marcher.counters["max_violation"] == dae.violation.max()


def test_sections_are_located_on_the_dae_as_on_the_tree():
    """A bar's crossings of hanging (a section on its hinge's angle): the same times."""
    m = one_bar(1.0, 1.3, t_end=3.0, sections=[section("pin", -math.pi / 2, "decreasing",
                                                       ("pin",))])
    times = []
    for dae in (False, True):
        _chunk, found, status = run_marcher(ReferenceMarcher(m, rtol=1e-12, dae=dae), 10_000)
        assert status.state == "finished"
        times.append(np.concatenate([c.time for c in found]))
        angles = np.concatenate([c.angle for c in found])
        np.testing.assert_allclose(angles[:, 0], -math.pi / 2, atol=1e-9)
    assert len(times[0]) == 2
    np.testing.assert_allclose(times[1], times[0], rtol=0, atol=1e-9)


# -- the four-bar by the command line, against HWP -------------------------------------------
def _run(tmp_path, name: str, *args: str):
    out = tmp_path / f"{name}.h5"
    result = CliRunner().invoke(cli, ["run", FOUR_BAR, "-o", str(out), "-q", *args])
    assert result.exit_code == 0, result.output
    return out


def _datasets(group, prefix=""):
    out = set()
    for key, item in group.items():
        out |= (_datasets(item, f"{prefix}{key}/") if isinstance(item, h5py.Group)
                else {prefix + key})
    return out


BARS = ("crank", "coupler", "rocker")


def test_four_bar_by_the_reference_agrees_with_hwp_at_second_order(tmp_path):
    """`mbsim run --method reference models/four_bar.yaml` (the DAE: C closes the loop), 10 s
    at the default rtol 1e-12, samples every 1e-3 s: the drift max |Φ| stays ≤ 1e-9 m
    (measured 6.7e-12 m), the energy constant to 1e-10 relative. HWP against it over the
    first 3 s: RMS of the centres of mass 1.3e-4, 3.3e-5, 3.3e-7 m at dt 2e-3, 1e-3, 1e-4
    (≤ 1e-6 at 1e-4), order 2.000; HWP's hinge reactions (λ, at each step's midpoint)
    against the DAE's λ there: 2.2e-2 and 5.5e-3 of the largest force at dt 4e-3, 2e-3,
    order 2 (the same sign: both are the force on the child). The same datasets as HWP's
    file (but its checkpoint)."""
    ref = _run(tmp_path, "ref", "--method", "reference", "--dt", "1e-3", "--every", "1")
    with h5py.File(ref, "r") as f:
        assert f.attrs["method"] == "reference"
        drift = f["solver/constraint_violation"][:]
        energy = f["energy/total"][:]
        t_ref = f["time"][:]
        pos_ref = np.stack([f[f"bodies/{k}/position"][:] for k in BARS], axis=1)
        reaction = np.stack([f[f"joints/{j}/reaction"][:] for j in "ABDC"], axis=1)
        keys = _datasets(f)
    assert t_ref[-1] == 10.0 and 0.0 < drift.max() <= 1e-9, drift.max()
    assert np.abs(energy - energy[0]).max() <= 1e-10 * np.abs(energy).max()
    errors, gaps = {}, {}
    for dt, every in ((4e-3, 1), (2e-3, 1), (1e-3, 1), (1e-4, 10)):
        out = _run(tmp_path, f"hwp{dt:g}", "--dt", str(dt), "--every", str(every),
                   "--t-end", "3")
        with h5py.File(out, "r") as f:
            t = f["time"][:]
            pos = np.stack([f[f"bodies/{k}/position"][:] for k in BARS], axis=1)
            hwp_reaction = np.stack([f[f"joints/{j}/reaction"][:] for j in "ABDC"], 1)
            assert _datasets(f) - keys == {k for k in _datasets(f)
                                           if k.startswith("checkpoint/")}
        at = np.rint(t / 1e-3).astype(int)
        np.testing.assert_allclose(t_ref[at], t, rtol=0, atol=1e-12)
        d = pos - pos_ref[at]
        errors[dt] = float(np.sqrt(np.mean(np.sum(d * d, axis=-1))))
        if dt > 1e-3:  # HWP's λ of the step ending at t is the reaction at t − dt/2
            mid = reaction[np.rint((t[1:] - dt / 2) / 1e-3).astype(int)]
            gaps[dt] = float(np.abs(hwp_reaction[1:] - mid).max() / np.abs(mid).max())
    assert errors[1e-4] <= 1e-6, errors
    order = math.log(errors[2e-3] / errors[1e-3]) / math.log(2.0)
    assert abs(order - 2.0) < 0.05, errors
    assert gaps[2e-3] <= 1e-2 and abs(math.log2(gaps[4e-3] / gaps[2e-3]) - 2.0) < 0.2, gaps


# -- sliders, built in code ------------------------------------------------------------------
def slider_crank(theta=1.0, omega=8.0, *, t_end=2.0, a=0.3, ell=1.0) -> Model:
    """A crank (bar a) hinged to ground at the origin, a connecting rod (bar ℓ) hinged to
    its end, a block on a horizontal ground slider through the origin hinged to the rod's
    other end (the closing joint). Crank angle θ, rate ω; the rod's angle ψ from
    a sin θ + ℓ sin ψ = 0, the block at x = a cos θ + ℓ cos ψ."""
    crank, rod, slab = bar("crank", a, 1.0), bar("rod", ell, 2.0), block("block", 3.0)
    psi = math.asin(-a * math.sin(theta) / ell)
    psidot = -a * math.cos(theta) * omega / (ell * math.cos(psi))
    tip = a * np.array([math.cos(theta), math.sin(theta)])
    vtip = a * omega * np.array([-math.sin(theta), math.cos(theta)])
    e = np.array([math.cos(psi), math.sin(psi)])
    x = tip[0] + ell * e[0]
    xdot = vtip[0] - ell * math.sin(psi) * psidot
    q = [[*(tip / 2), theta], [*(tip + ell / 2 * e), psi], [x, 0.0, 0.0]]
    qdot = [[*(vtip / 2), omega], [*(vtip + ell / 2 * psidot * np.array([-e[1], e[0]])), psidot],
            [xdot, 0.0, 0.0]]
    joints = [Revolute("A", GROUND, "crank", (0.0, 0.0), crank.point("a")),
              Revolute("B", "crank", "rod", crank.point("b"), rod.point("a")),
              Prismatic("slide", GROUND, "block", (0.0, 0.0), (1.0, 0.0), (0.0, 0.0)),
              Revolute("C", "rod", "block", rod.point("b"), (0.0, 0.0))]
    return scene([crank, rod, slab], joints, q, qdot, t_end=t_end, dt=0.01)


CART, POLE, H = 1.5, 0.4, 0.4  # kg, kg, m (half the pole's length)
ARM = (0.1, 0.05)  # the pole's hinge on the cart (cart frame, m)
TILT = (1.5, -G)  # gravity with a component along the rail, so the cart is pushed too


def cart_pole(x=0.2, xdot=-0.5, phi=-math.pi / 2 + 2.5, phidot=1.0, *, t_end=3.0) -> Model:
    """A cart on a horizontal ground slider (rotation locked at 0), a pole (a bar 2H) hinged
    at its end a to the cart's point ARM; the pole's angle φ from the scene's x axis."""
    cart, pole = block("cart", CART, 0.02), bar("pole", 2 * H, POLE)
    c, s = math.cos(phi), math.sin(phi)
    q = [[x, 0.0, 0.0], [x + ARM[0] + H * c, ARM[1] + H * s, phi]]
    qdot = [[xdot, 0.0, 0.0], [xdot - H * s * phidot, H * c * phidot, phidot]]
    joints = [Prismatic("rail", GROUND, "cart", (0.0, 0.0), (1.0, 0.0), (0.0, 0.0)),
              Revolute("pin", "cart", "pole", ARM, pole.point("a"))]
    return scene([cart, pole], joints, q, qdot, gravity=TILT, t_end=t_end, dt=0.01)


def cart_pole_rhs(_t, y):
    """The cart-pole's own equations in (x, φ) (Lagrange, T = ½ M ẋ² + ½ m |ṙ|² + ½ J φ̇²,
    r = (x, 0) + ARM + H (cos φ, sin φ), V = −M g_x x − m g·r):
    (M + m) ẍ − m H sin φ φ̈ = (M + m) g_x + m H cos φ φ̇²,
    −m H sin φ ẍ + (m H² + J) φ̈ = m H (g_y cos φ − g_x sin φ)."""
    x, phi, xdot, phidot = y
    c, s = math.cos(phi), math.sin(phi)
    J = POLE * (2 * H) ** 2 / 12
    mass = np.array([[CART + POLE, -POLE * H * s], [-POLE * H * s, POLE * H ** 2 + J]])
    rhs = np.array([(CART + POLE) * TILT[0] + POLE * H * c * phidot ** 2,
                    POLE * H * (TILT[1] * c - TILT[0] * s)])
    return [xdot, phidot, *np.linalg.solve(mass, rhs)]


def _energy_and_drift(m, every=1):
    marcher = ReferenceMarcher(m)
    chunk, _c, status = run_marcher(marcher, 10_000)
    assert status.state == "finished" and marcher.dae is not None
    y = body_states(m, chunk)
    kinetic, potential, total = marcher.dae.energy(y)
    scale = kinetic.max() + np.abs(potential).max()
    np.testing.assert_allclose(marcher.dae.violation(y), chunk.violation, rtol=0, atol=0)
    return chunk, np.abs(total - total[0]).max() / scale, chunk.violation.max()


def test_slider_crank_keeps_energy_and_its_joints():
    """2 s of a slider-crank (a loop through a slider): energy constant to 1e-10 of the
    exchange scale (measured 2.7e-12 over 3 s, 1.2e-11 over 10 s), drift ≤ 1e-10 m
    (measured 1.8e-12 m over 3 s, 1.7e-11 m over 10 s); the block
    stays on the rail at the closed-form x = a cos θ + sqrt(ℓ² − a² sin² θ), its tracked
    slots are [x, 0], the slider's λ slots hold its λ."""
    m = slider_crank()
    chunk, energy, drift = _energy_and_drift(m)
    assert energy <= 1e-10 and drift <= 1e-10, (energy, drift)
    block_ = chunk.position[:, 2]
    from mbsim.assembly.graph import Layout

    layout = Layout(m)
    theta = chunk.tracked[:, layout.tracked("crank")[0]]
    x = 0.3 * np.cos(theta) + np.sqrt(1.0 - 0.09 * np.sin(theta) ** 2)
    np.testing.assert_allclose(block_[:, 0], x, rtol=0, atol=1e-10)
    assert np.abs(block_[:, 1]).max() <= 1e-10 and theta[-1] - theta[0] > 2 * math.pi
    s, rel = (chunk.tracked[:, k] for k in layout.tracked("slide"))
    np.testing.assert_array_equal(s, chunk.angle[:, 2])
    np.testing.assert_allclose(s, x, rtol=0, atol=1e-10)
    assert np.abs(rel).max() <= 1e-10
    lam, mu = layout.constraint_slots("slide")
    np.testing.assert_array_equal(chunk.z[:, lam[0]], chunk.lam[:, 2])
    assert np.all(chunk.z[:, list(mu)] == 0.0) and np.all(np.isfinite(chunk.z[:, list(lam)]))


def test_cart_pole_follows_its_own_equations():
    """The DAE's cart x and pole φ against the two-coordinate equations of motion
    (cart_pole_rhs) by DOP853 at rtol 1e-13, 3 s: to 1e-8 (measured 1.8e-12 m and
    6.1e-12 rad, the cart travelling 5.2 m and the pole turning 5.1 rad); energy to 1e-10 of
    the exchange scale (measured 5.6e-13), drift 9.4e-12 m; the rail's multipliers are
    Newton's and Euler's laws on the cart: λ₁ = λ_pin,y − M g_y (n = (0, 1)) and
    λ₂ = ARM × λ_pin (the torque the rail holds)."""
    m = cart_pole()
    chunk, energy, drift = _energy_and_drift(m)
    assert energy <= 1e-10 and drift <= 1e-10, (energy, drift)
    ini = m.initial
    sol = solve_ivp(cart_pole_rhs, (0.0, 3.0), [ini.position[0][0], ini.orientation[1],
                                               ini.velocity[0][0], ini.spin[1]],
                    method="DOP853", rtol=1e-13, atol=1e-13, t_eval=chunk.time,
                    dense_output=False)
    from mbsim.assembly.graph import Layout

    layout = Layout(m)
    x = chunk.position[:, 0, 0]
    phi = chunk.tracked[:, layout.tracked("pole")[0]]
    err = max(np.abs(x - sol.y[0]).max(), np.abs(phi - sol.y[1]).max())
    assert err <= 1e-8, err
    assert np.abs(x - x[0]).max() > 0.1  # it moves
    rail, pin = (list(layout.constraint_slots(n)[0]) for n in ("rail", "pin"))
    lam_pin = chunk.z[:, pin]
    np.testing.assert_allclose(chunk.z[:, rail[0]], lam_pin[:, 1] - CART * TILT[1],
                               rtol=0, atol=1e-9 * np.abs(lam_pin).max())
    torque = ARM[0] * lam_pin[:, 1] - ARM[1] * lam_pin[:, 0]
    np.testing.assert_allclose(chunk.z[:, rail[1]], torque, rtol=0,
                               atol=1e-9 * np.abs(lam_pin).max())


def slot_pendulum(t_end=3.0) -> Model:
    """A bar pendulum hinged at its end a to ground, and a second bar whose end a is a pin
    in a slot along the first bar's axis (a pin-slot on a moving body: the parent's terms of
    the prismatic row), rotation free; 3 degrees of freedom, started moving."""
    b0, b1 = bar("arm", 1.2, 2.0), bar("swing", 0.6, 0.7)
    phi0, w0, s, sdot, phi1, w1 = -1.0, 1.5, 0.2, -0.4, 0.3, -2.0
    u, u_perp = np.array([math.cos(phi0), math.sin(phi0)]), np.array([-math.sin(phi0),
                                                                     math.cos(phi0)])
    r0, v0 = 0.6 * u, 0.6 * w0 * u_perp  # the arm's centre: its end a at the origin
    pin = r0 + s * u  # the slot's point O is the arm's centre, axis its x axis
    vpin = v0 + w0 * s * u_perp + sdot * u
    arm1 = _rot(phi1, b1.point("a"))
    r1 = pin - arm1
    v1 = vpin - w1 * np.array([-arm1[1], arm1[0]])
    joints = [Revolute("pivot", GROUND, "arm", (0.0, 0.0), b0.point("a")),
              Prismatic("slot", "arm", "swing", (0.0, 0.0), (1.0, 0.0), b1.point("a"), False)]
    return scene([b0, b1], joints, [[*r0, phi0], [*r1, phi1]], [[*v0, w0], [*v1, w1]],
                 t_end=t_end)


def test_pin_slot_on_a_moving_body_keeps_energy_and_its_joint():
    """3 s of slot_pendulum: energy to 1e-10 of the exchange scale (measured 2.2e-15), drift
    ≤ 1e-10 m (1.3e-11 m); the pin's tracked s is its distance along the arm from the arm's
    centre, and its relative angle φ_swing − φ_arm."""
    m = slot_pendulum()
    chunk, energy, drift = _energy_and_drift(m)
    assert energy <= 1e-10 and drift <= 1e-10, (energy, drift)
    from mbsim.assembly.graph import Layout

    layout = Layout(m)
    s, rel = (chunk.tracked[:, k] for k in layout.tracked("slot"))
    phi = [chunk.tracked[:, layout.tracked(n)[0]] for n in ("arm", "swing")]
    u = np.stack([np.cos(phi[0]), np.sin(phi[0])], -1)
    a = -0.3 * np.stack([np.cos(phi[1]), np.sin(phi[1])], -1)  # the swing's end a
    pin = chunk.position[:, 1] + a
    np.testing.assert_allclose(s, np.sum((pin - chunk.position[:, 0]) * u, -1), atol=1e-12)
    np.testing.assert_allclose(rel, phi[1] - phi[0], atol=1e-12)
    assert len(layout.constraint_slots("slot")[0]) == 1  # a pin-slot: one row
    assert np.ptp(s) > 0.1


# -- HWP's unknowns of a loop, and what the DAE refuses --------------------------------------
def test_the_four_bar_chunks_carry_hwp_unknowns():
    """The four-bar's chunks by the DAE: every hinge's λ slots hold its λ (the force on
    its child: the reaction dataset), μ 0, the bodies' own multipliers NaN (as tree_rigid);
    the tracked slots hold each body's φ and each hinge's relative angle, continuous from
    the model's initial angles."""
    from mbsim.assembly.graph import Layout
    from mbsim.model.loader import load_model

    m = load_model(FOUR_BAR).with_simulation(t_end=0.5)
    marcher = ReferenceMarcher(m)
    chunk, _c, status = run_marcher(marcher, 1000)
    assert status.state == "finished"
    layout = Layout(m)
    for j, jt in enumerate(m.joints):
        lam, mu = layout.constraint_slots(jt.name)
        assert np.all(np.isfinite(chunk.z[:, list(lam)])) and np.all(chunk.z[:, list(mu)] == 0)
        np.testing.assert_array_equal(chunk.z[:, lam[0]], chunk.lam[:, j])
        (slot,) = layout.tracked(jt.name)
        assert chunk.tracked[0, slot] == pytest.approx(m.initial.angle[j], abs=1e-12)
        np.testing.assert_array_equal(chunk.tracked[:, slot], chunk.angle[:, j])
    for b in m.bodies:
        lam, mu = layout.constraint_slots(b.name)
        assert np.all(np.isnan(chunk.z[:, list(lam + mu)]))
    y = body_states(m, chunk)
    np.testing.assert_allclose(chunk.z[:, [i for jt in m.joints
                                           for i in layout.constraint_slots(jt.name)[0]]],
                               marcher.dae.solve(y)[1], rtol=0, atol=1e-9)


def test_refusals_name_what_and_say_what_to_do():
    m = cart_pole()
    with pytest.raises(MbsimError, match="locks the rotation of point mass 'cart'.*pin-slot"):
        ReferenceMarcher(Model(**{**m.__dict__, "bodies": (Body("cart", 1.0),) + m.bodies[1:]}))
    twice = m.joints + (Prismatic("again", GROUND, "cart", (0.0, 0.0), (1.0, 0.0),
                                  (0.0, 0.0)),)
    with pytest.raises(MbsimError, match="dependent.*remove the redundant joint"):
        ReferenceMarcher(Model(**{**m.__dict__, "joints": twice}))
    turned = Prismatic("rail", GROUND, "cart", (0.0, 0.0), (1.0, 0.0), (0.0, 0.0), True,
                       math.pi)
    with pytest.raises(MbsimError, match="half a turn from its angle"):
        ReferenceMarcher(Model(**{**m.__dict__, "joints": (turned,) + m.joints[1:]}))
    ini = m.initial
    moved = InitialState(ini.angle, ini.rate, ((0.0, 0.01),) + ini.position[1:], ini.velocity,
                         ini.orientation, ini.spin, ini.slide, ini.slide_rate)
    with pytest.raises(MbsimError, match="does not satisfy joint 'rail'"):
        ReferenceMarcher(Model(**{**m.__dict__, "initial": moved}))
    from mbsim.model.types import Element

    # force elements of format 2 are modelled (mbsim/kernels/rigid_forces.py): a drag on
    # the cart makes the state one longer (the dissipated work)
    dragged = ReferenceMarcher(Model(**{**m.__dict__, "forces": (Element(
        "k", "drag", {"body": "cart", "damping": 0.1, "angular_damping": 0.0}),)}))
    assert dragged.dae.applied is not None and len(dragged.y0) == 6 * len(m.bodies) + 1
