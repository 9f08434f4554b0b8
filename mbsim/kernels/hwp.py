"""Compiled HWP time marching: Newton–Raphson, sections, the step loop.

This module (with the rest of :mod:`mbsim.kernels`) is the only place that imports numba.
Everything works on plain float64/int64 arrays prepared by :mod:`mbsim.assembly`: the
model enters as ``E``, the tuple of every element type's struct of arrays
(:attr:`mbsim.assembly.graph.Graph.elements`), whose terms the generated
:mod:`mbsim.kernels._assembled` sums. The readable NumPy twin of the residual (the compact matrix form) is
:func:`mbsim.assembly.compact.residual`, and the tests check that the two agree and that the
analytic Jacobian here matches finite differences.

Unknown vector ``z`` of one step. Its layout is :class:`mbsim.assembly.graph.Layout`'s: the
element terms read their slots from per-instance tables and never compute an offset. For
``nb`` planar point masses and ``nj`` hinges (format 1) it is::

    z[2b + k]            ξ   displacement x (k=0) / y (k=1) of body b at t_{n+1}
    z[2nb + 2b + k]      ρ   momentum p (k=0) / q (k=1) of body b at t_{n+1}
    z[4nb + j]           λ_j displacement-constraint multiplier of hinge j (over the step)
    z[4nb + nj + j]      μ_j momentum-constraint multiplier of hinge j (over the step)

Residual rows use the same slots, named as the paper's Table 1 names them: the row at ξ's
slot is the δx (δy) equation, the momentum balance; the row at ρ's slot is the δp (δq)
equation, the kinematic relation; the rows at λ and μ are the constraints f and g::

    R_δξ = ρ_{n+1} − ρ_n − Δt [Q + f_ξ(ξ̄)ᵀ λ + g_ξ(ξ̄, ρ̄)ᵀ μ]
    R_δρ = ξ_{n+1} − ξ_n − Δt [M⁻¹ ρ̄ − g_ρ(ξ̄)ᵀ μ]
    R_f  = f(ξ_{n+1})            (the paper: f(ξ_{n+1}) − f(ξ_n); see mbsim.elements.rod_hinge)
    R_g  = g(ξ_{n+1}, ρ_{n+1})

with ξ̄, ρ̄ the step midpoints (Eq. 12). The derivation from Eq. (8) is in
``docs/derivation.md``.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange
from numba.extending import register_jitable

from mbsim.elements.registry import index as _type_index
from mbsim.kernels import crossing
from mbsim.kernels.compact_jacobian import compact_jacobian
from mbsim.kernels._assembled import (add_jacobian, budget_step, join, kinematics, n_budget,
                                      residual)
from mbsim.kernels._assembled import jacobian  # noqa: F401  (K.jacobian: the tests' dense J)
from mbsim.kernels.hermite import hermite, hermite5

# the after-step kinematics inlined into the step loop (_run, which counts no references):
# called there, it was passed every element type's arrays each step, ~20 ns a type (the
# seed case 7 % slower with five more types); inlined, 2.7 %
_kinematics_step = njit(cache=True, inline="always", error_model="numpy")(
    getattr(kinematics, "py_func", kinematics))  # (no py_func with NUMBA_DISABLE_JIT)

# -- result codes of a step / a chunk (mapped to messages in mbsim.solver.hwp) ------------
OK = 0
NEWTON_MAXITER = 1  # no convergence within max_iterations
NEWTON_NONFINITE = 2  # residual or update became NaN/inf
SINGULAR = 3  # Jacobian singular to working precision
INTERRUPT_BUFFER = 4  # crossing buffer full: the chunk stops early (not an error)
STEP_STALLED = 5  # adaptive steps: the error test failed MAX_REJECTS times in a row

# Indices into the counters array returned by march().
C_STEPS = 0
C_ITER = 1
C_MAXITER = 2  # most iterations of one Newton solve (a step, a retry or a sub-step)
C_MAXVIOL = 3
C_ROUNDOFF = 4  # steps accepted at the round-off floor (tolerance below what is attainable)
C_LAST_RES = 5  # scaled residual norm of the last Newton iterate (for failure messages)
C_LAST_UPD = 6  # scaled update norm of the last Newton iterate
C_JAC = 7  # Jacobian evaluations (and factorizations)
C_SUBSTEPPED = 8  # steps that needed sub-stepping
C_SUBSTEPS = 9  # sub-steps taken by them in all
C_PIVOTED = 10  # steps the plan broke down on, retried with the pivoting dense LU
C_MAXTURN = 11  # largest |θ_{n+1} − θ_n| of any joint in one step (rad)
C_MAXTURN_JOINT = 12  # the joint (index) that turned it
N_COUNTERS = 13

# A Newton iterate whose update is this many ulps of the unknowns' scale and no longer
# shrinks by at least this factor has reached round-off: accept it and count it.
ROUNDOFF_ULPS = 64.0
ROUNDOFF_CONTRACTION = 0.5
# Simplified Newton: refresh the step's Jacobian when an iteration shrinks the update by
# less than this factor (full Newton from a good predictor contracts by ~1e-6).
JAC_REFRESH_RATE = 0.25
# Models with rigid bodies (format 2) also accept an iterate whose scaled residual is at
# round-off (at most this many ulps, and ≤ tol) when the contraction says it is within tol of
# the solution (Hairer and Wanner's stopping rule for simplified Newton: with θ the update's
# contraction, the distance left is about θ/(1 − θ) upd; on the first iteration, a full
# Newton step from the predictor, θ ≈ upd). The update test alone made them iterate once more
# to shrink updates that were round-off already: their multipliers (a body's μ_d) are
# resolved only to ~1e-13 of their scales, near the tolerance. Only a residual at round-off
# is accepted so: accepting any residual ≤ tol (~1e-14 left a step) put the slider-crank's
# energy error at 5e-12 instead of 2e-14 over a 10 s run. Format 1 keeps the update test alone, so its runs stay bit for bit.
RIGID_BODY = _type_index("rigid_body")
CONTRACTION_RES_ULPS = 8.0
# A composition's sub-steps (order 4, 6) stop by the same rule at a residual of one ulp
# (their energy is what the sub-steps leave: the chaotic seed case over 1,000 s at order 6,
# dt 0.05, kept 4.9e-14 at one ulp, 2.1e-13 at two, 7.5e-13 at eight, 7.3e-14 by the
# update test alone), which takes 1.2–1.5× fewer iterations than the update test: the
# seed case at order 4, dt 0.02, 7.0 a step instead of 10.4.
COMPOSED_RES_ULPS = 1.0
# The predictor's history for models with rigid bodies: five solutions, a quartic. From the
# cubic's O(Δt⁴) the first Newton iteration often left a residual above round-off (the
# four-bar at Δt = 1e-3: 1.62 iterations a step); the quartic's O(Δt⁵) takes it to 1.23
# (the slider-crank 2.51 → 2.13). Format 1 keeps four (its runs stay bit for bit).
HISTORY_RIGID = 5


# A composition's sub-steps keep six, a quintic: their steps are long (ωΔt of 0.5 and more),
# where each degree more cut the Newton iterations (the seed case at order 4, dt 0.02: 14.7
# a step with a cubic, 11.3 quartic, 10.4 quintic; at dt 0.125: 25.7, 23.7, 23.0).
HISTORY_COMPOSED = 6


def history(E, stages: int = 1) -> int:
    """How many past solutions :func:`march`'s predictor keeps for the model of ``E``, per
    sub-step of a step of ``stages`` sub-steps."""
    if stages > 1:
        return HISTORY_COMPOSED
    return HISTORY_RIGID if E[RIGID_BODY][0].shape[0] > 0 else 4
# A step whose Newton iteration fails is retried with 2, 4, ... 2**MAX_HALVINGS sub-steps.
MAX_HALVINGS = 6


# Kernels that allocate nothing and are not inlined are compiled without numba's reference
# counting (its ``_nrt`` option). With it, every call increments and decrements the count
# of each array argument with atomic instructions: perf put 30% of a step's samples in
# NRT_incref/NRT_decref, and turning it off made the double-pendulum step 1.8× faster.
# Only march() allocates (its work arrays), so only it keeps reference counting.
NO_REFCOUNT = dict(cache=True, error_model="numpy", _nrt=False)


# -- element terms: each element type owns its residual rows and Jacobian blocks in its
# module of mbsim.elements; the generated mbsim.kernels._assembled loops over them (one loop
# per type over its struct of arrays E[i]). Residual and Jacobian are separate functions
# (not one with a flag): most Newton iterations need only the residual, and a residual-only
# loop compiles to far less code.
# -- linear algebra --------------------------------------------------------------------------
@njit(cache=True, inline="always", error_model="numpy")
def lu_factor(A, perm):
    """LU factorization with partial pivoting of A (n, n), in place; row swaps in ``perm``.

    Returns False when a pivot is zero or not finite (singular to working precision).
    Hand-written because for the small dense systems of one step LAPACK's call overhead
    costs more than the arithmetic.
    """
    n = A.shape[0]
    for k in range(n):
        piv = k
        big = abs(A[k, k])
        for i in range(k + 1, n):
            v = abs(A[i, k])
            if v > big:
                big = v
                piv = i
        if not (big > 0.0) or not math.isfinite(big):
            return False
        perm[k] = piv
        if piv != k:
            for col in range(n):
                tmp = A[k, col]
                A[k, col] = A[piv, col]
                A[piv, col] = tmp
        inv = 1.0 / A[k, k]
        for i in range(k + 1, n):
            f = A[i, k] * inv
            A[i, k] = f
            if f != 0.0:
                for col in range(k + 1, n):
                    A[i, col] -= f * A[k, col]
    return True


@njit(cache=True, inline="always", error_model="numpy")
def plan_factor(J, prow, pcol, lptr, lrow, uptr, ucol):
    """LU factorization of ``J`` in place, in the fixed order of an elimination plan.

    The plan (:mod:`mbsim.assembly.elimination`) lists, for pivot k at (prow[k], pcol[k]),
    the rows below it and the columns right of it that hold entries (fill included), so
    only those are touched: O(nz) work for a tree instead of O(nz³). No row exchanges:
    returns False when a pivot is zero or not finite, and the caller falls back to
    :func:`lu_factor`.
    """
    for k in range(prow.shape[0]):
        r = prow[k]
        c = pcol[k]
        piv = J[r, c]
        if not (abs(piv) > 0.0) or not math.isfinite(piv):
            return False
        inv = 1.0 / piv
        for a in range(lptr[k], lptr[k + 1]):
            i = lrow[a]
            f = J[i, c] * inv
            J[i, c] = f
            for b in range(uptr[k], uptr[k + 1]):
                q = ucol[b]
                J[i, q] -= f * J[r, q]
    return True


@njit(cache=True, inline="always", error_model="numpy")
def plan_solve(LU, prow, pcol, lptr, lrow, uptr, ucol, b, x):
    """Solve with the factors of :func:`plan_factor`: ``x`` (nz,) from ``b`` (overwritten)."""
    n = prow.shape[0]
    for k in range(n):  # forward: L, column by column, on b in row order
        bk = b[prow[k]]
        if bk != 0.0:
            c = pcol[k]
            for a in range(lptr[k], lptr[k + 1]):
                i = lrow[a]
                b[i] -= LU[i, c] * bk
    for k in range(n - 1, -1, -1):  # backward: U, row by row, into x in column order
        r = prow[k]
        s = b[r]
        for a in range(uptr[k], uptr[k + 1]):
            q = ucol[a]
            s -= LU[r, q] * x[q]
        x[pcol[k]] = s / LU[r, pcol[k]]


@njit(cache=True, inline="always", error_model="numpy")
def plan_factor_compact(V, prow, pslot, lptr, lslot, uptr, uslot, fslot):
    """:func:`plan_factor` on the compact values ``V`` (the entries (zrow[a], zcol[a]) of the
    plan, :class:`mbsim.assembly.elimination.Plan`): the pivots at ``pslot``, the entries
    below and right of them at ``lslot``, ``uslot``, and for each pair of those the entry
    the elimination updates at ``fslot``: the same arithmetic in the same order, on
    contiguous memory."""
    f_at = 0
    for k in range(prow.shape[0]):
        piv = V[pslot[k]]
        if not (abs(piv) > 0.0) or not math.isfinite(piv):
            return False
        inv = 1.0 / piv
        for a in range(lptr[k], lptr[k + 1]):
            la = lslot[a]
            f = V[la] * inv
            V[la] = f
            for b in range(uptr[k], uptr[k + 1]):
                V[fslot[f_at]] -= f * V[uslot[b]]
                f_at += 1
    return True


@njit(cache=True, inline="always", error_model="numpy")
def plan_solve_compact(V, prow, pcol, pslot, lptr, lrow, lslot, uptr, ucol, uslot, b, x):
    """:func:`plan_solve` with the factors of :func:`plan_factor_compact`."""
    n = prow.shape[0]
    for k in range(n):
        bk = b[prow[k]]
        if bk != 0.0:
            for a in range(lptr[k], lptr[k + 1]):
                b[lrow[a]] -= V[lslot[a]] * bk
    for k in range(n - 1, -1, -1):
        s = b[prow[k]]
        for a in range(uptr[k], uptr[k + 1]):
            s -= V[uslot[a]] * x[ucol[a]]
        x[pcol[k]] = s / V[pslot[k]]


@njit(cache=True, inline="always", error_model="numpy")
def _solve_plan(J, plan, b, x):
    """Solve with the plan's factors: in ``J`` (small models), or in the plan's compact
    values when it has them (large models, :data:`mbsim.assembly.elimination.COMPACT_MIN`)."""
    prow, pcol, lptr, lrow, uptr, ucol, _zr, _zc, pslot, lslot, uslot, _fs, V = plan[:13]
    if V.shape[0] > 0:
        plan_solve_compact(V, prow, pcol, pslot, lptr, lrow, lslot, uptr, ucol, uslot, b, x)
    else:
        plan_solve(J, prow, pcol, lptr, lrow, uptr, ucol, b, x)


@njit(cache=True, inline="always", error_model="numpy")
def lu_solve(LU, perm, b):
    """Solve with the factors of :func:`lu_factor`; ``b`` (n,) is overwritten by x."""
    n = LU.shape[0]
    for k in range(n):
        piv = perm[k]
        if piv != k:
            tmp = b[k]
            b[k] = b[piv]
            b[piv] = tmp
    for i in range(n):
        s = b[i]
        for col in range(i):
            s -= LU[i, col] * b[col]
        b[i] = s
    for i in range(n - 1, -1, -1):
        s = b[i]
        for col in range(i + 1, n):
            s -= LU[i, col] * b[col]
        b[i] = s / LU[i, i]


# -- one step ----------------------------------------------------------------------------
@njit(**NO_REFCOUNT)
def _dense_lu(J, zscale, rscale, perm):
    """The pivoting LU of the Jacobian in ``J``, scaled by the natural sizes of rows and
    unknowns (partial pivoting compares entries); False if singular. Not inlined: only the
    fallback path calls it, and out of line it keeps the plan path's code small (the
    Jacobian itself comes from :func:`_refresh_jacobian`'s one copy of the terms)."""
    nz = J.shape[0]
    for i in range(nz):
        inv = 1.0 / rscale[i]
        for k in range(nz):
            J[i, k] *= zscale[k] * inv
    return lu_factor(J, perm)


