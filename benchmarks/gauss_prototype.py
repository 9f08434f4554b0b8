"""Issue 14's s-stage Gauss collocation of the constrained equations, beside mbsim's compositions.

    python benchmarks/gauss_prototype.py            # full: 500 s of the seed case (~15 min)
    python benchmarks/gauss_prototype.py --quick    # smoke check: 20 s runs, one repeat

A standalone prototype (it imports mbsim only to load the model, to run mbsim's own orders 4
and 6 beside it, and for nothing in the Gauss kernels). The scheme, for point masses on rods
f_k = ½(|x_c − x_p|² − L_k²) (Φ = ∂f/∂x, g = Φ M⁻¹ p, Γ = ∂g/∂x), stage i = 1..s, unknowns
X_i, P_i, λ_i, μ_i:

    V_i = M⁻¹ (P_i − Φ(X_i)ᵀ μ_i)           F_i = Q + Φ(X_i)ᵀ λ_i + Γ(X_i, P_i)ᵀ μ_i
    X_i = x_n + h Σ_j a_ij V_j               P_i = p_n + h Σ_j a_ij F_j
    Φ_k(X_i) V_i = 0                         Γ_k V_i + Φ_k M⁻¹ F_i = 0
    x_{n+1} = x_n + h Σ_i b_i V_i            p_{n+1} = p_n + h Σ_i b_i F_i

Every f_k is quadratic, so f_k = ½ xᵀH_k x + c_kᵀx + e_k with constant H_k: Φ_kᵀ = H_k x + c_k
and Γ_kᵀ = H_k M⁻¹ p. The kernels (numba, no allocation and no Python per step) evaluate the
12 s stage residuals and their analytic Jacobian (checked once against central differences),
factor it with an in-place partial-pivoting LU, and run simplified Newton from a predictor that
extrapolates the stage values of the last K steps. An optional projection after each step puts
(x, p) back on f = 0 and g = 0 along M⁻¹-orthogonal directions.

Measured in one process: observed order (s = 1, 2, 3) against DOP853 at rtol 1e-13 on the
minimum-coordinate ODE (masses, lengths, angles and gravity read from the model); energy and
constraints with and without projection; CPU time (time.process_time, best of N, compiled
code warm) to reach RMS ≤ 1e-4 m and ≤ 1e-6 m over 500 s, for Gauss s = 2, 3 and mbsim's
``hwp`` order 4 and order 6 (the HWPMarcher.advance loop) at the dts that just reach each band.
Results: benchmarks/RESULTS-gauss.md and stdout.
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import os
import sys
import time

import numba as nb
import numpy as np
from scipy.integrate import solve_ivp

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common as C  # noqa: E402

from mbsim.model.loader import load_model  # noqa: E402
from mbsim.solver.driver import chunk_samples  # noqa: E402
from mbsim.solver.hwp import HWPMarcher  # noqa: E402

MODEL = "models/double_pendulum.yaml"


# ------------------------------------------------------------------------------------------
# The mechanism, from the model file: point masses in a chain hinged by rods
# ------------------------------------------------------------------------------------------
class Mech:
    """Arrays of the rod-and-point-mass tree: M⁻¹, Q, the quadratic forms of f, scales."""

    def __init__(self, model):
        names = [b.name for b in model.bodies]
        nb_ = len(names)
        self.nq = nq = 2 * nb_
        self.nc = nc = len(model.joints)
        self.m = np.array([b.mass for b in model.bodies])
        self.minv = np.repeat(1.0 / self.m, 2)
        g = np.array(model.gravity, dtype=float)
        self.gvec = g
        self.Q = np.concatenate([b.mass * g for b in model.bodies])
        self.H = np.zeros((nc, nq, nq))
        self.c = np.zeros((nc, nq))
        self.e = np.zeros(nc)
        self.L = np.array([j.length for j in model.joints])
        self.child = np.zeros(nc, np.int64)
        self.parent = np.zeros(nc, np.int64)
        for k, j in enumerate(model.joints):
            ch = names.index(j.child)
            self.child[k] = ch
            I2 = np.eye(2)
            self.H[k, 2 * ch:2 * ch + 2, 2 * ch:2 * ch + 2] = I2
            if j.parent == "ground":
                a = np.array(j.at, dtype=float)
                self.parent[k] = -1
                self.c[k, 2 * ch:2 * ch + 2] = -a
                self.e[k] = 0.5 * (a @ a - j.length ** 2)
            else:
                p = names.index(j.parent)
                self.parent[k] = p
                self.H[k, 2 * p:2 * p + 2, 2 * p:2 * p + 2] = I2
                self.H[k, 2 * ch:2 * ch + 2, 2 * p:2 * p + 2] = -I2
                self.H[k, 2 * p:2 * p + 2, 2 * ch:2 * ch + 2] = -I2
                self.e[k] = -0.5 * j.length ** 2
        # the nonzeros of each H_k (row, column, value): what the kernels loop over
        nnz = [np.flatnonzero(self.H[k]) for k in range(nc)]
        width = max(len(z) for z in nnz)
        self.hn = np.array([len(z) for z in nnz], np.int64)
        self.hrow = np.zeros((nc, width), np.int64)
        self.hcol = np.zeros((nc, width), np.int64)
        self.hval = np.zeros((nc, width))
        for k, z in enumerate(nnz):
            r, col = np.unravel_index(z, (nq, nq))
            self.hrow[k, :len(z)], self.hcol[k, :len(z)] = r, col
            self.hval[k, :len(z)] = self.H[k][r, col]
        self.sp = (self.hn, self.hrow, self.hcol, self.hval)
        self.x0 = np.array(model.initial.position, dtype=float).ravel()
        self.v0 = np.array(model.initial.velocity, dtype=float).ravel()
        self.p0 = self.v0 / self.minv
        # natural scales of the unknowns (for the Newton norm), as mbsim's (derivation §7)
        Ltot = float(np.sum(self.L))
        V = math.sqrt(np.linalg.norm(g) * Ltot) + float(np.max(np.abs(self.v0), initial=0.0))
        self.zs = np.empty(2 * nq + 2 * nc)
        self.zs[:nq] = Ltot
        self.zs[nq:2 * nq] = np.repeat(self.m, 2) * V
        mc = self.m[self.child]
        self.zs[2 * nq:2 * nq + nc] = mc * (np.linalg.norm(g) + V * V / self.L) / self.L
        self.zs[2 * nq + nc:] = mc * V / self.L
        # the potential's zero: every rod hanging along gravity (mbsim's convention)
        self.x_low = np.zeros(nq)
        ghat = g / np.linalg.norm(g)
        for k, j in enumerate(model.joints):
            base = (np.array(j.at, float) if j.parent == "ground"
                    else self.x_low[2 * self.parent[k]:2 * self.parent[k] + 2])
            self.x_low[2 * self.child[k]:2 * self.child[k] + 2] = base + j.length * ghat

    def energy(self, x, p):
        """Total energy (J), V = 0 hanging: ½ pᵀM⁻¹p − Qᵀ(x − x_low); x, p (n, nq)."""
        return 0.5 * np.sum(p * p * self.minv, axis=-1) - (x - self.x_low) @ self.Q

    def f(self, x):
        """Constraint values (n, nc): ½(|d|² − L²)."""
        return 0.5 * np.einsum("ni,kij,nj->nk", x, self.H, x) + x @ self.c.T + self.e

    def g(self, x, p):
        """Φ M⁻¹ p (n, nc)."""
        phi = np.einsum("kij,nj->nki", self.H, x) + self.c[None]
        return np.einsum("nki,ni->nk", phi, p * self.minv)


def gauss_tableau(s):
    """Gauss–Legendre A, b, c of s stages (order 2s)."""
    xg, _ = np.polynomial.legendre.leggauss(s)
    c = np.sort(0.5 * (xg + 1.0))
    # A from the collocation conditions Σ_j a_ij c_j^{k−1} = c_i^k / k
    Vm = np.vander(c, s, increasing=True)  # (s, s): c_j^{k}
    rhs = np.array([[ci ** (k + 1) / (k + 1) for k in range(s)] for ci in c])
    A = np.linalg.solve(Vm.T, rhs.T).T
    b = np.linalg.solve(Vm.T, np.array([1.0 / (k + 1) for k in range(s)]))
    return A, b, c


def lagrange_weights(nodes, targets):
    """W[t, j]: value at targets[t] of the Lagrange basis polynomial of nodes[j]."""
    nodes = np.asarray(nodes, float)
    W = np.ones((len(targets), len(nodes)))
    for t, x in enumerate(targets):
        for j, xj in enumerate(nodes):
            for m, xm in enumerate(nodes):
                if m != j:
                    W[t, j] *= (x - xm) / (xj - xm)
    return W


def predictor_weights(c, K):
    """PW[k-1, j, kk, i] (k = 1..K steps of history): weight of stage i of the kk-th step
    back (0: the last) in the prediction of stage j of the next step, from the polynomial
    through the stage values of the last k steps (degree k s − 1)."""
    s = len(c)
    PW = np.zeros((K, s, K, s))
    for k in range(1, K + 1):
        nodes, where = [], []
        for kk in range(k):  # kk steps back: its stages sit at −kk + c_i
            for i in range(s):
                nodes.append(-kk + c[i])
                where.append((kk, i))
        W = lagrange_weights(nodes, [1.0 + cj for cj in c])
        for j in range(s):
            for col, (kk, i) in enumerate(where):
                PW[k - 1, j, kk, i] = W[j, col]
    return PW


# ------------------------------------------------------------------------------------------
# Kernels
# ------------------------------------------------------------------------------------------
@nb.njit(cache=True)
def stage_terms(X, P, lam, mu, minv, Q, sp, c, V, F, phi, gam, MiF):
    """V, F, Φ_kᵀ (phi), Γ_kᵀ (gam) and M⁻¹F of one stage, into the given buffers.

    sp = (hn, hrow, hcol, hval): the nonzeros of each H_k."""
    hn, hrow, hcol, hval = sp
    nq = X.size
    nc = lam.size
    for k in range(nc):
        for a in range(nq):
            phi[k, a] = c[k, a]
            gam[k, a] = 0.0
        for q in range(hn[k]):
            a, b, v = hrow[k, q], hcol[k, q], hval[k, q]
            phi[k, a] += v * X[b]
            gam[k, a] += v * minv[b] * P[b]
    for a in range(nq):
        v = P[a]
        fa = Q[a]
        for k in range(nc):
            v -= mu[k] * phi[k, a]
            fa += lam[k] * phi[k, a] + mu[k] * gam[k, a]
        V[a] = minv[a] * v
        F[a] = fa
        MiF[a] = minv[a] * fa


@nb.njit(cache=True)
def residual(Z, xn, pn, h, A, minv, Q, sp, c, R, Vs, Fs, phi, gam, MiF):
    """R(Z) of all s stages (row order per stage: X, P, f-rate, g-rate); Vs, Fs (s, nq)."""
    s = A.shape[0]
    nq = xn.size
    nc = c.shape[0]
    nzs = 2 * nq + 2 * nc
    for i in range(s):
        o = i * nzs
        stage_terms(Z[o:o + nq], Z[o + nq:o + 2 * nq], Z[o + 2 * nq:o + 2 * nq + nc],
                    Z[o + 2 * nq + nc:o + nzs], minv, Q, sp, c, Vs[i], Fs[i], phi[i], gam[i],
                    MiF[i])
    for i in range(s):
        o = i * nzs
        for a in range(nq):
            sv = 0.0
            sf = 0.0
            for j in range(s):
                sv += A[i, j] * Vs[j, a]
                sf += A[i, j] * Fs[j, a]
            R[o + a] = Z[o + a] - xn[a] - h * sv
            R[o + nq + a] = Z[o + nq + a] - pn[a] - h * sf
        for k in range(nc):
            rf = 0.0
            rg = 0.0
            for a in range(nq):
                rf += phi[i, k, a] * Vs[i, a]
                rg += gam[i, k, a] * Vs[i, a] + phi[i, k, a] * MiF[i, a]
            R[o + 2 * nq + k] = rf
            R[o + 2 * nq + nc + k] = rg


@nb.njit(cache=True)
def jacobian(Z, h, A, minv, Q, sp, c, J, Vs, Fs, phi, gam, MiF, DV, DF, HV):
    """∂R/∂Z (analytic) into J (N, N); residual() must have filled Vs, Fs, phi, gam, MiF at Z.

    Per stage, with Hμ = Σ μ_k H_k, Hλ = Σ λ_k H_k:
      ∂V/∂X = −M⁻¹Hμ, ∂V/∂P = M⁻¹, ∂V/∂μ_k = −M⁻¹Φ_kᵀ;
      ∂F/∂X = Hλ, ∂F/∂P = Hμ M⁻¹, ∂F/∂λ_k = Φ_kᵀ, ∂F/∂μ_k = Γ_kᵀ;
      ∂(Φ_k V) = (H_k V)ᵀ∂X + Φ_k ∂V;
      ∂(Γ_k V + Φ_k M⁻¹F) = (M⁻¹H_k V)ᵀ∂P + (H_k M⁻¹F)ᵀ∂X + Γ_k ∂V + Φ_k M⁻¹ ∂F.
    """
    hn, hrow, hcol, hval = sp
    s = A.shape[0]
    nc = c.shape[0]
    nq = c.shape[1]
    nzs = 2 * nq + 2 * nc
    J[:, :] = 0.0
    for j in range(s):
        o = j * nzs
        # DV, DF: (nq, nzs) derivatives of stage j's V and F w.r.t. its own unknowns
        DV[j, :, :] = 0.0
        DF[j, :, :] = 0.0
        for k in range(nc):
            lam = Z[o + 2 * nq + k]
            mu = Z[o + 2 * nq + nc + k]
            for q in range(hn[k]):
                a, b, v = hrow[k, q], hcol[k, q], hval[k, q]
                DV[j, a, b] -= minv[a] * mu * v
                DF[j, a, b] += lam * v
                DF[j, a, nq + b] += mu * v * minv[b]
        for a in range(nq):
            DV[j, a, nq + a] = minv[a]
            for k in range(nc):
                DV[j, a, 2 * nq + nc + k] = -minv[a] * phi[j, k, a]
                DF[j, a, 2 * nq + k] = phi[j, k, a]
                DF[j, a, 2 * nq + nc + k] = gam[j, k, a]
        # stage rows i depend on stage j through −h a_ij DV_j, −h a_ij DF_j
        for i in range(s):
            oi = i * nzs
            w = -h * A[i, j]
            for a in range(nq):
                rx = J[oi + a]
                rp = J[oi + nq + a]
                for col in range(nzs):
                    rx[o + col] += w * DV[j, a, col]
                    rp[o + col] += w * DF[j, a, col]
        for a in range(2 * nq):
            J[o + a, o + a] += 1.0
        # constraint-rate rows of stage j (its own unknowns only)
        for k in range(nc):
            rf = J[o + 2 * nq + k]
            rg = J[o + 2 * nq + nc + k]
            for q in range(hn[k]):
                a, b, v = hrow[k, q], hcol[k, q], hval[k, q]
                hv = v * Vs[j, b]
                rf[o + a] += hv
                rg[o + a] += v * MiF[j, b]
                rg[o + nq + a] += minv[a] * hv
            for col in range(nzs):
                sf = 0.0
                sg = 0.0
                for a in range(nq):
                    sf += phi[j, k, a] * DV[j, a, col]
                    sg += gam[j, k, a] * DV[j, a, col] + phi[j, k, a] * minv[a] * DF[j, a, col]
                rf[o + col] += sf
                rg[o + col] += sg


@nb.njit(cache=True, fastmath=True)
def lu_factor(J, piv):
    """In-place LU with partial pivoting (row-oriented); returns False on a zero pivot."""
    n = J.shape[0]
    for k in range(n):
        p = k
        big = abs(J[k, k])
        for r in range(k + 1, n):
            v = abs(J[r, k])
            if v > big:
                big = v
                p = r
        piv[k] = p
        if big == 0.0:
            return False
        if p != k:
            for col in range(n):
                t = J[k, col]
                J[k, col] = J[p, col]
                J[p, col] = t
        inv = 1.0 / J[k, k]
        rowk = J[k]
        for r in range(k + 1, n):
            rowr = J[r]
            l = rowr[k] * inv
            rowr[k] = l
            for col in range(k + 1, n):
                rowr[col] -= l * rowk[col]
    return True


@nb.njit(cache=True, fastmath=True)
def lu_solve(LU, piv, b):
    """Solve in place: b ← LU⁻¹ b."""
    n = LU.shape[0]
    for k in range(n):
        p = piv[k]
        if p != k:
            t = b[k]
            b[k] = b[p]
            b[p] = t
    for r in range(n):
        row = LU[r]
        s = b[r]
        for col in range(r):
            s -= row[col] * b[col]
        b[r] = s
    for r in range(n - 1, -1, -1):
        row = LU[r]
        s = b[r]
        for col in range(r + 1, n):
            s -= row[col] * b[col]
        b[r] = s / row[r]


@nb.njit(cache=True, fastmath=True)
def schur_factor(J, s, nq, nc, S, spiv, Ew, epiv, Gt):
    """Factor J by eliminating the multipliers first: per stage the constraint-rate rows
    touch only that stage's unknowns, so with y = (X, P) and w = (λ, μ) the blocks D = ∂r_w/∂y
    and E = ∂r_w/∂w are block diagonal (4 × 8 and 4 × 4 per stage). G = E⁻¹D per stage, then
    the Schur complement S = J_yy − J_yw G (8 s × 8 s) is factored. J is left intact (its J_yw
    is read by schur_solve). False on a zero pivot."""
    ny = 2 * nq
    nw = 2 * nc
    nzs = ny + nw
    for i in range(s):
        o = i * nzs
        for r in range(nw):
            for q in range(nw):
                Ew[i, r, q] = J[o + ny + r, o + ny + q]
        if not lu_factor(Ew[i], epiv[i]):
            return False
        for q in range(ny):
            g = Gt[i, q]
            for r in range(nw):
                g[r] = J[o + ny + r, o + q]
            lu_solve(Ew[i], epiv[i], g)
    for bi in range(s):
        for a in range(ny):
            row = J[bi * nzs + a]
            srow = S[bi * ny + a]
            for bj in range(s):
                for q in range(ny):
                    srow[bj * ny + q] = row[bj * nzs + q]
            for bj in range(s):
                oj = bj * nzs + ny
                for r in range(nw):
                    v = row[oj + r]
                    if v != 0.0:
                        for q in range(ny):
                            srow[bj * ny + q] -= v * Gt[bj, q, r]
    return lu_factor(S, spiv)


@nb.njit(cache=True, fastmath=True)
def schur_solve(J, s, nq, nc, S, spiv, Ew, epiv, Gt, b, ty, tw):
    """b ← J⁻¹ b with schur_factor's factors: t = E⁻¹ b_w; S δy = b_y − J_yw t;
    δw = t − G δy."""
    ny = 2 * nq
    nw = 2 * nc
    nzs = ny + nw
    for i in range(s):
        o = i * nzs
        for r in range(nw):
            tw[i, r] = b[o + ny + r]
        lu_solve(Ew[i], epiv[i], tw[i])
    for bi in range(s):
        for a in range(ny):
            row = J[bi * nzs + a]
            v = b[bi * nzs + a]
            for bj in range(s):
                oj = bj * nzs + ny
                for r in range(nw):
                    v -= row[oj + r] * tw[bj, r]
            ty[bi * ny + a] = v
    lu_solve(S, spiv, ty)
    for i in range(s):
        o = i * nzs
        for a in range(ny):
            b[o + a] = ty[i * ny + a]
        for r in range(nw):
            v = tw[i, r]
            for q in range(ny):
                v -= Gt[i, q, r] * ty[i * ny + q]
            b[o + ny + r] = v


@nb.njit(cache=True)
def _phi(x, sp, c, phi):
    """Φ_kᵀ = H_k x + c_k into phi (nc, nq)."""
    hn, hrow, hcol, hval = sp
    for k in range(c.shape[0]):
        for a in range(x.size):
            phi[k, a] = c[k, a]
        for q in range(hn[k]):
            phi[k, hrow[k, q]] += hval[k, q] * x[hcol[k, q]]


@nb.njit(cache=True)
def project(x, p, minv, sp, c, e, phi, phit, S, piv2, alpha, xt, rhs):
    """(x, p) onto f = 0 (x − M⁻¹Φ(x)ᵀα, Newton on α) then g = 0 (p − Φᵀβ, exact)."""
    nc = c.shape[0]
    nq = x.size
    _phi(x, sp, c, phi)  # the directions, at the unprojected x
    for k in range(nc):
        alpha[k] = 0.0
    for a in range(nq):
        xt[a] = x[a]
    for it in range(4):
        # f(xt) = ½(Φ(xt) + c)·xt + e (f quadratic); matrix Φ(xt) M⁻¹ Φ(x)ᵀ
        _phi(xt, sp, c, phit)
        worst = 0.0
        for k in range(nc):
            fk = e[k]
            for a in range(nq):
                fk += 0.5 * (phit[k, a] + c[k, a]) * xt[a]
            rhs[k] = fk
            worst = max(worst, abs(fk))
            for l in range(nc):
                sm = 0.0
                for a in range(nq):
                    sm += phit[k, a] * minv[a] * phi[l, a]
                S[k, l] = sm
        if worst <= 1e-16:
            break
        lu_factor(S, piv2)
        lu_solve(S, piv2, rhs)
        for k in range(nc):
            alpha[k] += rhs[k]
        for a in range(nq):
            v = x[a]
            for k in range(nc):
                v -= minv[a] * phi[k, a] * alpha[k]
            xt[a] = v
    for a in range(nq):
        x[a] = xt[a]
    # momenta: Φ M⁻¹ Φᵀ β = Φ M⁻¹ p at the projected x (g is linear in p: one solve)
    _phi(x, sp, c, phi)
    for k in range(nc):
        sg = 0.0
        for a in range(nq):
            sg += phi[k, a] * minv[a] * p[a]
        rhs[k] = sg
        for l in range(nc):
            sm = 0.0
            for a in range(nq):
                sm += phi[k, a] * minv[a] * phi[l, a]
            S[k, l] = sm
    lu_factor(S, piv2)
    lu_solve(S, piv2, rhs)
    for a in range(nq):
        for k in range(nc):
            p[a] -= phi[k, a] * rhs[k]


# counters of march()
C_STEPS, C_ITER, C_JAC, C_MAXIT, C_FAIL, C_SLOW = range(6)


@nb.njit(cache=True)
def march(x0, p0, h, nsteps, A, d, PW, K, minv, Q, sp, c, e, zs, tol, maxit, keep_jac,
          theta_max, max_refactor, do_proj, schur, out_x, out_p, counters, zlast):
    """nsteps Gauss steps of length h from (x0, p0); (x, p) after step n into out_x/out_p[n+1].

    Newton is simplified: the Jacobian is factored at the predictor (keep_jac False: every
    step; True: kept across steps and refactored only when an iteration contracts by less
    than theta_max). Stopping test on the scaled max-norm of the update δ (scales zs):
    ‖δ‖ ≤ tol, or the contraction estimate θ/(1 − θ)‖δ‖ ≤ tol (Hairer–Wanner). The step end
    is x_n + Σ d_i (X_i − x_n), d = bᵀA⁻¹ (the collocation polynomial at τ = 1).
    The last step's stage values go to zlast (N).
    schur: the linear solves by schur_factor/schur_solve (multipliers eliminated per
    stage, an 8 s LU), else a dense LU of all 12 s unknowns.
    Returns the number of steps taken (< nsteps: Newton failed on the next one).
    """
    s = A.shape[0]
    nq = x0.size
    nc = c.shape[0]
    nzs = 2 * nq + 2 * nc
    N = s * nzs
    # every buffer allocated once per call
    Z = np.zeros(N)
    R = np.zeros(N)
    J = np.zeros((N, N))
    piv = np.zeros(N, np.int64)
    hist = np.zeros((K, N))
    Vs = np.zeros((s, nq))
    Fs = np.zeros((s, nq))
    phi = np.zeros((s, nc, nq))
    gam = np.zeros((s, nc, nq))
    MiF = np.zeros((s, nq))
    DV = np.zeros((s, nq, nzs))
    DF = np.zeros((s, nq, nzs))
    HV = np.zeros(nq)
    S2 = np.zeros((nc, nc))
    piv2 = np.zeros(nc, np.int64)
    alpha = np.zeros(nc)
    xt = np.zeros(nq)
    rhs = np.zeros(nc)
    phi1 = np.zeros((nc, nq))
    phi2 = np.zeros((nc, nq))
    ny = 2 * nq
    S = np.zeros((s * ny, s * ny))
    spiv = np.zeros(s * ny, np.int64)
    Ew = np.zeros((s, 2 * nc, 2 * nc))
    epiv = np.zeros((s, 2 * nc), np.int64)
    Gt = np.zeros((s, ny, 2 * nc))
    ty = np.zeros(s * ny)
    tw = np.zeros((s, 2 * nc))
    xn = x0.copy()
    pn = p0.copy()
    zsc = np.empty(N)
    for i in range(s):
        zsc[i * nzs:(i + 1) * nzs] = zs
    out_x[0] = xn
    out_p[0] = pn
    nh = 0  # steps in the history
    newest = -1
    have_lu = False
    for n in range(nsteps):
        # -- predictor: the polynomial through the last min(nh, K) steps' stage values
        if nh == 0:
            for i in range(s):
                o = i * nzs
                for a in range(nq):
                    Z[o + a] = xn[a]
                    Z[o + nq + a] = pn[a]
                for k in range(2 * nc):
                    Z[o + 2 * nq + k] = 0.0
        else:
            kk_n = nh if nh < K else K
            for j in range(s):
                oj = j * nzs
                for q in range(nzs):
                    Z[oj + q] = 0.0
                for kk in range(kk_n):
                    row = (newest - kk) % K
                    for i in range(s):
                        w = PW[kk_n - 1, j, kk, i]
                        oi = i * nzs
                        for q in range(nzs):
                            Z[oj + q] += w * hist[row, oi + q]
        fresh = False
        if not keep_jac or not have_lu:
            residual(Z, xn, pn, h, A, minv, Q, sp, c, R, Vs, Fs, phi, gam, MiF)
            jacobian(Z, h, A, minv, Q, sp, c, J, Vs, Fs, phi, gam, MiF, DV, DF, HV)
            if schur:
                if not schur_factor(J, s, nq, nc, S, spiv, Ew, epiv, Gt):
                    return n
            elif not lu_factor(J, piv):
                return n
            counters[C_JAC] += 1
            have_lu = True
            fresh = True
        # -- simplified Newton
        refac = 0
        prev = 0.0
        done = False
        it = 0
        while it < maxit:
            residual(Z, xn, pn, h, A, minv, Q, sp, c, R, Vs, Fs, phi, gam, MiF)
            if schur:
                schur_solve(J, s, nq, nc, S, spiv, Ew, epiv, Gt, R, ty, tw)
            else:
                lu_solve(J, piv, R)
            nrm = 0.0
            for q in range(N):
                Z[q] -= R[q]
                v = abs(R[q]) / zsc[q]
                if v > nrm:
                    nrm = v
            it += 1
            if not (nrm < 1e300):
                return n
            if nrm <= tol:
                done = True
                break
            if prev > 0.0:  # a contraction estimate (none on the first iteration of a LU)
                theta = nrm / prev
                if theta < 1.0 and theta / (1.0 - theta) * nrm <= tol:
                    done = True
                    break
                if theta > theta_max:
                    if not fresh or refac < max_refactor:
                        # a stale Jacobian (or a slow contraction): refactor at the iterate
                        residual(Z, xn, pn, h, A, minv, Q, sp, c, R, Vs, Fs, phi, gam, MiF)
                        jacobian(Z, h, A, minv, Q, sp, c, J, Vs, Fs, phi, gam, MiF, DV, DF,
                                 HV)
                        if schur:
                            if not schur_factor(J, s, nq, nc, S, spiv, Ew, epiv, Gt):
                                return n
                        elif not lu_factor(J, piv):
                            return n
                        counters[C_JAC] += 1
                        counters[C_SLOW] += 1
                        refac += 1 if fresh else 0
                        fresh = True
                        nrm = 0.0  # no contraction estimate across the refactor
                    elif nrm < 1e-14:  # round-off floor: stalled, converged
                        done = True
                        break
            prev = nrm
        counters[C_ITER] += it
        if it > counters[C_MAXIT]:
            counters[C_MAXIT] = it
        if not done:
            counters[C_FAIL] += 1
            return n
        # -- the step's end on the collocation polynomial
        for a in range(nq):
            sx = 0.0
            sq = 0.0
            for i in range(s):
                o = i * nzs
                sx += d[i] * (Z[o + a] - xn[a])
                sq += d[i] * (Z[o + nq + a] - pn[a])
            xn[a] += sx
            pn[a] += sq
        if do_proj:
            project(xn, pn, minv, sp, c, e, phi1, phi2, S2, piv2, alpha, xt, rhs)
        newest = (newest + 1) % K
        for q in range(N):
            hist[newest, q] = Z[q]
        if nh < K:
            nh += 1
        out_x[n + 1] = xn
        out_p[n + 1] = pn
        counters[C_STEPS] += 1
    zlast[:] = Z
    return nsteps


class Gauss:
    """The s-stage scheme for a Mech: tableau, predictor weights, run()."""

    def __init__(self, mech: Mech, s: int, K: int = 2, tol: float = 1e-13, maxit: int = 30,
                 keep_jac: bool = False, theta_max: float = 0.1, project: bool = False,
                 max_refactor: int = 0, schur: bool = False):
        self.mech, self.s, self.K, self.tol, self.maxit = mech, s, K, tol, maxit
        self.schur = schur
        self.max_refactor = max_refactor
        self.keep_jac, self.theta_max, self.project = keep_jac, theta_max, project
        self.A, self.b, self.c = gauss_tableau(s)
        self.d = np.linalg.solve(self.A.T, self.b)  # bᵀA⁻¹
        self.PW = predictor_weights(self.c, K)

    def label(self):
        return (f"Gauss s={self.s}" + (" + projection" if self.project else ""))

    def run(self, h, t_end):
        """(x, p) at every step (n+1, nq) each, counters, the steps taken."""
        m = self.mech
        n = int(round(t_end / h))
        out_x = np.empty((n + 1, m.nq))
        out_p = np.empty((n + 1, m.nq))
        cnt = np.zeros(6, np.int64)
        self.zlast = np.zeros(self.s * (2 * m.nq + 2 * m.nc))
        got = march(m.x0, m.p0, h, n, self.A, self.d, self.PW, self.K, m.minv, m.Q, m.sp, m.c,
                    m.e, m.zs, self.tol, self.maxit, self.keep_jac, self.theta_max,
                    self.max_refactor, self.project, self.schur, out_x, out_p, cnt,
                    self.zlast)
        return out_x[:got + 1], out_p[:got + 1], cnt, got, n


def check_jacobian(mech: Mech, s: int, h: float = 0.05, seed: int = 1):
    """Max |analytic − central difference| / max|J| of the Jacobian at a random stage state."""
    A, b, c = gauss_tableau(s)
    nq, nc = mech.nq, mech.nc
    nzs = 2 * nq + 2 * nc
    N = s * nzs
    rng = np.random.default_rng(seed)
    Z = np.tile(mech.zs, s) * rng.uniform(-1, 1, N)
    xn = mech.x0 + 0.1 * rng.standard_normal(nq)
    pn = mech.p0 + 0.1 * rng.standard_normal(nq)
    bufs = dict(Vs=np.zeros((s, nq)), Fs=np.zeros((s, nq)), phi=np.zeros((s, nc, nq)),
                gam=np.zeros((s, nc, nq)), MiF=np.zeros((s, nq)))

    def res(z):
        R = np.zeros(N)
        residual(z, xn, pn, h, A, mech.minv, mech.Q, mech.sp, mech.c, R, *bufs.values())
        return R

    res(Z)
    J = np.zeros((N, N))
    jacobian(Z, h, A, mech.minv, mech.Q, mech.sp, mech.c, J, *bufs.values(),
             np.zeros((s, nq, nzs)), np.zeros((s, nq, nzs)), np.zeros(nq))
    Jfd = np.zeros((N, N))
    for q in range(N):
        eps = 1e-6 * np.tile(mech.zs, s)[q]
        zp, zm = Z.copy(), Z.copy()
        zp[q] += eps
        zm[q] -= eps
        Jfd[:, q] = (res(zp) - res(zm)) / (2 * eps)
    return float(np.max(np.abs(J - Jfd)) / np.max(np.abs(J)))


# ------------------------------------------------------------------------------------------
# The reference: the minimum-coordinate ODE (absolute angles from straight down), DOP853
# ------------------------------------------------------------------------------------------
class Truth:
    """DOP853 at rtol 1e-13, atol 1e-15 on the double pendulum's angle ODE, dense output."""

    def __init__(self, model, t_end, rtol=1e-13, atol=1e-15):
        (b1, b2), (j1, j2) = model.bodies, model.joints
        assert len(model.bodies) == 2 and j1.parent == "ground" and j2.parent == j1.child
        gx, gy = model.gravity
        assert gx == 0.0 and gy < 0.0, "the angle ODE assumes gravity along −y"
        m1, m2, L1, L2, g = b1.mass, b2.mass, j1.length, j2.length, -gy
        self.L1, self.L2, self.at = L1, L2, np.array(j1.at, float)

        @nb.njit(cache=False)
        def rhs(t, y):
            th1, th2, w1, w2 = y[0], y[1], y[2], y[3]
            dd = th1 - th2
            cs, sn = math.cos(dd), math.sin(dd)
            a11 = (m1 + m2) * L1 * L1
            a12 = m2 * L1 * L2 * cs
            a22 = m2 * L2 * L2
            r1 = -m2 * L1 * L2 * w2 * w2 * sn - g * (m1 + m2) * L1 * math.sin(th1)
            r2 = m2 * L1 * L2 * w1 * w1 * sn - g * m2 * L2 * math.sin(th2)
            det = a11 * a22 - a12 * a12
            out = np.empty(4)
            out[0], out[1] = w1, w2
            out[2] = (r1 * a22 - a12 * r2) / det
            out[3] = (a11 * r2 - a12 * r1) / det
            return out

        y0 = np.array([*model.initial.angle, *model.initial.rate], dtype=float)
        t0 = time.perf_counter()
        self.sol = solve_ivp(rhs, (0.0, t_end), y0, method="DOP853", rtol=rtol, atol=atol,
                             dense_output=True)
        assert self.sol.status == 0
        self.wall = time.perf_counter() - t0
        self.rtol, self.atol, self.nfev = rtol, atol, self.sol.nfev

    def positions(self, t):
        """Bob positions (n, 4): upper x, y, lower x, y."""
        th = self.sol.sol(t)
        up = self.at + np.stack([self.L1 * np.sin(th[0]), -self.L1 * np.cos(th[0])], -1)
        lo = up + np.stack([self.L2 * np.sin(th[1]), -self.L2 * np.cos(th[1])], -1)
        return np.concatenate([up, lo], axis=-1)


