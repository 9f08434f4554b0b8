r"""The reference for closed loops and sliders: an index-1 DAE in absolute coordinates.

Derivation: ``docs/derivation.md`` §13. Every rigid body has the absolute coordinates
q_b = (x, y, φ) (centre of mass and orientation, φ counter-clockwise from the scene's x
axis), M = diag(m, m, J) and the force F = (m g, 0). Every joint adds constraint rows
Φ(q) = 0 with the analytic Jacobian G = ∂Φ/∂q and γ = −Ġ q̇, and each right-hand side
solves the saddle system

.. math:: \begin{bmatrix} M & G^T \\ G & 0 \end{bmatrix}
          \begin{bmatrix} \ddot q \\ λ \end{bmatrix} = \begin{bmatrix} F \\ γ \end{bmatrix}
          \qquad (M \ddot q = F + G^T λ).

The formulation is deliberately not HWP's (natural coordinates, a director per body, the
constraints at the step's end): angles instead of directors, accelerations instead of a
discrete weak form, no projection. So it checks HWP on any format-2 scene — closed loops
(four-bar, slider-crank) and prismatic joints — where :mod:`mbsim.kernels.tree_rigid` (an open
tree of hinges in joint angles) cannot. Positions and velocities are *not* projected back on
the constraints: they drift at the integrator's tolerance, and the marcher reports that drift
(:meth:`RigidDae.violation`) as the run's constraint violation.

Rows per joint (P = r + R(φ)(a, b) a body point; ground: r = 0, φ = 0)
------------------------------------------------------------------------
* :class:`~mbsim.model.types.Revolute`: Φ = P_child − P_parent (2 rows); λ is the force of
  the hinge on its child (N).
* :class:`~mbsim.model.types.Prismatic`: with u = R(φ_p) axis, n = u⊥ and O = r_p +
  R(φ_p) parent_point, Φ₁ = n·(P_child − O) (λ₁ the normal force on the child along n, N);
  a slider (``locked``) also Φ₂ = sin(φ_c − φ_p − angle) (λ₂ ≈ the torque on the child,
  N m). A pin-slot has row 1 only.

Plain NumPy, vectorised over the joints of each type (index arrays built once) and over any
leading sample axes; no numba (the scenes are small; one function serves the right-hand
side and the stored samples).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mbsim.errors import MbsimError, Problem
from mbsim.kernels.tree_rigid import fill_bodies, format2_problems, in_file, rot90
from mbsim.model.tree import loop_closures
from mbsim.model.types import GROUND, Model, Prismatic, Revolute

__all__ = ["RigidDae", "rigid_dae", "needs_dae"]

CONSISTENT = 1e-9  # relative tolerance of the initial state's consistency check
SINGULAR = 1e-10  # smallest singular value of G M^-1/2 (relative) the DAE accepts at t_start


def needs_dae(model: Model) -> bool:
    """True when a format-2 model has a joint that closes a loop or a prismatic joint: the
    open-tree reference (:mod:`mbsim.kernels.tree_rigid`) cannot integrate it, the DAE can."""
    return bool(loop_closures(model)) or any(isinstance(j, Prismatic) for j in model.joints)


def _rotate(phi: np.ndarray, a: np.ndarray) -> np.ndarray:
    """R(φ_k) a_k for angles φ (…, k) and body-frame vectors a (k, 2): (…, k, 2)."""
    c, s = np.cos(phi), np.sin(phi)
    return np.stack([c * a[:, 0] - s * a[:, 1], s * a[:, 0] + c * a[:, 1]], axis=-1)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1]


@dataclass(frozen=True)
class _Joints:
    """One joint type's instances as arrays: model index, child and parent body (n_b for
    ground, a phantom body at rest at the origin), the child's point, the parent's point
    (the scene point for ground) and the first constraint row."""

    index: np.ndarray  # (k,) int64, into model.joints
    child: np.ndarray  # (k,) int64
    parent: np.ndarray  # (k,) int64, n_bodies for ground
    child_point: np.ndarray  # (k, 2) m
    parent_point: np.ndarray  # (k, 2) m
    row: np.ndarray  # (k,) int64

    def ends(self, r, phi, omega, rdot):
        """The child's arm R(φ_c) a_c, the parent's arm R(φ_p) b_p and the gap
        e = P_c − P_p with its rate ė (…, k, 2), and φ, ω of both ends (…, k)."""
        c, p = self.child, self.parent
        arm_c = _rotate(phi[..., c], self.child_point)
        arm_p = _rotate(phi[..., p], self.parent_point)
        e = r[..., c, :] + arm_c - r[..., p, :] - arm_p
        edot = (rdot[..., c, :] + omega[..., c, None] * rot90(arm_c)
                - rdot[..., p, :] - omega[..., p, None] * rot90(arm_p))
        return arm_c, arm_p, e, edot


@dataclass(frozen=True)
class RigidDae:
    """The DAE of a format-2 scene (see the module docstring). The state is
    y = [q (3 n_b), q̇ (3 n_b)], q_b = (x, y, φ) in the model's body order."""

    n_bodies: int
    mass: np.ndarray  # (n_b,) kg
    inertia: np.ndarray  # (n_b,) kg m²
    gravity: np.ndarray  # (2,) m/s²
    n_joints: int
    n_rows: int  # constraint rows
    hinges: _Joints  # Revolute
    slides: _Joints  # Prismatic
    axis: np.ndarray  # (k_s, 2) unit axis of each prismatic joint (parent frame)
    locked: np.ndarray  # (k_s,) bool: slider (a rotation row too) or pin-slot
    angle: np.ndarray  # (k_s,) rad: a slider's relative rotation
    row2: np.ndarray  # (k_s,) int64: a slider's rotation row (−1 for a pin-slot)
    reach: np.ndarray  # (k_s,) m: the child's farthest point, turning the rotation row into m
    offset: np.ndarray  # (n_joints,) rad: a hinge's relative angle minus φ_c − φ_p (whole turns)
    y0: np.ndarray  # (6 n_b,) the initial state
    entries: tuple  # (rows, cols) of G's nonzero entries, in the order _jacobian fills them

    @property
    def nq(self) -> int:
        return 3 * self.n_bodies

    def diagonal(self) -> np.ndarray:
        """M's diagonal (3 n_b,): (m, m, J) per body."""
        return np.stack([self.mass, self.mass, self.inertia], axis=-1).ravel()

    def lengths(self) -> np.ndarray:
        """The joints' arms |a|, |b| > 0 (m), for messages."""
        d = np.hypot(*np.concatenate([self.hinges.child_point, self.hinges.parent_point,
                                      self.slides.child_point, self.slides.parent_point]).T)
        return d[d > 0] if np.any(d > 0) else np.ones(1)

    # -- kinematics ---------------------------------------------------------------------
    def _bodies(self, y: np.ndarray):
        """r, φ, ω, ṙ of every body and of the ground phantom (index n_b), (…, n_b + 1, …)."""
        nb = self.n_bodies
        lead = y.shape[:-1]
        q = np.concatenate([y[..., :3 * nb].reshape(lead + (nb, 3)), np.zeros(lead + (1, 3))],
                           axis=-2)
        v = np.concatenate([y[..., 3 * nb:].reshape(lead + (nb, 3)), np.zeros(lead + (1, 3))],
                           axis=-2)
        return q[..., :2], q[..., 2], v[..., 2], v[..., :2]

    def _parts(self, y: np.ndarray):
        """Φ (…, n_rows), G's entries (…, n_entries) and γ (…, n_rows) at states y."""
        r, phi, omega, rdot = self._bodies(y)
        lead = y.shape[:-1]
        res = np.zeros(lead + (self.n_rows,))
        gamma = np.zeros_like(res)
        vals = []
        h = self.hinges
        if len(h.index):
            arm_c, arm_p, e, _ = h.ends(r, phi, omega, rdot)
            wc, wp = omega[..., h.child, None], omega[..., h.parent, None]
            res[..., h.row], res[..., h.row + 1] = e[..., 0], e[..., 1]
            g = arm_c * wc ** 2 - arm_p * wp ** 2  # γ = −Ġ q̇
            gamma[..., h.row], gamma[..., h.row + 1] = g[..., 0], g[..., 1]
            one = np.ones_like(e[..., 0])
            # row x: (1, 0, −a_cy | −1, 0, +a_py); row y: (0, 1, a_cx | 0, −1, −a_px)
            vals.append(np.stack([one, -arm_c[..., 1], -one, arm_p[..., 1],
                                  one, arm_c[..., 0], -one, -arm_p[..., 0]], axis=-1))
        s = self.slides
        if len(s.index):
            arm_c, arm_p, e, edot = s.ends(r, phi, omega, rdot)
            u = _rotate(phi[..., s.parent], self.axis)
            n = rot90(u)
            wc, wp = omega[..., s.child], omega[..., s.parent]
            res[..., s.row] = _dot(n, e)
            gamma[..., s.row] = (wp ** 2 * _dot(n, e) + 2 * wp * _dot(u, edot)
                                 + wc ** 2 * _dot(n, arm_c) - wp ** 2 * _dot(n, arm_p))
            delta = phi[..., s.child] - phi[..., s.parent] - self.angle
            cos = np.cos(delta)
            locked = self.row2 >= 0
            res[..., self.row2[locked]] = np.sin(delta[..., locked])
            gamma[..., self.row2[locked]] = (np.sin(delta) * (wc - wp) ** 2)[..., locked]
            row1 = np.stack([n[..., 0], n[..., 1], _dot(n, rot90(arm_c)),
                             -n[..., 0], -n[..., 1], -_dot(u, e) - _dot(n, rot90(arm_p))],
                            axis=-1)
            vals.append(row1)
            vals.append(np.stack([cos, -cos], axis=-1)[..., locked, :])
        flat = [v.reshape(lead + (-1,)) for v in vals]
        return res, (np.concatenate(flat, axis=-1) if flat else np.zeros(lead + (0,))), gamma

    def constraints(self, y: np.ndarray):
        """Φ (…, n_rows), G = ∂Φ/∂q (…, n_rows, 3 n_b) and γ = −Ġ q̇ (…, n_rows) at y."""
        res, vals, gamma = self._parts(y)
        rows, cols = self.entries
        G = np.zeros(y.shape[:-1] + (self.n_rows, 3 * self.n_bodies + 3))
        G[..., rows, cols] = vals  # within a row the columns differ: no sums needed
        return res, G[..., :3 * self.n_bodies], gamma

    def solve(self, y: np.ndarray):
        """q̈ (…, 3 n_b) and λ (…, n_rows) from the saddle system at states y."""
        _res, G, gamma = self.constraints(y)
        nq, nc = self.nq, self.n_rows
        lead = y.shape[:-1]
        A = np.zeros(lead + (nq + nc, nq + nc))
        A[..., np.arange(nq), np.arange(nq)] = self.diagonal()
        A[..., :nq, nq:] = np.swapaxes(G, -1, -2)
        A[..., nq:, :nq] = G
        b = np.zeros(lead + (nq + nc,))
        b[..., 0:nq:3] = self.mass * self.gravity[0]
        b[..., 1:nq:3] = self.mass * self.gravity[1]
        b[..., nq:] = gamma
        x = np.linalg.solve(A, b[..., None])[..., 0]
        return x[..., :nq], x[..., nq:]

    def rhs(self, y: np.ndarray) -> np.ndarray:
        """dy/dt = [q̇, q̈] at a state y (6 n_b,)."""
        qddot, _lam = self.solve(y)
        return np.concatenate([y[self.nq:], qddot])

    def violation(self, Y: np.ndarray) -> np.ndarray:
        """The largest constraint violation (m) at states Y (…): |Φ| of the position rows,
        and a slider's |sin(φ_c − φ_p − angle)| times its child's reach (how far its
        farthest point is off)."""
        res, _v, _g = self._parts(Y)
        gap = np.abs(res)
        locked = self.row2 >= 0
        gap[..., self.row2[locked]] *= self.reach[locked]
        return gap.max(axis=-1, initial=0.0)

    # -- outputs ------------------------------------------------------------------------
    def bodies(self, Y: np.ndarray):
        """Every body's ``(r, ṙ, φ, φ̇)`` in the model's body order: (…, n_b, 2) and (…, n_b)."""
        r, phi, omega, rdot = self._bodies(Y)
        nb = self.n_bodies
        return r[..., :nb, :], rdot[..., :nb, :], phi[..., :nb], omega[..., :nb]

    def coordinates(self, Y: np.ndarray):
        """The joints' coordinates and rates (…, n_joints, 2): a hinge's relative angle
        φ_c − φ_p (continuous, with the whole turns of the initial state) and nothing;
        a prismatic joint's displacement s = u·(P_c − O) and its relative angle φ_c − φ_p."""
        r, phi, omega, rdot = self._bodies(Y)
        lead = Y.shape[:-1]
        coord = np.zeros(lead + (self.n_joints, 2))
        rate = np.zeros_like(coord)
        for j, kind in ((self.hinges, 0), (self.slides, 1)):
            if not len(j.index):
                continue
            rel = phi[..., j.child] - phi[..., j.parent] + self.offset[j.index]
            relrate = omega[..., j.child] - omega[..., j.parent]
            if kind == 0:
                coord[..., j.index, 0], rate[..., j.index, 0] = rel, relrate
                continue
            _ac, _ap, e, edot = j.ends(r, phi, omega, rdot)
            u = _rotate(phi[..., j.parent], self.axis)
            wp = omega[..., j.parent]
            coord[..., j.index, 0] = _dot(u, e)
            rate[..., j.index, 0] = wp * _dot(rot90(u), e) + _dot(u, edot)
            coord[..., j.index, 1], rate[..., j.index, 1] = rel, relrate
        return coord, rate

    def energy(self, Y: np.ndarray):
        """Kinetic, potential (−Σ m g·r) and total energy (…) at states Y (J)."""
        r, rdot, _phi, omega = self.bodies(Y)
        kinetic = 0.5 * (np.einsum("k,...kx,...kx->...", self.mass, rdot, rdot)
                         + np.einsum("k,...k->...", self.inertia, omega ** 2))
        potential = -np.einsum("k,...kx,x->...", self.mass, r, self.gravity)
        return kinetic, potential, kinetic + potential

    def unknowns(self, Y: np.ndarray, lam: np.ndarray, model: Model, layout):
        """HWP's unknowns z (m, nz) and tracked coordinates and rates (m, n_tracked) at
        states Y (m, 6 n_b) with multipliers λ (m, n_rows), in ``layout``'s slots: the bodies'
        as :func:`mbsim.kernels.tree_rigid.fill_bodies` (their own multipliers NaN); a joint's
        λ slots its rows' λ (a pin-slot's second slot, if it has one, 0), its μ slots 0; a
        hinge's tracked slot its relative angle, a prismatic joint's two [s, relative
        angle]."""
        m = len(Y)
        z = np.full((m, layout.nz), np.nan)
        tracked = np.zeros((m, layout.n_tracked))
        rate = np.zeros_like(tracked)
        fill_bodies(z, tracked, rate, *self.bodies(Y), model, layout)
        coord, crate = self.coordinates(Y)
        rows = self.joint_rows()
        for j, joint in enumerate(model.joints):
            lslots, mslots = layout.constraint_slots(joint.name)
            z[:, list(lslots)] = 0.0
            z[:, list(mslots)] = 0.0
            mine = rows[j][:len(lslots)]
            z[:, list(lslots[:len(mine)])] = lam[:, mine]
            for k, slot in enumerate(layout.tracked(joint.name)[:2]):
                tracked[:, slot], rate[:, slot] = coord[:, j, k], crate[:, j, k]
        return z, tracked, rate

    def joint_rows(self) -> list[list[int]]:
        """Each joint's constraint rows, model order."""
        rows: list[list[int]] = [[] for _ in range(self.n_joints)]
        for j, r in zip(self.hinges.index, self.hinges.row):
            rows[j] = [int(r), int(r) + 1]
        for j, r, r2 in zip(self.slides.index, self.slides.row, self.row2):
            rows[j] = [int(r)] + ([int(r2)] if r2 >= 0 else [])
        return rows


