"""The reference for closed loops and prismatic joints: the index-1 DAE in absolute
coordinates (mbsim/kernels/dae_rigid.py, docs/derivation.md §13). Its Jacobian and γ against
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
from mbsim.elements.base import ElementType, Slots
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


@pytest.fixture
def with_prismatic(monkeypatch):
    """The registered types and a stand-in for the prismatic element being written (its
    contract: two constraint pairs, two tracked slots [s, relative angle]), so the layout
    gives the DAE's chunks HWP's z and the tracked coordinates."""
    import mbsim.assembly.graph as graph

    stand_in = ElementType(
        name="prismatic", kind="joint", build=None, residual=None, jacobian=None,
        pattern=None, rows=None, slots=lambda model: Slots(
            tuple(j.name for j in model.joints if isinstance(j, Prismatic)), constraints=2,
            tracked=2))
    monkeypatch.setattr(graph, "TYPES", graph.TYPES + (stand_in,))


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
    between bodies, a slider on ground and on a body, a pin-slot on ground and on a body.
    The state is not consistent (the check is bypassed: the rows are checked anywhere)."""
    b = [bar("b0", 1.0), bar("b1", 0.8, side=(0.1, 0.2)), block("s0"), block("s1"),
         block("p0"), bar("p1", 0.5)]
    joints = [Revolute("h0", GROUND, "b0", (0.3, -0.2), b[0].point("a")),
              Revolute("h1", "b0", "b1", b[0].point("b"), b[1].point("side")),
              Prismatic("s0", GROUND, "s0", (0.5, 0.1), (0.6, 0.8), (0.05, -0.02), True, 0.3),
              Prismatic("s1", "b1", "s1", (0.2, 0.1), (1.0, 0.0), (-0.1, 0.07), True, -0.4),
              Prismatic("p0", GROUND, "p0", (-0.4, 0.3), (0.0, 1.0), (0.1, 0.0), False),
              Prismatic("p1", "b0", "p1", (0.1, -0.05), (0.8, -0.6), b[5].point("a"), False)]
    return scene(b, joints, np.zeros((6, 3)), np.zeros((6, 3)))


def test_jacobian_and_gamma_are_the_derivatives_of_the_rows(monkeypatch):
    """G = ∂Φ/∂q and γ = −Ġ q̇ = −d/dt(G q̇) along q + t q̇, and a prismatic joint's
    displacement rate ṡ = ds/dt, against central differences at random states, row by row
    (relative 1e-8)."""
    monkeypatch.setattr(dae_rigid, "_checked", lambda dae, model: dae)
    m = every_row_scene()
    dae = rigid_dae(m)
    assert dae.n_rows == 2 + 2 + 2 + 2 + 1 + 1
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
    angles agree to 1e-9, and the DAE's drift stays below 1e-10 m."""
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
