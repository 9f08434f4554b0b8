r"""The reference for closed loops and sliders: an index-1 DAE in absolute coordinates.

Derivation: ``docs/derivation.md`` §14. Every rigid body has the absolute coordinates
q_b = (x, y, φ) (centre of mass and orientation, φ counter-clockwise from the scene's x
axis), M = diag(m, m, J) and the force F = (m g, 0). Every joint adds constraint rows
Φ(q) = 0 with the analytic Jacobian G = ∂Φ/∂q and γ = −Ġ q̇, and each right-hand side
solves the saddle system

.. math:: \begin{bmatrix} M & G^T \\ G & 0 \end{bmatrix}
          \begin{bmatrix} \ddot q \\ -λ \end{bmatrix} = \begin{bmatrix} F \\ γ \end{bmatrix}
          \qquad (M \ddot q = F + G^T λ:\ λ \text{ the joints' forces on their children}).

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
* A rod (a ``Prismatic`` with a ``rod_length`` L): Φ = (|e|² − L²)/(2L), e = P_c − P_p
  (≈ |e| − L, in m), G = eᵀ/L ∂e/∂q, γ = (φ̇_c² e·R_c a − φ̇_p² e·R_p b − |ė|²)/L; its λ is
  the tension-like multiplier, the force on the child λ e/L.
* A pin (a hinge with a point-mass end, a ``Prismatic`` with ``fixed`` and not ``locked``):
  as a hinge, Φ = P_child − P_parent. A point mass is a body (x, y, φ) with a placeholder
  inertia whose φ no row touches (its points are its centre): it stays at 0
  (``docs/derivation.md`` §15).

Plain NumPy, vectorised over the joints of each type (index arrays built once) and over any
leading sample axes; no numba (the scenes are small; one function serves the right-hand
side and the stored samples).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mbsim.errors import MbsimError, Problem
from mbsim.kernels.tree_rigid import fill_bodies, format2_problems, in_file
from mbsim.model.tree import loop_closures
from mbsim.model.types import GROUND, Model, Prismatic, Revolute

__all__ = ["RigidDae", "rigid_dae", "needs_dae"]

CONSISTENT = 1e-9  # relative tolerance of the initial state's consistency check
SINGULAR = 1e-10  # smallest singular value of G M^-1/2 (relative) the DAE accepts at t_start


PLACEHOLDER = 1.0  # kg m²: a point mass's inertia about its decoupled φ


def is_pin(jt) -> bool:
    """A hinge with a point-mass end, which the model writes as a prismatic joint held on
    two perpendicular lines (``fixed``, not ``locked``)."""
    return isinstance(jt, Prismatic) and jt.fixed and not jt.locked


def needs_dae(model: Model) -> bool:
    """True when a format-2 model has a joint that closes a loop or a prismatic joint: the
    open-tree reference (:mod:`mbsim.kernels.tree_rigid`) cannot integrate it, the DAE can."""
    return bool(loop_closures(model)) or any(isinstance(j, Prismatic) for j in model.joints)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a·b of plane vectors written as complex numbers x + i y."""
    return a.real * b.real + a.imag * b.imag


@dataclass(frozen=True)
class _Joints:
    """One joint type's instances as arrays: model index, child and parent body (n_b for
    ground, a phantom body at rest at the origin), the child's point and the parent's point
    (the scene point for ground) as complex numbers a + i b, and the first constraint row."""

    index: np.ndarray  # (k,) int64, into model.joints
    child: np.ndarray  # (k,) int64
    parent: np.ndarray  # (k,) int64, n_bodies for ground
    child_point: np.ndarray  # (k,) complex, m
    parent_point: np.ndarray  # (k,) complex, m
    row: np.ndarray  # (k,) int64

    def ends(self, r, turn, omega, rdot):
        """The child's arm R(φ_c) a_c, the parent's arm R(φ_p) b_p and the gap
        e = P_c − P_p with its rate ė (…, k), complex; from the bodies' centres r,
        e^{iφ} ``turn``, ω and ṙ (…, n_b + 1)."""
        c, p = self.child, self.parent
        arm_c = turn[..., c] * self.child_point
        arm_p = turn[..., p] * self.parent_point
        e = r[..., c] + arm_c - r[..., p] - arm_p
        edot = rdot[..., c] + 1j * (omega[..., c] * arm_c) - rdot[..., p] \
            - 1j * (omega[..., p] * arm_p)
        return arm_c, arm_p, e, edot


