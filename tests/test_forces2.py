"""Forces of format 2 (docs/derivation.md §17): the torsional spring-damper at a hinge, the
axial spring-damper on a slider, drag, the spring-damper at rigid-body points.

Checked: the Jacobians by central differences; a spring-mass-damper against its closed
form at order 2 and its energy balance over 10⁵ steps; the torsional spring's energy over
10⁵ steps (and a midpoint-evaluated torque's drift at the same dt, for contrast) and its
period 2π√(J/k); a damped torsional pendulum under gravity against the reference solver at
order 2; hostile inputs refused with FILE:LINE:COL and a remedy.
"""
from __future__ import annotations

import dataclasses
import math
import os

import numpy as np
import pytest

from mbsim.assembly.graph import build
from mbsim.errors import MbsimError
from mbsim.kernels import hwp as K
from mbsim.model.loader import load_model
from mbsim.solver.driver import simulate

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _model(text, **sim):
    m = load_model("test.yaml", text=text)
    return dataclasses.replace(m, simulation=dataclasses.replace(m.simulation, **sim)) \
        if sim else m


def _file(name, **sim):
    m = load_model(os.path.join(ROOT, "models", name))
    return dataclasses.replace(m, simulation=dataclasses.replace(m.simulation, **sim)) \
        if sim else m


class Keep:
    """A sink keeping the chunks' times, joint coordinates and energies."""

    def __init__(self):
        self.t, self.angle, self.rate, self.total, self.dissipated = [], [], [], [], []

    def append(self, chunk, energy, crossings, checkpoint):
        self.t.append(chunk.time)
        self.angle.append(chunk.angle)
        self.rate.append(chunk.rate)
        self.total.append(energy[2])
        self.dissipated.append(energy[3])

    def get(self, key):
        return np.concatenate(getattr(self, key))


# A scene with every new force: two bars on hinges (one to ground, one between them), a
# plate on a slider carried by the lower bar, a free point mass on springs.
EVERY = """
mbsim: 2
name: every
gravity: [0.3, -9.807]
bodies:
  upper: {type: bar, mass: 1.5, length: 0.8}
  lower: {type: bar, mass: 0.7, length: 0.6}
  plate: {type: rigid, mass: 0.4, inertia: 0.02, points: {p: [0.05, 0.02]}}
  bob: {mass: 0.3}
joints:
  top: {type: hinge, parent: ground, at: [0, 0], child: upper, child_point: a}
  knee: {type: hinge, parent: upper, parent_point: b, child: lower, child_point: [-0.25, 0.02]}
  rail: {type: slider, parent: lower, parent_point: [0, 0.05], axis: [1, 0.2], child: plate,
         child_point: p}
forces:
  t1: {type: torsional-spring, joint: top, stiffness: 3, rest_angle: -80 deg, damping: 0.2}
  t2: {type: torsional-spring, joint: knee, stiffness: 1.5, rest_angle: 10 deg, damping: 0.1}
  ax: {type: axial-spring, joint: rail, stiffness: 20, rest: 0.05, damping: 0.3}
  d1: {type: drag, body: upper, damping: 0.2, angular_damping: 0.05}
  d2: {type: drag, body: bob, damping: 0.1}
  s1: {type: spring-damper, between: [lower, bob], points: {lower: b}, stiffness: 10,
       rest_length: 0.2, damping: 0.2}
  s2: {type: spring-damper, between: [ground, plate], at: [0.5, -0.5],
       points: {plate: [0.1, -0.03]}, stiffness: 4, rest_length: 0.3, damping: 0.05}
initial:
  top: {angle: -60 deg, rate: 0.5}
  knee: {angle: 30 deg, rate: -0.3}
  rail: {displacement: 0.02, displacement_rate: 0.1}
  bob: {position: [0.9, -0.9], velocity: [0.1, 0.0]}
simulation: {t_end: 1, dt: 0.01}
"""