@njit(**NO_REFCOUNT)
def _dense_update(J, perm, R, zscale, rscale, y):
    """The update ``y`` from the factors of :func:`_dense_lu` (scaled system)."""
    nz = R.shape[0]
    for i in range(nz):
        y[i] = -R[i] / rscale[i]
    lu_solve(J, perm, y)
    for i in range(nz):
        y[i] *= zscale[i]


@njit(cache=True, inline="always", error_model="numpy")
def _refresh_jacobian(z, zn, t, dt, E, zscale, rscale, J, perm,
                      plan, pivoting):
    """Evaluate and factor the Jacobian at ``z``; False if singular (or a plan pivot is zero).

    With the plan (``pivoting`` False) only the factors' entries are cleared and the matrix
    is factored as it is: a fixed order makes no choices, so scaling would change nothing.
    A large model's plan carries compact values (its 13th array, not empty): the terms
    then write straight into them (:mod:`mbsim.kernels.compact_jacobian`), and ``J`` is
    not touched (the factors of a 1000-link chain use 0.1 % of the 288 MB array, and each
    entry touched in it was a cache miss: assembling there and moving the entries out cost
    0.58 ms, straight into the values 0.09 ms); a Jacobian one of whose writes its table
    did not expect is assembled again in ``J`` and moved, as before. With ``pivoting``
    the whole of ``J`` is cleared and assembled, then scaled and factored (:func:`_dense_lu`).
    """
    prow, pcol, lptr, lrow, uptr, ucol, zrow, zcol, pslot, lslot, uslot, fslot, V, wtab, \
        cursor = plan
    nz = z.shape[0]
    compact = V.shape[0] > 0
    dense = pivoting or not compact
    while True:
        if pivoting:
            for i in range(nz):
                for k in range(nz):
                    J[i, k] = 0.0
        elif dense:
            for a in range(zrow.shape[0]):
                J[zrow[a], zcol[a]] = 0.0
        else:
            for a in range(V.shape[0]):
                V[a] = 0.0
            cursor[0] = 0
            cursor[1] = 0
        # the one call site of the terms, one type for every path (each inlined copy of
        # them cost compile time: a second one, 2–24 s of a cold first run)
        add_jacobian(z, zn, t, dt, E, compact_jacobian(J, V, wtab, cursor, nz, dense))
        if dense or cursor[1] == 0:
            break
        dense = True  # a term wrote an entry its table did not expect: in the array, once
    if pivoting:
        return _dense_lu(J, zscale, rscale, perm)
    if not compact:
        return plan_factor(J, prow, pcol, lptr, lrow, uptr, ucol)
    if dense:
        for a in range(zrow.shape[0]):
            V[a] = J[zrow[a], zcol[a]]
    return plan_factor_compact(V, prow, pslot, lptr, lslot, uptr, uslot, fslot)


@njit(cache=True, inline="always", error_model="numpy")
def _plan_covers(plan, z):
    """Whether the elimination plan pivots every unknown (else the steps use the dense LU).

    Also the one way :func:`newton`'s ``pivoting`` flag is made: a flag known only at run
    time. A constant ``True``/``False`` argument is typed as a literal, and numba compiles
    ``newton`` (and all it inlines) once per literal: 5 s of a cold first run.
    """
    return plan[0].shape[0] == z.shape[0]


