"""The reference ODE of a tree of planar rigid bodies on hinges at points (format 2,
mbsim/kernels/tree_rigid.py, docs/derivation.md §12): exact periods of a bar and of a
physical pendulum, energy conservation of two- and three-bar pendulums, the reduction to
format 1's tree ODE for point-like bodies, and HWP's unknowns z built from its state."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.special import ellipk

from _models import G, run_marcher, section, tree_model
from mbsim.elements.base import ElementType, Slots
from mbsim.errors import MbsimError
from mbsim.kernels.tree_ode import tree_rhs_numpy, tree_samples_numpy
from mbsim.kernels.tree_rigid import rigid_tree, rot90
from mbsim.model.types import (GROUND, Body, InitialState, Joint, Model, Output, Revolute,
                               RigidBody, Simulation)
from mbsim.solver.reference import ReferenceMarcher, rigid_layout, tree_arrays

DOWN = -math.pi / 2  # the orientation of a body whose local x axis points down


def _rot(phi: float, p) -> np.ndarray:
    c, s = math.cos(phi), math.sin(phi)
    return np.array([c * p[0] - s * p[1], s * p[0] + c * p[1]])


def bar(name: str, length: float, mass: float = 1.0, **points) -> RigidBody:
    """A uniform bar with ends a, b (and more named points)."""
    pts = {"a": (-length / 2, 0.0), "b": (length / 2, 0.0), **points}
    return RigidBody(name, mass, mass * length ** 2 / 12, tuple(pts.items()), type="bar")


def hinge(name, parent, child, parent_point, child_point) -> Revolute:
    return Revolute(name, parent, child, tuple(map(float, parent_point)),
                    tuple(map(float, child_point)))


def rigid_model(bodies, joints, angles, rates=None, *, gravity=(0.0, -G), t_end=1.0,
                dt=0.01, sections=(), spread=False) -> Model:
    """A model of rigid bodies on hinges with a consistent initial state from the joints'
    relative angles and rates (parents first): φ_c = φ_p + θ, ω_c = ω_p + θ̇,
    P = r_p + R(φ_p) p_parent, v_P = v_p + ω_p × R(φ_p) p_parent,
    r_c = P − R(φ_c) p_child, v_c = v_P − ω_c × R(φ_c) p_child. ``spread``: orientations
    given with whole turns added (the reference keeps them)."""
    rates = [0.0] * len(joints) if rates is None else list(rates)
    index = {b.name: i for i, b in enumerate(bodies)}
    nb = len(bodies)
    phi, omega = np.zeros(nb), np.zeros(nb)
    pos, vel = np.zeros((nb, 2)), np.zeros((nb, 2))
    for jt, th, w in zip(joints, angles, rates):
        c = index[jt.child]
        if jt.parent == GROUND:
            phi_p = omega_p = 0.0
            P, vP = np.asarray(jt.parent_point, float), np.zeros(2)
        else:
            p = index[jt.parent]
            phi_p, omega_p = phi[p], omega[p]
            arm = _rot(phi_p, jt.parent_point)
            P, vP = pos[p] + arm, vel[p] + omega_p * rot90(arm)
        phi[c], omega[c] = phi_p + th, omega_p + w
        arm = _rot(phi[c], jt.child_point)
        pos[c], vel[c] = P - arm, vP - omega[c] * rot90(arm)
    turns = 2 * math.pi * np.arange(nb) if spread else np.zeros(nb)
    initial = InitialState(tuple(map(float, angles)), tuple(map(float, rates)),
                           tuple(map(tuple, pos.tolist())), tuple(map(tuple, vel.tolist())),
                           tuple((phi + turns).tolist()), tuple(omega.tolist()))
    return Model(name="rigid", gravity=tuple(map(float, gravity)), bodies=tuple(bodies),
                 joints=tuple(joints), initial=initial,
                 simulation=Simulation(t_end=t_end, dt=dt, tolerance=1e-10,
                                       max_iterations=20),
                 output=Output(every=1), sections=tuple(sections), format_version=2)


def one_bar(theta0: float, length: float = 1.0, **kw) -> Model:
    """A bar pinned at its end a to the origin, θ0 from hanging (rad), at rest."""
    b = bar("bar", length)
    return rigid_model([b], [hinge("pin", GROUND, "bar", (0, 0), b.point("a"))],
                       [DOWN + theta0], **kw)


def crossings(model: Model) -> np.ndarray:
    _chunk, found, status = run_marcher(ReferenceMarcher(model, rtol=1e-12), 10_000)
    assert status.state == "finished"
    return np.concatenate([c.time for c in found])


# -- (a), (b): exact periods ------------------------------------------------------------------
@pytest.mark.parametrize("degrees", [10.0, 60.0, 150.0])
def test_bar_pinned_at_an_end_has_the_elliptic_period(degrees):
    """θ'' = −(3g/2L) sin θ: T = 4 sqrt(2L/(3g)) K(sin²(θ0/2)), to 1e-8 relative (the first
    downward crossing of hanging is at T/4, the next at 5T/4)."""
    theta0, length = math.radians(degrees), 1.3
    period = 4 * math.sqrt(2 * length / (3 * G)) * ellipk(math.sin(theta0 / 2) ** 2)
    m = one_bar(theta0, length, t_end=1.3 * period,
                sections=[section("pin", DOWN, "decreasing", ("pin",))])
    t = crossings(m)
    assert len(t) == 2
    assert abs(t[0] - period / 4) <= 1e-8 * period
    assert abs((t[1] - t[0]) - period) <= 1e-8 * period


def test_physical_pendulum_small_amplitude_period():
    """A body pinned at an interior point p (h = |p| from the centre, off its axis):
    ω0² = m g h / (J + m h²). At 0.01 rad the period is 2π/ω0 to 1e-5 and the exact
    4 K(sin²(θ0/2))/ω0 to 1e-8."""
    mass, length, p = 2.0, 1.0, (0.12, -0.16)
    body = bar("body", length, mass, pin=p)
    h = math.hypot(*p)
    omega0 = math.sqrt(mass * G * h / (body.inertia + mass * h ** 2))
    # hanging: the centre below the pin, R(φ) p = (0, h)
    rest = math.pi / 2 - math.atan2(p[1], p[0])
    theta0 = 0.01
    exact = 4 / omega0 * ellipk(math.sin(theta0 / 2) ** 2)
    m = rigid_model([body], [hinge("pin", GROUND, "body", (0.3, 0.4), p)], [rest + theta0],
                    t_end=1.3 * exact, sections=[section("pin", rest, "decreasing", ("pin",))])
    t = crossings(m)
    assert len(t) == 2
    period = t[1] - t[0]
    assert abs(period - 2 * math.pi / omega0) <= 1e-5 * period
    assert abs(period - exact) <= 1e-8 * period


# -- (c): energy ------------------------------------------------------------------------------
def two_bars(**kw) -> Model:
    b0, b1 = bar("upper", 1.0, 2.0), bar("lower", 0.7, 1.0)
    return rigid_model([b0, b1], [hinge("j0", GROUND, "upper", (0, 0), b0.point("a")),
                                  hinge("j1", "upper", "lower", b0.point("b"), b1.point("a"))],
                       [DOWN + 2.0, 0.5], [0.0, 1.0], **kw)


def three_bars(**kw) -> Model:
    """A tree: two bars hang from the first, one from its end and one from an interior
    point, off its axis."""
    b0, b1 = bar("top", 1.0, 1.5, side=(0.1, 0.05)), bar("end", 0.8, 1.0)
    b2 = RigidBody("side", 0.7, 0.03, (("pin", (-0.2, 0.1)),))
    joints = [hinge("j0", GROUND, "top", (0.5, 1.0), b0.point("a")),
              hinge("j1", "top", "end", b0.point("b"), b1.point("a")),
              hinge("j2", "top", "side", b0.point("side"), b2.point("pin"))]
    return rigid_model([b0, b1, b2], joints, [DOWN + 1.5, -0.8, 2.5], [1.0, -2.0, 3.0], **kw)


@pytest.mark.parametrize("make", [two_bars, three_bars])
def test_energy_is_conserved(make):
    """|ΔE| ≤ 1e-9 E over 10 s at rtol 1e-12 (E: the kinetic energy's largest value plus
    the largest |potential|, the scale of the exchange)."""
    m = make(t_end=10.0, dt=0.01)
    chunk, _c, status = run_marcher(ReferenceMarcher(m, rtol=1e-12), 100_000)
    assert status.state == "finished"
    tree = rigid_tree(m)
    y = np.concatenate([chunk.angle, chunk.rate], axis=1)
    kinetic, potential, total = tree.energy(y)
    scale = kinetic.max() + np.abs(potential).max()
    drift = np.abs(total - total[0]).max() / scale
    assert drift <= 1e-9, drift
    assert kinetic.max() > 0.2 * scale  # it moves


# -- (d): the reduction to format 1 -----------------------------------------------------------
def point_like(masses, lengths, parents, angles, rates, gravity):
    """Format 1's tree of point masses on rods, as J = 0 bodies whose centre is the rod's
    end: body k's inbound hinge at (−L_k, 0), its children hinged at its centre."""
    bodies = [RigidBody(f"b{i}", m, 0.0) for i, m in enumerate(masses)]
    joints, rel = [], []
    for i, (p, length, th) in enumerate(zip(parents, lengths, angles)):
        parent = GROUND if p < 0 else f"b{p}"
        joints.append(hinge(f"j{i}", parent, f"b{i}", (0.3, -0.2) if p < 0 else (0, 0),
                            (-length, 0)))
        rel.append(th - (0.0 if p < 0 else angles[p]) + (DOWN if p < 0 else 0.0))
    rrates = [w - (0.0 if p < 0 else rates[p]) for p, w in zip(parents, rates)]
    return rigid_model(bodies, joints, rel, rrates, gravity=gravity)