def test_jacobian_of_every_new_force_matches_finite_differences():
    """Every block of the new types (hinge to ground and between bodies, a slider on a
    moving body, drag on a rigid body and a point mass, springs at rigid points and at a
    point mass), with damping, by central differences of the residual, and inside the
    declared pattern."""
    from mbsim.assembly.elimination import pattern

    g = build(_model(EVERY))
    rng = np.random.default_rng(3)
    pat = pattern(g)
    for _ in range(3):
        zn = g.z0 + 0.05 * rng.standard_normal(g.nz)
        z = zn + 0.02 * rng.standard_normal(g.nz)
        dt = 0.01
        J = np.empty((g.nz, g.nz))
        K.jacobian(z, zn, 0.0, dt, g.elements, J)
        Jfd = np.empty_like(J)
        R1, R2 = np.empty(g.nz), np.empty(g.nz)
        for i in range(g.nz):
            h = 1e-6 * max(1.0, abs(z[i]))
            zp, zm = z.copy(), z.copy()
            zp[i] += h
            zm[i] -= h
            K.residual(zp, zn, 0.0, dt, g.elements, R1)
            K.residual(zm, zn, 0.0, dt, g.elements, R2)
            Jfd[:, i] = (R1 - R2) / (2 * h)
        np.testing.assert_allclose(J, Jfd, rtol=1e-6, atol=1e-7)
        outside = (J != 0) & ~pat
        assert not outside.any(), np.argwhere(outside)[:5]


def test_torsional_jacobian_near_a_zero_turn_uses_the_series():
    """Δφ/a by its series for small turns: the residual and Jacobian are smooth through a
    step with no turn at all (a = 0 exactly)."""
    g = build(_model(EVERY))
    zn = g.z0.copy()
    z = zn.copy()  # no motion: a = 0 for every director
    J = np.empty((g.nz, g.nz))
    K.jacobian(z, zn, 0.0, 0.01, g.elements, J)
    assert np.all(np.isfinite(J))
    R = np.empty(g.nz)
    K.residual(z, zn, 0.0, 0.01, g.elements, R)
    assert np.all(np.isfinite(R))


def test_every_force_keeps_the_energy_balance():
    """total + dissipated = E(0) to round-off for the scene with every new force."""
    s = simulate(_model(EVERY, t_end=3.0, dt=0.002))
    assert s.status.state == "finished", s.status
    assert s.energy_change < 1e-12, s.energy_change
    assert s.dissipated > 0.01


# -- the spring-mass-damper ---------------------------------------------------------------
def _smd_exact(t, x0=0.1, m=1.0, k=100.0, c=0.4):
    w = math.sqrt(k / m)
    zeta = c / (2 * math.sqrt(k * m))
    wd = w * math.sqrt(1 - zeta ** 2)
    return x0 * np.exp(-zeta * w * t) * (np.cos(wd * t) + zeta * w / wd * np.sin(wd * t))


def test_spring_mass_damper_against_the_closed_form_at_order_two():
    errors = []
    for dt in (4e-3, 2e-3, 1e-3):
        keep = Keep()
        simulate(_file("spring_mass_damper.yaml", t_end=2.0, dt=dt), keep)
        x = keep.get("angle")[:, 0]  # the slider's displacement
        errors.append(float(np.sqrt(np.mean((x - _smd_exact(keep.get("t"))) ** 2))))
    order = [math.log2(errors[i] / errors[i + 1]) for i in range(2)]
    assert errors[-1] < 2e-5, errors
    assert all(abs(p - 2.0) < 0.05 for p in order), (errors, order)


@pytest.mark.parametrize("damping", [0.0, 0.4])
def test_spring_mass_damper_energy_balance_over_1e5_steps(damping):
    m = _file("spring_mass_damper.yaml", t_end=100.0, dt=1e-3)
    m = dataclasses.replace(m, forces=tuple(
        dataclasses.replace(f, params={**f.params, "damping": damping}) for f in m.forces))
    s = simulate(m)
    assert s.counters["steps"] == 100_000
    assert s.energy_change <= 1e-12, s.energy_change
    if damping:
        assert s.dissipated == pytest.approx(0.5, rel=1e-12)  # all of E(0), 40 decay times


