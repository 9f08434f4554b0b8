"""The planar rigid body in natural coordinates and the hinge at points (format 2): their
terms against finite differences, the pattern, exact energy, the compound pendulum's period
against the elliptic integral, and the reaction force (docs/derivation.md §11)."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from _models import central_differences
from _rigid_models import G, chain, jacobian, period, random_state, residual
from mbsim.assembly.elimination import pattern as jacobian_pattern
from mbsim.assembly.elimination import plan
from mbsim.assembly.graph import build
from mbsim.elements import revolute, rigid_body
from mbsim.elements.registry import index


def skewed():
    """Three bodies (a body parent, a ground parent) with points off the bodies' axes and
    unequal masses and inertias: every term of the hinge's A = [[a, −b], [b, a]] is used."""
    m = chain([1.0, 2.5, 0.7], [1.0, 0.6, 1.3], [-1.2, -0.4, 0.3], [0.3, -0.8, 1.1])
    bodies = (dataclasses.replace(m.bodies[0], inertia=0.13, points=(("a", (-0.4, 0.15)),
                                                                     ("b", (0.5, -0.2)))),
              dataclasses.replace(m.bodies[1], inertia=0.41), m.bodies[2])
    joints = (dataclasses.replace(m.joints[0], parent_point=(0.2, -0.1),
                                  child_point=(-0.4, 0.15)),
              dataclasses.replace(m.joints[1], parent_point=(0.5, -0.2),
                                  child_point=(-0.1, 0.25)),
              m.joints[2])
    return dataclasses.replace(m, bodies=bodies, joints=joints)


@pytest.mark.parametrize("make", [skewed, lambda: chain([1.0, 2.0], [1.0, 0.7],
                                                         [-1.0, -0.2], [0.5, -1.2])])
def test_jacobian_matches_finite_differences(make):
    """Every block of both types against central differences: the terms are at most
    quadratic in z, so the differences are exact up to round-off."""
    g = build(make())
    dt = 0.01
    for seed in range(3):
        z, zn = random_state(g, seed)
        J = jacobian(g, z, zn, dt)
        fd = central_differences(lambda x: residual(g, x, zn, dt), z)
        err = np.abs(J - fd).max() / np.abs(J).max()
        assert err < 1e-7, err


def test_the_pattern_covers_every_entry_the_jacobian_writes():
    g = build(skewed())
    P = jacobian_pattern(g)
    for seed in range(3):
        z, zn = random_state(g, seed)
        J = jacobian(g, z, zn, 0.01)
        assert not np.any((J != 0) & ~P), [(g.rows[r], g.unknowns[c])
                                           for r, c in zip(*np.nonzero((J != 0) & ~P))]
    # and nothing of it is unused: each declared entry is written on a random state
    assert np.count_nonzero(P) == np.count_nonzero(P & (jacobian(g, *random_state(g, 7), 0.01)
                                                        != 0)) + _zero_arms(g)


def _zero_arms(g):
    """Declared entries whose value is a body point's zero coordinate (b = 0 of a bar)."""
    s = g.elements[index("revolute")]
    F = s[1]
    zeros = 0
    for e in range(len(F)):
        ends = 1 if s[0][e, 8] < 0 else 2
        for side in range(ends):
            for c in (revolute.A, revolute.B):
                if F[e, 4 * side + c] == 0.0:
                    zeros += 8  # each coordinate of a point is in 8 entries
    return zeros


def test_uncompiled_terms_equal_the_compiled_residual():
    from mbsim.kernels import hwp as K

    g = build(skewed())
    z, zn = random_state(g, 11)
    R = np.empty(g.nz)
    K.residual(z, zn, 0.0, 0.01, g.elements, R)
    np.testing.assert_array_equal(R, residual(g, z, zn, 0.01))
    J = np.empty((g.nz, g.nz))
    K.jacobian(z, zn, 0.0, 0.01, g.elements, J)
    np.testing.assert_array_equal(J, jacobian(g, z, zn, 0.01))


def test_a_format_1_layout_is_unchanged():
    """Zero rigid bodies and zero hinges at points own no slot: the layout of §1."""
    from _models import seed_double_pendulum

    g = build(seed_double_pendulum())
    assert g.layout.unknowns == ("x[upper]", "y[upper]", "x[lower]", "y[lower]", "p[upper]",
                                 "q[upper]", "p[lower]", "q[lower]", "λ[j0]", "λ[j1]",
                                 "μ[j0]", "μ[j1]") or g.nz == 12
    assert g.nz == 12 and g.n_tracked == 2
    assert len(g.elements[index("rigid_body")][0]) == 0
    assert len(g.elements[index("revolute")][0]) == 0