@njit(**NO_REFCOUNT)
def newton(z, zn, t, dt, E, zscale, rscale, tols,
           maxit, R, J, perm, y, out, plan, pivoting):
    """Solve one HWP step from ``zn`` at time ``t`` to ``z`` at ``t + dt`` (in place) by
    Newton–Raphson, starting from ``z``.

    Norms are taken with rows and unknowns divided by ``rscale`` and ``zscale`` (the
    natural size of each residual row and unknown), so ``tol`` is relative; ``tols`` is
    ``(tol, ulps)``. Converged when the last scaled update and the scaled residual at the
    updated point are both ≤ ``tol``, or (``ulps`` > 0) the residual is at round-off (at most
    ``ulps`` ulps: CONTRACTION_RES_ULPS for models with rigid bodies, COMPOSED_RES_ULPS for
    a composition's sub-steps, 0 otherwise) and the contraction θ = upd_k/upd_{k−1}
    (θ ≈ upd_1 on the first, full Newton, iteration) puts the iterate within
    θ/(1 − θ) upd_k ≤ ``tol`` of the solution (Hairer–Wanner); an iterate whose update
    stalls at the round-off floor is accepted and flagged.

    The linear solves use the elimination ``plan`` (sparse, fixed order) or, with
    ``pivoting``, the dense LU with partial pivoting (the fallback of :func:`recover`).

    The Jacobian is evaluated and factored once per step, at the predictor, and kept for
    the step's later iterations (simplified Newton, as scipy's Radau does): from a
    predictor within O(Δt³) the first iteration is a full Newton step and the second
    already lands at round-off, so a second factorization buys nothing. It is refreshed
    at the current iterate when an iteration contracts the update by less than
    ``JAC_REFRESH_RATE`` (a poor predictor, a hard step), so convergence stays robust.

    Returns ``(code, iterations, jacobian_evaluations, roundoff)``; ``out[0]``, ``out[1]``
    receive the last scaled residual and update norms.
    """
    nz = z.shape[0]
    upd = np.inf
    prev_upd = np.inf
    n_jac = 0
    fresh = False
    tol, ulps = tols
    for it in range(maxit + 1):
        residual(z, zn, t, dt, E, R)
        res = 0.0
        for i in range(nz):
            v = abs(R[i] / rscale[i])
            if not math.isfinite(v):
                out[0] = np.inf
                out[1] = upd
                return NEWTON_NONFINITE, it, n_jac, False
            if v > res:
                res = v
        out[0] = res
        out[1] = upd
        if it > 0:
            if upd <= tol and res <= tol:
                return OK, it, n_jac, False
            if ulps > 0.0 and res <= min(tol, ulps * 2.2e-16):
                theta = upd / prev_upd if it > 1 else upd
                if theta < 1.0 and theta / (1.0 - theta) * upd <= tol:
                    return OK, it, n_jac, False
            # The attainable accuracy is the round-off floor times the conditioning of the
            # step (extreme mass ratios raise it far above a few ulps): an iterate whose
            # residual is converged and whose update no longer shrinks has reached it.
            stalled = upd > ROUNDOFF_CONTRACTION * prev_upd
            if stalled and (upd <= ROUNDOFF_ULPS * 2.2e-16 or res <= tol):
                return OK, it, n_jac, True
        if it == maxit:
            break
        # one call site: _refresh_jacobian is inlined, and each copy costs compile time
        if it == 0 or (not fresh and upd > JAC_REFRESH_RATE * prev_upd):
            n_jac += 1
            if not _refresh_jacobian(z, zn, t, dt, E, zscale,
                                     rscale, J, perm, plan, pivoting):
                return SINGULAR, it, n_jac, False
            fresh = True
        if pivoting:
            _dense_update(J, perm, R, zscale, rscale, y)
        else:
            for i in range(nz):
                R[i] = -R[i]
            _solve_plan(J, plan, R, y)
        fresh = False
        prev_upd = upd
        upd = 0.0
        for i in range(nz):
            v = abs(y[i] / zscale[i])
            if not math.isfinite(v):
                out[1] = np.inf
                return NEWTON_NONFINITE, it + 1, n_jac, False
            if v > upd:
                upd = v
            z[i] += y[i]
    return NEWTON_MAXITER, maxit, n_jac, False


@njit(**NO_REFCOUNT)
def _retry_pivoting(code, z, zp, zn, t, h, E,
                    zscale, rscale, tols, maxit, R, J, perm, y, nout, plan):
    """After :func:`newton` with the plan ended with ``code``: if the plan broke down (a zero
    pivot, a non-finite value), solve the step again from its start ``zp`` with the pivoting
    dense LU. A step Newton could not converge is left as it is: a dense solve would reach
    the same iterates at O(nz³) cost. Returns ``(code, iterations, jacobians, roundoff,
    pivoted)`` of the retry (zeros and ``pivoted`` False when there was none).
    """
    broke_down = code == SINGULAR or code == NEWTON_NONFINITE
    if not broke_down:
        return code, 0, 0, False, False
    for i in range(z.shape[0]):
        z[i] = zp[i]
    code, its, njac, ro = newton(z, zn, t, h, E, zscale, rscale, tols, maxit, R, J, perm, y,
                                 nout, plan, broke_down)
    return code, its, njac, ro, True


@njit(**NO_REFCOUNT)
def _solve_substep(z, zn, t, h, E, zscale, rscale,
                   tols, maxit, R, J, perm, y, nout, plan, zp):
    """One sub-step by :func:`newton` with the plan, then :func:`_retry_pivoting`. Returns
    ``(code, iterations, jacobians, roundoff, pivoted, most iterations of one solve)``."""
    for i in range(z.shape[0]):
        zp[i] = z[i]
    code, its, njac, ro = newton(z, zn, t, h, E, zscale, rscale, tols, maxit, R, J, perm, y,
                                 nout, plan, not _plan_covers(plan, z))
    if code == OK:
        return code, its, njac, ro, False, its
    code, its2, njac2, ro2, pv = _retry_pivoting(code, z, zp, zn, t, h, E, zscale, rscale,
                                                 tols, maxit, R, J, perm, y, nout, plan)
    return code, its + its2, njac + njac2, ro or ro2, pv, max(its, its2)


@njit(**NO_REFCOUNT)
def recover(code, zn, t, h, z, zp, E, zscale,
            rscale, tols, maxit, R, J, perm, y, nout, zs0, zs1, plan, budget, saved):
    """Retry a step that failed with the elimination plan (result ``code``).

    First :func:`_retry_pivoting` on the whole step from its predictor ``zp``; if the step
    still fails, 2, 4, … 2^MAX_HALVINGS equal sub-steps from ``zn``, each by
    :func:`_solve_substep`. On success ``z`` holds the state at the end of the step.
    Returns ``(code, iterations, jacobians, n_substeps, roundoff, pivoted, most)`` with
    ``iterations`` summed over the retry and all sub-steps, ``most`` the most of any one
    Newton solve among them, ``n_substeps`` 1 when the whole step succeeded; on failure
    the code of the last sub-step that failed. A step split into sub-steps adds their
    budget (dissipated work, work put in) to ``budget`` one by one, from ``saved`` (the
    budget before the step) at each level tried: the whole step's would not be theirs.
    """
    nz = zn.shape[0]
    code, its, njac, roundoff, pivoted = _retry_pivoting(code, z, zp, zn, t, h, E,
                                                         zscale, rscale, tols, maxit, R, J,
                                                         perm, y, nout, plan)
    most = its
    if code == OK:
        return OK, its, njac, 1, roundoff, pivoted, most
    for level in range(1, MAX_HALVINGS + 1):
        n = 2 ** level
        hs = h / n
        for i in range(nz):
            zs0[i] = zn[i]
        for i in range(budget.shape[0]):
            budget[i] = saved[i]
        ok = True
        for k in range(n):
            for i in range(nz):
                z[i] = zs0[i]
            code, it, nj, ro, pv, mo = _solve_substep(z, zs0, t + k * hs, hs, E, zscale,
                                                      rscale, tols, maxit, R, J, perm, y, nout,
                                                      plan, zs1)
            its += it
            most = max(most, mo)
            njac += nj
            roundoff = roundoff or ro
            pivoted = pivoted or pv
            if code != OK:
                ok = False
                break
            budget_step(z, zs0, t + k * hs, hs, E, budget)
            for i in range(nz):
                zs0[i] = z[i]
        if ok:
            return OK, its, njac, n, roundoff, pivoted, most
    return code, its, njac, 2 ** MAX_HALVINGS, roundoff, pivoted, most


# -- sections: crossings located inside the step -----------------------------------------
# The rule (which levels a step crosses) and the locator are mbsim.kernels.crossing's, the
# interpolant mbsim.kernels.hermite's: written once, compiled here, called plain by
# mbsim.post.sections and mbsim.solver.reference.
_inline = njit(cache=True, inline="always", error_model="numpy")
_hermite = _inline(hermite)
# crossing.hermite_at calls the plain hermite: compiled code may call it too (as a function:
# registered inlined, it cost 0.2 s of a cold first run; it runs only at a crossing)
register_jitable(error_model="numpy")(hermite)
_hermite5 = _inline(hermite5)
register_jitable(error_model="numpy")(hermite5)
_hermite_at = _inline(crossing.hermite_at)
_hermite5_at = _inline(crossing.hermite5_at)
_level_index = _inline(crossing.level_index)
_levels_crossed = _inline(crossing.levels_crossed)
_section_level = _inline(crossing.section_level)
_locate = _inline(crossing.locate)
_time_slack = _inline(crossing.time_slack)
_time_first = _inline(crossing.time_first)