def rms_error(truth, t, x):
    """RMS position error (m) over the samples, the larger of the two bobs'."""
    e = x - truth.positions(t)
    return float(max(np.sqrt(np.mean(e[:, 0] ** 2 + e[:, 1] ** 2)),
                     np.sqrt(np.mean(e[:, 2] ** 2 + e[:, 3] ** 2))))


# ------------------------------------------------------------------------------------------
# mbsim's own orders: HWPMarcher.advance, as benchmarks/bench_engine.py times it
# ------------------------------------------------------------------------------------------
def mbsim_run(model, order, dt, t_end):
    """(CPU s of the advance loop after a one-step warm-up, steps timed, t, x, v, marcher)."""
    m = model.with_simulation(dt=dt, t_end=t_end)
    mk = HWPMarcher(m, order=order)
    first = mk.initial_sample()
    warm, _, st = mk.advance(1)
    steps0 = mk.counters["steps"]
    n = chunk_samples(m.output.every)
    chunks = [first, warm]
    t0 = time.process_time()
    while not st.done:
        ch, _, st = mk.advance(n)
        chunks.append(ch)
    cpu = time.process_time() - t0
    assert st.state == "finished", st
    t = np.concatenate([c.time for c in chunks])
    x = np.concatenate([c.position for c in chunks]).reshape(len(t), -1)
    v = np.concatenate([c.velocity for c in chunks]).reshape(len(t), -1)
    return cpu, mk.counters["steps"] - steps0, t, x, v, mk