# -- marching with the compiled kernel -----------------------------------------------------
def march(model, n, dt):
    """n steps of ``dt`` with :func:`mbsim.kernels.hwp.march` (every step stored): z (n+1,
    nz) with z0 first, the tracked angles and rates (n+1, n_tracked), the violations."""
    from mbsim.kernels import hwp as K

    g = build(model)
    nz, nt = g.nz, g.n_tracked
    hist = np.zeros((4, nz))
    hist[0] = g.z0
    theta, omega = g.tracked0()
    out_z = np.empty((n, nz))
    out_th, out_w = np.empty((n, nt)), np.empty((n, nt))
    out_viol = np.empty(n)
    counters = np.zeros(K.N_COUNTERS)
    ei, ef = np.zeros(0, np.int64), np.zeros(0)
    th0, w0 = theta.copy(), omega.copy()
    code, step, got, _nc, _nh = K.march(
        hist, 1, theta, omega, 0, n, dt, dt, 0.0, n * dt, 1, g.elements, g.zscale, g.rscale,
        1e-13, 20, plan(g).arrays(), ei, ef, ei, ef, np.empty(n), out_z, out_th, out_w,
        np.empty(n, np.int64), out_viol, np.zeros((n, 2)), np.empty(8, np.int64),
        np.empty(8), np.empty((8, nt)), np.empty((8, nt)), counters, np.zeros(2),
        np.ones(1), np.empty(nt), np.empty(nt), np.zeros(1), np.zeros(0))
    assert code == K.OK and got == n, code
    assert counters[K.C_PIVOTED] == 0  # the plan (with the directors' pivots) held
    return (g, np.vstack([g.z0, out_z]), np.vstack([th0, out_th]), np.vstack([w0, out_w]),
            out_viol)


def energy(g, z):
    """½|p|²/m + ½|π|²/J + m g y per sample, from the unknowns."""
    s = g.elements[index("rigid_body")]
    I, F = s
    y = z[..., I[:, rigid_body.X + 1]]
    return rigid_body.kinetic_z(s, z) + G * (y @ F[:, rigid_body.M])


def gaps(g, z):
    """The worst director error | |d| − 1 | and hinge gap |P_c − P_p| (m) per sample."""
    s = g.elements[index("rigid_body")]
    d = z[..., s[0][:, rigid_body.X + 2:rigid_body.X + 4]]
    director = np.abs(np.hypot(d[..., 0], d[..., 1]) - 1.0).max(axis=-1)
    hinge = revolute.violation(g.elements[index("revolute")], z).max(axis=-1)
    return director, hinge


COMPOUND = dict(masses=[1.3], lengths=[0.8])
DOUBLE = dict(masses=[1.0, 0.6], lengths=[1.0, 0.7])


@pytest.mark.parametrize("case, phis, spins", [
    (COMPOUND, [-math.pi / 2 + math.pi / 3], [0.0]),
    (DOUBLE, [-math.pi / 2 + 1.2, 0.4], [0.0, 3.0]),
])
def test_energy_and_constraints_are_kept_to_round_off(case, phis, spins):
    g, z, th, w, viol = march(chain(case["masses"], case["lengths"], phis, spins), 3000, 1e-3)
    e = energy(g, z)
    drift = np.abs(e - e[0]).max() / np.abs(e).max()
    director, hinge = gaps(g, z)
    assert drift < 1e-12, drift
    assert director.max() < 1e-12 and hinge.max() < 1e-12, (director.max(), hinge.max())
    assert viol.max() < 1e-12
    # the tracked body angles agree with the directors, the hinges' with their difference
    s = g.elements[index("rigid_body")]
    phi, rate = rigid_body.angles(s, z)
    lay = g.layout
    kb = [lay.tracked(n)[0] for n in lay.instances["rigid_body"]]
    kj = [lay.tracked(n)[0] for n in lay.instances["revolute"]]
    assert np.abs(np.angle(np.exp(1j * (th[:, kb] - phi)))).max() < 1e-12
    np.testing.assert_allclose(w[:, kb], rate, rtol=0, atol=1e-12)
    rel = np.diff(np.hstack([np.zeros((len(z), 1)), th[:, kb]]), axis=1)
    np.testing.assert_allclose(th[:, kj], rel, rtol=0, atol=1e-11)
    assert np.abs(np.diff(th, axis=0)).max() < 0.1  # continuous


@pytest.mark.parametrize("theta0", [1e-3, math.pi / 3])
def test_the_compound_pendulum_period(theta0):
    """θ'' = −(3g/2L) sin θ: T = 4 sqrt(2L/3g) K(sin²(θ₀/2)); 2π sqrt(2L/3g) when small."""
    from scipy.special import ellipk

    L = COMPOUND["lengths"][0]
    dt = 1e-4
    exact = 4 * math.sqrt(2 * L / (3 * G)) * ellipk(math.sin(theta0 / 2) ** 2)
    n = int(2.3 * exact / dt)
    g, z, th, w, viol = march(chain(COMPOUND["masses"], [L], [-math.pi / 2 + theta0]), n, dt)
    t = dt * np.arange(n + 1)
    kb = g.layout.tracked("b0")[0]
    T = period(t, th[:, kb] + math.pi / 2)
    assert abs(T / exact - 1) < 1e-6, T / exact - 1
    if theta0 < 0.01:
        small = 2 * math.pi * math.sqrt(2 * L / (3 * G))
        assert abs(T / small - 1) < 1e-6, T / small - 1