@njit(**NO_REFCOUNT)
def _locate_hermite(y0, y1, w0, w1, h, level):
    """The crossing of ``level`` in [0, h] by the step's Hermite, by
    :func:`mbsim.kernels.crossing.locate` to a bracket of ``HERMITE_RTOL * h``.

    Out of line, so compiled once however many callers (find_crossings has two signatures);
    ``locate`` itself is inlined here because a function that takes the interpolant as an
    argument without being inlined cannot be cached.
    """
    return _locate(_hermite_at, (y0, y1, w0, w1, h), 0.0, h, level, crossing.HERMITE_RTOL * h)


@njit(**NO_REFCOUNT)
def _locate_hermite5(y0, y1, w0, w1, h, ym, wm, hm, level):
    """:func:`_locate_hermite` on the quintic of the step and the one before it."""
    return _locate(_hermite5_at, (y0, y1, w0, w1, h, ym, wm, hm), 0.0, h, level,
                   crossing.HERMITE_RTOL * h)


@njit(cache=True, inline="always", error_model="numpy")
def _interpolate(y0, y1, w0, w1, h, s, ym, wm, hm):
    """The step's dense output at ``s``: the cubic Hermite, or with ``hm`` > 0 (a scheme of
    order 4 or 6, once a step before this one is known) the quintic over both steps."""
    if hm > 0.0:
        return _hermite5(y0, y1, w0, w1, h, s, ym, wm, hm)
    return _hermite(y0, y1, w0, w1, h, s)


@njit(**NO_REFCOUNT)
def find_crossings(t0, t1, h, th0, th1, w0, w1, sec_joint, sec_angle, sec_dir, sec_period,
                   c_sec, c_t, c_th, c_w, nc, thm, wm, hm):
    """Append the section points inside the step [t0, t1] (length h) to the crossing buffers.

    Section s with ``sec_period[s] = 0`` is an angle section: crossed when joint
    ``sec_joint[s]``'s angle passes ``sec_angle[s] + 2πk``; ``sec_dir`` is its
    :data:`mbsim.kernels.crossing.DIRECTION` code (−1 decreasing, +1 increasing, 0 both), and
    :func:`mbsim.kernels.crossing.levels_crossed` says which levels count. Each crossing is
    located (:func:`mbsim.kernels.crossing.locate`) on the cubic Hermite interpolant of the
    angle built from the step's end angles and rates (4th order, beyond the scheme's 2nd),
    or with ``hm`` > 0 on the quintic through the step before it too (``thm``, ``wm`` at
    t0 − hm; :func:`mbsim.kernels.hermite.hermite5`, 6th order, for schemes of order 4, 6).
    Section s with ``sec_period[s] = T > 0`` is a time section (``sec_joint[s]`` −1): its
    times t_k = ``sec_angle[s]`` (the phase) + k·T that the step holds
    (:func:`mbsim.kernels.crossing.time_first`: t0 < t_k ≤ t1 to a few ulps, ``t1`` the
    step's end by the arithmetic of the next step's start) are taken at s* = t_k − t0, or, for
    a t_k at t1, as the step-end values themselves. At every point, every joint's angle
    and rate are recorded from the same Hermite. Returns the new count, or −1 when the buffer
    is full.
    """
    for s in range(sec_joint.shape[0]):
        period = sec_period[s]
        if period > 0.0:  # a time section
            phase = sec_angle[s]
            k = _time_first(t0, phase, period)
            slack1 = _time_slack(t1)
            tk = phase + k * period
            while tk <= t1 + slack1:
                if nc >= c_t.shape[0]:
                    return -1
                at_end = abs(tk - t1) <= slack1
                c_sec[nc] = s
                c_t[nc] = tk
                for q in range(th0.shape[0]):
                    if at_end:  # the step-end values themselves (the slope's h·w/h rounds)
                        c_th[nc, q] = th1[q]
                        c_w[nc, q] = w1[q]
                    else:
                        v, d = _interpolate(th0[q], th1[q], w0[q], w1[q], h, tk - t0,
                                            thm[q], wm[q], hm)
                        c_th[nc, q] = v
                        c_w[nc, q] = d
                nc += 1
                k += 1.0
                tk = phase + k * period
            continue
        j = sec_joint[s]
        a = sec_angle[s]
        first, count = _levels_crossed(_level_index(th0[j], a), _level_index(th1[j], a),
                                       sec_dir[s])
        for m in range(int(count)):
            if nc >= c_t.shape[0]:
                return -1
            level = _section_level(a, first + m)
            if hm > 0.0:
                sstar = _locate_hermite5(th0[j], th1[j], w0[j], w1[j], h, thm[j], wm[j], hm,
                                         level)
            else:
                sstar = _locate_hermite(th0[j], th1[j], w0[j], w1[j], h, level)
            c_sec[nc] = s
            c_t[nc] = t0 + sstar
            for q in range(th0.shape[0]):
                v, d = _interpolate(th0[q], th1[q], w0[q], w1[q], h, sstar, thm[q], wm[q], hm)
                c_th[nc, q] = v
                c_w[nc, q] = d
            nc += 1
    return nc


# -- the marching loop -------------------------------------------------------------------
@njit(cache=True, inline="always", error_model="numpy")
def _retried(code, zn, t, h, z, zp, E, zscale, rscale, tols, maxit, R, J, perm, y, nout, zs0,
             zs1, plan, budget, saved, counters, its, most, roundoff):
    """After a (sub-)step's Newton ended with ``code``: if it failed, :func:`recover`, its
    counts added to the step's. Returns ``(code, iterations, most, roundoff, sub-steps)``."""
    nsteps = 1  # sub-steps the step took (recover's split)
    if code != OK:
        code, its2, njac2, nsub, ro2, pv, mo = recover(code, zn, t, h, z, zp, E, zscale,
                                                       rscale, tols, maxit, R, J, perm, y, nout,
                                                       zs0, zs1, plan, budget, saved)
        its += its2
        most = max(most, mo)
        counters[C_JAC] += njac2
        roundoff = roundoff or ro2
        if pv:
            counters[C_PIVOTED] += 1
        nsteps = nsub
        if nsub > 1:
            counters[C_SUBSTEPPED] += 1
            counters[C_SUBSTEPS] += nsub
    counters[C_LAST_RES] = nout[0]
    counters[C_LAST_UPD] = nout[1]
    return code, its, most, roundoff, nsteps


@njit(cache=True, inline="always", error_model="numpy")
def _work_arrays(nz, nj, budget):
    """The step loops' work arrays (``R, J, perm, y, z, zn, zs0, zp, zs1, th1, w1, nout,
    saved``), allocated once a chunk by :func:`march` and :func:`march_adaptive`."""
    return (np.empty(nz), np.empty((nz, nz)), np.empty(nz, dtype=np.int64), np.empty(nz),
            np.empty(nz), np.empty(nz), np.empty(nz), np.empty(nz), np.empty(nz),
            np.empty(nj), np.empty(nj), np.zeros(2), np.empty(budget.shape[0]))


@njit(cache=True, inline="always", error_model="numpy")
def _count(counters, turn, turned, its, most, viol, roundoff):
    """Count an accepted step: its turn, iterations, violation, round-off stop."""
    if turn > counters[C_MAXTURN]:
        counters[C_MAXTURN] = turn
        counters[C_MAXTURN_JOINT] = turned
    counters[C_STEPS] += 1
    counters[C_ITER] += its
    if most > counters[C_MAXITER]:
        counters[C_MAXITER] = most
    if viol > counters[C_MAXVIOL]:
        counters[C_MAXVIOL] = viol
    if roundoff:
        counters[C_ROUNDOFF] += 1


@njit(cache=True, inline="always", error_model="numpy")
def _sample(ns, t, z, th1, w1, its, viol, budget, budgeted, out_t, out_z, out_th, out_w,
            out_it, out_viol, out_e):
    """Store sample ``ns`` (time ``t``) of the step just accepted."""
    out_t[ns] = t
    for i in range(z.shape[0]):
        out_z[ns, i] = z[i]
    for q in range(th1.shape[0]):
        out_th[ns, q] = th1[q]
        out_w[ns, q] = w1[q]
    out_it[ns] = its
    out_viol[ns] = viol
    if budgeted:  # else the caller filled out_e with the (constant) budget
        for i in range(budget.shape[0]):
            out_e[ns, i] = budget[i]

@njit(cache=True, inline="always", error_model="numpy")
def _advance_angles(theta, omega, th1, w1):
    """The accepted step's tracked angles and rates ``th1``, ``w1`` become the state
    ``theta``, ``omega``; returns the largest turn of one in the step and which it was."""
    turn = 0.0
    turned = 0
    for q in range(theta.shape[0]):
        d = abs(th1[q] - theta[q])
        if d > turn:
            turn = d
            turned = q
        theta[q] = th1[q]
        omega[q] = w1[q]
    return turn, turned


@njit(cache=True, inline="always", error_model="numpy")
def _starts(gamma):
    """Where each sub-step of the composition ``gamma`` starts, in units of the step."""
    cstart = np.zeros(gamma.shape[0])
    for k in range(1, gamma.shape[0]):
        cstart[k] = cstart[k - 1] + gamma[k - 1]
    return cstart