# -- the torsional spring ---------------------------------------------------------------
NOGRAV = """
mbsim: 2
name: coil
gravity: [0, 0]
bodies:
  bar: {type: bar, mass: 1, length: 0.6}
joints:
  pivot: {type: hinge, parent: ground, at: [0, 0], child: bar, child_point: a}
forces:
  coil: {type: torsional-spring, joint: pivot, stiffness: 2, rest_angle: -90 deg}
initial:
  pivot: {angle: %s, rate: 0}
simulation: {t_end: 10, dt: %s, tolerance: 1.0e-13}
"""
J_PIVOT = 1.0 * 0.6 ** 2 / 3.0
OMEGA = math.sqrt(2.0 / J_PIVOT)


def _midpoint_variant(model, n_steps):
    """The same model stepped with the *midpoint-evaluated* torque k (θ(q̄) − θ₀) ∇θ(q̄)
    (∇θ = R d̄/|d̄|² on the child's director) instead of the discrete gradient: the compiled
    residual with the spring's stiffness zeroed plus this term, Newton in Python (the
    discrete gradient's Jacobian, a close approximation). Returns the energies."""
    g = build(model)
    from mbsim.elements import registry, torsional_spring as ts

    i = registry.index(ts.NAME)
    I, F = g.elements[i]
    k, theta0 = float(F[0, ts.K]), float(F[0, ts.THETA0])
    F0 = F.copy()
    F0[:, ts.K] = 0.0
    E0 = list(g.elements)
    E0[i] = (I, F0)
    E0 = tuple(E0)
    dx, dy = int(I[0, ts.DC]), int(I[0, ts.DC + 1])
    dt = model.simulation.dt
    z = g.z0.copy()
    R = np.empty(g.nz)
    Jm = np.empty((g.nz, g.nz))

    def res(z, zn):
        K.residual(z, zn, 0.0, dt, E0, R)
        mx, my = 0.5 * (z[dx] + zn[dx]), 0.5 * (z[dy] + zn[dy])
        w = math.atan2(my, mx) - theta0
        w -= 2 * math.pi * math.floor(w / (2 * math.pi) + 0.5)
        nn = mx * mx + my * my
        out = R.copy()
        out[dx] += dt * k * w * (-my) / nn
        out[dy] += dt * k * w * mx / nn
        return out

    energies = []
    for _ in range(n_steps):
        zn = z.copy()
        z = zn.copy()
        K.jacobian(z, zn, 0.0, dt, g.elements, Jm)
        for _it in range(30):
            r = res(z, zn)
            step = np.linalg.solve(Jm, -r)
            z += step
            if np.max(np.abs(step)) < 1e-15:
                break
        energies.append(float(g.energy(np.zeros((1, 1, 2)), np.zeros((1, 1, 2)),
                                       z[None, :])[2][0]))
    return np.array(energies)


def test_torsional_spring_keeps_energy_where_a_midpoint_torque_drifts():
    """At Δt = 0.05 s (ωΔt = 0.2, 31 steps a period) from 60° off rest, without gravity:
    the discrete gradient keeps the energy to ≤ 1e-12 over 10⁵ steps; the midpoint-evaluated
    torque, stepped the same way, is off by ~1e-4 within a few periods."""
    dt = 0.05
    m = _model(NOGRAV % ("-30 deg", dt), t_end=1e5 * dt)
    s = simulate(m)
    assert s.counters["steps"] == 100_000
    assert s.energy_change <= 1e-12, s.energy_change
    # the midpoint torque (an uncompiled Newton loop, 200 steps: ~3 periods)
    mid = _midpoint_variant(_model(NOGRAV % ("-30 deg", dt)), 200)
    e0 = 0.5 * 2.0 * (math.pi / 3) ** 2
    drift = float(np.max(np.abs(mid - e0)) / e0)
    assert drift > 1e-5, drift  # measured: see the derivation §17
    print(f"midpoint-evaluated torque: energy off by {drift:.3g} relative (discrete "
          f"gradient: {s.energy_change:.3g} over 1e5 steps)")