def test_rhs_reduces_to_the_tree_ode_of_point_masses():
    """For J = 0 bodies with the centre at the rod end, φ = θ − π/2 and φ̈ equals format 1's
    tree_rhs_numpy θ̈, positions and velocities its samples', to round-off."""
    rng = np.random.default_rng(7)
    masses, lengths = [1.0, 2.0, 0.5, 1.5, 0.8], [1.0, 0.6, 1.4, 0.9, 0.5]
    parents, gravity = [-1, 0, 1, 0, 3], (2.0, -G)
    angles, rates = rng.uniform(-2, 2, 5), rng.uniform(-3, 3, 5)
    rigid = rigid_tree(point_like(masses, lengths, parents, angles, rates, gravity))
    fmt1 = tree_model(masses, lengths, parents, angles, rates, gravity=gravity,
                      pivot=(0.3, -0.2))
    t = tree_arrays(fmt1)
    theta_ddot = tree_rhs_numpy(np.concatenate([angles, rates]), *t.rhs_args())[5:]
    phi, phidot = angles + DOWN, rates
    np.testing.assert_allclose(rigid.accelerations(phi, phidot), theta_ddot,
                               rtol=1e-12, atol=1e-12)
    # the marcher's state: relative angles and rates, whose θ̈ are the differences
    y0 = rigid_model_angles(rigid, fmt1)
    dy = rigid.rhs(y0)
    np.testing.assert_allclose(rigid.absolute(dy[:5], dy[5:])[1], theta_ddot,
                               rtol=1e-12, atol=1e-12)
    pos, vel, ang, spin = rigid.bodies(y0)
    pos1, vel1, _lam = tree_samples_numpy(np.concatenate([angles, rates])[None],
                                          *t.sample_args())
    np.testing.assert_allclose(pos, pos1[0], rtol=0, atol=1e-13)
    np.testing.assert_allclose(vel, vel1[0], rtol=0, atol=1e-13)
    np.testing.assert_allclose(ang, phi, rtol=0, atol=1e-13)
    np.testing.assert_allclose(spin, phidot, rtol=0, atol=1e-13)


