r"""The reference ODE of an open tree of planar rigid bodies hinged at points (format 2).

Derivation: ``docs/derivation.md`` §12. Plain NumPy, vectorised over the tree (the (n, n)
path arrays) and over any leading sample axes; no numba: the trees are small, the cost is
the O(n³) mass matrix and its solve, and one function serves the right-hand side (one
state) and the stored samples (many).

Tree (joints in model order, parents first; body k is the child of joint k)
---------------------------------------------------------------------------
``path[k, i] = 1`` when joint i lies on the path from ground to joint k (``i == k``
included). ``v[k, i]`` (body i's frame, m) is, for ``i ≠ k`` on the path, the vector from
body i's inbound hinge point (its joint's ``child_point``) to its outbound hinge point toward
k (the ``parent_point`` of the next joint on the path); for ``i == k`` the vector from the
inbound hinge point to the centre of mass (``−child_point``); zero off the path. With
``base[k]`` the ground point of k's root joint,

.. math:: r_k = \mathrm{base}_k + \sum_i R(φ_i)\, v_{ki}, \qquad
          \dot r_k = \sum_i φ̇_i\, (R(φ_i) v_{ki})^⊥ \quad(a^⊥ = (−a_y, a_x)).

Coordinates
-----------
The *dynamics* are written in the absolute body angles φ (the mass matrix and the velocity
terms are simplest there: ∂²r_k/∂φ_i∂φ_j vanishes for i ≠ j); the *state* is the model's own
joint coordinates, ``y = [θ (n), θ̇ (n)]`` with θ_j = φ_child − φ_parent, so the marcher's
sections, samples and crossings read a joint's relative angle straight from y, as for
format 1. The map is linear and constant, φ = path θ (+ a constant multiple of 2π per body,
``offset``, from the initial orientations), so θ̈_j = φ̈_j − φ̈_parent(j) exactly.

Equations (Lagrange, T = Σ ½ m_k|ṙ_k|² + ½ J_k φ̇_k², V = −Σ m_k g·r_k):

.. math:: \sum_j M_{ij} φ̈_j = Q_i, \qquad
          M_{ij} = \sum_k m_k w_{ki}\cdot w_{kj} + J_i δ_{ij}, \qquad
          Q_i = \sum_k m_k w_{ki}\cdot\Bigl(g + \sum_j φ̇_j^2\, u_{kj}\Bigr),

with ``u_ki = R(φ_i) v_ki`` and ``w_ki = u_ki⊥ = ∂r_k/∂φ_i``.
"""
from __future__ import annotations

import dataclasses

import math
from dataclasses import dataclass

import numpy as np

from mbsim.errors import MbsimError, Problem
from mbsim.model.tree import joint_parents
from mbsim.model.types import GROUND, Model, Revolute, RigidBody

__all__ = ["RigidTree", "rigid_tree", "is_rigid", "rot90", "fill_bodies", "format2_problems",
           "in_file"]

CONSISTENT = 1e-9  # relative tolerance of the initial state's consistency check


def is_rigid(model: Model) -> bool:
    """True when the model has a rigid body, a format-2 joint (a point mass on a pin or
    a pin-slot, which the DAE models) or a drive (format 2's: point masses on paths too):
    the reference integrates it here."""
    from mbsim.model.types import Prismatic

    return (any(isinstance(b, RigidBody) for b in model.bodies)
            or any(isinstance(j, (Revolute, Prismatic)) for j in model.joints)
            or bool(getattr(model, "drives", ())))


def rot90(a: np.ndarray) -> np.ndarray:
    """a⊥: the vectors (…, 2) turned by +90° (ω × (x, y) = ω (−y, x))."""
    return np.stack([-a[..., 1], a[..., 0]], axis=-1)