# ------------------------------------------------------------------------------------------
# Component costs of one step, timed inside one compiled loop (no Python in the loop)
# ------------------------------------------------------------------------------------------
@nb.njit(cache=True)
def _component_loop(Z, xn, pn, h, A, minv, Q, sp, c, e, nrep, what):
    s = A.shape[0]
    nq = xn.size
    nc = c.shape[0]
    nzs = 2 * nq + 2 * nc
    N = s * nzs
    R = np.zeros(N)
    J = np.zeros((N, N))
    J0 = np.zeros((N, N))
    piv = np.zeros(N, np.int64)
    Vs = np.zeros((s, nq))
    Fs = np.zeros((s, nq))
    phi = np.zeros((s, nc, nq))
    gam = np.zeros((s, nc, nq))
    MiF = np.zeros((s, nq))
    DV = np.zeros((s, nq, nzs))
    DF = np.zeros((s, nq, nzs))
    HV = np.zeros(nq)
    residual(Z, xn, pn, h, A, minv, Q, sp, c, R, Vs, Fs, phi, gam, MiF)
    jacobian(Z, h, A, minv, Q, sp, c, J0, Vs, Fs, phi, gam, MiF, DV, DF, HV)
    J[:, :] = J0
    lu_factor(J, piv)
    x = xn.copy()
    p = pn.copy()
    x1 = xn.copy()
    p1 = pn.copy()
    S2 = np.zeros((nc, nc))
    piv2 = np.zeros(nc, np.int64)
    ph1 = np.zeros((nc, nq))
    ph2 = np.zeros((nc, nq))
    al = np.zeros(nc)
    xt = np.zeros(nq)
    rhs = np.zeros(nc)
    acc = 0.0
    for r in range(nrep):
        if what == 0:
            residual(Z, xn, pn, h, A, minv, Q, sp, c, R, Vs, Fs, phi, gam, MiF)
            acc += R[0]
        elif what == 1:
            jacobian(Z, h, A, minv, Q, sp, c, J0, Vs, Fs, phi, gam, MiF, DV, DF, HV)
            acc += J0[0, 0]
        elif what == 2:
            J0[0, 0] += 1e-300  # copy + factor (the factor overwrites its matrix)
            J[:, :] = J0
            lu_factor(J, piv)
            acc += J[N - 1, N - 1]
        elif what == 3:
            J0[0, 0] += 1e-300
            J[:, :] = J0
            acc += J[N - 1, N - 1]
        elif what == 4:
            R[0] += 1e-300
            lu_solve(J, piv, R)
            acc += R[0]
        elif what == 5:
            x[:] = x1
            p[:] = p1
            project(x, p, minv, sp, c, e, ph1, ph2, S2, piv2, al, xt, rhs)
            acc += x[0]
    return acc