@njit(cache=True, inline="always", error_model="numpy")
def _extrapolate(z, hist, b, nh):
    """``z`` one step ahead of the ``nh`` (2 to 6) solutions in rows b, b + 1, … of ``hist``
    (newest first): the polynomial through them (linear to quintic)."""
    nz = z.shape[0]
    if nh >= 6:
        for i in range(nz):
            z[i] = (6.0 * hist[b, i] - 15.0 * hist[b + 1, i] + 20.0 * hist[b + 2, i]
                    - 15.0 * hist[b + 3, i] + 6.0 * hist[b + 4, i] - hist[b + 5, i])
    elif nh >= 5:
        for i in range(nz):
            z[i] = (5.0 * hist[b, i] - 10.0 * hist[b + 1, i] + 10.0 * hist[b + 2, i]
                    - 5.0 * hist[b + 3, i] + hist[b + 4, i])
    elif nh >= 4:
        for i in range(nz):
            z[i] = (4.0 * hist[b, i] - 6.0 * hist[b + 1, i] + 4.0 * hist[b + 2, i]
                    - hist[b + 3, i])
    elif nh == 3:
        for i in range(nz):
            z[i] = 3.0 * hist[b, i] - 3.0 * hist[b + 1, i] + hist[b + 2, i]
    else:
        for i in range(nz):
            z[i] = 2.0 * hist[b, i] - hist[b + 1, i]


@njit(cache=True, error_model="numpy")
def march(hist, n_hist, theta, omega, step, n_total, dt, dt_last, t_start, t_end, every,
          E, zscale, rscale, tol, maxit, plan,
          sec_joint, sec_angle, sec_dir, sec_period,
          out_t, out_z, out_th, out_w, out_it, out_viol, out_e,
          c_sec, c_t, c_th, c_w, counters, budget, gamma, thm, wm, hm, comp):
    """Advance from step index ``step`` until ``out_t`` is full, ``n_total`` steps or a failure.

    A step of length h is ``gamma.shape[0]`` = s HWP steps (sub-steps) of lengths
    gamma[0]·h, gamma[1]·h, … (:mod:`mbsim.schemes.composition`: ``[1.0]`` is the paper's
    step of order 2, a symmetric composition of order 4 or 6 otherwise; some of its
    sub-steps go backwards). Every sub-step is the exact step: energy, constraints and the
    budget are kept sub-step by sub-step.

    ``hist`` (s·k, nz) holds, for sub-step i in rows b … b + k − 1 with b = ((i + 1) mod s)·k,
    its solutions z_n, z_{n−1}, … z_{n−k+1} (``n_hist`` valid; k = 4, or
    :data:`HISTORY_RIGID` for models with rigid bodies, :data:`HISTORY_COMPOSED` for
    compositions, see :func:`history`): the last
    sub-step's come first, so row 0 is the state at the end of the last step. ``n_hist``
    counts the last sub-step's solutions, the initial state among them: the other
    sub-steps have one fewer (with s > 1 it runs to k + 1, all k rows of each valid).
    It is updated in place, as are ``theta``/``omega`` (joint state at step ``step``) and
    ``counters`` (among them the largest turn of a joint in one step, C_MAXTURN: a step too
    long for the motion still converges and conserves energy, and this is how the run sees
    it). The predictor of sub-step i extrapolates its own last ``n_hist`` solutions, a
    step apart (cubic when four exist: from O(Δt⁴) the step converges in two Newton
    iterations; quartic when five do, which only a five-row history holds); with one, it
    starts from the sub-step's start.
    Each step's linear solves use the elimination ``plan`` (the arrays of
    :meth:`mbsim.assembly.elimination.Plan.arrays`); a (sub-)step that fails with it is
    retried by :func:`recover`. A sample is stored every ``every`` steps and at the last
    step; the sections' points (``sec_*``: angle crossings and section times,
    :func:`find_crossings`) are found in every step, stored or not: with s > 1 on the
    quintic through the step before (``thm``, ``wm`` at its start, ``hm[0]`` its length, 0
    until there is one; updated here).
    ``budget`` (2 + 2 n_w,) accumulates, every accepted step, the work removed by dissipative
    elements (budget[0], J) and the work put in by drives and loads (budget[1], J; and per
    each of the n_w instances that put work in, its own and its mean power over the last
    step, see :func:`mbsim.kernels._assembled.work`); ``out_e`` (n, 2 + 2 n_w) stores it
    at each sample (only when the model has such elements: otherwise the
    budget is constant and the caller fills ``out_e``). Step ``step`` runs from
    t_start + step·dt.

    Returns ``(code, step, n_samples, n_crossings, n_hist)``.
    """
    nz = hist.shape[1]
    nj = theta.shape[0]
    ng = gamma.shape[0]
    R, J, perm, y, z, zn, zs0, zp, zs1, th1, w1, nout, saved = _work_arrays(nz, nj, budget)
    # a composition's sub-steps: their solutions until the step is accepted, the angles
    # before each, the budget before each (the step's own for one sub-step) and starts
    zsub = np.empty((ng if ng > 1 else 0, nz))
    thb = np.empty(nj if ng > 1 else 0)
    wb = np.empty(nj if ng > 1 else 0)
    saved_k = np.empty(budget.shape[0]) if ng > 1 else saved
    cstart = _starts(gamma)
    budgeted = n_budget(E) > 0
    plan_ok = _plan_covers(plan, z)
    ns = 0
    nc = 0
    cap = out_t.shape[0]
    if ng > 1:
        tols = (tol, COMPOSED_RES_ULPS)
    else:
        tols = (tol, CONTRACTION_RES_ULPS if E[RIGID_BODY][0].shape[0] > 0 else 0.0)
    if ng == 1:  # (compiled in march; march_composed compiles the other, when first used)
        return _run(hist, n_hist, theta, omega, step, n_total, dt, dt_last, t_start, t_end,
                    every, E, zscale, rscale, tols, maxit, plan, sec_joint, sec_angle, sec_dir,
                    sec_period, out_t, out_z, out_th, out_w, out_it, out_viol, out_e, c_sec,
                    c_t, c_th, c_w, counters, budget, R, J, perm, y, z, zn, zs0, zp, zs1, th1,
                    w1, nout, saved, budgeted, plan_ok, ns, nc, cap, nz, nj)
    return _run_composed(hist, n_hist, theta, omega, step, n_total, dt, dt_last, t_start,
                         t_end, every, E, zscale, rscale, tols, maxit, plan, sec_joint,
                         sec_angle, sec_dir, sec_period, out_t, out_z, out_th, out_w, out_it,
                         out_viol, out_e, c_sec, c_t, c_th, c_w, counters, budget, R, J, perm,
                         y, z, zn, zs0, zp, zs1, th1, w1, nout, saved, budgeted, plan_ok, ns,
                         nc, cap, nz, nj, gamma, cstart, zsub, thb, wb, saved_k, thm, wm, hm, comp,
                         np.empty(comp.shape[0]))


@njit(**NO_REFCOUNT)
def _run(hist, n_hist, theta, omega, step, n_total, dt, dt_last, t_start, t_end,
         every, E, zscale, rscale, tols, maxit, plan, sec_joint, sec_angle, sec_dir,
         sec_period, out_t, out_z, out_th, out_w, out_it, out_viol, out_e, c_sec, c_t,
         c_th, c_w, counters, budget, R, J, perm, y, z, zn, zs0, zp, zs1, th1, w1, nout,
         saved, budgeted, plan_ok, ns, nc, cap, nz, nj):
    """:func:`march`'s step loop for the paper's step (order 2), which allocates nothing and
    so runs without numba's reference counting; the element types' arrays ``E`` reach it
    once a chunk, and the kinematics after each step are inlined (a call per step passed all
    of them). A composition's loop is :func:`_run_composed`: the four-bar's order-2 step
    measured 8–11 % slower in one loop written for both."""
    while step < n_total and ns < cap:
        h = dt_last if step == n_total - 1 else dt
        for i in range(nz):
            zn[i] = hist[0, i]
        # predictor: polynomial extrapolation through the last solutions
        if n_hist >= 5:
            for i in range(nz):
                z[i] = (5.0 * hist[0, i] - 10.0 * hist[1, i] + 10.0 * hist[2, i]
                        - 5.0 * hist[3, i] + hist[4, i])
        elif n_hist >= 4:
            for i in range(nz):
                z[i] = 4.0 * hist[0, i] - 6.0 * hist[1, i] + 4.0 * hist[2, i] - hist[3, i]
        elif n_hist == 3:
            for i in range(nz):
                z[i] = 3.0 * hist[0, i] - 3.0 * hist[1, i] + hist[2, i]
        elif n_hist == 2:
            for i in range(nz):
                z[i] = 2.0 * hist[0, i] - hist[1, i]
        else:
            for i in range(nz):
                z[i] = hist[0, i]
        t0 = t_start + step * dt
        for i in range(budget.shape[0]):  # the budget before the step: a step not accepted
            saved[i] = budget[i]  # (a full crossing buffer) or split is counted from it
        # _solve_substep's first half, written out: calling it here measured 10–20% slower
        for i in range(nz):
            zp[i] = z[i]
        code, its, njac, roundoff = newton(z, zn, t0, h, E, zscale, rscale, tols, maxit, R, J,
                                           perm, y, nout, plan, not plan_ok)
        counters[C_JAC] += njac
        # the step's iterations are summed over retries; the max is per solve
        code, its, most, roundoff, nsteps = _retried(
            code, zn, t0, h, z, zp, E, zscale, rscale, tols, maxit, R, J, perm, y, nout, zs0,
            zs1, plan, budget, saved, counters, its, its, roundoff)
        if code != OK:
            for i in range(budget.shape[0]):  # (a split that failed counted some sub-steps)
                budget[i] = saved[i]
            return code, step, ns, nc, n_hist
        viol = _kinematics_step(z, zn, t0, E, h, theta, omega, th1, w1, budget, nsteps == 1)
        # the step's end as the next step's start (or a sample's time) computes it
        t1 = t_end if step == n_total - 1 else t_start + (step + 1) * dt
        nc2 = find_crossings(t0, t1, h, theta, th1, omega, w1, sec_joint, sec_angle,
                             sec_dir, sec_period, c_sec, c_t, c_th, c_w, nc, th1, w1, 0.0)
        if nc2 < 0:  # crossing buffer full: stop before this step, the caller drains it
            for i in range(budget.shape[0]):
                budget[i] = saved[i]
            return INTERRUPT_BUFFER, step, ns, nc, n_hist
        nc = nc2
        # accept the step
        for i in range(nz):
            for r in range(hist.shape[0] - 1, 0, -1):
                hist[r, i] = hist[r - 1, i]
            hist[0, i] = z[i]
        if n_hist < hist.shape[0]:
            n_hist += 1
        turn, turned = _advance_angles(theta, omega, th1, w1)
        step += 1
        _count(counters, turn, turned, its, most, viol, roundoff)
        if step % every == 0 or step == n_total:
            _sample(ns, t_start + step * dt if step < n_total else t_end, z, th1, w1, its, viol,
                    budget, budgeted, out_t, out_z, out_th, out_w, out_it, out_viol, out_e)
            ns += 1
    return OK, step, ns, nc, n_hist


