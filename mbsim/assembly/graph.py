"""The HWP residual graph of a model: coordinate slots, elements and their arrays.

Bodies are nodes that own coordinate slots (a planar point mass owns x, y and p, q: only
what the scene needs); hinges are edges that own a displacement constraint f, a momentum
constraint g and their multipliers λ, μ; gravity is a generalized-force term on each body.
:func:`build` turns a resolved :class:`mbsim.model.types.Model` into a :class:`Graph`: the
plain arrays the compiled kernels (:mod:`mbsim.kernels.hwp`) work on, the names of every
unknown and residual row, the natural scales used to make the Newton tolerance relative,
and the initial unknown vector.

The slot layout is documented in :mod:`mbsim.kernels.hwp`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mbsim.elements.registry import TYPES
from mbsim.model.types import GROUND, Model


class Layout:
    """Slots of the unknown vector z: ξ (x, y) of every body, then ρ (p, q), then the
    multipliers λ of every joint, then μ. The one place that knows the layout: element
    types look their slots up here when they build their tables (``build(model, layout)``).
    """

    def __init__(self, model: Model):
        self.nb = len(model.bodies)
        self.nj = len(model.joints)
        self._index = {b.name: i for i, b in enumerate(model.bodies)}
        self.nz = 4 * self.nb + 2 * self.nj

    def body(self, name: str) -> int:
        return self._index[name]

    def xi(self, b: int) -> tuple[int, int]:
        return 2 * b, 2 * b + 1

    def rho(self, b: int) -> tuple[int, int]:
        return 2 * self.nb + 2 * b, 2 * self.nb + 2 * b + 1

    def multipliers(self, j: int) -> tuple[int, int]:
        return 4 * self.nb + j, 4 * self.nb + self.nj + j


def elements(model: Model, layout: Layout) -> tuple:
    """Every element type's struct of arrays for ``model``, in registry order (the ``E`` of
    the kernels); contiguous, so their types are the same for every model."""
    return tuple(tuple(np.ascontiguousarray(a) for a in t.build(model, layout)) for t in TYPES)


@dataclass(frozen=True)
class Graph:
    """Arrays and labels of one model's HWP residual.

    Attributes
    ----------
    mass : (nb,) float64, kg
    gravity : (2,) float64, m/s²
    jparent : (nj,) int64, parent body index, −1 for ground
    jchild : (nj,) int64, child body index
    janchor : (nj, 2) float64, pivot of a ground parent (zeros otherwise), m
    jlength : (nj,) float64, m
    zscale, rscale : (nz,) float64, natural size of each unknown and residual row
    unknowns, rows : tuple of str, names of the slots ("x[upper]", ...) and rows ("δx[upper]")
    z0 : (nz,) float64, the unknowns at t_start (multipliers zero)
    rlow : (nb, 2) float64, each body's position when every rod hangs along gravity: the
        zero of the potential energy, so that energy is never negative (m)
    elements : tuple, every element type's struct of arrays in registry order (the kernels'
        ``E``; see :mod:`mbsim.elements.base`)
    """

    model: Model
    mass: np.ndarray
    gravity: np.ndarray
    jparent: np.ndarray
    jchild: np.ndarray
    janchor: np.ndarray
    jlength: np.ndarray
    zscale: np.ndarray
    rscale: np.ndarray
    unknowns: tuple
    rows: tuple
    z0: np.ndarray
    rlow: np.ndarray
    elements: tuple = ()

    @property
    def nb(self) -> int:
        return int(self.mass.shape[0])

    @property
    def nj(self) -> int:
        return int(self.jparent.shape[0])

    @property
    def nz(self) -> int:
        return 4 * self.nb + 2 * self.nj

    # slot helpers
    def xi(self, b: int) -> slice:
        return slice(2 * b, 2 * b + 2)

    def rho(self, b: int) -> slice:
        return slice(2 * self.nb + 2 * b, 2 * self.nb + 2 * b + 2)

    def lam(self, j: int) -> int:
        return 4 * self.nb + j

    def mu(self, j: int) -> int:
        return 4 * self.nb + self.nj + j

    def split(self, z: np.ndarray):
        """(…, nz) → positions (…, nb, 2), momenta (…, nb, 2), λ (…, nj), μ (…, nj)."""
        nb, nj = self.nb, self.nj
        lead = z.shape[:-1]
        pos = z[..., : 2 * nb].reshape(lead + (nb, 2))
        mom = z[..., 2 * nb: 4 * nb].reshape(lead + (nb, 2))
        return pos, mom, z[..., 4 * nb: 4 * nb + nj], z[..., 4 * nb + nj:]


def free_bodies(model: Model) -> list[int]:
    """Indices of the bodies no joint holds (held by forces only)."""
    held = {jt.child for jt in model.joints}
    return [i for i, b in enumerate(model.bodies) if b.name not in held]


def _path_lengths(model: Model, free: float = 0.0) -> np.ndarray:
    """For each body, the summed rod length from its ground pivot (m); a free body and
    the chain below it count from ``free``."""
    index = {b.name: i for i, b in enumerate(model.bodies)}
    out = np.zeros(len(model.bodies))
    out[free_bodies(model)] = free
    for jt in model.joints:  # parents first
        base = 0.0 if jt.parent == GROUND else out[index[jt.parent]]
        out[index[jt.child]] = base + jt.length
    return out


def build(model: Model) -> Graph:
    """Assemble the residual graph of ``model`` (planar point masses and hinges)."""
    index = {b.name: i for i, b in enumerate(model.bodies)}
    nb, nj = len(model.bodies), len(model.joints)
    mass = np.array([b.mass for b in model.bodies], dtype=np.float64)
    gravity = np.array(model.gravity, dtype=np.float64)
    jparent = np.array([-1 if jt.parent == GROUND else index[jt.parent] for jt in model.joints],
                       dtype=np.int64)
    jchild = np.array([index[jt.child] for jt in model.joints], dtype=np.int64)
    janchor = np.array([jt.at if jt.at is not None else (0.0, 0.0) for jt in model.joints],
                       dtype=np.float64).reshape(nj, 2)
    jlength = np.array([jt.length for jt in model.joints], dtype=np.float64)

    # Natural scales: lengths from the chain, a speed from gravity and the initial motion,
    # forces from the mass carried by each rod. They make the Newton tolerance relative and
    # equilibrate the Jacobian for extreme mass and length ratios.
    layout = Layout(model)
    E = elements(model, layout)
    # a free body's length scale: the longest a force element declares (a spring's length)
    lforce = max([float(t.length(s)) for t, s in zip(TYPES, E) if t.length is not None],
                 default=0.0)
    free = free_bodies(model)
    lpath = _path_lengths(model, lforce if lforce > 0.0 else 1.0)
    lref = float(lpath.max())
    vel0 = np.asarray(model.initial.velocity, dtype=np.float64).reshape(nb, 2)
    vref = math.sqrt(float(np.hypot(*gravity)) * lref) + float(np.abs(vel0).max(initial=0.0))
    if vref == 0.0:  # no gravity and at rest: nothing moves; any positive scale will do
        vref = lref / max(model.simulation.t_end - model.simulation.t_start, 1e-300)
    gnorm = float(np.hypot(*gravity))
    carried = mass.copy()  # mass hanging from each body, itself included
    for jt in reversed(model.joints):
        if jt.parent != GROUND:
            carried[index[jt.parent]] += carried[index[jt.child]]
    zscale = np.empty(4 * nb + 2 * nj)
    rscale = np.empty_like(zscale)
    for b in range(nb):
        zscale[2 * b: 2 * b + 2] = lpath[b]
        zscale[2 * nb + 2 * b: 2 * nb + 2 * b + 2] = mass[b] * vref
        rscale[2 * b: 2 * b + 2] = mass[b] * vref  # δξ rows: momentum balance
        rscale[2 * nb + 2 * b: 2 * nb + 2 * b + 2] = lpath[b]  # δρ rows: kinematics
    for j in range(nj):
        c = jchild[j]
        L = jlength[j]
        force = carried[c] * (gnorm + vref * vref / L)
        zscale[4 * nb + j] = force / (2.0 * L)
        zscale[4 * nb + nj + j] = mass[c] * vref / L
        rscale[4 * nb + j] = 2.0 * L * L
        rscale[4 * nb + nj + j] = L * vref

    names = [b.name for b in model.bodies]
    jnames = [jt.name for jt in model.joints]
    unknowns = tuple([f"{c}[{n}]" for n in names for c in ("x", "y")]
                     + [f"{c}[{n}]" for n in names for c in ("p", "q")]
                     + [f"λ[{n}]" for n in jnames] + [f"μ[{n}]" for n in jnames])
    rows = tuple([f"δ{c}[{n}]" for n in names for c in ("x", "y")]
                 + [f"δ{c}[{n}]" for n in names for c in ("p", "q")]
                 + [f"f[{n}]" for n in jnames] + [f"g[{n}]" for n in jnames])

    pos0 = np.asarray(model.initial.position, dtype=np.float64).reshape(nb, 2)
    z0 = np.zeros(4 * nb + 2 * nj)
    z0[: 2 * nb] = pos0.ravel()
    z0[2 * nb: 4 * nb] = (vel0 * mass[:, None]).ravel()
    ghat = gravity / gnorm if gnorm > 0.0 else np.zeros(2)
    rlow = np.zeros((nb, 2))
    rlow[free] = pos0[free]  # a free body has no lowest place: its potential is 0 at its start
    for j, jt in enumerate(model.joints):  # parents first
        base = janchor[j] if jt.parent == GROUND else rlow[index[jt.parent]]
        rlow[index[jt.child]] = base + jt.length * ghat
    return Graph(model, mass, gravity, jparent, jchild, janchor, jlength, zscale, rscale,
                 unknowns, rows, z0, rlow, E)