def rigid_model_angles(rigid, fmt1):
    """The relative angles and rates of the point-like model (its initial state)."""
    theta = np.asarray(fmt1.initial.angle) + DOWN
    rate = np.asarray(fmt1.initial.rate)
    return np.concatenate([rigid.relative(theta), rigid.relative(rate)])


def test_one_bar_pinned_at_an_end():
    """θ'' = −(3g/2L) sin θ, θ from hanging."""
    m = one_bar(0.0)
    tree = rigid_tree(m)
    for theta in (0.3, -1.2, 2.9):
        acc = tree.rhs(np.array([DOWN + theta, 0.7]))[1]
        assert abs(acc + 1.5 * G * math.sin(theta)) <= 1e-13 * G


# -- (e): HWP's unknowns ----------------------------------------------------------------------
def _stand_in(name, cls, **slots):
    """A stand-in element type that only declares slots (the registered rigid body and
    hinge replace it at merge time: their slots must be these)."""
    return ElementType(name=name, kind="body", build=None, residual=None, jacobian=None,
                       pattern=None, rows=None, slots=lambda model: Slots(
                           tuple(x.name for x in model.bodies + model.joints
                                 if isinstance(x, cls)), **slots))


RIGID_SLOTS = dict(coordinates=("x", "y", "dx", "dy"), momenta=("p", "q", "πx", "πy"),
                   constraints=1, tracked=1)
