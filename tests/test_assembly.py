"""The HWP residual graph: element assembly vs the compact form, the paper's Appendix A,
and the analytic Jacobian vs finite differences."""
from __future__ import annotations

import numpy as np
import pytest

from _models import central_differences, seed_double_pendulum, tree_model
from mbsim.assembly import compact, elimination
from mbsim.assembly.graph import build
from mbsim.assembly.table import render, terms
from mbsim.kernels import hwp as K
from mbsim.model.tree import hanging_positions


def _kernel_residual(g, z, zn, dt):
    R = np.empty(g.nz)
    K.residual(z, zn, 0.0, dt, g.elements, R)
    return R


def _kernel_jacobian(g, z, zn, dt):
    J = np.empty((g.nz, g.nz))
    K.jacobian(z, zn, 0.0, dt, g.elements, J)
    return J


def _random_step(g, rng, spread=0.3):
    """A random step: zn near the initial state, z near zn, with non-zero multipliers."""
    zn = g.z0 + spread * rng.standard_normal(g.nz)
    z = zn + 0.05 * rng.standard_normal(g.nz)
    return z, zn


# A branched tree off a ground pivot away from the origin, gravity not along −y, mixed masses.
BRANCHED = dict(masses=[2.0, 0.5, 3.0, 1.5], lengths=[1.5, 0.7, 2.0, 0.4],
                parents=[-1, 0, 0, 2], angles=[0.3, -1.2, 2.0, 0.1],
                rates=[0.5, -1.0, 0.2, 3.0], gravity=(1.0, -9.0), pivot=(0.7, -0.4))


@pytest.mark.parametrize("model", [seed_double_pendulum(), tree_model(**BRANCHED)],
                         ids=["double", "branched"])
