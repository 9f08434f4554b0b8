"""Loads of format 2 (forces at body points and torques, functions of time): their terms
against central differences, their motion against closed forms, the energy budget, and
the files that use them wrongly."""
from __future__ import annotations

import math

import numpy as np
import pytest

from mbsim.assembly.graph import build
from mbsim.elements.registry import TYPES
from mbsim.errors import MbsimError
from mbsim.model.loader import load_model
from mbsim.solver.hwp import HWPMarcher

FREE = """mbsim: 2
name: free
gravity: [0, 0]
bodies:
  plate: {{type: rigid, mass: 2.0, inertia: 0.5, points: {{tip: [0.3, 0.1]}}}}
  bead: {{mass: 0.5}}
initial:
  plate: {{position: [0, 0], angle: 0.3, rate: 0.2}}
  bead: {{position: [1, 0], velocity: [0, 0.1]}}
forces:
{forces}
simulation: {{t_end: {t_end}, dt: {dt}, tolerance: 1.0e-13}}
"""


def free(forces: str, t_end=2.0, dt=0.01):
    return load_model("free.yaml", text=FREE.format(forces=forces, t_end=t_end, dt=dt))


def run(model, n=None):
    m = HWPMarcher(model)
    m.prepare()
    steps = n or round(model.simulation.t_end / model.simulation.dt)
    chunk, _cr, status = m.advance(steps)
    return m, chunk, status


def _residual(g, z, zn, t, dt):
    R = np.zeros_like(z)
    for T, s in zip(TYPES, g.elements):
        for e in range(len(s[0])):
            T.residual(e, s, z, zn, t, dt, R)
    return R


def _jacobian(g, z, zn, t, dt):
    J = np.zeros((z.size, z.size))
    for T, s in zip(TYPES, g.elements):
        if T.jacobian is not None:
            for e in range(len(s[0])):
                T.jacobian(e, s, z, zn, t, dt, J)
    return J


LOADS = """  a: {type: load, body: plate, point: tip, x: {sine: {amplitude: 2 N, frequency: 1 Hz}},
      y: 0.5, frame: body}
  b: {type: load, body: plate, torque: {ramp: {rate: 1.5, blend: 0.4 s}}}
  c: {type: load, body: bead, x: -1.0, y: {polynomial: {coefficients: [0, 1, -0.3]}}}
"""


def test_the_jacobian_matches_central_differences():
    g = build(free(LOADS))
    rng = np.random.default_rng(3)
    zn = g.z0 + 1e-2 * rng.standard_normal(g.nz)
    z = zn + 1e-2 * rng.standard_normal(g.nz)
    t, dt = 0.23, 0.02
    J = _jacobian(g, z, zn, t, dt)
    fd = np.empty_like(J)
    h = 1e-6
    for k in range(g.nz):
        e = np.zeros(g.nz)
        e[k] = h
        fd[:, k] = (_residual(g, z + e, zn, t, dt) - _residual(g, z - e, zn, t, dt)) / (2 * h)
    assert np.abs(J - fd).max() < 1e-8 * max(1.0, np.abs(fd).max())


def test_the_compiled_terms_equal_the_python_ones():
    from mbsim.kernels import hwp as K

    g = build(free(LOADS))
    rng = np.random.default_rng(4)
    zn = g.z0 + 1e-2 * rng.standard_normal(g.nz)
    z = zn + 1e-2 * rng.standard_normal(g.nz)
    R = np.empty(g.nz)
    K.residual(z, zn, 0.7, 0.01, g.elements, R)
    np.testing.assert_allclose(R, _residual(g, z, zn, 0.7, 0.01), rtol=0, atol=1e-15)


def test_a_constant_force_on_a_point_mass_is_exact():
    """x = x0 + v0 t + ½ (F/m) t²: the midpoint rule integrates a constant force exactly."""
    model = free("  c: {type: load, body: bead, x: -1.0, y: 0.25}")
    _m, chunk, status = run(model)
    t = chunk.time
    b = [b.name for b in model.bodies].index("bead")
    x = chunk.position[:, b]
    np.testing.assert_allclose(x[:, 0], 1.0 - 0.5 * (1.0 / 0.5) * t ** 2, atol=1e-13)
    np.testing.assert_allclose(x[:, 1], 0.1 * t + 0.5 * (0.25 / 0.5) * t ** 2, atol=1e-13)


def test_a_sine_force_converges_at_order_two_to_the_closed_form():
    """F = A sin ωt on a point mass from rest: x = A/(mω²) (ωt − sin ωt)."""
    A, w, m = 2.0, 3.0, 0.5
    errors = []
    for dt in (0.02, 0.01, 0.005):
        model = free(f"  c: {{type: load, body: bead, x: {{sine: {{amplitude: {A}, "
                     f"angular_frequency: {w}}}}}}}", dt=dt)
        _m, chunk, _s = run(model)
        b = [b.name for b in model.bodies].index("bead")
        t = chunk.time
        exact = 1.0 + A / (m * w * w) * (w * t - np.sin(w * t))
        errors.append(np.abs(chunk.position[:, b, 0] - exact).max())
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(orders - 2.0) < 0.1), (errors, orders)