REVOLUTE_SLOTS = dict(constraints=2, tracked=1)


@pytest.fixture(params=["bodies first", "joints first"])
def rigid_types(request, monkeypatch):
    """Layout's types replaced by stand-ins for the rigid body and the hinge, in either
    registry order."""
    import mbsim.assembly.graph as graph

    types = [_stand_in("rigid_body", RigidBody, **RIGID_SLOTS),
             _stand_in("revolute", Revolute, **REVOLUTE_SLOTS)]
    monkeypatch.setattr(graph, "TYPES", tuple(types[::-1] if request.param == "joints first"
                                              else types))


def test_unknowns_are_consistent(rigid_types):
    """|d| = 1, every hinge's two points coincide (1e-12 m), ρ = (m ṙ, J ḋ) with ḋ = φ̇ J d,
    the tracked slots hold φ, φ̇ and the joints' angles, the multipliers are NaN."""
    from mbsim.assembly.graph import Layout

    m = three_bars(t_end=2.0, dt=0.05)
    m = Model(**{**m.__dict__, "initial": three_bars(spread=True).initial})  # whole turns
    layout = Layout(m)
    chunk, _c, status = run_marcher(ReferenceMarcher(m, rtol=1e-12), 1000)
    assert status.state == "finished" and chunk.z is not None
    z, tr, trr = chunk.z, chunk.tracked, chunk.tracked_rate
    assert z.shape == (len(chunk), layout.nz) and tr.shape == (len(chunk), layout.n_tracked)
    slots = {b.name: layout.coordinates(b.name) for b in m.bodies}
    frame = {}
    for b, body in enumerate(m.bodies):
        xi, rho = (list(s) for s in slots[body.name])
        r, d = z[:, xi[:2]], z[:, xi[2:]]
        np.testing.assert_allclose(np.hypot(d[:, 0], d[:, 1]), 1.0, rtol=0, atol=1e-14)
        np.testing.assert_allclose(r, chunk.position[:, b], rtol=0, atol=0)
        np.testing.assert_allclose(z[:, rho[:2]], body.mass * chunk.velocity[:, b],
                                   rtol=0, atol=1e-14)
        phi, spin = tr[:, layout.tracked(body.name)[0]], trr[:, layout.tracked(body.name)[0]]
        np.testing.assert_allclose(d, np.stack([np.cos(phi), np.sin(phi)], -1), atol=1e-15)
        np.testing.assert_allclose(z[:, rho[2:]], body.inertia * spin[:, None] * rot90(d),
                                   rtol=0, atol=1e-14)
        frame[body.name] = (r, d, phi)
    assert frame["end"][2][0] - m.initial.angle[0] - m.initial.angle[1] == \
        pytest.approx(2 * math.pi, abs=1e-12)  # the whole turn given is kept
    for j, jt in enumerate(m.joints):
        r, d, _ = frame[jt.child]
        child = r + jt.child_point[0] * d + jt.child_point[1] * rot90(d)
        if jt.parent == GROUND:
            parent = np.broadcast_to(jt.parent_point, child.shape)
        else:
            rp, dp, _ = frame[jt.parent]
            parent = rp + jt.parent_point[0] * dp + jt.parent_point[1] * rot90(dp)
        np.testing.assert_allclose(child, parent, rtol=0, atol=1e-12)
        slot = layout.tracked(jt.name)[0]
        np.testing.assert_array_equal(tr[:, slot], chunk.angle[:, j])
        np.testing.assert_array_equal(trr[:, slot], chunk.rate[:, j])
        # relative angle = φ_child − φ_parent up to whole turns
        rel = frame[jt.child][2] - (0.0 if jt.parent == GROUND else frame[jt.parent][2])
        turns = (rel - chunk.angle[:, j]) / (2 * math.pi)
        np.testing.assert_allclose(turns, np.round(turns), rtol=0, atol=1e-12)
    for name in [jt.name for jt in m.joints] + [b.name for b in m.bodies]:
        lam, mu = layout.constraint_slots(name)
        assert np.all(np.isnan(z[:, list(lam + mu)]))