def test_torsional_spring_period_is_2pi_sqrt_j_over_k():
    """Without gravity J θ'' = −k (θ − θ₀), J about the pivot: harmonic at any amplitude,
    period 2π√(J/k); the scheme's period is the midpoint rule's, ωΔt/(2 atan(ωΔt/2)) times
    that (to 1e-9: the zero crossings are interpolated)."""
    dt = 1e-3
    keep = Keep()
    simulate(_model(NOGRAV % ("-89 deg", dt), t_end=8.0), keep)
    t, th = keep.get("t"), keep.get("angle")[:, 0] + math.pi / 2
    up = np.flatnonzero((th[:-1] < 0) & (th[1:] >= 0))
    cross = t[up] - th[up] * (t[up + 1] - t[up]) / (th[up + 1] - th[up])
    period = float(np.mean(np.diff(cross)))
    exact = 2 * math.pi * math.sqrt(J_PIVOT / 2.0)
    lag = OMEGA * dt / (2 * math.atan(OMEGA * dt / 2))
    assert period == pytest.approx(exact * lag, rel=1e-8), (period, exact, lag)
    assert period == pytest.approx(exact, rel=2e-6)


def test_a_spring_wound_past_half_a_turn_is_detected():
    """The residual sees θ − θ₀ in [−π, π): past half a turn the run says so."""
    from mbsim.elements import torsional_spring as ts

    m = _model(NOGRAV.replace("rate: 0", "rate: 15") % ("-90 deg", 0.01), t_end=2.0)
    keep = []

    class Tracked:
        def append(self, chunk, energy, crossings, checkpoint):
            keep.append(chunk.tracked)

    summary = simulate(m, Tracked())
    g = build(m)
    wound = ts.wound(m, np.concatenate(keep), g.layout)
    assert wound and wound[0][0] == "coil" and wound[0][1] >= math.pi
    from mbsim.schemes.hwp import SCHEME

    (warning,) = [p for p in SCHEME.run_warnings(summary, m, "coil.yaml")
                  if "torsional spring 'coil'" in p.message]
    assert "half a turn" in warning.message


# -- hostile inputs -----------------------------------------------------------------------
HOST = """mbsim: 2
name: h
gravity: [0, -9.807]
bodies:
  bar: {type: bar, mass: 1, length: 0.6}
  block: {type: rigid, mass: 1, inertia: 0.01}
  bead: {mass: 0.2}
joints:
  pivot: {type: hinge, parent: ground, at: [0, 0], child: bar, child_point: a}
  rail: {type: slider, parent: ground, at: [0, -2], axis: [1, 0], child: block,
         child_point: [0, 0]}
  pin: {type: hinge, parent: bar, parent_point: b, child: bead, child_point: [0, 0]}
forces:
  f: %s
"""


def _refused(force: str):
    with pytest.raises(MbsimError) as info:
        load_model("h.yaml", text=HOST % force)
    rows = info.value.problems
    assert len(rows) == 1, [p.format() for p in rows]
    p = rows[0]
    assert p.file == "h.yaml" and p.line == 14 and p.column is not None, p.format()
    assert p.hint, p.format()
    return p


@pytest.mark.parametrize("force, words", [
    ("{type: torsional-spring, joint: pivot, stiffness: -1}", "must be >= 0"),
    ("{type: torsional-spring, joint: pivot, stiffness: 1, damping: -0.1}", "must be >= 0"),
    ("{type: axial-spring, joint: rail, stiffness: -3}", "must be >= 0"),
    ("{type: drag, body: bar, damping: -1}", "must be >= 0"),
    ("{type: torsional-spring, joint: pivt, stiffness: 1}", "unknown joint 'pivt'"),
    ("{type: torsional-spring, joint: rail, stiffness: 1}", "is a slider"),
    ("{type: torsional-spring, joint: pin, stiffness: 1}", "point mass 'bead'"),
    ("{type: axial-spring, joint: pivot, stiffness: 1}", "is a hinge"),
    ("{type: drag, body: barr, damping: 1}", "unknown body 'barr'"),
    ("{type: drag, body: bead, damping: 1, angular_damping: 0.1}", "no rotation"),
    ("{type: spring-damper, between: [bar, ground], points: {bar: c}, stiffness: 1}",
     "not a point of 'bar'"),
])
def test_hostile_forces_are_refused_with_line_column_and_a_remedy(force, words):
    p = _refused(force)
    text = p.format()
    assert words in text, text
    assert text.startswith("h.yaml:14:"), text