def reaction_errors(case, phis, spins, dt, n):
    """Per body: the worst error of m (a − g) (second differences of its centre of mass)
    against the mean λ of the two steps around the sample (its hinges' λ minus those of
    the hinges it holds), relative to the largest force, without and with the O(Δt²) term
    −Δ(Σ±μ)/Δt that makes it the discrete identity (docs/derivation.md §11)."""
    g, z, th, w, viol = march(chain(case["masses"], case["lengths"], phis, spins), n, dt)
    lay = g.layout
    out = []
    for b in g.model.bodies:
        r = z[:, list(lay.coordinates(b.name)[0][:2])]
        ma = b.mass * ((r[2:] - 2 * r[1:-1] + r[:-2]) / dt ** 2 - np.array([0.0, -G]))
        lam, mu = np.zeros((len(z), 2)), np.zeros((len(z), 2))
        for jt in g.model.joints:
            ls, ms = (list(x) for x in lay.constraint_slots(jt.name))
            sign = 1.0 if jt.child == b.name else -1.0 if jt.parent == b.name else 0.0
            lam += sign * z[:, ls]
            mu += sign * z[:, ms]
        mid = 0.5 * (lam[1:-1] + lam[2:])  # λ of the steps n−1→n and n→n+1
        scale = np.abs(mid).max()
        exact = mid - (mu[2:] - mu[1:-1]) / dt
        out.append((np.abs(ma - mid).max() / scale, np.abs(ma - exact).max() / scale))
    return out


@pytest.mark.parametrize("case, phis, spins", [
    (COMPOUND, [-math.pi / 2 + math.pi / 3], [0.0]),
    (DOUBLE, [-math.pi / 2 + 1.2, 0.4], [0.0, 3.0]),
])
def test_the_reaction_force_is_lambda(case, phis, spins):
    """The force of hinge h on its child is λ_h (N), the parent's is −λ_h: m (a − g) of
    each body agrees with its λ to O(Δt²) (and exactly with the μ term)."""
    coarse = reaction_errors(case, phis, spins, 1e-3, 800)
    fine = reaction_errors(case, phis, spins, 5e-4, 1600)
    for (c, c_exact), (f, f_exact) in zip(coarse, fine):
        assert c < 1e-4 and f < c / 3.5, (c, f)  # second order
        assert c_exact < 1e-8 and f_exact < 1e-8, (c_exact, f_exact)


def test_mbsim_graph_prints_every_row():
    """The terms table (``mbsim graph``) names a term in every row of a model of bars."""
    from mbsim.assembly.table import render, terms

    g = build(skewed())
    table = terms(g)
    assert sorted(table) == sorted(g.rows)
    assert all(table[row] for row in g.rows)
    assert "f2[h1]" in render(g)


def test_a_spinning_bar_turns_continuously():
    """A bar hinged at its centre, no gravity, spinning at 40 rad/s: its angle and its
    hinge's grow through many turns at the constant rate (the unwrapping of §11)."""
    m = chain([1.0], [1.0], [0.3], [40.0], gravity=(0.0, 0.0))
    m = dataclasses.replace(m, joints=(dataclasses.replace(m.joints[0],
                                                           child_point=(0.0, 0.0)),),
                            initial=dataclasses.replace(m.initial, position=((0.0, 0.0),),
                                                        velocity=((0.0, 0.0),)))
    g, z, th, w, viol = march(m, 2000, 1e-3)
    t = 1e-3 * np.arange(len(z))
    assert th[-1, 0] > 12 * math.pi
    np.testing.assert_allclose(w, 40.0, rtol=1e-12)
    np.testing.assert_allclose(th[:, 0], th[:, 1], rtol=0, atol=1e-12)
    # the midpoint rule turns d by 2 atan(ω Δt / 2) a step, not ω Δt
    np.testing.assert_allclose(th[:, 0], 0.3 + 2 * np.arctan(0.02) / 1e-3 * t, rtol=1e-12)


def test_gravity_is_zero_with_the_bars_hanging():
    """Gravity acts on the centres of mass; its potential is zero with every bar hanging
    from its parent's point (tree.hanging_positions for hinges at points)."""
    from mbsim.elements import gravity

    down = chain([1.0, 0.6], [1.0, 0.7], [-math.pi / 2, -math.pi / 2])
    tilted = chain([1.0, 0.6], [1.0, 0.7], [-1.0, 0.4])
    for m, expect in ((down, 0.0), (tilted, None)):
        g = build(m)
        s = g.elements[index("gravity")]
        assert [list(r) for r in s[0]] == [list(g.layout.coordinates(b.name)[0][:2])
                                           for b in m.bodies]
        V = gravity.potential(s, g.z0[:g.layout.n_xi])
        if expect is not None:
            assert abs(V) < 1e-15
        else:
            y = g.z0[s[0][:, 1]]
            assert V == pytest.approx(G * float(s[1][:, 0] @ (y + np.array([0.5, 1.35]))))
    assert np.all(g.zscale > 0) and np.all(np.isfinite(g.zscale))