def component_costs(mech: Mech, gauss: "Gauss", Z, xn, pn, h, repeats=3, nrep=200_000):
    """µs per call: residual, Jacobian, LU (the copy subtracted), solve, projection.

    Z: a step's converged stage values; (xn, pn): a step end (the projection starts there)."""
    m = mech
    names = ("residual", "jacobian", "lu", "copy", "solve", "projection")
    args = (Z, xn, pn, h, gauss.A, m.minv, m.Q, m.sp, m.c, m.e)
    out = {name: 1e9 for name in names}
    for what in range(len(names)):
        _component_loop(*args, 10, what)  # compile
    for _ in range(repeats):  # round-robin over the kernels, best of `repeats`
        for what, name in enumerate(names):
            t0 = time.process_time()
            _component_loop(*args, nrep, what)
            out[name] = min(out[name], 1e6 * (time.process_time() - t0) / nrep)
    out["lu"] = max(out["lu"] - out["copy"], 0.0)
    return out


# ------------------------------------------------------------------------------------------
# The measurements
# ------------------------------------------------------------------------------------------
BANDS = (1e-4, 1e-6)  # m, RMS position error over the run
ORDER_DTS = {  # dts of the observed-order runs (each halving)
    ("gauss", 1): (0.02, 0.01, 0.005), ("gauss", 2): (0.1, 0.05, 0.025),
    ("gauss", 3): (0.2, 0.1, 0.05), ("hwp", 4): (0.1, 0.05, 0.025),
    ("hwp", 6): (0.2, 0.1, 0.05),
}
LOOSE = 1e-12  # a looser Gauss stopping tolerance, timed beside the default
TIGHT = 1e-13  # a tighter mbsim Newton tolerance, timed beside the model's
GAUSS_OPTS = dict(K=2, tol=1e-14, maxit=30, max_refactor=1)  # predictor, Newton (notes)