def test_no_unknowns_without_the_rigid_types(monkeypatch):
    """When the registered types give a rigid body no director slots (format 1's point mass
    claiming every body) the chunks carry no z; the motion is the same."""
    import mbsim.assembly.graph as graph

    monkeypatch.setattr(graph, "TYPES", (
        _stand_in("point_mass", RigidBody, coordinates=("x", "y"), momenta=("p", "q")),
        _stand_in("rod_hinge", Revolute, constraints=1, tracked=1)))
    m = two_bars(t_end=0.1, dt=0.05)
    assert rigid_layout(m) is None
    chunk, _c, status = run_marcher(ReferenceMarcher(m), 100)
    assert status.state == "finished" and chunk.z is None and chunk.tracked is None
    assert np.all(np.isnan(chunk.lam)) and chunk.position.shape == (3, 2, 2)


# -- refusals ---------------------------------------------------------------------------------
def test_refuses_point_masses_with_rigid_bodies():
    m = two_bars()
    mixed = Model(**{**m.__dict__, "bodies": m.bodies + (Body("bob", 1.0),),
                     "joints": m.joints + (Joint("rod", "lower", "bob", 1.0),)})
    with pytest.raises(MbsimError, match="not both yet"):
        ReferenceMarcher(mixed)


def test_refuses_an_inconsistent_initial_state():
    m = two_bars()
    bad = InitialState(m.initial.angle, m.initial.rate, m.initial.position,
                       m.initial.velocity, (m.initial.orientation[0] + 0.1,
                                            m.initial.orientation[1]), m.initial.spin)
    with pytest.raises(MbsimError, match="orientation"):
        ReferenceMarcher(Model(**{**m.__dict__, "initial": bad}))
    moved = ((m.initial.position[0][0] + 1e-3, m.initial.position[0][1]),
             m.initial.position[1])
    bad = InitialState(m.initial.angle, m.initial.rate, moved, m.initial.velocity,
                       m.initial.orientation, m.initial.spin)
    with pytest.raises(MbsimError, match="position"):
        ReferenceMarcher(Model(**{**m.__dict__, "initial": bad}))


def test_refuses_a_body_on_no_joint():
    m = two_bars()
    loose = Model(**{**m.__dict__, "joints": m.joints[:1]})
    with pytest.raises(MbsimError, match="hangs from no joint"):
        ReferenceMarcher(loose)


def test_refuses_a_loop_that_does_not_close_and_joints_out_of_order():
    """A loop goes to the DAE (mbsim/kernels/dae_rigid.py), which refuses an initial state
    that does not close it, by joint; an open tree out of order stays refused."""
    m = two_bars()
    b0, b1 = m.bodies
    loop = hinge("again", GROUND, "lower", (1.0, 0.0), b1.point("b"))
    with pytest.raises(MbsimError, match="does not satisfy joint 'again'"):
        ReferenceMarcher(Model(**{**m.__dict__, "joints": m.joints + (loop,)}))
    with pytest.raises(MbsimError, match="not the child of an earlier joint"):
        ReferenceMarcher(Model(**{**m.__dict__, "joints": m.joints[::-1]}))