def test_format_1_refuses_the_format_2_forces():
    text = """mbsim: 1
name: p
gravity: [0, -9.807]
bodies:
  a: {mass: 1}
joints:
  j: {parent: ground, child: a, length: 1}
forces:
  t: {type: torsional-spring, joint: j, stiffness: 1}
"""
    with pytest.raises(MbsimError) as info:
        load_model("p.yaml", text=text)
    (p,) = info.value.problems
    assert "format 2" in p.format() and p.line == 9


# -- against the references -------------------------------------------------------------
class Positions:
    def __init__(self):
        self.t, self.pos, self.dissipated = [], [], []

    def append(self, chunk, energy, crossings, checkpoint):
        self.t.append(chunk.time)
        self.pos.append(chunk.position)
        self.dissipated.append(chunk.dissipated)

    def get(self, key):
        return np.concatenate(getattr(self, key))


def _against_reference(model, dts, rtol=1e-12):
    """RMS distance of every body's centre, HWP at each dt against the reference (the
    samples of the coarsest dt: output.every makes them the same times), and the last
    dissipated work of both."""
    ref = Positions()
    coarse = dts[0]
    simulate(dataclasses.replace(model, simulation=dataclasses.replace(
        model.simulation, dt=coarse)), ref, method="reference", rtol=rtol)
    errors = []
    for dt in dts:
        every = int(round(coarse / dt))
        m = dataclasses.replace(model, simulation=dataclasses.replace(model.simulation, dt=dt),
                                output=dataclasses.replace(model.output, every=every))
        got = Positions()
        simulate(m, got)
        np.testing.assert_allclose(got.get("t"), ref.get("t"), rtol=0, atol=1e-12)
        d = got.get("pos") - ref.get("pos")
        errors.append(float(np.sqrt(np.mean(np.sum(d * d, axis=-1)))))
    return errors, float(got.get("dissipated")[-1]), float(ref.get("dissipated")[-1])


def test_damped_torsional_pendulum_agrees_with_the_tree_reference_at_order_two():
    """The tree ODE of §12 with the torsional spring-damper as the generalised force
    −k(θ − θ₀) − c θ̇ on its joint coordinate (it never sees the discrete gradient)."""
    m = _file("torsional_pendulum.yaml", t_end=3.0)
    errors, w_hwp, w_ref = _against_reference(m, (4e-3, 2e-3, 1e-3))
    order = [math.log2(errors[i] / errors[i + 1]) for i in range(2)]
    print("torsional pendulum, HWP against the tree reference (RMS, m):", errors, order)
    assert all(abs(p - 2.0) < 0.05 for p in order), (errors, order)
    assert errors[-1] < 1e-5
    assert w_hwp == pytest.approx(w_ref, rel=1e-5)


def test_every_new_force_agrees_with_the_dae_reference_at_order_two():
    """The scene with every new force (a slider on a moving bar: the DAE of §14) against
    the DAE with the forces as applied forces and torques."""
    m = _model(EVERY, t_end=1.0)
    errors, w_hwp, w_ref = _against_reference(m, (4e-3, 2e-3, 1e-3))
    order = [math.log2(errors[i] / errors[i + 1]) for i in range(2)]
    print("every force, HWP against the DAE reference (RMS, m):", errors, order)
    assert all(abs(p - 2.0) < 0.1 for p in order), (errors, order)
    assert w_hwp == pytest.approx(w_ref, rel=1e-4)


def test_the_tree_reference_keeps_its_energy_balance_with_forces():
    from mbsim.solver.reference import ReferenceMarcher

    m = _file("torsional_pendulum.yaml", t_end=3.0)
    s = simulate(m, method="reference")
    assert s.energy_change < 1e-9, s.energy_change
    assert ReferenceMarcher(m).rigid is not None  # the tree, not the DAE


def test_graph_prints_every_new_force():
    from mbsim.assembly.table import render

    text = render(build(_model(EVERY)))
    for name in ("t1", "t2", "ax", "d1", "d2", "s1", "s2"):
        assert f" {name} " in text, name
    assert "G·Δd = Δφ exactly" in text and "midpoint gradient is exact" in text


