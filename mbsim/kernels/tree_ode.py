r"""Minimum-coordinate ODE of an open tree of hinged point masses (the reference model).

This generalises the seed paper's Eq. (13) (the double pendulum in minimum coordinates) from
two links to any open tree, and adds the exact continuous constraint multipliers in the HWP
convention so the reference solution can be compared with the HWP engine's ``λ``.

Tree description (plain arrays, joints in model order, parents first)
-------------------------------------------------------------------
``n`` joints, ``n_b`` bodies; every body is the child of exactly one joint.

``parent``       (n,)   int64    index of the joint whose child is joint j's parent body; −1 if
                                 joint j hangs from ground.  ``parent[j] < j``.
``ancestor``     (n, n) int64    ``ancestor[j, k] = 1`` if joint k lies on the path from ground
                                 to joint j (``k == j`` included), else 0.
``child_body``   (n,)   int64    body index of joint j's child.
``child_mass``   (n,)   float64  mass of joint j's child body (kg).
``subtree_mass`` (n,)   float64  ``S_j``: total mass of the bodies at and below joint j's child,
                                 ``S = ancestorᵀ @ child_mass``.
``length``       (n,)   float64  rod lengths ``L_j`` (m).
``pivot``        (n, 2) float64  fixed pivot of a ground joint (m); ignored where parent ≥ 0.
``gravity``      (2,)   float64  ``g = (g_x, g_y)`` (m/s²), any direction.

State ``y = [θ_0 … θ_{n−1}, ω_0 … ω_{n−1}]`` (rad, rad/s).

Derivation (Lagrange)
---------------------
With ``u_j = (sin θ_j, −cos θ_j)`` (the rod direction) and ``e_j = du_j/dθ_j = (cos θ_j, sin θ_j)``,
body b, the child of joint j, sits at

.. math:: r_b = p_{root(j)} + \sum_{k \in P(j)} L_k u_k, \qquad
          v_b = \sum_{k \in P(j)} L_k \omega_k e_k,

where :math:`P(j)` is the path of joints from ground to j (``ancestor[j, :]``). The kinetic energy
is :math:`T = \tfrac12 \sum_b m_b |v_b|^2`, so

.. math:: \frac{\partial T}{\partial \omega_j} = \sum_{b \,\mathrm{below}\, j} m_b L_j e_j \cdot v_b,
          \qquad
          \frac{d}{dt}\frac{\partial T}{\partial \omega_j} - \frac{\partial T}{\partial \theta_j}
          = \sum_{b \,\mathrm{below}\, j} m_b L_j e_j \cdot a_b,

because ``de_j/dt = −ω_j u_j`` and ``∂v_b/∂θ_j = −L_j ω_j u_j``: the two ``ω_j u_j`` terms cancel.
The body acceleration is :math:`a_b = \sum_{k \in P(b)} L_k (\dot\omega_k e_k - \omega_k^2 u_k)`, and
``e_j · e_k = cos(θ_j − θ_k)``, ``e_j · u_k = −sin(θ_j − θ_k)``. Collecting terms, Lagrange's
equations :math:`\frac{d}{dt}\partial T/\partial\omega_j - \partial T/\partial\theta_j = Q_j` read

.. math:: \sum_k M_{jk} \dot\omega_k = Q_j - \sum_k m_{jk} L_j L_k \sin(\theta_j - \theta_k)\,\omega_k^2,

.. math:: M_{jk} = m_{jk} L_j L_k \cos(\theta_j - \theta_k), \qquad
          m_{jk} = \sum_{b:\; j, k \in P(b)} m_b =
          \begin{cases} S_j & k \in P(j) \\ S_k & j \in P(k) \\ 0 & \text{else,} \end{cases}

.. math:: Q_j = \sum_{b \,\mathrm{below}\, j} m_b\, g \cdot \frac{\partial r_b}{\partial \theta_j}
              = S_j L_j (g_x \cos\theta_j + g_y \sin\theta_j).

``M`` is symmetric positive definite (it is the Gram matrix of the velocity map weighted by
positive masses), so it is factored by Cholesky. For the double pendulum (``S_1 = m_1 + m_2``,
``S_2 = m_2``, ``g = (0, −g)``) this is exactly Eq. (13):
``(m_1+m_2) l_1² ω̇_1 + m_2 l_1 l_2 cos(θ_1−θ_2) ω̇_2 = −m_2 l_1 l_2 ω_2² sin(θ_1−θ_2) − g(m_1+m_2) l_1 sin θ_1``
and ``m_2 l_1 l_2 cos(θ_1−θ_2) ω̇_1 + m_2 l_2² ω̇_2 = m_2 l_1 l_2 ω_1² sin(θ_1−θ_2) − g m_2 l_2 sin θ_2``.

Multipliers in the HWP convention
---------------------------------
HWP appends ``f_j = |r_c − r_p|² − L_j²`` with multiplier ``λ_j`` (and ``g_j`` with ``μ_j``) to the
momentum equations ``ρ̇ = Q + f_ξᵀ λ + g_ξᵀ μ`` (Eq. 8). Rod j therefore pushes its child c with
``2 λ_j d_j`` (``d_j = r_c − r_p = L_j u_j``) and its parent body with ``−2 λ_j d_j``; ``μ = 0`` in the
continuous problem. Newton's law for c, ``m_c a_c = m_c g + 2 λ_j d_j − Σ_{k: parent(k)=c} 2 λ_k d_k``,
solved from the leaves up gives the rod force

.. math:: F_j = 2 \lambda_j d_j = \sum_{b \,\mathrm{below}\, j} m_b (a_b - g), \qquad
          \lambda_j = \frac{d_j \cdot F_j}{2 L_j^2} = \frac{u_j \cdot F_j}{2 L_j}.

(The equation of motion above is exactly ``e_j · F_j = 0``: the rod force is along the rod.)
A pendulum hanging at rest has ``λ = −m|g|/(2L) < 0``: tension pulls the child to the pivot.

Every kernel here is ``@njit(cache=True)`` on plain arrays and has a readable NumPy twin
(suffix ``_numpy``) used by the tests; ``NUMBA_DISABLE_JIT=1`` runs the kernels as Python.
"""
from __future__ import annotations