@dataclass(frozen=True)
class RigidDae:
    """The DAE of a format-2 scene (see the module docstring). The state is
    y = [q (3 n_b), q̇ (3 n_b)], q_b = (x, y, φ) in the model's body order. Plane vectors
    are complex numbers x + i y inside (R(φ) a = e^{iφ} a, a⊥ = i a: one NumPy operation
    where components would take two, which is most of a right-hand side's cost)."""

    n_bodies: int
    mass: np.ndarray  # (n_b,) kg
    inertia: np.ndarray  # (n_b,) kg m²
    gravity: np.ndarray  # (2,) m/s²
    n_joints: int
    n_rows: int  # constraint rows
    hinges: _Joints  # Revolute
    slides: _Joints  # Prismatic
    rods: _Joints  # a rod (Prismatic with a rod_length): one row (|e|² − L²)/(2L)
    rod_length: np.ndarray  # (k_r,) m
    axis: np.ndarray  # (k_s,) complex: unit axis of each prismatic joint (parent frame)
    locked: np.ndarray  # (k_s,) bool: slider (a rotation row too) or pin-slot
    angle: np.ndarray  # (k_s,) rad: a slider's relative rotation
    row2: np.ndarray  # (k_s,) int64: a slider's rotation row (−1 for a pin-slot)
    row3: np.ndarray  # (k_s,) int64: a weld's row along the axis (−1 for the others)
    reach: np.ndarray  # (k_s,) m: the child's farthest point, turning the rotation row into m
    offset: np.ndarray  # (n_joints,) rad: a hinge's relative angle minus φ_c − φ_p (whole turns)
    pins: np.ndarray  # (k_h,) bool: a hinge row pair that is a pin (a point-mass end)
    y0: np.ndarray  # (6 n_b,) the initial state
    fixed: np.ndarray  # (n_rows, 3 n_b + 3): G's constant entries (the ±1 of the centres)
    entries: tuple  # (rows, cols) of G's other entries, in the order _parts gives them
    saddle: np.ndarray  # (3 n_b + n_rows,)²: the saddle matrix with M = diag(m, m, J) only
    load: np.ndarray  # (3 n_b + n_rows,): [F; 0], F = (m g_x, m g_y, 0) per body
    # the force elements (mbsim.kernels.rigid_forces.Applied), or None; with them the state
    # is [q, q̇, W], W the work they dissipated (derivation §17)
    applied: object = None

    @property
    def nq(self) -> int:
        return 3 * self.n_bodies

    def diagonal(self) -> np.ndarray:
        """M's diagonal (3 n_b,): (m, m, J) per body."""
        return np.stack([self.mass, self.mass, self.inertia], axis=-1).ravel()

    def lengths(self) -> np.ndarray:
        """The joints' arms |a|, |b| > 0 (m), for messages."""
        d = np.abs(np.concatenate([self.hinges.child_point, self.hinges.parent_point,
                                   self.slides.child_point, self.slides.parent_point,
                                   self.rods.child_point, self.rods.parent_point,
                                   self.rod_length + 0j]))
        return d[d > 0] if np.any(d > 0) else np.ones(1)

    # -- kinematics ---------------------------------------------------------------------
    def _bodies(self, y: np.ndarray):
        """Centres r (complex), φ, ω and ṙ (complex) of every body and of the ground
        phantom (index n_b, at rest at the origin), (…, n_b + 1)."""
        nb = self.n_bodies
        q = y[..., :3 * nb].reshape(y.shape[:-1] + (nb, 3))
        v = y[..., 3 * nb:6 * nb].reshape(y.shape[:-1] + (nb, 3))
        r, rdot = (np.zeros(y.shape[:-1] + (nb + 1,), complex) for _ in range(2))
        phi, omega = (np.zeros(y.shape[:-1] + (nb + 1,)) for _ in range(2))
        r.real[..., :nb], r.imag[..., :nb], phi[..., :nb] = q[..., 0], q[..., 1], q[..., 2]
        rdot.real[..., :nb], rdot.imag[..., :nb], omega[..., :nb] = v[..., 0], v[..., 1], v[..., 2]
        return r, phi, omega, rdot

    def _parts(self, y: np.ndarray):
        """Φ (…, n_rows), G's varying entries (…, n_entries) and γ (…, n_rows) at y."""
        r, phi, omega, rdot = self._bodies(y)
        turn = np.exp(1j * phi)
        lead = y.shape[:-1]
        res = np.zeros(lead + (self.n_rows,))
        gamma = np.zeros_like(res)
        vals = []
        h = self.hinges
        if len(h.index):
            arm_c, arm_p, e, _ = h.ends(r, turn, omega, rdot)
            res[..., h.row], res[..., h.row + 1] = e.real, e.imag
            g = arm_c * omega[..., h.child] ** 2 - arm_p * omega[..., h.parent] ** 2
            gamma[..., h.row], gamma[..., h.row + 1] = g.real, g.imag  # γ = −Ġ q̇
            # the φ columns: ∂P/∂φ = i R a, so (−a_y, a_x) of the child's arm, minus the parent's
            vals += [-arm_c.imag, arm_c.real, arm_p.imag, -arm_p.real]
        s = self.slides
        if len(s.index):
            arm_c, arm_p, e, edot = s.ends(r, turn, omega, rdot)
            u = turn[..., s.parent] * self.axis
            n = 1j * u
            wc, wp = omega[..., s.child], omega[..., s.parent]
            ne = _dot(n, e)
            res[..., s.row] = ne
            gamma[..., s.row] = (wp ** 2 * (ne - _dot(n, arm_p)) + 2 * wp * _dot(u, edot)
                                 + wc ** 2 * _dot(n, arm_c))
            # n·(i R a_c) = u·R a_c; ∂Φ₁/∂φ_p = ∂n/∂φ_p·e − n·(i R b_p) = −u·(e + R b_p)
            vals += [n.real, n.imag, _dot(u, arm_c), -n.real, -n.imag, -_dot(u, e + arm_p)]
            locked = self.row2 >= 0
            if np.any(locked):
                delta = (phi[..., s.child] - phi[..., s.parent] - self.angle)[..., locked]
                res[..., self.row2[locked]] = np.sin(delta)
                gamma[..., self.row2[locked]] = np.sin(delta) * ((wc - wp)[..., locked]) ** 2
                cos = np.cos(delta)
                vals += [cos, -cos]
            held = self.row3 >= 0
            if np.any(held):  # a weld: Φ₃ = u·(P_c − O), as Φ₁ with u for n
                uh, nh, eh = u[..., held], n[..., held], e[..., held]
                res[..., self.row3[held]] = _dot(uh, eh)
                gamma[..., self.row3[held]] = (
                    wp[..., held] ** 2 * (_dot(uh, eh) - _dot(uh, arm_p[..., held]))
                    - 2 * wp[..., held] * _dot(nh, edot[..., held])
                    + wc[..., held] ** 2 * _dot(uh, arm_c[..., held]))
                vals += [uh.real, uh.imag, -_dot(nh, arm_c[..., held]), -uh.real, -uh.imag,
                         _dot(nh, eh + arm_p[..., held])]
        k = self.rods
        if len(k.index):  # Φ = (|e|² − L²)/(2L): G = eᵀ/L ∂e/∂q, γ = (ω_c² e·R_c a
            arm_c, arm_p, e, edot = k.ends(r, turn, omega, rdot)  # − ω_p² e·R_p b − |ė|²)/L
            ell = self.rod_length
            res[..., k.row] = (_dot(e, e) - ell ** 2) / (2 * ell)
            gamma[..., k.row] = (omega[..., k.child] ** 2 * _dot(e, arm_c)
                                 - omega[..., k.parent] ** 2 * _dot(e, arm_p)
                                 - _dot(edot, edot)) / ell
            el = e / ell
            vals += [el.real, el.imag, _dot(el, 1j * arm_c), -el.real, -el.imag,
                     -_dot(el, 1j * arm_p)]
        flat = np.concatenate(vals, axis=-1) if vals else np.zeros(lead + (0,))
        return res, flat, gamma

    def constraints(self, y: np.ndarray):
        """Φ (…, n_rows), G = ∂Φ/∂q (…, n_rows, 3 n_b) and γ = −Ġ q̇ (…, n_rows) at y."""
        res, vals, gamma = self._parts(y)
        rows, cols = self.entries
        G = np.broadcast_to(self.fixed, y.shape[:-1] + self.fixed.shape).copy()
        G[..., rows, cols] = vals  # within a row the columns differ: no sums needed
        return res, G[..., :3 * self.n_bodies], gamma

    def solve(self, y: np.ndarray):
        """q̈ (…, 3 n_b) and λ (…, n_rows) from the saddle system at states y, with the sign
        convention M q̈ = F + Gᵀλ (so λ is the force on the child): the system solved is
        [[M, Gᵀ], [G, 0]] [q̈; −λ] = [F; γ]."""
        _res, G, gamma = self.constraints(y)
        nq = self.nq
        lead = y.shape[:-1]
        A = np.broadcast_to(self.saddle, lead + self.saddle.shape).copy()
        A[..., :nq, nq:] = np.swapaxes(G, -1, -2)
        A[..., nq:, :nq] = G
        b = np.broadcast_to(self.load, lead + self.load.shape).copy()
        b[..., nq:] = gamma
        if self.applied is not None:  # the force elements' generalised forces
            b[..., :nq] += self.applied_forces(y)[0].reshape(lead + (nq,))
        x = np.linalg.solve(A, b[..., None])[..., 0]
        return x[..., :nq], -x[..., nq:]

    def rhs(self, y: np.ndarray) -> np.ndarray:
        """dy/dt = [q̇, q̈] at a state y (6 n_b,)."""
        qddot, _lam = self.solve(y)
        if self.applied is None:
            return np.concatenate([y[self.nq:], qddot])
        return np.concatenate([y[self.nq:2 * self.nq], qddot, [self.applied_forces(y)[1]]])

    def applied_forces(self, y: np.ndarray):
        """The force elements' (Q_x, Q_y, Q_φ) per body (…, n_b, 3) and their power (…)
        at states y (:mod:`mbsim.kernels.rigid_forces`), a hinge's θ = φ_c − φ_p + its
        initial whole turns."""
        r, phi, omega, rdot = self._bodies(y)
        nb = self.n_bodies
        plane = lambda c: np.stack([c.real, c.imag], axis=-1)[..., :nb, :]  # noqa: E731
        theta = np.zeros(y.shape[:-1] + (self.n_joints,))
        rate = np.zeros_like(theta)
        h = self.hinges
        if len(h.index):
            theta[..., h.index] = phi[..., h.child] - phi[..., h.parent] + self.offset[h.index]
            rate[..., h.index] = omega[..., h.child] - omega[..., h.parent]
        return self.applied.forces(plane(r), phi[..., :nb], plane(rdot), omega[..., :nb],
                                   theta, rate)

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
        plane = lambda c: np.stack([c.real, c.imag], axis=-1)[..., :nb, :]  # noqa: E731
        return plane(r), plane(rdot), phi[..., :nb], omega[..., :nb]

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
            if kind == 0:  # a pin's slots are a prismatic joint's: [s = 0, angle]
                at = np.where(self.pins, 1, 0)
                coord[..., j.index, at], rate[..., j.index, at] = rel, relrate
                continue
            _ac, _ap, e, edot = j.ends(r, np.exp(1j * phi), omega, rdot)
            u = np.exp(1j * phi[..., j.parent]) * self.axis
            coord[..., j.index, 0] = _dot(u, e)
            rate[..., j.index, 0] = omega[..., j.parent] * _dot(1j * u, e) + _dot(u, edot)
            coord[..., j.index, 1], rate[..., j.index, 1] = rel, relrate
        k = self.rods
        if len(k.index):  # [|e|, its direction from the parent's x axis]: in (−π, π] plus
            _ac, _ap, e, edot = k.ends(r, np.exp(1j * phi), omega, rdot)  # initial turns
            coord[..., k.index, 0] = np.abs(e)
            rate[..., k.index, 0] = _dot(e, edot) / np.abs(e)
            coord[..., k.index, 1] = (np.angle(e) - phi[..., k.parent]
                                      + self.offset[k.index])
            rate[..., k.index, 1] = (_dot(1j * e, edot) / _dot(e, e)
                                     - omega[..., k.parent])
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
            if getattr(joint, "rod_length", 0.0) > 0.0:  # HWP's f = |e|² − L² = 2L Φ
                z[:, lslots[0]] = lam[:, mine[0]] / (2 * joint.rod_length)
            if is_pin(joint):  # HWP's rows n·e, u·e (u = R(φ_p) x̂): λ₁ = n·F, λ₃ = u·F
                phi_p = (0.0 if joint.parent == GROUND
                         else self.bodies(Y)[2][:, model.body_index(joint.parent)])
                c, s = np.cos(phi_p), np.sin(phi_p)
                fx, fy = lam[:, mine[0]], lam[:, mine[1]]
                z[:, lslots[0]], z[:, lslots[1]] = -s * fx + c * fy, c * fx + s * fy
            for k, slot in enumerate(layout.tracked(joint.name)[:2]):
                tracked[:, slot], rate[:, slot] = coord[:, j, k], crate[:, j, k]
        return z, tracked, rate

    def joint_rows(self) -> list[list[int]]:
        """Each joint's constraint rows, model order."""
        rows: list[list[int]] = [[] for _ in range(self.n_joints)]
        for j, r in zip(self.hinges.index, self.hinges.row):
            rows[j] = [int(r), int(r) + 1]
        for j, r, r2, r3 in zip(self.slides.index, self.slides.row, self.row2, self.row3):
            rows[j] = [int(r)] + ([int(r2)] if r2 >= 0 else []) + ([int(r3)] if r3 >= 0 else [])
        for j, r in zip(self.rods.index, self.rods.row):
            rows[j] = [int(r)]
        return rows