def _rotate(phi: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R(φ_i) v_ki for φ (…, n) and v (n, n, 2): (…, n, n, 2)."""
    c, s = np.cos(phi)[..., None, :], np.sin(phi)[..., None, :]
    return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], axis=-1)


@dataclass(frozen=True)
class RigidTree:
    """The tree of rigid bodies (see the module docstring); arrays in joint order."""

    parent: np.ndarray  # (n,) int64: the joint whose child is joint j's parent body, or −1
    child_body: np.ndarray  # (n,) int64: model index of joint j's child
    path: np.ndarray  # (n, n) float: joint i on the path to joint k
    v: np.ndarray  # (n, n, 2) m, body-frame vectors v_ki
    base: np.ndarray  # (n, 2) m, ground point of k's root joint
    mass: np.ndarray  # (n,) kg, of joint j's child
    inertia: np.ndarray  # (n,) kg m², about its centre of mass
    gravity: np.ndarray  # (2,) m/s²
    offset: np.ndarray  # (n,) rad, φ_k − (path θ)_k at the start (multiples of 2π)
    n_bodies: int
    # the force elements (mbsim.kernels.rigid_forces.Applied), or None; with them the state
    # is [θ, θ̇, W], W the work they dissipated (derivation §17)
    applied: object = None

    @property
    def n(self) -> int:
        return len(self.parent)

    def lengths(self) -> np.ndarray:
        """The hinge-to-hinge and hinge-to-centre distances |v_ki| > 0 (m), for messages."""
        d = np.hypot(self.v[..., 0], self.v[..., 1])
        return d[d > 0] if np.any(d > 0) else np.ones(1)

    # -- maps --------------------------------------------------------------------------
    def absolute(self, theta: np.ndarray, rate: np.ndarray):
        """Body angles φ and rates φ̇ (…, n), joint order, from the joint coordinates."""
        phi = np.einsum("ki,...i->...k", self.path, theta) + self.offset
        return phi, np.einsum("ki,...i->...k", self.path, rate)

    def relative(self, phi: np.ndarray) -> np.ndarray:
        """The joint quantities (θ, θ̇ or θ̈) from the bodies' (φ, φ̇ or φ̈), (…, n)."""
        out = phi.copy()
        has = self.parent >= 0
        out[..., has] -= phi[..., self.parent[has]]
        return out

    def kinematics(self, phi: np.ndarray, phidot: np.ndarray):
        """``(r, ṙ, u, w)``: centres of mass and their velocities (…, n, 2), joint order,
        and u_ki = R(φ_i) v_ki, w_ki = ∂r_k/∂φ_i (…, n, n, 2)."""
        u = _rotate(phi, self.v)
        w = rot90(u)
        r = self.base + u.sum(axis=-2)
        rdot = np.einsum("...kix,...i->...kx", w, phidot)
        return r, rdot, u, w

    def accelerations(self, phi: np.ndarray, phidot: np.ndarray, extra=None) -> np.ndarray:
        """φ̈ (…, n) from M(φ) φ̈ = Q(φ, φ̇) (§12), plus the generalised forces ``extra``
        (…, n) of force elements on φ."""
        _r, _rd, u, w = self.kinematics(phi, phidot)
        mw = self.mass[:, None, None] * w
        mass = np.einsum("...kix,...kjx->...ij", mw, w) + np.diag(self.inertia)
        # the accelerations at φ̈ = 0: −Σ_j φ̇_j² u_kj; gravity g
        pull = self.gravity + np.einsum("...kjx,...j->...kx", u, phidot ** 2)
        q = np.einsum("...kix,...kx->...i", mw, pull)
        if extra is not None:
            q = q + extra
        return np.linalg.solve(mass, q[..., None])[..., 0]

    def rhs(self, y: np.ndarray) -> np.ndarray:
        """dy/dt at states y = [θ, θ̇] (…, 2n) (with force elements [θ, θ̇, W]: Ẇ the power
        they dissipate)."""
        n = self.n
        phi, phidot = self.absolute(y[..., :n], y[..., n:2 * n])
        if self.applied is None:
            return np.concatenate([y[..., n:], self.relative(self.accelerations(phi, phidot))],
                                  axis=-1)
        extra, power = self.generalised(y, phi, phidot)
        return np.concatenate([y[..., n:2 * n],
                               self.relative(self.accelerations(phi, phidot, extra)),
                               power[..., None]], axis=-1)

    def generalised(self, y, phi, phidot):
        """The force elements' generalised forces on φ (…, n) and their power (…): with the
        bodies' (F_k, τ_k) (:mod:`mbsim.kernels.rigid_forces`), Q_i = Σ_k w_ki·F_k + τ_i
        (virtual work, ∂r_k/∂φ_i = w_ki); the torsional springs read θ, θ̇ from y."""
        n = self.n
        r, rdot, _u, w = self.kinematics(phi, phidot)
        lead = y.shape[:-1]
        cb = self.child_body
        pos = np.zeros(lead + (self.n_bodies, 2))
        vel = np.zeros_like(pos)
        ang = np.zeros(lead + (self.n_bodies,))
        spin = np.zeros_like(ang)
        pos[..., cb, :], vel[..., cb, :], ang[..., cb], spin[..., cb] = r, rdot, phi, phidot
        Qb, power, _in = self.applied.forces(pos, ang, vel, spin, y[..., :n], y[..., n:2 * n])
        F, tau = Qb[..., cb, :2], Qb[..., cb, 2]
        return np.einsum("...kix,...kx->...i", w, F) + tau, power

    def hinge_forces(self, Y: np.ndarray) -> np.ndarray:
        """The force (…, n, 2) each hinge exerts on its child at states Y (N, scene frame):
        Newton's law for the bodies at and below joint j, F_j = Σ_{k: j∈P(k)} m_k (r̈_k − g),
        with r̈_k = Σ_i w_ki φ̈_i − Σ_i u_ki φ̇_i² (§12). Not HWP's multipliers (their sign and
        scale are the hinge element's convention): a check, and what they are made from."""
        n = self.n
        phi, phidot = self.absolute(Y[..., :n], Y[..., n:2 * n])
        phiddot = self.accelerations(phi, phidot)
        _r, _rd, u, w = self.kinematics(phi, phidot)
        acc = (np.einsum("...kix,...i->...kx", w, phiddot)
               - np.einsum("...kix,...i->...kx", u, phidot ** 2))
        own = self.mass[:, None] * (acc - self.gravity)
        return np.einsum("kj,...kx->...jx", self.path, own)

    def bodies(self, Y: np.ndarray):
        """Every body's ``(r, ṙ, φ, φ̇)`` in the model's body order: (…, n_b, 2) and (…, n_b)."""
        n = self.n
        phi, phidot = self.absolute(Y[..., :n], Y[..., n:2 * n])
        r, rdot, _u, _w = self.kinematics(phi, phidot)
        lead = Y.shape[:-1]
        pos = np.zeros(lead + (self.n_bodies, 2))
        vel = np.zeros_like(pos)
        ang = np.zeros(lead + (self.n_bodies,))
        spin = np.zeros_like(ang)
        cb = self.child_body
        pos[..., cb, :], vel[..., cb, :], ang[..., cb], spin[..., cb] = r, rdot, phi, phidot
        return pos, vel, ang, spin

    def energy(self, Y: np.ndarray):
        """Kinetic, potential (−Σ m g·r) and total energy (…) at states Y (J)."""
        n = self.n
        phi, phidot = self.absolute(Y[..., :n], Y[..., n:2 * n])
        r, rdot, _u, _w = self.kinematics(phi, phidot)
        kinetic = 0.5 * (np.einsum("k,...kx,...kx->...", self.mass, rdot, rdot)
                         + np.einsum("k,...k->...", self.inertia, phidot ** 2))
        potential = -np.einsum("k,...kx,x->...", self.mass, r, self.gravity)
        return kinetic, potential, kinetic + potential

    def unknowns(self, Y: np.ndarray, model: Model, layout):
        """HWP's unknowns z (m, nz) and tracked coordinates and rates (m, n_tracked) at
        states Y (m, 2n), in ``layout``'s slots (:class:`mbsim.assembly.graph.Layout`):
        the bodies' as :func:`fill_bodies`; multipliers NaN (the reference does not compute
        them); tracked: every joint's relative angle and rate."""
        m = len(Y)
        z = np.full((m, layout.nz), np.nan)
        tracked = np.zeros((m, layout.n_tracked))
        rate = np.zeros_like(tracked)
        fill_bodies(z, tracked, rate, *self.bodies(Y), model, layout)
        for j, joint in enumerate(model.joints):
            for slot in layout.tracked(joint.name)[:1]:
                tracked[:, slot], rate[:, slot] = Y[:, j], Y[:, self.n + j]
        return z, tracked, rate


def fill_bodies(z, tracked, rate, pos, vel, ang, spin, model: Model, layout) -> None:
    """Write every body's part of HWP's unknowns into z (m, nz) and its tracked slot into
    ``tracked``, ``rate`` (m, n_tracked), from the bodies' centres, velocities (m, n_b, 2),
    orientations and spins (m, n_b): ξ = (x, y, d_x, d_y), ρ = (m ẋ, m ẏ, J ḋ_x, J ḋ_y),
    d = (cos φ, sin φ), ḋ = φ̇ d⊥; tracked φ, φ̇. The bodies' multiplier slots are left
    alone (the references do not compute the director's multipliers)."""
    for b, body in enumerate(model.bodies):
        xi, rho = (list(s) for s in layout.coordinates(body.name))
        if not isinstance(body, RigidBody):  # a point mass: ξ = r, ρ = m ṙ
            z[:, xi], z[:, rho] = pos[:, b], body.mass * vel[:, b]
            continue
        d = np.stack([np.cos(ang[:, b]), np.sin(ang[:, b])], axis=-1)
        ddot = spin[:, b, None] * rot90(d)
        z[:, xi] = np.concatenate([pos[:, b], d], axis=-1)
        z[:, rho] = np.concatenate([body.mass * vel[:, b], body.inertia * ddot], axis=-1)
        for slot in layout.tracked(body.name)[:1]:
            tracked[:, slot], rate[:, slot] = ang[:, b], spin[:, b]


def in_file(model: Model, problems: list) -> list:
    """The problems, named by the model's file (``FILE: key.path: …``, not ``<input>``)."""
    return [p if p.file else dataclasses.replace(p, file=model.source_path) for p in problems]


def format2_problems(model: Model, joints: tuple, noun: str, point_masses=False) -> list:
    """What a format-2 reference does not model in ``model``: a body that is not a rigid
    body (unless ``point_masses``: the DAE models them), a joint not of the types ``joints``
    (``noun`` says which), force elements."""
    problems = []
    for b in model.bodies:
        if not isinstance(b, RigidBody) and not point_masses:
            problems.append(Problem(
                f"body {b.name!r} is a {b.type} in a model with rigid bodies",
                "the reference integrates trees of rigid bodies on hinges, or (format 1) of "
                "point masses on rods, not both yet: run this model with --method hwp",
                path=f"bodies.{b.name}"))
    for jt in model.joints:
        if not isinstance(jt, joints):
            problems.append(Problem(
                f"joint {jt.name!r} is a {jt.type} in a model with rigid bodies",
                f"the reference models {noun} only: run this model with --method hwp",
                path=f"joints.{jt.name}"))
    return problems  # force elements: mbsim.kernels.rigid_forces


def rigid_tree(model: Model) -> RigidTree:
    """Describe ``model`` as an open tree of rigid bodies on hinges; raise
    :class:`MbsimError` when it is not one the reference can integrate, or when its initial
    state is not consistent (§12: φ_c = φ_p + θ, and the centres of mass and their velocities
    from the hinges)."""
    problems = format2_problems(model, (Revolute,), "hinges at points")
    if problems:
        raise MbsimError(in_file(model, problems))
    n = len(model.joints)
    parent, child_body, problems, orphans = joint_parents(model)
    base = np.zeros((n, 2))
    for j, jt in enumerate(model.joints):
        if j in orphans:
            problems.append(Problem(
                f"parent body {jt.parent!r} is not the child of an earlier joint",
                "the reference needs every rigid body hung from ground by a chain of hinges, "
                "joints ordered from ground outwards", path=f"joints.{jt.name}"))
        else:  # parents first: a parent's base is known
            base[j] = jt.parent_point if jt.parent == GROUND else base[parent[j]]
    held = {jt.child for jt in model.joints}
    for b in model.bodies:
        if b.name not in held:
            problems.append(Problem(
                f"body {b.name!r} hangs from no joint",
                "the reference integrates rigid bodies hung from ground by hinges only: run "
                "this model with --method hwp", path=f"bodies.{b.name}"))
    if problems:
        raise MbsimError(in_file(model, problems))
    path = np.zeros((n, n))
    v = np.zeros((n, n, 2))
    for k in range(n):
        path[k, k] = 1.0
        v[k, k] = -np.asarray(model.joints[k].child_point, float)
        below, i = k, parent[k]
        while i >= 0:  # walk up: body i's outbound point is joint `below`'s parent_point
            path[k, i] = 1.0
            v[k, i] = (np.asarray(model.joints[below].parent_point, float)
                       - np.asarray(model.joints[i].child_point, float))
            below, i = i, parent[i]
    bodies = [model.bodies[b] for b in child_body]
    from mbsim.kernels.rigid_forces import applied

    tree = RigidTree(parent=parent, child_body=child_body, path=path, v=v, base=base,
                     mass=np.array([b.mass for b in bodies], float),
                     inertia=np.array([b.inertia for b in bodies], float),
                     gravity=np.asarray(model.gravity, float), offset=np.zeros(n),
                     n_bodies=len(model.bodies), applied=applied(model))
    return _with_offset(tree, model)


def _with_offset(tree: RigidTree, model: Model) -> RigidTree:
    """Check the initial state's body form against its joint form; keep the orientations'
    whole turns (φ_k − Σ θ on the path) as ``offset``."""
    ini = model.initial
    n = tree.n
    theta, rate = np.asarray(ini.angle, float), np.asarray(ini.rate, float)
    phi, _ = tree.absolute(theta, rate)
    offset = np.zeros(n)
    if len(ini.orientation):
        given = np.asarray(ini.orientation, float)[tree.child_body]
        turns = np.round((given - phi) / (2 * math.pi))
        offset = 2 * math.pi * turns
        bad = np.abs(given - phi - offset) > CONSISTENT * (1 + np.abs(given))
        if np.any(bad):
            k = int(np.flatnonzero(bad)[0])
            name = model.bodies[tree.child_body[k]].name
            raise MbsimError(Problem(
                f"body {name!r}: its orientation {given[k]!r} rad is not the sum of the "
                f"joint angles on its path ({phi[k]!r} rad) up to whole turns",
                "give a consistent initial state (φ_child = φ_parent + θ)",
                path=f"initial.{name}"))
    tree = RigidTree(**{**tree.__dict__, "offset": offset})
    y0 = np.concatenate([theta, rate])
    pos, vel, _a, spin = tree.bodies(y0)
    scale = 1 + float(np.abs(pos).max(initial=0.0))
    vscale = 1 + float(np.abs(vel).max(initial=0.0))
    checks = [(np.asarray(ini.position, float), pos, scale, "position"),
              (np.asarray(ini.velocity, float), vel, vscale, "velocity")]
    if len(ini.spin):
        checks.append((np.asarray(ini.spin, float), spin, vscale, "spin"))
    for given, mine, s, what in checks:
        if given.shape == mine.shape and np.abs(given - mine).max(initial=0.0) > CONSISTENT * s:
            b = int(np.unravel_index(np.argmax(np.abs(given - mine)), given.shape)[0])
            name = model.bodies[b].name
            raise MbsimError(Problem(
                f"body {name!r}: its initial {what} {given[b].tolist()!r} is not the one the "
                f"joint angles and rates give ({mine[b].tolist()!r})",
                "give a consistent initial state (r_c = P − R(φ_c) p_child, "
                "v_c = v_P − ω_c × R(φ_c) p_child)", path=f"initial.{name}"))
    return tree