def invariants(mech, x, p):
    """max |E − E0|/E0, max |f| (m²: ½(|d|² − L²)), max |g| (m²/s: d·ḋ) over the samples."""
    E = mech.energy(x, p)
    return (float(np.max(np.abs(E - E[0])) / abs(E[0])), float(np.max(np.abs(mech.f(x)))),
            float(np.max(np.abs(mech.g(x, p)))))


def windows(mech, t, x, p, frac=0.1):
    """invariants() over the first and over the last `frac` of the run (E0 from the start)."""
    E = mech.energy(x, p)
    T = t[-1]
    out = []
    for sel in (t <= frac * T, t >= (1 - frac) * T):
        out.append((float(np.max(np.abs(E[sel] - E[0])) / abs(E[0])),
                    float(np.max(np.abs(mech.f(x[sel])))),
                    float(np.max(np.abs(mech.g(x[sel], p[sel]))))))
    return out


class Method:
    """One of the four contenders: run at n steps over t_end, its error, its timing."""

    def __init__(self, kind, order, mech, model, truth, t_end, mbsim_tolerance=None,
                 **gauss_opts):
        self.kind, self.order, self.mech = kind, order, mech
        self.model = (model if mbsim_tolerance is None
                      else model.with_simulation(tolerance=mbsim_tolerance))
        self.mbsim_tolerance = mbsim_tolerance
        self.truth, self.t_end = truth, t_end
        if kind == "gauss":
            self.gauss = Gauss(mech, order, **{**GAUSS_OPTS, **gauss_opts})
        self.cache = {}

    @property
    def name(self):
        if self.kind == "gauss":
            g = self.gauss
            return (f"Gauss s={self.order}" + (" + projection" if g.project else "")
                    + (" (Jacobian kept across steps)" if g.keep_jac else "")
                    + (f", Newton tolerance {g.tol:g}" if g.tol != GAUSS_OPTS["tol"] else "")
                    + (", multipliers eliminated first (8 s LU)" if g.schur else ""))
        return f"mbsim hwp order {self.order}" + (
            f", Newton tolerance {self.mbsim_tolerance:g}" if self.mbsim_tolerance else "")

    def run(self, n, t_end=None):
        """dict: cpu (s), steps, t, x, p, iterations per step, jacobians per step, ok."""
        T = self.t_end if t_end is None else t_end
        dt = T / n
        if self.kind == "gauss":
            t0 = time.process_time()
            x, p, cnt, got, nn = self.gauss.run(dt, T)
            cpu = time.process_time() - t0
            return dict(cpu=cpu, steps=got, t=np.arange(got + 1) * dt, x=x, p=p,
                        it=cnt[C_ITER] / max(cnt[C_STEPS], 1),
                        jac=cnt[C_JAC] / max(cnt[C_STEPS], 1), maxit=int(cnt[C_MAXIT]),
                        ok=got == nn, dt=dt, sub_it=None)
        cpu, steps, t, x, v, mk = mbsim_run(self.model, str(self.order), dt, T)
        c = mk.counters
        sub = mk.composition.stages
        return dict(cpu=cpu, steps=steps, t=t, x=x, p=v / self.mech.minv,
                    it=c["iterations"] / c["steps"], jac=c["jacobians"] / c["steps"],
                    maxit=c["max_iterations"], ok=True, dt=dt,
                    sub_it=c["iterations"] / (c["steps"] * sub))

    def error(self, n):
        if n not in self.cache:
            r = self.run(n)
            self.cache[n] = rms_error(self.truth, r["t"], r["x"]) if r["ok"] else math.inf
        return self.cache[n]