@njit(**NO_REFCOUNT)
def _run_composed(hist, n_hist, theta, omega, step, n_total, dt, dt_last, t_start, t_end,
         every, E, zscale, rscale, tols, maxit, plan, sec_joint, sec_angle, sec_dir,
         sec_period, out_t, out_z, out_th, out_w, out_it, out_viol, out_e, c_sec, c_t,
         c_th, c_w, counters, budget, R, J, perm, y, z, zn, zs0, zp, zs1, th1, w1, nout,
         saved, budgeted, plan_ok, ns, nc, cap, nz, nj, gamma, cstart, zsub, thb, wb,
         saved_k, thm, wm, hm, comp, csaved):
    """:func:`_run` for a composition (``gamma`` of two or more sub-steps): each step is its
    sub-steps (:func:`_composed`), each sub-step's solution kept in ``zsub`` for its history
    until the step is accepted; sections on the quintic through the step before (``thm``,
    ``wm``, ``hm``)."""
    ng = gamma.shape[0]
    nk = hist.shape[0] // ng  # history rows per sub-step
    while step < n_total and ns < cap:
        h = dt_last if step == n_total - 1 else dt
        t0 = t_start + step * dt
        for i in range(budget.shape[0]):  # the budget before the step: a step not accepted
            saved[i] = budget[i]  # (a full crossing buffer) or split is counted from it
        for i in range(comp.shape[0]):  # (and the state's compensation)
            csaved[i] = comp[i]
        code, its, most, viol, roundoff = _composed(
            hist[0], t0, h, gamma, cstart, hist, n_hist, nk, 0, zsub, zsub, zsub, 0.0, 0.0,
            E, zscale, rscale, tols, maxit, R, J, perm, y, z, zn, zs0, zp, zs1, nout, plan,
            plan_ok, theta, omega, th1, w1, thb, wb, budget, saved_k, counters, zsub, zsub, comp)
        if code != OK:
            for i in range(budget.shape[0]):  # (a split that failed counted some sub-steps)
                budget[i] = saved[i]
            for i in range(comp.shape[0]):
                comp[i] = csaved[i]
            return code, step, ns, nc, n_hist
        # the step's end as the next step's start (or a sample's time) computes it
        t1 = t_end if step == n_total - 1 else t_start + (step + 1) * dt
        nc2 = find_crossings(t0, t1, h, theta, th1, omega, w1, sec_joint, sec_angle,
                             sec_dir, sec_period, c_sec, c_t, c_th, c_w, nc, thm, wm, hm[0])
        if nc2 < 0:  # crossing buffer full: stop before this step, the caller drains it
            for i in range(budget.shape[0]):
                budget[i] = saved[i]
            for i in range(comp.shape[0]):
                comp[i] = csaved[i]
            return INTERRUPT_BUFFER, step, ns, nc, n_hist
        nc = nc2
        # accept the step
        for k in range(ng):
            b = 0 if k == ng - 1 else (k + 1) * nk
            for i in range(nz):
                for r in range(b + nk - 1, b, -1):
                    hist[r, i] = hist[r - 1, i]
                hist[b, i] = zsub[k, i]
        if n_hist < nk + 1:  # (+1: the others' histories lack the initial state)
            n_hist += 1
        for q in range(nj):  # the step's start: the next step's quintic goes through it
            thm[q] = theta[q]
            wm[q] = omega[q]
        turn, turned = _advance_angles(theta, omega, th1, w1)
        hm[0] = h
        step += 1
        _count(counters, turn, turned, its, most, viol, roundoff)
        if step % every == 0 or step == n_total:
            _sample(ns, t_start + step * dt if step < n_total else t_end, z, th1, w1, its, viol,
                    budget, budgeted, out_t, out_z, out_th, out_w, out_it, out_viol, out_e)
            ns += 1
    return OK, step, ns, nc, n_hist


# -- adaptive steps ------------------------------------------------------------------------
# Step-size control (Hairer, Nørsett and Wanner I, §II.4): a new step is the last one times
# SAFETY · err^(−1/(p+1)), within [FAC_MIN, FAC_MAX]; a step whose Newton fails is retried
# at FAC_FAIL of its length, at most MAX_REJECTS times in a row.
SAFETY = 0.9
FAC_MIN = 0.2
FAC_MAX = 4.0
FAC_FAIL = 0.25
MAX_REJECTS = 40
# counters of the adaptive loop, after the fixed-step ones
# The steps' estimated errors add up to more than the run's error (their signs differ, and
# an accepted step's estimate is below its share): on the seed case and the triple pendulum
# (orders 4, 6; rtol 1e-4 … 1e-10; 20 s and 200 s) the error reached was 0.05–0.14 of the
# summed shares. Each step's share is ERROR_SHARE times H/span, so that a run reaches
# about 0.25–0.7 of rtol (tests/test_orders.py holds it within 10× of what was asked).
ERROR_SHARE = 5.0
C_REJECTED = N_COUNTERS  # steps rejected by the error test (or a failed Newton)
C_MIN_H = N_COUNTERS + 1  # shortest and longest accepted step (s)
C_MAX_H = N_COUNTERS + 2
C_ERR = N_COUNTERS + 3  # largest accepted error estimate (of 1: the tolerance)
N_COUNTERS_ADAPTIVE = N_COUNTERS + 4


@njit(cache=True, inline="always", error_model="numpy")
def _compensate(z, zscale, rscale, R, J, perm, y, plan, plan_ok, comp):
    """Compensated summation of a sub-step's state (derivation §18.7): ``comp`` holds what
    the state unknowns z[:nst] (nst = comp's length) lack of the exact solution, below their
    last bit. The solution of the step from the rounded start ``zn`` lacks, to first order,
    the start's own remainder (the step's map is the identity plus O(h)) and its own
    rounding, which one more Newton correction from the factored ``J`` measures: its rows
    take differences z − zn that are exact, so the residual is accurate to the round-off
    of the increments, not of the values. Both are added to ``comp`` and the sum's leading
    part moved into z (Kahan's update). ``R`` holds the residual at z: :func:`newton`
    returns converged right after evaluating it."""
    if plan_ok:
        for i in range(R.shape[0]):
            R[i] = -R[i]
        _solve_plan(J, plan, R, y)
    else:
        _dense_update(J, perm, R, zscale, rscale, y)
    for i in range(comp.shape[0]):
        c = comp[i] + y[i]
        s = z[i] + c
        comp[i] = c - (s - z[i])
        z[i] = s