def _entries(hinges: _Joints, slides: _Joints, row2: np.ndarray) -> tuple:
    """The (row, column) of every entry :meth:`RigidDae._parts` produces, in its order."""
    rows, cols = [], []
    for c, p, r in zip(hinges.child, hinges.parent, hinges.row):
        rows += [r, r, r, r, r + 1, r + 1, r + 1, r + 1]
        cols += [3 * c, 3 * c + 2, 3 * p, 3 * p + 2, 3 * c + 1, 3 * c + 2, 3 * p + 1, 3 * p + 2]
    for c, p, r in zip(slides.child, slides.parent, slides.row):
        rows += [r] * 6
        cols += [3 * c, 3 * c + 1, 3 * c + 2, 3 * p, 3 * p + 1, 3 * p + 2]
    for c, p, r in zip(slides.child, slides.parent, row2):
        if r >= 0:
            rows += [r, r]
            cols += [3 * c + 2, 3 * p + 2]
    return np.array(rows, dtype=np.int64), np.array(cols, dtype=np.int64)


def _farthest(body) -> float:
    """The distance of a body's farthest named point from its centre, at least
    sqrt(J/m) (its radius of gyration) (m)."""
    pts = [math.hypot(*p) for _n, p in body.points]
    gyration = math.sqrt(body.inertia / body.mass) if body.mass > 0 else 0.0
    return max(pts + [gyration]) or 1.0