def _entries(hinges: _Joints, slides: _Joints, row2: np.ndarray, row3: np.ndarray,
             n_rows: int, n_bodies: int, rods: _Joints) -> tuple:
    """G's constant entries (n_rows, 3 n_b + 3) and the (rows, columns) of the others, in
    the order :meth:`RigidDae._parts` gives them (each quantity for all joints of a type)."""
    fixed = np.zeros((n_rows, 3 * n_bodies + 3))
    h, s = hinges, slides
    for k in range(2):  # a hinge's rows on the centres: +I for the child, −I for the parent
        fixed[h.row + k, 3 * h.child + k] = 1.0
        fixed[h.row + k, 3 * h.parent + k] = -1.0
    locked = row2 >= 0
    held = row3 >= 0
    rows = [h.row, h.row + 1, h.row, h.row + 1, *[s.row] * 6, row2[locked], row2[locked],
            *[row3[held]] * 6, *[rods.row] * 6]
    cols = [3 * h.child + 2, 3 * h.child + 2, 3 * h.parent + 2, 3 * h.parent + 2,
            3 * s.child, 3 * s.child + 1, 3 * s.child + 2,
            3 * s.parent, 3 * s.parent + 1, 3 * s.parent + 2,
            3 * s.child[locked] + 2, 3 * s.parent[locked] + 2,
            3 * s.child[held], 3 * s.child[held] + 1, 3 * s.child[held] + 2,
            3 * s.parent[held], 3 * s.parent[held] + 1, 3 * s.parent[held] + 2,
            *[3 * rods.child + k for k in range(3)], *[3 * rods.parent + k for k in range(3)]]
    return fixed, (np.concatenate(rows).astype(np.int64), np.concatenate(cols).astype(np.int64))