@njit(**NO_REFCOUNT)
def _composed(zs, t0, h, gamma, cstart, hist, n_hist, nk, nst, pz0, pz1, ps, ph, shift, E,
              zscale, rscale, tols, maxit, R, J, perm, y, z, zn, zs0, zp, zs1, nout, plan,
              plan_ok, th0, w0, th1, w1, thb, wb, budget, saved_k, counters, sz0, sz1, comp):
    """One step of length ``h`` from ``zs`` at ``t0``, as the composition ``gamma``'s
    sub-steps, into ``z``; the tracked angles from ``th0``, ``w0`` into ``th1``, ``w1`` and the
    sub-steps' budget into ``budget``; sub-step k's end into ``sz1[k]`` and, for adaptive
    steps (``nk`` 0), its start into ``sz0[k]``.

    Sub-step k's predictor (derivation §18.4):

    * fixed steps (``nk`` > 0): from its own history in ``hist`` (see :func:`march`; ``n_hist``
      valid), extrapolated a step ahead; a later sub-step as the extrapolated increment from
      the sub-step before, added to where that one ended;
    * adaptive steps (``nk`` 0): from the same sub-step of an earlier step of length ``ph``
      (none if ph ≤ 0) that started ``shift`` seconds before this one: its start ``pz0[k]``,
      end ``pz1[k]`` and their rates of change with the start time ``ps[k]`` (of the increment
      for the ``nst`` leading unknowns, the states; of the value for the multipliers): the
      increment (h/ph)(pz1[k] − pz0[k] + shift·ps[k]) on the sub-step's start, and the
      multipliers pz1[k] + shift·ps[k].

    Returns ``(code, iterations, most, violation, roundoff)``.
    """
    nz = z.shape[0]
    ng = gamma.shape[0]
    its = 0
    most = 0
    viol = 0.0
    roundoff = False
    for k in range(ng):
        hk = gamma[k] * h
        tk = t0 + cstart[k] * h
        for i in range(nz):
            zn[i] = zs[i] if k == 0 else z[i]
        for i in range(budget.shape[0]):
            saved_k[i] = budget[i]
        if nk > 0:  # fixed steps (the last sub-step's rows first: row 0 is the state)
            b = 0 if k == ng - 1 else (k + 1) * nk
            # (all but the last sub-step's history lack the initial state)
            nh = min(n_hist, nk) if k == ng - 1 else n_hist - 1
            if k > 0 and n_hist >= 3:
                # the sub-step before is never the last: n_hist − 1 solutions (the chaotic
                # seed case at order 6, dt 0.05, took 49 Newton iterations a step instead
                # of 58 extrapolating this sub-step alone)
                m = min(nh, n_hist - 1)
                _extrapolate(z, hist, b, m)
                _extrapolate(y, hist, k * nk, m)  # (y: Newton's, free until then)
                for i in range(nz):
                    z[i] += zn[i] - y[i]
            elif nh >= 2:
                _extrapolate(z, hist, b, nh)
            else:
                for i in range(nz):
                    z[i] = zn[i]
        elif ph > 0.0:
            r = h / ph
            for i in range(nst):
                z[i] = zn[i] + r * (pz1[k, i] - pz0[k, i] + shift * ps[k, i])
            for i in range(nst, nz):
                z[i] = pz1[k, i] + shift * ps[k, i]
        else:
            for i in range(nz):
                z[i] = zn[i]
        for i in range(nz):
            zp[i] = z[i]
        code, its1, njac, ro1 = newton(z, zn, tk, hk, E, zscale, rscale, tols, maxit, R, J,
                                       perm, y, nout, plan, not plan_ok)
        if code == OK and comp.shape[0] > 0:
            _compensate(z, zscale, rscale, R, J, perm, y, plan, plan_ok, comp)
        its += its1
        most = max(most, its1)
        roundoff = roundoff or ro1
        counters[C_JAC] += njac
        code, its, most, roundoff, nsteps = _retried(
            code, zn, tk, hk, z, zp, E, zscale, rscale, tols, maxit, R, J, perm, y, nout, zs0,
            zs1, plan, budget, saved_k, counters, its, most, roundoff)
        if code != OK:
            return code, its, most, viol, roundoff
        if k == 0:
            pth = th0
            pw = w0
        else:  # the angles after the last sub-step are this one's start
            for q in range(th1.shape[0]):
                thb[q] = th1[q]
                wb[q] = w1[q]
            pth = thb
            pw = wb
        v = _kinematics_step(z, zn, tk, E, hk, pth, pw, th1, w1, budget, nsteps == 1)
        if v > viol:
            viol = v
        if nk == 0:  # (the adaptive steps' predictor reads the starts; fixed steps do not)
            for i in range(nz):
                sz0[k, i] = zn[i]
        for i in range(nz):
            sz1[k, i] = z[i]
    return OK, its, most, viol, roundoff


@njit(cache=True, error_model="numpy")
def march_adaptive(state, theta, omega, clock, n_samples_done, n_out, t_end, out_dt, E, zscale,
                   rscale, tol, maxit, plan, sec_joint, sec_angle, sec_dir, sec_period,
                   out_t, out_z, out_th, out_w, out_it, out_viol, out_e,
                   c_sec, c_t, c_th, c_w, counters, budget, gamma, order, nst, rtol, atol,
                   pz0, pz1, ps, thm, wm, comp):
    """Advance with step-size control until ``out_t`` is full, t_end, or a failure.

    ``state`` (nz,) is z at the clock's time and ``theta``/``omega`` its tracked angles and
    rates; ``clock`` = [t, h_next, ph, hm, t_start, span]: the time, the step to try next, the
    last accepted (half) step's length (its sub-steps' starts and ends in ``pz0``, ``pz1``,
    (s, nz), and their rates of change with the start time in ``ps``: the next predictor,
    :func:`_composed`) and the length of the step before the last for the
    sections' quintic (its start's angles in ``thm``, ``wm``), the run's start time and
    span (its length when it began). All are updated in place.

    Each step of length H is taken once whole and once as two halves, every (sub-)step the
    exact step (:func:`_composed`); the halves' result is kept, and the difference
    estimates its error (step doubling: err ≈ |z_H − z_{H/2,H/2}| / (2^p − 1) for order
    p = ``order``), measured in each of the ``nst`` state unknowns against its share H/span
    of ``atol·zscale_i + rtol·|z_i|`` (error per unit step: the errors of the steps add up to
    about the tolerance over the run's ``span`` = clock[5], instead of growing with the
    number of steps). A step whose largest ratio is ≤ 1 is accepted, else taken again
    shorter. Samples are at the times t_start + j·``out_dt`` (j > ``n_samples_done``):
    a step never passes one, so every sample is a step's end, exact in energy and
    constraints like the fixed steps; sections are located in both halves. Sample
    ``n_out`` is at ``t_end``.

    Returns ``(code, n_samples, n_crossings)``.
    """
    nz = state.shape[0]
    nj = theta.shape[0]
    ng = gamma.shape[0]
    R, J, perm, y, z, zn, zs0, zp, zs1, th1, w1, nout, saved = _work_arrays(nz, nj, budget)
    zbig = np.empty(nz)
    zmid = np.empty(nz)
    thmid = np.empty(nj)
    wmid = np.empty(nj)
    thx = np.empty(nj)
    wx = np.empty(nj)
    thb = np.empty(nj)
    wb = np.empty(nj)
    saved_k = np.empty(budget.shape[0])
    scratch = np.empty(budget.shape[0])
    sz0 = np.empty((ng, nz))
    sz1 = np.empty((ng, nz))
    cw = np.empty(comp.shape[0])  # the state's compensation through the halves
    nocomp = np.empty(0)  # (the whole step, only compared, goes without)
    hz0 = np.empty((ng, nz))
    hz1 = np.empty((ng, nz))
    cstart = _starts(gamma)
    budgeted = n_budget(E) > 0
    plan_ok = _plan_covers(plan, z)
    cap = out_t.shape[0]
    ns = 0
    nc = 0
    tols = (tol, COMPOSED_RES_ULPS)
    denom = 2.0 ** order - 1.0
    expo = -1.0 / order  # (the error per unit step shrinks as H^p)
    t = clock[0]
    t_start = clock[4]
    span = clock[5]
    rejects = 0
    while ns < cap and n_samples_done + ns < n_out:
        j = n_samples_done + ns + 1  # the next sample (the n_out-th at t_end)
        t_next = t_end if j >= n_out else t_start + j * out_dt
        left = t_next - t
        H = clock[1]
        if H >= left * (1.0 - 1e-12):
            H = left
        elif H > 0.5 * left:
            H = 0.5 * left  # two equal steps rather than a long one and a sliver
        ph = clock[2]
        for i in range(budget.shape[0]):
            saved[i] = budget[i]
            scratch[i] = budget[i]
        for i in range(comp.shape[0]):
            cw[i] = comp[i]
        # the whole step (its budget and angles thrown away) ...
        code, it0, mo0, _v0, _r0 = _composed(
            state, t, H, gamma, cstart, pz0, 0, 0, nst, pz0, pz1, ps, ph, ph, E, zscale,
            rscale, tols, maxit, R, J, perm, y, zbig, zn, zs0, zp, zs1, nout, plan, plan_ok,
            theta, omega, thx, wx, thb, wb, scratch, saved_k, counters, hz0, hz1, nocomp)
        its = it0
        most = mo0
        if code == OK:  # ... and its two halves
            code, it1, mo1, v1, r1 = _composed(
                state, t, 0.5 * H, gamma, cstart, pz0, 0, 0, nst, pz0, pz1, ps, ph, ph, E,
                zscale, rscale, tols, maxit, R, J, perm, y, zmid, zn, zs0, zp, zs1, nout, plan,
                plan_ok, theta, omega, thmid, wmid, thb, wb, budget, saved_k, counters, hz0,
                hz1, cw)
            its += it1
            most = max(most, mo1)
        if code == OK:  # (predicted from the first half, a half step before)
            half = 0.5 * H
            code, it2, mo2, v2, r2 = _composed(
                zmid, t + half, half, gamma, cstart, pz0, 0, 0, nst, hz0, hz1, ps, half, half,
                E, zscale, rscale, tols, maxit, R, J, perm, y, z, zn, zs0, zp, zs1, nout, plan,
                plan_ok, thmid, wmid, th1, w1, thb, wb, budget, saved_k, counters, sz0, sz1, cw)
            its += it2
            most = max(most, mo2)
        counters[C_ITER] += its
        if code != OK:
            for i in range(budget.shape[0]):
                budget[i] = saved[i]
            counters[C_REJECTED] += 1
            rejects += 1
            if rejects > MAX_REJECTS:
                return code, ns, nc
            clock[1] = FAC_FAIL * H
            continue
        err = 0.0
        share = ERROR_SHARE * H / span  # this step's share of the run's error
        for i in range(nst):
            sc = (atol * zscale[i] + rtol * max(abs(z[i]), abs(state[i]))) * share
            e = abs(z[i] - zbig[i]) / (denom * sc)
            if not (e <= err):  # (NaN counts as too large)
                err = e if math.isfinite(e) else np.inf
        fac = FAC_MAX if err == 0.0 else min(FAC_MAX, max(FAC_MIN, SAFETY * err ** expo))
        if err > 1.0:
            for i in range(budget.shape[0]):
                budget[i] = saved[i]
            counters[C_REJECTED] += 1
            rejects += 1
            if rejects > MAX_REJECTS:
                return STEP_STALLED, ns, nc
            clock[1] = min(fac, 0.9) * H
            continue
        rejects = 0
        landed = H == left
        t_mid = t + 0.5 * H
        t1 = t_next if landed else t + H
        hm = clock[3]
        nc2 = find_crossings(t, t_mid, 0.5 * H, theta, thmid, omega, wmid, sec_joint,
                             sec_angle, sec_dir, sec_period, c_sec, c_t, c_th, c_w, nc, thm,
                             wm, hm if ng > 1 else 0.0)
        if nc2 >= 0:
            nc2 = find_crossings(t_mid, t1, t1 - t_mid, thmid, th1, wmid, w1, sec_joint,
                                 sec_angle, sec_dir, sec_period, c_sec, c_t, c_th, c_w, nc2,
                                 theta, omega, 0.5 * H if ng > 1 else 0.0)
        if nc2 < 0:
            for i in range(budget.shape[0]):
                budget[i] = saved[i]
            return INTERRUPT_BUFFER, ns, nc
        nc = nc2
        # accept: the halves' end is the new state
        for q in range(nj):
            thm[q] = thmid[q]
            wm[q] = wmid[q]
        turn, turned = _advance_angles(theta, omega, th1, w1)
        for i in range(nz):
            state[i] = z[i]
        for i in range(comp.shape[0]):
            comp[i] = cw[i]
        # the next predictor: the second half's sub-steps and how they changed from the
        # first half's, per second of start time
        for k in range(ng):
            for i in range(nz):
                if i < nst:
                    ps[k, i] = ((sz1[k, i] - sz0[k, i]) - (hz1[k, i] - hz0[k, i])) / (0.5 * H)
                else:
                    ps[k, i] = (sz1[k, i] - hz1[k, i]) / (0.5 * H)
                pz0[k, i] = sz0[k, i]
                pz1[k, i] = sz1[k, i]
        viol = max(v1, v2)
        _count(counters, turn, turned, 0, most, viol, r1 or r2)  # (iterations: counted)
        if counters[C_MIN_H] == 0.0 or H < counters[C_MIN_H]:
            counters[C_MIN_H] = H
        if H > counters[C_MAX_H]:
            counters[C_MAX_H] = H
        if err > counters[C_ERR]:
            counters[C_ERR] = err
        t = t1
        clock[0] = t
        clock[2] = 0.5 * H
        clock[3] = 0.5 * H
        # the next step: from what this one measured (not from a shortened landing step's)
        clock[1] = fac * H if not landed or fac < 1.0 else max(clock[1], fac * H)
        if landed:
            _sample(ns, t, z, th1, w1, its, viol, budget, budgeted, out_t, out_z, out_th, out_w,
                    out_it, out_viol, out_e)
            ns += 1
    return OK, ns, nc