def rigid_dae(model: Model) -> RigidDae:
    """The DAE of a format-2 ``model`` (rigid bodies on hinges and prismatic joints, loops
    allowed); raise :class:`MbsimError` for what it does not model, an initial state that
    does not satisfy the constraints, or constraints that are dependent at the start."""
    problems = format2_problems(model, (Revolute, Prismatic), "hinges and prismatic joints")
    nb = len(model.bodies)
    index = {b.name: i for i, b in enumerate(model.bodies)}
    for jt in model.joints:
        if jt.child == jt.parent:
            problems.append(Problem(f"joint {jt.name!r} joins body {jt.child!r} to itself",
                                    "give it another parent", path=f"joints.{jt.name}"))
    if problems:
        raise MbsimError(in_file(model, problems))
    row = 0
    kinds = {Revolute: [], Prismatic: []}
    for j, jt in enumerate(model.joints):
        kinds[type(jt)].append((j, jt, row))
        row += 2 if isinstance(jt, Revolute) else 1
    n_rows_1 = row

    def table(items) -> _Joints:
        return _Joints(
            index=np.array([j for j, _jt, _r in items], dtype=np.int64),
            child=np.array([index[jt.child] for _j, jt, _r in items], dtype=np.int64),
            parent=np.array([nb if jt.parent == GROUND else index[jt.parent]
                             for _j, jt, _r in items], dtype=np.int64),
            child_point=np.array([jt.child_point for _j, jt, _r in items],
                                 float).reshape(-1, 2),
            parent_point=np.array([jt.parent_point for _j, jt, _r in items],
                                  float).reshape(-1, 2),
            row=np.array([r for _j, _jt, r in items], dtype=np.int64))

    hinges, slides = table(kinds[Revolute]), table(kinds[Prismatic])
    prism = [jt for _j, jt, _r in kinds[Prismatic]]
    axis = np.array([jt.axis for jt in prism], float).reshape(-1, 2)
    norm = np.hypot(axis[:, 0], axis[:, 1])
    for jt, a in zip(prism, norm):
        if not a > 0:
            raise MbsimError(in_file(model, [Problem(
                f"joint {jt.name!r}: its axis {jt.axis!r} has no direction",
                "give a nonzero axis, e.g. [1, 0]", path=f"joints.{jt.name}.axis")]))
    axis = axis / norm[:, None] if len(axis) else axis
    locked = np.array([jt.locked for jt in prism], dtype=bool)
    row2 = np.full(len(prism), -1, dtype=np.int64)
    row2[locked] = n_rows_1 + np.arange(int(locked.sum()))
    ini = model.initial
    q0 = np.zeros((nb, 3))
    v0 = np.zeros((nb, 3))
    q0[:, :2] = np.asarray(ini.position, float).reshape(nb, 2)
    v0[:, :2] = np.asarray(ini.velocity, float).reshape(nb, 2)
    q0[:, 2] = np.asarray(ini.orientation, float).reshape(nb)
    v0[:, 2] = np.asarray(ini.spin, float).reshape(nb)
    dae = RigidDae(
        n_bodies=nb, mass=np.array([b.mass for b in model.bodies], float),
        inertia=np.array([b.inertia for b in model.bodies], float),
        gravity=np.asarray(model.gravity, float), n_joints=len(model.joints),
        n_rows=n_rows_1 + int(locked.sum()), hinges=hinges, slides=slides, axis=axis,
        locked=locked, angle=np.array([jt.angle for jt in prism], float), row2=row2,
        reach=np.array([_farthest(model.bodies[index[jt.child]]) for jt in prism], float),
        offset=np.zeros(len(model.joints)),
        y0=np.concatenate([q0.ravel(), v0.ravel()]), entries=_entries(hinges, slides, row2))
    return _checked(dae, model)


