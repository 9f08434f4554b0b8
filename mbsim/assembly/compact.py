"""The HWP step residual in compact matrix form: the readable NumPy twin of the kernels.

Written from the matrix statement of the scheme, not element by element, so that agreeing
with :func:`mbsim.kernels.hwp.assemble` is a real check of the element assembly::

    ρₙ₊₁ − ρₙ = Δt [Q + f_ξ(ξ̄)ᵀλ + g_ξ(ξ̄, ρ̄)ᵀμ]
    ξₙ₊₁ − ξₙ = Δt [M⁻¹ρ̄ − g_ρ(ξ̄)ᵀμ]
    f(ξₙ₊₁) = 0          (the paper writes f(ξₙ₊₁) − f(ξₙ) = 0: equal while f(ξₙ) = 0;
                          see mbsim.kernels.hwp.hinge_residual for why we depart)
    g(ξₙ₊₁, ρₙ₊₁) = 0

with ξ̄ = (ξₙ + ξₙ₊₁)/2, ρ̄ = (ρₙ + ρₙ₊₁)/2 (the paper's Eq. 12).

It reads format 1's scene (point masses, hinges, gravity) from the model itself, not from
the element types' tables, and its energy is written from the same statement: it is the
independent check on the element modules, for the scenes it covers.
"""
from __future__ import annotations

import numpy as np

from dataclasses import dataclass

from mbsim.assembly.graph import Graph
from mbsim.elements.registry import TYPES
from mbsim.model.tree import hanging_positions
from mbsim.model.types import GROUND


@dataclass(frozen=True)
class Scene1:
    """Format 1's scene as arrays, read from the model."""

    nb: int
    nj: int
    mass: np.ndarray  # (nb,) kg
    gravity: np.ndarray  # (2,) m/s²
    jparent: np.ndarray  # (nj,) parent body index, −1 for ground
    jchild: np.ndarray  # (nj,) child body index
    janchor: np.ndarray  # (nj, 2) pivot of a ground parent (zeros otherwise), m
    jlength: np.ndarray  # (nj,) m
    rlow: np.ndarray  # (nb, 2) positions with every rod hanging along gravity, m


def scene(graph: Graph) -> Scene1:
    m = graph.model
    index = {b.name: i for i, b in enumerate(m.bodies)}
    nj = len(m.joints)
    return Scene1(len(m.bodies), nj, np.array([b.mass for b in m.bodies], dtype=np.float64),
                  np.array(m.gravity, dtype=np.float64),
                  np.array([-1 if j.parent == GROUND else index[j.parent] for j in m.joints],
                           dtype=np.int64),
                  np.array([index[j.child] for j in m.joints], dtype=np.int64),
                  np.array([j.at if j.at is not None else (0.0, 0.0) for j in m.joints],
                           dtype=np.float64).reshape(nj, 2),
                  np.array([j.length for j in m.joints], dtype=np.float64),
                  hanging_positions(m))


def _incidence(sc: Scene1) -> np.ndarray:
    """C (nj, nb): +1 at each hinge's child, −1 at its parent body, so d = C r − anchor."""
    C = np.zeros((sc.nj, sc.nb))
    for j in range(sc.nj):
        C[j, sc.jchild[j]] = 1.0
        if sc.jparent[j] >= 0:
            C[j, sc.jparent[j]] = -1.0
    return C


def constraints(graph: Graph, xi: np.ndarray, rho: np.ndarray):
    """f (nj,), g (nj,), f_ξ (nj, 2nb), g_ξ (nj, 2nb), g_ρ (nj, 2nb) at (ξ, ρ) of shape (2nb,)."""
    sc = scene(graph)
    nb = sc.nb
    C = _incidence(sc)
    r = xi.reshape(nb, 2)
    v = rho.reshape(nb, 2) / sc.mass[:, None]
    anchor = np.where((sc.jparent < 0)[:, None], sc.janchor, 0.0)
    d = C @ r - anchor  # (nj, 2)
    u = C @ v  # (nj, 2)
    f = np.sum(d * d, axis=1) - sc.jlength ** 2
    g = np.sum(d * u, axis=1)
    # ∂/∂r_b of d_j is C[j, b] I, so each gradient is (C[j, b] * vector_j) laid out per body
    f_xi = (2.0 * C[:, :, None] * d[:, None, :]).reshape(sc.nj, 2 * nb)
    g_xi = (C[:, :, None] * u[:, None, :]).reshape(sc.nj, 2 * nb)
    g_rho = (C[:, :, None] * d[:, None, :] / sc.mass[None, :, None]).reshape(sc.nj, 2 * nb)
    return f, g, f_xi, g_xi, g_rho


def residual(graph: Graph, z: np.ndarray, zn: np.ndarray, dt: float) -> np.ndarray:
    """Residual (nz,) of the step from ``zn`` to ``z``, rows in the kernel's slot order."""
    sc = scene(graph)
    nb, nj = sc.nb, sc.nj
    xi1, rho1 = z[: 2 * nb], z[2 * nb: 4 * nb]
    xi0, rho0 = zn[: 2 * nb], zn[2 * nb: 4 * nb]
    lam, mu = z[4 * nb: 4 * nb + nj], z[4 * nb + nj:]
    xib, rhob = 0.5 * (xi0 + xi1), 0.5 * (rho0 + rho1)
    minv = np.repeat(1.0 / sc.mass, 2)
    Q = (sc.mass[:, None] * sc.gravity[None, :]).ravel()
    _, _, f_xi, g_xi, g_rho = constraints(graph, xib, rhob)
    f1, g1, *_ = constraints(graph, xi1, rho1)
    return np.concatenate([
        rho1 - rho0 - dt * (Q + f_xi.T @ lam + g_xi.T @ mu),
        xi1 - xi0 - dt * (minv * rhob - g_rho.T @ mu),
        f1,
        g1,
    ])


def energy(graph: Graph, position: np.ndarray, velocity: np.ndarray):
    """Kinetic, potential and total energy (J) of states ``position``, ``velocity`` (..., nb, 2).

    The potential V = −Σ m g·(r − r_low) is zero with every rod hanging along gravity
    (``r_low``, :func:`mbsim.model.tree.hanging_positions`), so it is never negative and
    E(0) is non-zero for any moving start; force elements beyond format 1 (a spring) add
    their element type's ``potential``. Returns three arrays of shape (...).
    """
    sc = scene(graph)
    kinetic = 0.5 * np.sum(velocity ** 2, axis=-1) @ sc.mass
    potential = -np.sum((position - sc.rlow) * sc.gravity, axis=-1) @ sc.mass
    xi = None
    for t, s in zip(TYPES, graph.elements):  # force types beyond format 1
        if t.potential is not None and t.collection is not None and len(s[0]):
            if xi is None:  # the ξ part of z, indexed by ξ slots (Layout: ξ first)
                xi = np.asarray(position).reshape(np.shape(position)[:-2] + (-1,))
            potential = potential + t.potential(s, xi)
    return kinetic, potential, kinetic + potential