def _complex(points) -> np.ndarray:
    """Plane vectors [(x, y), …] as complex numbers x + i y (k,)."""
    a = np.array(points, float).reshape(-1, 2)
    return a[:, 0] + 1j * a[:, 1]


def _farthest(body) -> float:
    """The distance of a body's farthest named point from its centre, at least
    sqrt(J/m) (its radius of gyration) (m)."""
    if not hasattr(body, "inertia"):  # a point mass: no rotation row reaches it
        return 1.0
    pts = [math.hypot(*p) for _n, p in body.points]
    gyration = math.sqrt(body.inertia / body.mass) if body.mass > 0 else 0.0
    return max(pts + [gyration]) or 1.0


def rigid_dae(model: Model) -> RigidDae:
    """The DAE of a format-2 ``model`` (rigid bodies on hinges and prismatic joints, loops
    allowed); raise :class:`MbsimError` for what it does not model, an initial state that
    does not satisfy the constraints, or constraints that are dependent at the start."""
    problems = format2_problems(model, (Revolute, Prismatic), "hinges and prismatic joints",
                                point_masses=True)
    nb = len(model.bodies)
    index = {b.name: i for i, b in enumerate(model.bodies)}
    rigid = {b.name: hasattr(b, "inertia") for b in model.bodies}
    for jt in model.joints:
        for end, point in ((jt.child, jt.child_point), (jt.parent, jt.parent_point)):
            if end == GROUND or rigid.get(end, True):
                continue
            if isinstance(jt, Prismatic) and jt.locked:
                problems.append(Problem(
                    f"joint {jt.name!r} locks the rotation of point mass {end!r}, which has "
                    "none", "hold a point mass by a pin-slot or a hinge (or make it a rigid "
                    "body)", path=f"joints.{jt.name}"))
            elif (isinstance(jt, Prismatic) and not jt.fixed and not jt.rod_length > 0
                  and end == jt.parent):
                problems.append(Problem(
                    f"pin-slot {jt.name!r}: point mass {end!r} carries no line (it has no "
                    "orientation)", "make the parent a rigid body", path=f"joints.{jt.name}"))
            elif tuple(point) != (0.0, 0.0):
                problems.append(Problem(
                    f"joint {jt.name!r} holds point mass {end!r} at {tuple(point)!r}, off "
                    "its centre", "a point mass's point is its centre, [0, 0] (or make it a "
                    "rigid body)", path=f"joints.{jt.name}"))
        if jt.child == jt.parent:
            problems.append(Problem(f"joint {jt.name!r} joins body {jt.child!r} to itself",
                                    "give it another parent", path=f"joints.{jt.name}"))
    if problems:
        raise MbsimError(in_file(model, problems))
    row = 0
    kinds = {Revolute: [], Prismatic: []}
    for j, jt in enumerate(model.joints):
        # a pin (a hinge with a point-mass end, HWP's two perpendicular lines): here as a
        # hinge, P_c − P_p = 0, its point-mass end's point its centre (so no row touches
        # that body's φ)
        kind = (Revolute if is_pin(jt) else "rod" if getattr(jt, "rod_length", 0.0) > 0
                else type(jt))
        kinds.setdefault(kind, []).append((j, jt, row))
        row += 2 if kind is Revolute else 1
    n_rows_1 = row

    def table(items) -> _Joints:
        return _Joints(
            index=np.array([j for j, _jt, _r in items], dtype=np.int64),
            child=np.array([index[jt.child] for _j, jt, _r in items], dtype=np.int64),
            parent=np.array([nb if jt.parent == GROUND else index[jt.parent]
                             for _j, jt, _r in items], dtype=np.int64),
            child_point=_complex([jt.child_point for _j, jt, _r in items]),
            parent_point=_complex([jt.parent_point for _j, jt, _r in items]),
            row=np.array([r for _j, _jt, r in items], dtype=np.int64))

    hinges, slides = table(kinds[Revolute]), table(kinds[Prismatic])
    rods = table(kinds.get("rod", []))
    prism = [jt for _j, jt, _r in kinds[Prismatic]]
    axis = _complex([jt.axis for jt in prism])
    norm = np.abs(axis)
    for jt, a in zip(prism, norm):
        if not a > 0:
            raise MbsimError(in_file(model, [Problem(
                f"joint {jt.name!r}: its axis {jt.axis!r} has no direction",
                "give a nonzero axis, e.g. [1, 0]", path=f"joints.{jt.name}.axis")]))
    axis = axis / norm if len(axis) else axis
    locked = np.array([jt.locked for jt in prism], dtype=bool)
    row2 = np.full(len(prism), -1, dtype=np.int64)
    row2[locked] = n_rows_1 + np.arange(int(locked.sum()))
    held = np.array([jt.fixed for jt in prism], dtype=bool)
    row3 = np.full(len(prism), -1, dtype=np.int64)
    row3[held] = n_rows_1 + int(locked.sum()) + np.arange(int(held.sum()))
    n_rows = n_rows_1 + int(locked.sum()) + int(held.sum())
    ini = model.initial
    q0 = np.zeros((nb, 3))
    v0 = np.zeros((nb, 3))
    q0[:, :2] = np.asarray(ini.position, float).reshape(nb, 2)
    v0[:, :2] = np.asarray(ini.velocity, float).reshape(nb, 2)
    q0[:, 2] = np.asarray(ini.orientation, float).reshape(nb)
    v0[:, 2] = np.asarray(ini.spin, float).reshape(nb)
    mass = np.array([b.mass for b in model.bodies], float)
    # a point mass: φ decoupled (no row has its φ column: its points are its centre), at
    # rest at 0, with a placeholder inertia (its ½ J ω² stays 0)
    inertia = np.array([getattr(b, "inertia", PLACEHOLDER) for b in model.bodies], float)
    gravity = np.asarray(model.gravity, float)
    from mbsim.kernels.rigid_forces import applied

    forces = applied(model)
    saddle = np.zeros((3 * nb + n_rows,) * 2)
    saddle[:3 * nb, :3 * nb] = np.diag(np.stack([mass, mass, inertia], axis=-1).ravel())
    load = np.zeros(3 * nb + n_rows)
    load[0:3 * nb:3], load[1:3 * nb:3] = mass * gravity[0], mass * gravity[1]
    dae = RigidDae(
        n_bodies=nb, saddle=saddle, load=load, mass=mass, inertia=inertia, gravity=gravity,
        n_joints=len(model.joints),
        n_rows=n_rows, hinges=hinges, slides=slides, axis=axis, rods=rods,
        rod_length=np.array([jt.rod_length for _j, jt, _r in kinds.get("rod", [])], float),
        locked=locked, angle=np.array([jt.angle for jt in prism], float), row2=row2,
        row3=row3,
        reach=np.array([_farthest(model.bodies[index[jt.child]]) for jt in prism], float),
        offset=np.zeros(len(model.joints)),
        pins=np.array([is_pin(jt) for _j, jt, _r in kinds[Revolute]], dtype=bool),
        y0=np.concatenate([q0.ravel(), v0.ravel()] + ([np.zeros(1)] if forces else [])),
        applied=forces,
        **dict(zip(("fixed", "entries"), _entries(hinges, slides, row2, row3, n_rows, nb, rods))))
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
    rates = G @ y0[dae.nq:2 * dae.nq]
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
        if isinstance(jt, Prismatic) and jt.rod_length > 0 and len(ini.angle) == dae.n_joints:
            coord = dae.coordinates(y0)[0][j, 1]  # its direction in (−π, π]
            offset[j] = 2 * math.pi * round((ini.angle[j] - coord) / (2 * math.pi))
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