def _checked(dae: RigidDae, model: Model) -> RigidDae:
    """Check the initial state against the constraints (Φ = 0, G q̇ = 0, a slider's
    relative rotation at its angle, not half a turn off) and G's rank; keep the hinges'
    whole turns (the model's relative angle minus φ_c − φ_p) as ``offset``."""
    y0 = dae.y0
    res, G, _g = dae.constraints(y0)
    pos, vel, phi, spin = dae.bodies(y0)
    scale = 1 + float(np.abs(pos).max(initial=0.0))
    vscale = 1 + float(np.abs(vel).max(initial=0.0)) + float(np.abs(spin).max(initial=0.0))
    rates = G @ y0[dae.nq:]
    rows = dae.joint_rows()
    ini = model.initial
    problems = []
    offset = np.zeros(dae.n_joints)
    for j, jt in enumerate(model.joints):
        where = f"joints.{jt.name}"
        gap, slip = np.abs(res[rows[j]]).max(), np.abs(rates[rows[j]]).max()
        if gap > CONSISTENT * scale or slip > CONSISTENT * vscale:
            problems.append(Problem(
                f"the initial state does not satisfy joint {jt.name!r} (position gap "
                f"{gap:.3g}, rate {slip:.3g})",
                "give a consistent initial state (the loader makes one from a model file: "
                "run it from its YAML)", path=where))
            continue
        pc = phi[model.body_index(jt.child)]
        pp = 0.0 if jt.parent == GROUND else phi[model.body_index(jt.parent)]
        if isinstance(jt, Revolute) and len(ini.angle) == dae.n_joints:
            turns = round((ini.angle[j] - (pc - pp)) / (2 * math.pi))
            offset[j] = 2 * math.pi * turns
            if abs(ini.angle[j] - (pc - pp) - offset[j]) > CONSISTENT * (1 + abs(ini.angle[j])):
                problems.append(Problem(
                    f"joint {jt.name!r}: its angle {ini.angle[j]!r} rad is not the child's "
                    f"orientation minus the parent's ({pc - pp!r} rad) up to whole turns",
                    "give a consistent initial state (φ_child = φ_parent + θ)", path=where))
        if isinstance(jt, Prismatic) and jt.locked and math.cos(pc - pp - jt.angle) < 0:
            problems.append(Problem(
                f"slider {jt.name!r}: the child's rotation relative to the parent is "
                f"{pc - pp!r} rad, half a turn from its angle {jt.angle!r} rad",
                "give a consistent initial state (φ_child = φ_parent + angle)", path=where))
    if problems:
        raise MbsimError(in_file(model, problems))
    if dae.n_rows:
        w = np.sqrt(dae.diagonal())
        sv = np.linalg.svd(G / np.where(w > 0, w, 1.0), compute_uv=False)
        if dae.n_rows > dae.nq or sv[-1] <= SINGULAR * sv[0]:
            raise MbsimError(in_file(model, [Problem(
                f"the joints' {dae.n_rows} constraints are dependent at the initial state "
                "(a redundant joint, or a linkage at a dead point): the DAE's saddle system "
                "is singular", "remove the redundant joint or start away from the dead point",
                path="joints")]))
    return RigidDae(**{**dae.__dict__, "offset": offset})