def test_a_constant_torque_spins_a_free_body_up_at_order_two():
    """φ = φ0 + ω0 t + ½ (τ/J) t² for a free rigid body."""
    errors = []
    for dt in (0.02, 0.01, 0.005):
        model = free("  b: {type: load, body: plate, torque: 0.8}", dt=dt)
        m, chunk, _s = run(model)
        slot = m.graph.layout.tracked("plate")[0]
        t = chunk.time
        errors.append(np.abs(chunk.tracked[:, slot] - (0.3 + 0.2 * t + 0.5 * 0.8 / 0.5 * t ** 2)
                             ).max())
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(orders - 2.0) < 0.15), (errors, orders)


def test_the_energy_budget_holds_to_round_off():
    model = free(LOADS, t_end=20.0, dt=0.002)
    m, chunk, status = run(model)
    g = m.graph
    _k, _p, total = g.energy(chunk.position, chunk.velocity, chunk.z)
    balance = total - chunk.input + chunk.dissipated
    scale = max(abs(total).max(), abs(chunk.input).max())
    assert abs(chunk.input[-1]) > 1.0  # the loads did work
    assert np.abs(balance - balance[0]).max() <= 1e-12 * scale
    # per load: the works add up to the input
    np.testing.assert_allclose(chunk.work[:, :, 0].sum(axis=1), chunk.input, rtol=0,
                               atol=1e-12 * scale)


PENDULUM = """mbsim: 2
name: p
gravity: [0, -9.807]
bodies:
  bar: {type: bar, mass: 1, length: 1}
  bob: {mass: 1}
joints:
  pivot: {type: hinge, parent: ground, at: [0, 0], child: bar, child_point: a}
initial:
  bob: {position: [2, 0]}
"""


@pytest.mark.parametrize("forces, line, path, words", [
    ("  f: {type: load, body: barr, x: 1}", 12, "forces.f.body",
     "acts on body 'barr', which does not exist"),
    ("  f: {type: load, body: bar}", 12, "forces.f", "gives no force and no torque"),
    ("  f: {type: load, body: bob, torque: 1}", 12, "forces.f.torque", "a point mass"),
    ("  f: {type: load, body: bob, x: 1, frame: body}", 12, "forces.f.frame", "no body frame"),
    ("  f: {type: load, body: bar, point: c, x: 1}", 12, "forces.f.point", "has no point 'c'"),
    ("  f: {type: load, body: bar, x: {table: {times: [0, 2, 1], values: [0, 1, 2]}}}", 12,
     "forces.f.x.table.times", "increasing"),
    ("  f: {type: load, body: bar, x: 2 m}", 12, "forces.f.x", "unit of length"),
])
def test_hostile_loads_are_refused_with_their_place(forces, line, path, words):
    with pytest.raises(MbsimError) as info:
        load_model("p.yaml", text=PENDULUM + "forces:\n" + forces + "\n")
    rows = [p for p in info.value.problems]
    text = "\n".join(p.format() for p in rows)
    assert any(f"p.yaml:{line}:" in p.format() and words in p.format() for p in rows), text
    assert any(path in p.format() for p in rows), text


def test_loads_need_format_2():
    text = ("mbsim: 1\nname: p\ngravity: [0, -9.807]\nbodies:\n  a: {mass: 1}\njoints:\n"
            "  j: {parent: ground, child: a, length: 1}\nforces:\n  f: {type: load, body: a, "
            "x: 1}\n")
    with pytest.raises(MbsimError) as info:
        load_model("p.yaml", text=text)
    assert "need format 2" in info.value.problems[0].message


def test_the_load_point_is_where_the_force_acts():
    """A force along x at the tip of a bar hinged at its end: its torque about the pivot
    is −F·(tip_y) + … — checked through the generalised forces: Q·δq = F·δP for a virtual
    rotation of the body."""
    from mbsim.elements import load

    model = load_model("p.yaml", text=PENDULUM + "forces:\n  f: {type: load, body: bar, point: "
                       "b, x: 3.0, y: -1.0}\n")
    g = build(model)
    s = g.elements[[t.name for t in TYPES].index("load")]
    z = g.z0.copy()
    q = load.generalised(0, s, z, z, 0.0, 0.0)
    # a virtual rotation δφ about the centre: δr = 0, δd = R d δφ; δP = R (P − r) δφ
    d = z[list(g.layout.coordinates("bar")[0][2:4])]
    work = q[2] * (-d[1]) + q[3] * d[0]
    arm = np.array([0.5 * d[0], 0.5 * d[1]])  # point b of a bar: +L/2 along its axis
    moment = arm[0] * (-1.0) - arm[1] * 3.0
    assert math.isclose(work, moment, abs_tol=1e-14)
