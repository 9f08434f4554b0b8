r"""The reference ODE with forces and free bodies: minimum coordinates ``q = [θ, X]``.

:mod:`mbsim.kernels.tree_ode` is the ODE of a tree of hinged point masses under gravity. This
extends it (``docs/derivation.md`` §10) with

* **free bodies**: a body no joint holds (held by forces only) gets its Cartesian position as
  two minimum coordinates, ``X_f = r_f``, with mass matrix ``m_f I`` (no joint may hang from
  it here: the reference refuses that topology), and gravity ``Q = m_f g``;
* **force elements** with a reference contribution (``ElementType.reference_force``): each
  gives the continuous force ``F_b`` on every body, mapped to generalised forces
  ``Q = Jᵀ F`` with ``J = ∂r/∂q`` of the bodies (the attachment points). For a body below
  joint j, ``∂r_b/∂θ_j = L_j e_j``, so ``Q_j = L_j e_j · Σ_{b below j} F_b``; for a free body
  ``Q_{X_f} = F_f``.

The mass matrix is block diagonal (tree block of ``tree_ode``, ``m_f I``), so

.. math:: M(θ) \dot ω = Q_g(θ) − C(θ) ω^2 + Q_F, \qquad m_f \dot V_f = m_f g + F_f,
          \qquad \dot W = P,

with ``W`` the work the forces dissipate (their power ``P ≥ 0``), carried as the last state
component so the reference writes ``/energy/dissipated``. State
``y = [θ (n), X (2 n_f), ω (n), V (2 n_f), W]``.

Everything here is NumPy, batched over leading sample axes: one function serves the
right-hand side (one state) and the stored samples (many). With no force and no free body
it is the same ODE as :func:`mbsim.kernels.tree_ode.tree_rhs` (a test checks it); the
hinge-only models keep using that compiled kernel, bit for bit.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ForcedTree"]


@dataclass
class ForcedTree:
    """The extended tree (see the module docstring).

    ``tree``: :class:`mbsim.solver.reference.TreeArrays` of the joints; ``free`` (n_f,) body
    indices of the free bodies and ``free_mass`` (n_f,); ``xi`` (n_b, 2) every body's ξ slots
    (the layout element structs index by); ``forces``: ``(reference_force, struct)`` pairs.
    """

    tree: object
    n_bodies: int
    free: np.ndarray
    free_mass: np.ndarray
    xi: np.ndarray
    forces: list

    @property
    def n(self) -> int:
        return len(self.tree.length)

    @property
    def nq(self) -> int:
        return self.n + 2 * len(self.free)

    def initial(self, angle, rate, position, velocity) -> np.ndarray:
        """``y0`` from the model's initial state (bodies in model order)."""
        position, velocity = np.asarray(position, float), np.asarray(velocity, float)
        return np.concatenate([np.asarray(angle, float), position[self.free].ravel(),
                               np.asarray(rate, float), velocity[self.free].ravel(), [0.0]])

    def _state(self, Y):
        n, nq = self.n, self.nq
        return Y[..., :n], Y[..., n:nq], Y[..., nq:nq + n], Y[..., nq + n:2 * nq]

    def kinematics(self, Y):
        """Body positions and velocities (…, n_b, 2), and the rod directions u, e (…, n, 2)."""
        t = self.tree
        theta, X, omega, V = self._state(Y)
        u = np.stack([np.sin(theta), -np.cos(theta)], axis=-1)
        e = np.stack([np.cos(theta), np.sin(theta)], axis=-1)
        anc = t.ancestor.astype(float)
        root = np.arange(self.n)
        for j in range(self.n):  # parents first
            if t.parent[j] >= 0:
                root[j] = root[t.parent[j]]
        lead = Y.shape[:-1]
        pos = np.zeros(lead + (self.n_bodies, 2))
        vel = np.zeros_like(pos)
        # r_b = p + Σ_{k∈P(j)} L_k u_k, v_b = Σ_{k∈P(j)} L_k ω_k e_k
        pos[..., t.child_body, :] = t.pivot[root] + np.einsum(
            "jk,...kx->...jx", anc, t.length[:, None] * u)
        vel[..., t.child_body, :] = np.einsum("jk,...kx->...jx", anc,
                                              (t.length * omega)[..., None] * e)
        pos[..., self.free, :] = X.reshape(lead + (len(self.free), 2))
        vel[..., self.free, :] = V.reshape(lead + (len(self.free), 2))
        return pos, vel, u, e

    def body_forces(self, pos, vel):
        """The force elements' force on every body (…, n_b, 2) and their power (…,)."""
        lead = pos.shape[:-2]
        nxi = 2 * self.n_bodies
        x = np.zeros(lead + (nxi,))
        v = np.zeros_like(x)
        x[..., self.xi] = pos
        v[..., self.xi] = vel
        f = np.zeros_like(x)
        power = np.zeros(lead)
        for reference_force, s in self.forces:
            df, dp = reference_force(s, x, v)
            f = f + df
            power = power + dp
        return f[..., self.xi], power

    def evaluate(self, Y):
        """Everything at states ``Y`` (…, n_y): ``(dY, pos, vel, force, u, e)``."""
        t = self.tree
        theta, X, omega, V = self._state(Y)
        pos, vel, u, e = self.kinematics(Y)
        force, power = self.body_forces(pos, vel)
        g = t.gravity
        lead = Y.shape[:-1]
        # free bodies: m V̇ = m g + F
        fdot = (g + force[..., self.free, :] / self.free_mass[:, None]).reshape(
            lead + (2 * len(self.free),))
        wdot = np.zeros(lead + (self.n,))
        if self.n:
            anc = t.ancestor.astype(bool)
            shared = np.where(anc, t.subtree_mass[:, None],
                              np.where(anc.T, t.subtree_mass[None, :], 0.0))
            coupling = shared * np.outer(t.length, t.length)
            dth = theta[..., :, None] - theta[..., None, :]
            mass = coupling * np.cos(dth)
            # Q_j = S_j L_j g·e_j (gravity) + L_j e_j · Σ_{b below j} F_b (Jᵀ F)
            below = np.einsum("kj,...kx->...jx", t.ancestor.astype(float),
                              force[..., t.child_body, :])
            q = (t.subtree_mass * t.length * (e @ g)
                 + t.length * np.sum(e * below, axis=-1)
                 - np.einsum("...jk,...k->...j", coupling * np.sin(dth), omega ** 2))
            wdot = np.linalg.solve(mass, q[..., None])[..., 0]
        dY = np.concatenate([omega, V, wdot, fdot, power[..., None]], axis=-1)
        return dY, pos, vel, force, u, e

    def rhs(self, y):
        """``dy/dt`` at one state (n_y,)."""
        return self.evaluate(y)[0]

    def samples(self, Y):
        """Positions, velocities (m, n_b, 2), multipliers λ (m, n) and dissipated work (m,).

        ``λ_j = u_j · F_j / (2 L_j)`` with the rod force on joint j's child
        ``F_j = Σ_{b below j} (m_b (a_b − g) − F_b)`` (Newton's law with the elements' forces).
        """
        t = self.tree
        dY, pos, vel, force, u, e = self.evaluate(Y)
        theta, X, omega, V = self._state(Y)
        lam = np.zeros(Y.shape[:-1] + (self.n,))
        if self.n:
            wdot = dY[..., self.nq:self.nq + self.n]
            anc = t.ancestor.astype(float)
            acc = np.einsum("jk,...kx->...jx", anc, t.length[:, None] * (
                wdot[..., None] * e - (omega ** 2)[..., None] * u))
            own = t.child_mass[:, None] * (acc - t.gravity) - force[..., t.child_body, :]
            rod = np.einsum("kj,...kx->...jx", anc, own)
            lam = np.sum(u * rod, axis=-1) / (2.0 * t.length)
        return pos, vel, lam, Y[..., -1].copy()