def test_the_dt_check_knows_the_new_forces():
    """Each type's time scales (§17): the torsional spring's √(k/J_h) with J_h about the
    hinge, the axial spring's √(k/m), drag's c/m."""
    from mbsim.model.timescale import dt_warnings, element_scales

    m = _model(NOGRAV % ("-30 deg", 0.1))
    (w,) = [p for p in dt_warnings(m) if "torsional spring 'coil'" in p.message]
    assert w.path == "forces.coil.stiffness" and w.line is not None
    (scale,) = [s for s, _p in element_scales(m)]
    assert scale.rate == pytest.approx(OMEGA, rel=1e-12)
    smd = _file("spring_mass_damper.yaml")
    rates = sorted(s.rate for s, _p in element_scales(smd))
    assert rates == pytest.approx([0.4, 10.0], rel=1e-12)  # c/m, √(k/m)
    d = _model(HOST % "{type: drag, body: bar, damping: 2, angular_damping: 0.06}")
    rates = sorted(s.rate for s, _p in element_scales(d))
    assert rates == pytest.approx([2.0, 0.06 / (0.6 ** 2 / 12)], rel=1e-12)


def test_format_1_refuses_points_on_a_spring():
    text = """mbsim: 1
name: p
gravity: [0, -9.807]
bodies:
  a: {mass: 1}
joints:
  j: {parent: ground, child: a, length: 1}
forces:
  s: {type: spring-damper, between: [ground, a], points: {a: [0, 0]}, stiffness: 1}
"""
    with pytest.raises(MbsimError) as info:
        load_model("p.yaml", text=text)
    (p,) = info.value.problems
    assert "format 2" in p.format() and p.line == 9 and p.path == "forces.s.points"


TWO_BARS = """
mbsim: 2
name: two-bars
gravity: [0, -9.807]
bodies:
  upper: {type: bar, mass: 1.2, length: 0.7}
  lower: {type: bar, mass: 0.8, length: 0.5}
joints:
  top: {type: hinge, parent: ground, at: [0, 0], child: upper, child_point: a}
  knee: {type: hinge, parent: upper, parent_point: b, child: lower, child_point: a}
forces:
  t1: {type: torsional-spring, joint: top, stiffness: 4, rest_angle: -70 deg, damping: 0.05}
  t2: {type: torsional-spring, joint: knee, stiffness: 2, rest_angle: 20 deg, damping: 0.03}
  d1: {type: drag, body: lower, damping: 0.3, angular_damping: 0.01}
  s1: {type: spring-damper, between: [ground, lower], at: [0.6, -0.9], points: {lower: b},
       stiffness: 6, rest_length: 0.4, damping: 0.1}
initial:
  top: {angle: -30 deg, rate: 1.0}
  knee: {angle: 40 deg, rate: -2.0}
simulation: {t_end: 2, dt: 0.01}
"""


def test_a_tree_with_every_force_but_the_axial_agrees_with_the_tree_reference():
    """Torsional springs at a hinge to ground and between two bars, drag, a spring at a
    bar's end: the tree ODE (Q = Σ w·F + τ) against HWP, order 2."""
    from mbsim.solver.reference import ReferenceMarcher

    m = _model(TWO_BARS)
    assert ReferenceMarcher(m).rigid is not None  # the tree, not the DAE
    errors, w_hwp, w_ref = _against_reference(m, (4e-3, 2e-3, 1e-3))
    order = [math.log2(errors[i] / errors[i + 1]) for i in range(2)]
    print("two bars, HWP against the tree reference (RMS, m):", errors, order)
    assert all(abs(p - 2.0) < 0.1 for p in order), (errors, order)
    assert w_hwp == pytest.approx(w_ref, rel=1e-4)


def test_the_two_references_agree_on_the_forces():
    """The same forces through the tree ODE (joint coordinates) and the DAE (absolute
    coordinates, forced with dae=True): positions and dissipated work to ~1e-9."""
    from mbsim.solver.reference import ReferenceMarcher

    m = _model(TWO_BARS, t_end=1.0, dt=0.01)
    tree, dae = Positions(), Positions()
    simulate(m, tree, marcher=ReferenceMarcher(m))
    simulate(m, dae, marcher=ReferenceMarcher(m, dae=True))
    assert np.max(np.abs(tree.get("pos") - dae.get("pos"))) < 1e-9
    assert tree.get("dissipated")[-1] == pytest.approx(dae.get("dissipated")[-1], rel=1e-8)