import numpy as np
from numba import njit

__all__ = [
    "tree_rhs",
    "tree_samples",
    "tree_rhs_numpy",
    "tree_samples_numpy",
    "tree_mass_matrix_numpy",
    "tree_generalized_force_numpy",
]


# -- compiled kernels ---------------------------------------------------------------------
@njit(cache=True)
def _solve_spd(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve ``a x = b`` for a small SPD ``a`` (n, n) by Cholesky; ``a`` is overwritten."""
    n = b.shape[0]
    for j in range(n):
        s = a[j, j]
        for k in range(j):
            s -= a[j, k] * a[j, k]
        d = np.sqrt(s)
        a[j, j] = d
        for i in range(j + 1, n):
            s = a[i, j]
            for k in range(j):
                s -= a[i, k] * a[j, k]
            a[i, j] = s / d
    x = b.copy()
    for i in range(n):  # forward: L z = b
        s = x[i]
        for k in range(i):
            s -= a[i, k] * x[k]
        x[i] = s / a[i, i]
    for i in range(n - 1, -1, -1):  # backward: Lᵀ x = z
        s = x[i]
        for k in range(i + 1, n):
            s -= a[k, i] * x[k]
        x[i] = s / a[i, i]
    return x


@njit(cache=True)
def tree_rhs(y: np.ndarray, ancestor: np.ndarray, subtree_mass: np.ndarray,
             length: np.ndarray, gravity: np.ndarray) -> np.ndarray:
    """Right-hand side ``dy/dt`` of the tree ODE (generalised Eq. 13).

    Parameters
    ----------
    y : (2n,) float64
        ``[θ, ω]``.
    ancestor : (n, n) int64
    subtree_mass, length : (n,) float64
    gravity : (2,) float64

    Returns
    -------
    (2n,) float64
        ``[ω, ω̇]``.
    """
    n = length.shape[0]
    mass = np.empty((n, n))
    rhs = np.empty(n)
    for j in range(n):
        th_j = y[j]
        rhs[j] = subtree_mass[j] * length[j] * (gravity[0] * np.cos(th_j)
                                                + gravity[1] * np.sin(th_j))
        for k in range(n):
            if ancestor[j, k]:
                m_jk = subtree_mass[j]
            elif ancestor[k, j]:
                m_jk = subtree_mass[k]
            else:
                mass[j, k] = 0.0
                continue
            c = m_jk * length[j] * length[k]
            dth = th_j - y[k]
            mass[j, k] = c * np.cos(dth)
            w_k = y[n + k]
            rhs[j] -= c * np.sin(dth) * w_k * w_k
    out = np.empty(2 * n)
    out[:n] = y[n:]
    out[n:] = _solve_spd(mass, rhs)
    return out


@njit(cache=True)
def tree_samples(ys: np.ndarray, parent: np.ndarray, ancestor: np.ndarray,
                 child_body: np.ndarray, child_mass: np.ndarray, subtree_mass: np.ndarray,
                 length: np.ndarray, pivot: np.ndarray, gravity: np.ndarray):
    """Body positions, velocities and HWP multipliers ``λ`` for a batch of states.

    Parameters
    ----------
    ys : (m, 2n) float64
        States ``[θ, ω]``, one a row.
    parent, child_body : (n,) int64
    ancestor : (n, n) int64
    child_mass, subtree_mass, length : (n,) float64
    pivot : (n, 2) float64
    gravity : (2,) float64

    Returns
    -------
    position, velocity : (m, n, 2) float64
        Body kinematics, bodies in model order (``n_b == n`` for a tree).
    lam : (m, n) float64
        ``λ_j = u_j · F_j / (2 L_j)`` with ``F_j`` the rod force on joint j's child.
    """
    m = ys.shape[0]
    n = length.shape[0]
    position = np.empty((m, n, 2))
    velocity = np.empty((m, n, 2))
    lam = np.empty((m, n))
    acc = np.empty((n, 2))  # per joint: acceleration of its child body
    force = np.empty((n, 2))
    for s in range(m):
        y = ys[s]
        wdot = tree_rhs(y, ancestor, subtree_mass, length, gravity)[n:]
        for j in range(n):  # parents first: kinematics down the tree
            sn, cs = np.sin(y[j]), np.cos(y[j])
            w = y[n + j]
            lj = length[j]
            b = child_body[j]
            p = parent[j]
            if p < 0:
                px, py, vx, vy, ax, ay = pivot[j, 0], pivot[j, 1], 0.0, 0.0, 0.0, 0.0
            else:
                pb = child_body[p]
                px, py = position[s, pb, 0], position[s, pb, 1]
                vx, vy = velocity[s, pb, 0], velocity[s, pb, 1]
                ax, ay = acc[p, 0], acc[p, 1]
            position[s, b, 0] = px + lj * sn
            position[s, b, 1] = py - lj * cs
            velocity[s, b, 0] = vx + lj * w * cs
            velocity[s, b, 1] = vy + lj * w * sn
            acc[j, 0] = ax + lj * (wdot[j] * cs - w * w * sn)
            acc[j, 1] = ay + lj * (wdot[j] * sn + w * w * cs)
            force[j, 0] = child_mass[j] * (acc[j, 0] - gravity[0])
            force[j, 1] = child_mass[j] * (acc[j, 1] - gravity[1])
        for j in range(n - 1, -1, -1):  # leaves first: rod forces up the tree
            lam[s, j] = (np.sin(y[j]) * force[j, 0] - np.cos(y[j]) * force[j, 1]) / (
                2.0 * length[j])
            p = parent[j]
            if p >= 0:
                force[p, 0] += force[j, 0]
                force[p, 1] += force[j, 1]
    return position, velocity, lam


# -- readable NumPy twins -----------------------------------------------------------------
def _shared_mass(ancestor: np.ndarray, subtree_mass: np.ndarray) -> np.ndarray:
    """``m_jk``, the mass below both joints j and k; (n, n)."""
    anc = ancestor.astype(bool)
    return np.where(anc, subtree_mass[:, None], np.where(anc.T, subtree_mass[None, :], 0.0))


def tree_mass_matrix_numpy(theta: np.ndarray, ancestor: np.ndarray, subtree_mass: np.ndarray,
                           length: np.ndarray) -> np.ndarray:
    """Mass matrix ``M_jk = m_jk L_j L_k cos(θ_j − θ_k)``; (n, n)."""
    dth = theta[:, None] - theta[None, :]
    return _shared_mass(ancestor, subtree_mass) * np.outer(length, length) * np.cos(dth)


def tree_generalized_force_numpy(theta: np.ndarray, subtree_mass: np.ndarray,
                                 length: np.ndarray, gravity: np.ndarray) -> np.ndarray:
    """Gravity's generalised force ``Q_j = S_j L_j (g_x cos θ_j + g_y sin θ_j)``; (n,)."""
    return subtree_mass * length * (gravity[0] * np.cos(theta) + gravity[1] * np.sin(theta))


def tree_rhs_numpy(y: np.ndarray, ancestor: np.ndarray, subtree_mass: np.ndarray,
                   length: np.ndarray, gravity: np.ndarray) -> np.ndarray:
    """NumPy twin of :func:`tree_rhs`; (2n,) → (2n,)."""
    n = length.shape[0]
    theta, omega = y[:n], y[n:]
    dth = theta[:, None] - theta[None, :]
    coupling = _shared_mass(ancestor, subtree_mass) * np.outer(length, length)
    mass = coupling * np.cos(dth)
    rhs = (tree_generalized_force_numpy(theta, subtree_mass, length, gravity)
           - (coupling * np.sin(dth)) @ omega**2)
    return np.concatenate([omega, np.linalg.solve(mass, rhs)])


def tree_samples_numpy(ys: np.ndarray, parent: np.ndarray, ancestor: np.ndarray,
                       child_body: np.ndarray, child_mass: np.ndarray,
                       subtree_mass: np.ndarray, length: np.ndarray, pivot: np.ndarray,
                       gravity: np.ndarray):
    """NumPy twin of :func:`tree_samples`, written with path sums over ``ancestor``."""
    n = length.shape[0]
    anc = ancestor.astype(float)
    root = np.array([j if parent[j] < 0 else -1 for j in range(n)])
    for j in range(n):  # each joint's root joint (parents come first)
        if root[j] < 0:
            root[j] = root[parent[j]]
    position = np.empty((len(ys), n, 2))
    velocity = np.empty_like(position)
    lam = np.empty((len(ys), n))
    for s, y in enumerate(ys):
        theta, omega = y[:n], y[n:]
        wdot = tree_rhs_numpy(y, ancestor, subtree_mass, length, gravity)[n:]
        u = np.stack([np.sin(theta), -np.cos(theta)], axis=1)  # rod directions
        e = np.stack([np.cos(theta), np.sin(theta)], axis=1)  # du/dθ
        pos = pivot[root] + anc @ (length[:, None] * u)  # r_b = p + Σ_{k∈P(b)} L_k u_k
        vel = anc @ ((length * omega)[:, None] * e)
        acc = anc @ (length[:, None] * (wdot[:, None] * e - (omega**2)[:, None] * u))
        rod_force = anc.T @ (child_mass[:, None] * (acc - gravity))  # F_j: sum below j
        lam[s] = np.einsum("jx,jx->j", u, rod_force) / (2.0 * length)
        position[s, child_body] = pos
        velocity[s, child_body] = vel
    return position, velocity, lam