# -- many members of one model in one call -----------------------------------------------
@njit(cache=True, error_model="numpy", parallel=True)
def march_members(active, parallel, hist, n_hist, theta, omega, step, n_total, dt, dt_last,
                  t_start, t_end, every, EI, EF, zscale, rscale, tol, maxit, plan,
                  sec_joint, sec_angle, sec_dir, sec_period, row0,
                  out_t, out_z, out_th, out_w, out_it, out_viol, out_e,
                  c_sec, c_t, c_th, c_w, counters, budget, gamma, thm, wm, hm, comp):
    """:func:`march` for M members of one model (one ``E``, ``plan``, sections and
    ``gamma``) in one call: each active member advances until its chunk is full, its run
    ends, its crossing buffer fills or it fails, exactly as its own run would: the same
    compiled :func:`march` is called on the member's rows, so each member is bit for bit
    its own run, counters included (but C_JAC, C_PIVOTED and the sub-step counts of a step
    taken again after a full crossing buffer, which count it twice: as in a single run whose
    buffer fills, so they match it only when the buffers fill at the same steps).

    Every per-member argument is the stack of what :func:`march` takes, member first:
    ``hist`` (M, s·k, nz), ``n_hist``, ``step``, ``n_total``, ``dt``, ``dt_last``,
    ``t_start``, ``t_end``, ``every`` and ``tol`` (M,), ``theta``, ``omega``, ``thm``, ``wm``
    (M, nt), ``hm`` (M, 1), ``zscale``, ``rscale`` (M, nz), ``comp`` (M, nst or 0),
    ``counters`` (M, N_COUNTERS), ``budget`` (M, nb); ``maxit`` is shared. The state
    arrays are updated in place, as :func:`march` updates its own. Member m's samples go to
    ``out_*[m]`` from row ``row0[m]`` (the rows a chunk already holds: ``out_t`` (M, K),
    ``out_z`` (M, K, nz), …), its crossings to ``c_*[m]`` from row 0 (``c_sec``, ``c_t``
    (M, rows), ``c_th``, ``c_w`` (M, rows, nt)): a member stopped by a full buffer
    (INTERRUPT_BUFFER) is called again once the caller has drained it.

    Each argument :func:`march` receives has the type :class:`mbsim.solver.hwp.HWPMarcher`
    gives it from Python (a row of a C-contiguous stack, and a slice of one from a row on,
    are C-contiguous; the scalars come out of int64 and float64 arrays), so the call is
    to the specialization a single run compiles and caches, not to another compiled from
    the same source. ``E`` comes as ``EI``, ``EF``: the tuples of each element type's int
    and float table (``tuple(s[0] for s in E)``, ``tuple(s[1] for s in E)``), joined again
    per member (:func:`mbsim.kernels._assembled.join`): numba's parallel loop hands tuples
    of arrays to its threads, not tuples of tuples. ``plan`` is the plan's tuple of arrays;
    its workspaces, the compact factors' values (empty below
    :data:`mbsim.assembly.elimination.COMPACT_MIN` unknowns) and the write table's cursor
    (:meth:`mbsim.assembly.elimination.Plan.arrays`), are copied for each member, so that
    no two threads share them. :func:`march` allocates its other work arrays itself,
    once a call.

    Members with ``active`` False are skipped. With ``parallel`` the active members are
    shared among numba's threads (``prange``: static chunks of equal counts of active
    members), else taken in order on the calling thread. The results do not depend on it:
    each member's arithmetic is its own. (The two loops' bodies are the same lines: a helper
    taking this many arguments is not inlined by numba, and a call from a parallel loop
    costs its own compilation of ``march``.)

    Returns ``(codes, samples, crossings)`` (M,) int64: each member's result code (OK for
    one skipped), the samples it wrote from ``row0`` and the crossings it wrote.
    """
    M = hist.shape[0]
    codes = np.zeros(M, dtype=np.int64)
    written = np.zeros(M, dtype=np.int64)
    crossed = np.zeros(M, dtype=np.int64)
    idx = np.nonzero(active)[0]
    if parallel:
        for a in prange(idx.shape[0]):
            m = idx[a]
            r = row0[m]
            own = (plan[0], plan[1], plan[2], plan[3], plan[4], plan[5], plan[6], plan[7],
                   plan[8], plan[9], plan[10], plan[11], plan[12].copy(), plan[13],
                   plan[14].copy())
            code, s, ns, nc, nh = march(
                hist[m], n_hist[m], theta[m], omega[m], step[m], n_total[m], dt[m],
                dt_last[m], t_start[m], t_end[m], every[m], join(EI, EF), zscale[m],
                rscale[m], tol[m], maxit, own, sec_joint, sec_angle, sec_dir, sec_period,
                out_t[m, r:], out_z[m, r:], out_th[m, r:], out_w[m, r:], out_it[m, r:],
                out_viol[m, r:], out_e[m, r:], c_sec[m], c_t[m], c_th[m], c_w[m],
                counters[m], budget[m], gamma, thm[m], wm[m], hm[m], comp[m])
            step[m] = s
            n_hist[m] = nh
            codes[m] = code
            written[m] = ns
            crossed[m] = nc
    else:  # (the same body: a helper with this many arguments cannot be inlined)
        for a in range(idx.shape[0]):
            m = idx[a]
            r = row0[m]
            own = (plan[0], plan[1], plan[2], plan[3], plan[4], plan[5], plan[6], plan[7],
                   plan[8], plan[9], plan[10], plan[11], plan[12].copy(), plan[13],
                   plan[14].copy())
            code, s, ns, nc, nh = march(
                hist[m], n_hist[m], theta[m], omega[m], step[m], n_total[m], dt[m],
                dt_last[m], t_start[m], t_end[m], every[m], join(EI, EF), zscale[m],
                rscale[m], tol[m], maxit, own, sec_joint, sec_angle, sec_dir, sec_period,
                out_t[m, r:], out_z[m, r:], out_th[m, r:], out_w[m, r:], out_it[m, r:],
                out_viol[m, r:], out_e[m, r:], c_sec[m], c_t[m], c_th[m], c_w[m],
                counters[m], budget[m], gamma, thm[m], wm[m], hm[m], comp[m])
            step[m] = s
            n_hist[m] = nh
            codes[m] = code
            written[m] = ns
            crossed[m] = nc
    return codes, written, crossed