def test_the_scheme_accepts_a_rigid_tree():
    """The reference scheme's model check takes a rigid tree (and refuses a loop in one
    that does not close); prepare() makes the integrator."""
    from mbsim.schemes.reference import SCHEME

    m = three_bars()
    SCHEME.check_model(m)
    loop = hinge("again", GROUND, "end", (1.0, 0.0), m.bodies[1].point("b"))
    with pytest.raises(MbsimError, match="does not satisfy joint 'again'"):
        SCHEME.check_model(Model(**{**m.__dict__, "joints": m.joints + (loop,)}))
    marcher = ReferenceMarcher(m)
    marcher.prepare()
    first = marcher.initial_sample()
    np.testing.assert_allclose(first.position[0], m.initial.position, rtol=0, atol=1e-15)
    np.testing.assert_allclose(first.velocity[0], m.initial.velocity, rtol=0, atol=1e-14)


def test_double_bar_pendulum_equations():
    """Two uniform bars hinged end to end (θ absolute from hanging, the textbook form):
    (m1/3 + m2) L1² θ1'' + (m2/2) L1 L2 c θ2'' = −(m2/2) L1 L2 θ2'² s − (m1/2 + m2) g L1 sin θ1,
    (m2/2) L1 L2 c θ1'' + (m2/3) L2² θ2'' = (m2/2) L1 L2 θ1'² s − (m2/2) g L2 sin θ2,
    c, s = cos, sin(θ1 − θ2); the rhs agrees to round-off."""
    m = two_bars()
    tree = rigid_tree(m)
    (m1, m2), (l1, l2) = (2.0, 1.0), (1.0, 0.7)
    rng = np.random.default_rng(3)
    for _ in range(5):
        th, w = rng.uniform(-3, 3, 2), rng.uniform(-4, 4, 2)
        c, s = math.cos(th[0] - th[1]), math.sin(th[0] - th[1])
        k = m2 / 2 * l1 * l2
        mass = np.array([[(m1 / 3 + m2) * l1 ** 2, k * c], [k * c, m2 / 3 * l2 ** 2]])
        q = np.array([-k * w[1] ** 2 * s - (m1 / 2 + m2) * G * l1 * math.sin(th[0]),
                      k * w[0] ** 2 * s - m2 / 2 * G * l2 * math.sin(th[1])])
        expected = np.linalg.solve(mass, q)
        y = np.concatenate([tree.relative(th + DOWN), tree.relative(w)])
        got = tree.absolute(*np.split(tree.rhs(y), 2))[1]
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12 * np.abs(q).max())


def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def test_newton_euler_balance():
    """Newton–Euler, independently of Lagrange: with the hinge forces F_j on each child
    (−F_j on its parent), every body's J φ̈ equals the torque of its hinges' forces about its
    centre (1e-12 relative), and a tree hanging at rest carries its weight."""
    m = three_bars()
    tree = rigid_tree(m)
    rng = np.random.default_rng(11)
    Y = np.concatenate([rng.uniform(-3, 3, (6, 3)), rng.uniform(-4, 4, (6, 3))], axis=1)
    force = tree.hinge_forces(Y)
    phi, phidot = tree.absolute(Y[:, :3], Y[:, 3:])
    phiddot = tree.accelerations(phi, phidot)
    torque = np.zeros((6, 3))
    for k, jt in enumerate(m.joints):
        arm = np.stack([_rot(a, jt.child_point) for a in phi[:, k]])
        torque[:, k] += _cross(arm, force[:, k])
        if tree.parent[k] >= 0:
            p = tree.parent[k]
            arm = np.stack([_rot(a, jt.parent_point) for a in phi[:, p]])
            torque[:, p] -= _cross(arm, force[:, k])
    np.testing.assert_allclose(tree.inertia * phiddot, torque, rtol=0,
                               atol=1e-12 * np.abs(torque).max())
    hanging = rigid_tree(two_bars()).hinge_forces(np.array([DOWN, 0.0, 0.0, 0.0]))
    np.testing.assert_allclose(hanging, [(0.0, 3.0 * G), (0.0, G)], rtol=1e-14, atol=1e-14)