def find_n(method, band, n0):
    """The fewest steps n (largest dt = t_end/n, to 1 % in dt) whose RMS error ≤ band."""
    E = method.error
    n0 = max(1, int(n0))
    if E(n0) <= band:
        hi = n0
        while True:
            lo = max(1, int(hi / 1.3))
            if lo == hi or E(lo) > band:
                break
            hi = lo
        if lo == hi:
            return hi
    else:
        lo = n0
        while True:
            hi = int(lo * 1.3) + 1
            if E(hi) <= band:
                break
            lo = hi
    while hi - lo > max(1, hi // 100):
        mid = (lo + hi) // 2
        if E(mid) <= band:
            hi = mid
        else:
            lo = mid
    return hi


def fmt(v, spec=".2e"):
    return "—" if v is None else format(v, spec)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="20 s runs, one repeat (smoke check)")
    ap.add_argument("--repeats", type=int, help="best of this many (default 3; quick 1)")
    ap.add_argument("--out", help="Markdown file (default benchmarks/RESULTS-gauss.md; "
                                  "with --quick: none)")
    args = ap.parse_args(argv)
    t_end = 20.0 if args.quick else 500.0
    repeats = args.repeats or (1 if args.quick else 3)
    out = args.out or (None if args.quick else os.path.join(C.BENCH, "RESULTS-gauss.md"))
    started = time.perf_counter()
    log = C.log
    info = C.machine()

    loaded = load_model(os.path.join(C.ROOT, MODEL))
    # sections off for every contender (the Gauss prototype locates none; mbsim's loop would
    # bisect a Hermite at each crossing): the same work for all
    model = dataclasses.replace(loaded, sections=()).with_simulation(t_end=t_end)
    mech = Mech(model)

    # -- 0. the analytic Jacobian against central differences
    fd = {s: check_jacobian(mech, s) for s in (1, 2, 3)}
    log("Jacobian vs central differences: " + ", ".join(f"s={s} {v:.1e}" for s, v in fd.items()))

    # -- 1. the reference
    log("reference: DOP853 rtol 1e-13 ...")
    truth = Truth(model, t_end)
    truth12 = Truth(model, t_end, rtol=1e-12, atol=1e-14)
    tt = np.linspace(0.0, t_end, 20001)
    d = truth.positions(tt) - truth12.positions(tt)
    truth_gap = float(max(np.sqrt(np.mean(d[:, 0] ** 2 + d[:, 1] ** 2)),
                          np.sqrt(np.mean(d[:, 2] ** 2 + d[:, 3] ** 2))))
    log(f"  {truth.wall:.1f} s, nfev {truth.nfev:,}; rtol 1e-12 vs 1e-13: RMS {truth_gap:.1e} m")

    # -- 2. s = 1 is the paper's midpoint step (mbsim's order 2) -----------------------------
    g1 = Gauss(mech, 1, K=3, tol=1e-15)
    x1, p1, c1, got1, n1 = g1.run(0.01, t_end)
    r2 = mbsim_run(model.with_simulation(tolerance=1e-13), "2", 0.01, t_end)
    same = float(np.max(np.abs(x1 - r2[3])))
    err1 = rms_error(truth, np.arange(got1 + 1) * 0.01, x1)
    log(f"s=1 vs mbsim order 2 at dt 0.01: max |Δx| {same:.1e} m (error {err1:.2e} m)")

    # -- 3. observed order ---------------------------------------------------------------
    methods = {}
    for (kind, order) in ORDER_DTS:
        methods[(kind, order)] = Method(kind, order, mech, model, truth, t_end)
    order_rows = []
    fit = {}
    for key, dts in ORDER_DTS.items():
        meth = methods[key]
        errs = [meth.error(int(round(t_end / h))) for h in dts]
        ps = [math.log2(errs[i] / errs[i + 1]) for i in range(len(errs) - 1)]
        fit[key] = (dts[-1], errs[-1], ps[-1])
        order_rows.append([meth.name, ", ".join(f"{h:g}" for h in dts),
                           ", ".join(f"{e:.3e}" for e in errs), ", ".join(f"{p:.2f}" for p in ps)])
        log(f"order {meth.name}: " + ", ".join(f"{p:.2f}" for p in ps))

    # -- 4. the dts that just reach each band --------------------------------------------
    contenders = [("gauss", 2), ("hwp", 4), ("gauss", 3), ("hwp", 6)]
    chosen = {}
    for key in contenders:
        meth = methods[key]
        h_ref, e_ref, p = fit[key]
        p = max(p, 1.0)
        for band in BANDS:
            h0 = h_ref * (band / e_ref) ** (1.0 / p)
            n = find_n(meth, band, t_end / h0)
            chosen[(key, band)] = n
            log(f"{meth.name}, RMS ≤ {band:g}: n {n}, dt {t_end / n:.5g}, "
                f"RMS {meth.error(n):.3e} ({len(meth.cache)} runs)")

    # -- 5. timing, round-robin, best of `repeats` ----------------------------------------
    jobs = []  # (row key, Method, n)
    variants = {  # the same dt as the plain row: what each setting costs or saves
        "gauss": {
            "proj": lambda o: Method("gauss", o, mech, model, truth, t_end, project=True),
            "keep": lambda o: Method("gauss", o, mech, model, truth, t_end, keep_jac=True),
            "loose": lambda o: Method("gauss", o, mech, model, truth, t_end, tol=LOOSE),
            "schur": lambda o: Method("gauss", o, mech, model, truth, t_end, schur=True),
        },
        "hwp": {
            "tight": lambda o: Method("hwp", o, mech, model, truth, t_end,
                                      mbsim_tolerance=TIGHT),
        },
    }
    extra = {}
    for band in BANDS:
        for key in contenders:
            jobs.append(((key, band, ""), methods[key], chosen[(key, band)]))
            for v, make in variants[key[0]].items():
                extra.setdefault((key, v), make(key[1]))
                jobs.append(((key, band, v), extra[(key, v)], chosen[(key, band)]))
    for _, meth, n in jobs:  # warm-up: every kernel compiled / loaded, one discarded run
        meth.run(n)
    best, walls = {}, {}
    for rep in range(repeats):
        for rk, meth, n in jobs:
            r = meth.run(n)
            walls.setdefault(rk, []).append(r["cpu"])
            if rk not in best or r["cpu"] < best[rk]["cpu"]:
                best[rk] = r
        log(f"timing repeat {rep + 1}/{repeats} done")

    # -- 6. the table -------------------------------------------------------------------
    header = ["RMS band (m)", "method", "dt (s)", "steps", "CPU (s)", "µs/step",
              "Newton it/step", "Jacobians/step", "RMS error (m)", "max ΔE/E0", "max |f| (m²)",
              "max |g| (m²/s)"]
    rows = []
    summary = {}
    for band in BANDS:
        for rk, meth, n in jobs:
            if rk[1] != band:
                continue
            r = best[rk]
            err = rms_error(truth, r["t"], r["x"]) if r["ok"] else math.inf
            dE, fmax, gmax = invariants(mech, r["x"], r["p"])
            it = f"{r['it']:.2f}" + (f" ({r['sub_it']:.2f} per sub-step)" if r["sub_it"] else "")
            summary[rk] = dict(cpu=r["cpu"], err=err, dE=dE, f=fmax, g=gmax, it=r["it"],
                               jac=r["jac"],
                               us=1e6 * r["cpu"] / r["steps"], dt=r["dt"], steps=r["steps"])
            rows.append([f"≤ {band:g}", meth.name, f"{r['dt']:.5g}", f"{r['steps']:,}",
                         f"{r['cpu']:.4f}", f"{1e6 * r['cpu'] / r['steps']:.2f}", it,
                         f"{r['jac']:.3f}", f"{err:.3e}", f"{dE:.1e}", f"{fmax:.1e}",
                         f"{gmax:.1e}"])

    # -- 7. invariants over ten times the run: the random walk, and the projection ----------
    long_rows = []
    T10 = 10 * t_end
    for key in contenders:
        n = chosen[(key, BANDS[1])] * 10
        for v in ("", "proj"):
            if v and key[0] != "gauss":
                continue
            meth = methods[key] if not v else extra[(key, v)]
            r = meth.run(n, T10)
            (e0, f0, g0), (e1, f1, g1) = windows(mech, r["t"], r["x"], r["p"])
            long_rows.append([meth.name, f"{r['dt']:.5g}", f"{e0:.1e} → {e1:.1e}",
                              f"{f0:.1e} → {f1:.1e}", f"{g0:.1e} → {g1:.1e}"])

    # -- 8. what a Gauss step costs, piece by piece --------------------------------------
    comp_rows = []
    comp = {}
    for s in (2, 3):
        meth = methods[("gauss", s)]
        n = chosen[(("gauss", s), BANDS[0])]
        x, p, cnt, got, nn = meth.gauss.run(t_end / n, t_end)
        cc = component_costs(mech, meth.gauss, meth.gauss.zlast, x[-1].copy(), p[-1].copy(),
                             t_end / n, repeats=repeats,
                             nrep=20_000 if args.quick else 200_000)
        comp[s] = cc
        for band in BANDS:
            sm = summary[((("gauss", s)), band, "")]
            newton = cc["jacobian"] + cc["lu"] + sm["it"] * (cc["residual"] + cc["solve"])
            comp_rows.append([f"Gauss s={s} (N = {12 * s})", f"≤ {band:g}",
                              f"{cc['residual']:.3f}", f"{cc['jacobian']:.3f}",
                              f"{cc['lu']:.3f}", f"{cc['solve']:.3f}", f"{sm['it']:.2f}",
                              f"{newton:.2f}", f"{sm['us']:.2f}", f"{cc['projection']:.3f}",
                              f"{summary[(('gauss', s), band, 'proj')]['us'] - sm['us']:+.2f}"])

    # -- 8b. the Newton settings: predictor history K and stopping tolerance --------------
    newton_rows = []
    for s_ in (2, 3):
        for band in BANDS:
            n = chosen[(("gauss", s_), band)]
            for K in (1, 2, 3):
                for tol in (1e-14, 1e-12):
                    meth = Method("gauss", s_, mech, model, truth, t_end, K=K, tol=tol)
                    r = meth.run(n)
                    dE, fmax, gmax = invariants(mech, r["x"], r["p"])
                    newton_rows.append([f"Gauss s={s_}", f"{r['dt']:.5g}", str(K), f"{tol:g}",
                                        "yes" if r["ok"] else
                                        f"no: Newton failed at step {r['steps'] + 1}",
                                        f"{r['it']:.2f}", str(r["maxit"]), f"{dE:.1e}",
                                        f"{fmax:.1e}", f"{gmax:.1e}"])

    # -- 9. the verdict, from the numbers -------------------------------------------------
    verdict = []
    for band in BANDS:
        for gk, hk in ((("gauss", 2), ("hwp", 4)), (("gauss", 3), ("hwp", 6))):
            a, b = summary[(gk, band, "")], summary[(hk, band, "")]
            ratio = a["cpu"] / b["cpu"]
            word = "slower" if ratio > 1 else "faster"
            cc = comp[gk[1]]
            newton = cc["jacobian"] + cc["lu"] + a["it"] * (cc["residual"] + cc["solve"])
            # the LU's share of the step: of the kernels' sum (or of the measured step if
            # larger), so that a noisy kernel timing cannot put it above its share of the sum
            share = min(cc["lu"] * a["jac"] / max(newton, a["us"]), 1.0)
            free = a["cpu"] * (1.0 - share)
            verdict.append(f"- RMS ≤ {band:g} m: Gauss s={gk[1]} {a['cpu']:.4f} s "
                           f"(dt {a['dt']:.4g}, {a['steps']:,} steps, {a['us']:.2f} µs/step, "
                           f"{a['it']:.2f} Newton it/step) against mbsim order {hk[1]} "
                           f"{b['cpu']:.4f} s (dt {b['dt']:.4g}, {b['steps']:,} steps, "
                           f"{b['us']:.2f} µs/step): Gauss {max(ratio, 1 / ratio):.2f}× {word}. "
                           f"At equal accuracy Gauss's dt is {a['dt'] / b['dt']:.2f}× mbsim's "
                           f"and its step costs {a['us'] / b['us']:.2f}× mbsim's; its dense LU "
                           f"is {100 * share:.0f} % of its step, and with the LU free it would "
                           f"take {free:.4f} s ({free / b['cpu']:.2f}× mbsim's time).")
            rivals = {v: summary[(gk, band, v)] for v in ("", "keep", "loose", "schur")}
            v_best = min(rivals, key=lambda v: rivals[v]["cpu"])
            r_best = rivals[v_best]
            tight = summary[(hk, band, "tight")]
            verdict.append(f"  - Gauss's fastest variant here: {extra[(gk, v_best)].name if v_best else methods[gk].name} "
                           f"{r_best['cpu']:.4f} s ({r_best['cpu'] / b['cpu']:.2f}× mbsim; "
                           f"max ΔE/E0 {r_best['dE']:.1e}, |f| {r_best['f']:.1e}, |g| "
                           f"{r_best['g']:.1e}); mbsim at Newton tolerance {TIGHT:g}: "
                           f"{tight['cpu']:.4f} s ({tight['cpu'] / b['cpu']:.2f}× its default; "
                           f"max ΔE/E0 {tight['dE']:.1e}).")
        allc = {k: summary[(k, band, "")]["cpu"] for k in contenders}
        fastest = min(allc, key=allc.get)
        verdict.append(f"- RMS ≤ {band:g} m, fastest of the four: "
                       f"{methods[fastest].name} ({allc[fastest]:.4f} s).")

    lines = ["# Gauss collocation (issue 14) beside mbsim's compositions", ""]
    lines += C.machine_lines(info, C.command_line())
    try:
        import subprocess
        last = subprocess.run(["git", "-C", C.ROOT, "log", "-1", "--format=%h", "--", "mbsim"],
                              capture_output=True, text=True).stdout.strip()
        if last:
            lines += [f"- `mbsim/` last changed in commit {last} (this script changes nothing "
                      "under it)"]
    except OSError:
        pass
    lines += [f"- Model `{MODEL}` (masses, lengths, initial angles, gravity read by "
              f"`load_model`), sections off for all; {t_end:g} s per run; CPU time "
              f"`time.process_time`, best of {repeats}, round-robin over all rows, compiled "
              "code warm (numba compile and cache load excluded)",
              f"- Reference: DOP853 at rtol 1e-13, atol 1e-15 on the minimum-coordinate ODE "
              f"({truth.nfev:,} evaluations); against rtol 1e-12 it differs by RMS "
              f"{truth_gap:.1e} m (the floor of every error below)",
              "- RMS error: over every step end, of each bob's position, the larger of the two "
              "bobs'; f = ½(|d|² − L²) per rod, g = d·ḋ, energy with V = 0 hanging", ""]
    lines += ["## Cost to reach an accuracy", ""]
    lines += C.md_table(header, rows)
    lines += ["", "Per-run CPU times (s), in run order: " + "; ".join(
        f"{m_.name} dt {t_end / n:.4g}: " + ", ".join(f"{w:.4f}" for w in walls[rk])
        for rk, m_, n in jobs), ""]
    lines += ["### Verdict (computed from the table)", ""] + verdict + [""]
    lines += ["## Observed order", "",
              "RMS error at three dts (each half the last); order = log2 of successive ratios.",
              ""]
    lines += C.md_table(["method", "dt (s)", "RMS error (m)", "observed order"], order_rows)
    lines += ["", f"Gauss s=1 is the paper's midpoint step: at dt 0.01 over {t_end:g} s its "
              f"positions differ from mbsim's order 2 (Newton tolerance 1e-13) by at most "
              f"{same:.1e} m, against its own error {err1:.2e} m (the only difference: mbsim "
              "writes f(x_{n+1}) = 0, g(x_{n+1}, p_{n+1}) = 0 where s=1 writes their "
              "differences, derivation §5).", ""]
    lines += [f"## Invariants over {T10:g} s (10× the run), first → last tenth", "",
              "At the dts of the RMS ≤ 1e-6 band; max relative energy change, max |f|, max |g| "
              "in the first and in the last tenth of the run.", ""]
    lines += C.md_table(["method", "dt (s)", "ΔE/E0", "|f| (m²)", "|g| (m²/s)"], long_rows)
    lines += ["", "## What a Gauss step costs", "",
              "µs per call of each kernel, timed in a compiled loop (best of "
              f"{repeats}); Newton = Jacobian + LU + it × (residual + solve), against the "
              "measured µs per step; the projection alone, and the measured difference it "
              "makes per step.", ""]
    lines += C.md_table(["scheme", "band", "residual", "Jacobian", "LU (dense, pivoting)",
                         "solve", "it/step", "Newton (sum)", "measured µs/step",
                         "projection", "Δ µs/step with projection"], comp_rows)
    lines += ["", "### Newton settings", "",
              "At the band dts, untimed: the predictor through the stage values of the last K "
              "steps (degree K s − 1) and the stopping tolerance on the scaled update "
              "(the rows above use K = 2, 1e-14).", ""]
    lines += C.md_table(["scheme", "dt (s)", "K", "tolerance", f"reached {t_end:g} s",
                         "Newton it/step", "max it", "max ΔE/E0", "max |f| (m²)",
                         "max |g| (m²/s)"], newton_rows)
    lines += ["", "Jacobian check: max |analytic − central difference| / max |J| = "
              + ", ".join(f"{v:.1e} (s={s})" for s, v in fd.items())
              + " (central differences with steps 1e-6 of each unknown's scale).", ""]
    lines += NOTES
    C.emit(lines, out, started, what="Benchmark")