def test_element_assembly_matches_compact_form(model):
    g = build(model)
    rng = np.random.default_rng(1)
    for _ in range(5):
        z, zn = _random_step(g, rng)
        dt = float(rng.uniform(0.001, 0.1))
        np.testing.assert_allclose(_kernel_residual(g, z, zn, dt),
                                   compact.residual(g, z, zn, dt), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("model", [seed_double_pendulum(), tree_model(**BRANCHED)],
                         ids=["double", "branched"])
def test_jacobian_matches_finite_differences(model):
    g = build(model)
    rng = np.random.default_rng(2)
    z, zn = _random_step(g, rng)
    dt = 0.02
    J = _kernel_jacobian(g, z, zn, dt)
    fd = central_differences(lambda x: _kernel_residual(g, x, zn, dt), z)
    np.testing.assert_allclose(J, fd, rtol=1e-7, atol=1e-8)
    assert np.count_nonzero(J) > 2 * g.nz  # the check is not vacuous


def _appendix_a(x, z, p, q, xf, zf, pf, qf, lam, mu, m, grav, dt):
    """The seed paper's Appendix A, written out literally (z down, gravity +g in z).

    Index 0/1 is the upper/lower bob; x, z, p, q at t_n ('i'), xf... at t_{n+1} ('f').
    """
    xb, zb = (x + xf) / 2, (z + zf) / 2
    pb, qb = (p + pf) / 2, (q + qf) / 2
    m1, m2 = m
    l1, l2 = lam
    u1, u2 = mu
    return np.array([
        pb[0] - pf[0] + l1 * xb[0] * dt - l2 * (xb[1] - xb[0]) * dt + 0.5 * u1 * (pb[0] / m1) * dt
        - 0.5 * u2 * ((pb[1] / m2) - (pb[0] / m1)) * dt,
        qb[0] - qf[0] + l1 * zb[0] * dt - l2 * (zb[1] - zb[0]) * dt + 0.5 * u1 * (qb[0] / m1) * dt
        - 0.5 * u2 * ((qb[1] / m2) - (qb[0] / m1)) * dt + 0.5 * grav * m1 * dt,
        -xb[0] + xf[0] - 0.5 * (pb[0] / m1) * dt + 0.5 * (u1 / m1) * xb[0] * dt
        - 0.5 * (u2 / m1) * (xb[1] - xb[0]) * dt,
        -zb[0] + zf[0] - 0.5 * (qb[0] / m1) * dt + 0.5 * (u1 / m1) * zb[0] * dt
        - 0.5 * (u2 / m1) * (zb[1] - zb[0]) * dt,
        pb[1] - pf[1] + l2 * (xb[1] - xb[0]) * dt + 0.5 * u2 * ((pb[1] / m2) - (pb[0] / m1)) * dt,
        qb[1] - qf[1] + l2 * (zb[1] - zb[0]) * dt + 0.5 * u2 * ((qb[1] / m2) - (qb[0] / m1)) * dt
        + 0.5 * grav * m2 * dt,
        -xb[1] + xf[1] - 0.5 * (pb[1] / m2) * dt + 0.5 * (u2 / m2) * (xb[1] - xb[0]) * dt,
        -zb[1] + zf[1] - 0.5 * (qb[1] / m2) * dt + 0.5 * (u2 / m2) * (zb[1] - zb[0]) * dt,
        (xf[0] ** 2 + zf[0] ** 2) - (x[0] ** 2 + z[0] ** 2),
        ((xf[1] - xf[0]) ** 2 + (zf[1] - zf[0]) ** 2) - ((x[1] - x[0]) ** 2 + (z[1] - z[0]) ** 2),
        xf[0] * (pf[0] / m1) + zf[0] * (qf[0] / m1),
        (xf[1] - xf[0]) * (pf[1] / m2 - pf[0] / m1) + (zf[1] - zf[0]) * (qf[1] / m2 - qf[0] / m1),
    ])


def test_appendix_a_comes_out_of_the_assembly():
    """The 12 equations of Appendix A are the assembled rows, up to a fixed factor per row.

    The paper's rows are −½ (momentum balance) and ½ (kinematics) of ours, with z = −y
    flipping the sign of the vertical rows; its multipliers are exactly ours. Its f rows are
    f(ξ_{n+1}) − f(ξ_n) where ours are f(ξ_{n+1}): they differ by f(ξ_n), zero on the
    constraint manifold.
    """
    model = seed_double_pendulum()
    g = build(model)
    rng = np.random.default_rng(3)
    grav = 9.807
    factor = np.array([-0.5, 0.5, 0.5, -0.5, -0.5, 0.5, 0.5, -0.5, 1, 1, 1, 1])
    # paper row order: δx1 δz1 δp1 δq1 δx2 δz2 δp2 δq2 f1 f2 g1 g2 -> our slots
    ours = [0, 1, 4, 5, 2, 3, 6, 7, 8, 9, 10, 11]
    for _ in range(5):
        z1, z0 = _random_step(g, rng)
        dt = 0.01
        pos0, mom0 = z0[:4].reshape(2, 2), z0[4:8].reshape(2, 2)
        pos1, mom1 = z1[:4].reshape(2, 2), z1[4:8].reshape(2, 2)
        paper = _appendix_a(pos0[:, 0], -pos0[:, 1], mom0[:, 0], -mom0[:, 1],
                            pos1[:, 0], -pos1[:, 1], mom1[:, 0], -mom1[:, 1],
                            z1[8:10], z1[10:12], compact.scene(g).mass, grav, dt)
        R = _kernel_residual(g, z1, z0, dt)[ours]
        f0, *_ = compact.constraints(g, z0[:4], z0[4:8])
        R[8:10] -= f0
        np.testing.assert_allclose(paper, factor * R, rtol=1e-12, atol=1e-13)


def test_table_lists_every_term_by_element():
    g = build(seed_double_pendulum())
    t = terms(g)
    assert list(t)[:4] == ["δx[b0]", "δy[b0]", "δp[b0]", "δq[b0]"]
    assert len(t) == 12
    # Table 1's pattern: the lower hinge adds to both bodies' rows, gravity to δy rows only
    assert [e for _, e, _ in t["δx[b0]"]] == ["b0", "j0", "j1"]
    assert [c for c, _, _ in t["δy[b1]"]] == ["Body", "Force", "Joint"]
    assert all(c == "Joint" for c, _, _ in t["f[j1]"] + t["g[j1]"])
    text = render(g)
    assert "12 equations in 12 unknowns" in text and "λ[j1]" in text


def test_energy_reference_is_the_hanging_configuration():
    g = build(seed_double_pendulum())
    low = hanging_positions(g.model)
    np.testing.assert_allclose(low, [[0, -5], [0, -7]])
    for energy in (compact.energy, g.energy):  # the compact form and the element types'
        kin, pot, tot = energy(g, low[None], np.zeros((1, 2, 2))) if energy is compact.energy \
            else energy(low[None], np.zeros((1, 2, 2)))
        assert kin[0] == 0 and abs(pot[0]) < 1e-12


def test_element_energy_is_the_compact_forms_bit_for_bit():
    """The element types' kinetic and potential terms (what runs write) and the compact
    form's (written from the matrix statement) agree exactly on random states."""
    rng = np.random.default_rng(3)
    for model in (seed_double_pendulum(), _chain(7)):
        g = build(model)
        pos = rng.normal(size=(40, g.nb, 2))
        vel = rng.normal(size=(40, g.nb, 2))
        for a, b in zip(compact.energy(g, pos, vel), g.energy(pos, vel)):
            np.testing.assert_array_equal(a, b)


def _chain(n):
    return tree_model(masses=[1.0] * n, lengths=[0.5] * n, parents=list(range(-1, n - 1)),
                      angles=[0.3] * n)


PLAN_MODELS = [seed_double_pendulum(), tree_model(**BRANCHED), _chain(6)]
PLAN_IDS = ["double", "branched", "chain6"]


@pytest.mark.parametrize("model", PLAN_MODELS, ids=PLAN_IDS)
def test_kernel_jacobian_lies_inside_the_declared_pattern(model):
    """The elimination plan is made from the elements' declared patterns: the kernels must
    write nowhere else, and the declaration must not be loose."""
    g = build(model)
    P = elimination.pattern(g)
    rng = np.random.default_rng(3)
    for _ in range(5):
        z, zn = _random_step(g, rng)
        J = _kernel_jacobian(g, z, zn, float(rng.uniform(0.001, 0.1)))
        assert not np.any(J[~P]), "kernel Jacobian entry outside the declared pattern"
        assert np.count_nonzero(J) == P.sum()  # every declared entry is used


@pytest.mark.parametrize("model", PLAN_MODELS, ids=PLAN_IDS)
def test_elimination_plan_solves_like_the_dense_lu(model):
    g = build(model)
    p = elimination.compacted(elimination.plan(g))  # (with the compact positions too)
    rng = np.random.default_rng(4)
    for _ in range(5):
        z, zn = _random_step(g, rng)
        J = _kernel_jacobian(g, z, zn, 0.01)
        b = rng.standard_normal(g.nz)
        expect = np.linalg.solve(J, b)
        A = J.copy()  # in the (nz, nz) array (small models) ...
        assert K.plan_factor(A, p.prow, p.pcol, p.lptr, p.lrow, p.uptr, p.ucol)
        x = np.empty(g.nz)
        K.plan_solve(A, p.prow, p.pcol, p.lptr, p.lrow, p.uptr, p.ucol, b.copy(), x)
        np.testing.assert_allclose(x, expect, rtol=0, atol=1e-9 * np.abs(expect).max())
        V = J[p.zrow, p.zcol]  # ... and compact (large ones): every entry there
        assert np.count_nonzero(V) == np.count_nonzero(J)
        assert K.plan_factor_compact(V, p.prow, p.pslot, p.lptr, p.lslot, p.uptr, p.uslot,
                                     p.fslot)
        xc = np.empty(g.nz)
        K.plan_solve_compact(V, p.prow, p.pcol, p.pslot, p.lptr, p.lrow, p.lslot, p.uptr,
                             p.ucol, p.uslot, b.copy(), xc)
        np.testing.assert_array_equal(xc, x)  # the same arithmetic in the same order


def test_elimination_plan_work_grows_linearly_along_a_chain():
    """No fill beyond the tree: a chain 4× as long costs 4× the work, not 64×."""
    work = {n: elimination.plan(build(_chain(n))).multiply_adds for n in (10, 40)}
    assert 3.5 < work[40] / work[10] < 4.5
    nz = build(_chain(40)).nz
    assert work[40] < 0.01 * nz ** 3 / 3  # against the dense LU's ~nz³/3
    assert elimination.plan(build(seed_double_pendulum())).multiply_adds < 576 / 3


def test_elimination_order_refuses_a_structurally_zero_pivot():
    g = build(seed_double_pendulum())
    prow, pcol = elimination.order(g)
    assert not elimination.pattern(g)[prow[0], g.lam(1)]
    bad = pcol.copy()
    k = int(np.flatnonzero(pcol == g.lam(1))[0])
    bad[0], bad[k] = bad[k], bad[0]
    with pytest.raises(ValueError, match="structurally zero"):
        elimination.symbolic(g, prow, bad)


@pytest.mark.parametrize("order", [None, "4"])
def test_compact_factors_march_bit_for_bit_like_the_array(order):
    """A large model's plan keeps its factors compact (elimination.COMPACT_MIN) and its
    Jacobian is assembled straight into them; the same plan with compact values forced on
    a small chain marches to the same bits, at order 2 and through a composition's
    compensated solves, with the terms' write table and without (every Jacobian then
    misses it at its first write and is assembled again in the array)."""
    from mbsim.solver.hwp import HWPMarcher

    model = _chain(12).with_simulation(t_end=0.5, dt=0.01)
    runs = []
    for variant in ("array", "table", "no table"):
        mk = HWPMarcher(model, order=order)
        if variant != "array":
            assert mk.plan[12].shape[0] == 0  # (small: the array's path by default)
            p = elimination.plan(mk.graph)
            mk.plan = elimination.compacted(p, mk.graph if variant == "table" else None
                                            ).arrays()
            assert mk.plan[12].shape[0] > 0
            assert (mk.plan[13].shape[0] > 2) == (variant == "table")
        mk.initial_sample()
        chunk, _, status = mk.advance(1000)
        assert status.state == "finished"
        runs.append(chunk.z)
    np.testing.assert_array_equal(runs[0], runs[1])
    np.testing.assert_array_equal(runs[0], runs[2])