NOTES = [
    "## Notes", "",
    "- Gauss kernel: 12 s unknowns (X, P, λ, μ per stage) for two point masses and two rods; "
    "residual and analytic Jacobian over the nonzeros of the constant Hessians H_k; dense "
    "in-place LU with partial pivoting; every buffer allocated once per run; the step end "
    "x_n + Σ d_i (X_i − x_n) with d = bᵀA⁻¹. Simplified Newton: one Jacobian and LU per "
    "step at the predictor, and at most one more at the iterate if an iteration contracts "
    "by less than 0.1 (only at the largest dts; Jacobians/step above 1 counts them); "
    "stopping test on the scaled max-norm of the update (mbsim's natural scales): "
    "‖δ‖ ≤ 1e-14 or θ/(1 − θ)‖δ‖ ≤ 1e-14 (θ the last contraction).",
    "- Predictor: the polynomial through the stage values of the last K steps (degree "
    "K s − 1), extrapolated to the next step's nodes (K = 2 unless stated; the Newton "
    "settings table compares K = 1, 2, 3 and the stopping tolerance).",
    "- \"Jacobian kept across steps\": the LU reused from step to step, refactored at the "
    "current iterate when an iteration contracts by less than 0.1 (then no contraction "
    "estimate until the next iteration): fewer LUs, more iterations.",
    "- \"Multipliers eliminated first\": the constraint-rate rows of a stage touch only its "
    "own unknowns, so the 4 × 4 blocks ∂(rates)/∂(λ, μ) are eliminated stage by stage and "
    "the Schur complement on (X, P), 8 s × 8 s, is factored instead of the 12 s × 12 s "
    "matrix (the same Newton iterates to round-off).",
    "- Projection: after each step, x ← x − M⁻¹Φ(x)ᵀα with f(x) = 0 (Newton on α, 2 × 2), "
    "then p ← p − Φᵀβ with Φ M⁻¹ Φᵀ β = Φ M⁻¹ p (g = 0, exact).",
    "- mbsim: `HWPMarcher(model, order=\"4\" | \"6\")` (Suzuki's 5 and Kahan–Li's 9 "
    "sub-steps of the exact step), its `advance` loop timed after a one-step warm-up, "
    "samples every step, the model's Newton tolerance (simulation.tolerance); its it/step "
    "and Jacobians/step count all sub-steps. "
    "Its f, g and energy are computed here from its stored positions and velocities.",
    "",
]


if __name__ == "__main__":
    main()
