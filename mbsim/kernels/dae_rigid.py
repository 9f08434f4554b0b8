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

Drives (``docs/derivation.md`` §14a): rheonomic rows c(q, t) = 0, the time functions
evaluated through the drives' programs (:func:`mbsim.elements.timefn.evaluate`):

* an angle: c = φ_c − φ_p − θ(t) (plus the initial whole turns), λ the torque on the child;
* a displacement: c = u·(P_c − O) − s(t), λ the force on the child along the axis;
* a path: c = P(q) − (x(t), y(t)) (2 rows), λ the force on the body at its point.

G = ∂c/∂q, and γ = −(dG/dt) q̇ − c_tq q̇ − c_tt (so G q̈ = γ); none of the three has a
c_tq, so γ is the scleronomic part plus θ̈, s̈ or (ẍ, ÿ). The state carries one more
variable per drive, its work W = ∫ λ·(G q̇) dt (the power its multipliers put into the
bodies), integrated with the motion at the integrator's accuracy.

Plain NumPy, vectorised over the joints of each type (index arrays built once) and over any
leading sample axes; no numba (the scenes are small; one function serves the right-hand
side and the stored samples).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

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
    """True when a format-2 model has a joint that closes a loop, a prismatic joint, a
    drive or a load (a function of time): the open-tree reference (:mod:`mbsim.kernels.tree_rigid`) cannot integrate it,
    the DAE can."""
    return (bool(loop_closures(model)) or any(isinstance(j, Prismatic) for j in model.joints)
            or bool(getattr(model, "drives", ()))
            or any(f.element == "load" for f in model.forces))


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


def _timefn(program: np.ndarray, t) -> np.ndarray:
    """(value, d/dt, d²/dt²) of a compiled time function at times t (scalar or any shape):
    (…, 3)."""
    from mbsim.elements.timefn import evaluate

    if np.ndim(t) == 0:  # a right-hand side's
        return np.array(evaluate(program, 0, float(t)))
    t = np.asarray(t, dtype=float)
    out = np.array([evaluate(program, 0, float(x)) for x in t.ravel()], dtype=float)
    return out.reshape(t.shape + (3,))


@dataclass(frozen=True)
class _Drives:
    """The drives as DAE rows (``docs/derivation.md`` §14a), model order: kind, first row,
    the child body (a path's body) and the parent (n_b for ground or none), their points as
    complex numbers (a path's point on its body), a displacement's unit axis (parent frame),
    an angle's whole turns at t_start (rad), the child's reach (the violation of an angle
    row in m) and the compiled time functions (one per row)."""

    kind: tuple = ()  # "angle" | "displacement" | "path"
    row: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    child: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    parent: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    child_point: np.ndarray = field(default_factory=lambda: np.zeros(0, complex))
    parent_point: np.ndarray = field(default_factory=lambda: np.zeros(0, complex))
    axis: np.ndarray = field(default_factory=lambda: np.zeros(0, complex))
    turns: np.ndarray = field(default_factory=lambda: np.zeros(0))
    reach: np.ndarray = field(default_factory=lambda: np.zeros(0))
    programs: tuple = ()  # per drive: its programs (float64 arrays), one per row

    def __len__(self) -> int:
        return len(self.kind)

    def rows(self, k: int) -> list[int]:
        r = int(self.row[k])
        return [r, r + 1] if self.kind[k] == "path" else [r]


@dataclass(frozen=True)
class RigidDae:
    """The DAE of a format-2 scene (see the module docstring). The state is
    y = [q (3 n_b), q̇ (3 n_b), W (n_d)], q_b = (x, y, φ) in the model's body order, W the
    drives' work since t_start (none without drives). Plane vectors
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
    drives: _Drives = field(default_factory=_Drives)  # rheonomic rows, after the joints'
    t0: float = 0.0  # s: t_start (where the initial state is checked)
    # the force elements (mbsim.kernels.rigid_forces.Applied), or None; with them the state
    # is [q, q̇, W_drives…, W], W the work they dissipated (derivation §17)
    applied: object = None

    @property
    def has_loads(self) -> bool:
        return self.applied is not None and bool(self.applied.loads)

    @property
    def input_state(self) -> int:
        """The state holding the loads' work (after the drives' works)."""
        return 2 * self.nq + len(self.drives)

    @property
    def dissipated_state(self) -> int:
        """The state holding the work the force elements dissipated (the last)."""
        return self.input_state + (1 if self.has_loads else 0)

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

    def _parts(self, y: np.ndarray, t=None):
        """Φ (…, n_rows), G's varying entries (…, n_entries), γ (…, n_rows) and the rows'
        explicit rates ∂Φ/∂t (…, n_rows; zero but a drive's) at states y and times t
        (scalar or (…); needed when there are drives)."""
        r, phi, omega, rdot = self._bodies(y)
        turn = np.exp(1j * phi)
        lead = y.shape[:-1]
        res = np.zeros(lead + (self.n_rows,))
        gamma = np.zeros_like(res)
        rate = np.zeros_like(res)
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
        if len(self.drives):
            self._drive_parts(r, phi, omega, rdot, turn, t, lead, res, gamma, rate, vals)
        flat = np.concatenate(vals, axis=-1) if vals else np.zeros(lead + (0,))
        return res, flat, gamma, rate

    def _drive_parts(self, r, phi, omega, rdot, turn, t, lead, res, gamma, rate, vals):
        """The drives' rows (§14a) into res, γ and ∂Φ/∂t, their G entries appended to vals
        (as :func:`_entries` lists them): an angle c = φ_c − φ_p + turns − θ(t), G = ±1 on
        the φ columns (constant), γ = θ̈; a displacement c = u·(P_c − O) − s(t), G and γ a
        weld's along-row's (§14) plus s̈; a path c = r + R a − (x, y)(t), G = [I, (R a)⊥],
        γ = R a ω² + (ẍ, ÿ)."""
        if t is None:
            raise ValueError("the DAE has drives: its rows need the time t")
        d = self.drives
        if np.ndim(t) or lead:
            t = np.broadcast_to(np.asarray(t, dtype=float), lead)
        for k, kind in enumerate(d.kind):
            row, c, p = int(d.row[k]), int(d.child[k]), int(d.parent[k])
            fns = [_timefn(prog, t) for prog in d.programs[k]]
            if kind == "angle":
                th = fns[0]
                res[..., row] = phi[..., c] - phi[..., p] + d.turns[k] - th[..., 0]
                rate[..., row] = -th[..., 1]
                gamma[..., row] = th[..., 2]
                continue
            arm_c = turn[..., c] * d.child_point[k]
            wc = omega[..., c]
            if kind == "path":
                pos = r[..., c] + arm_c
                g = arm_c * wc ** 2
                for i, (part, fn) in enumerate(((pos.real, fns[0]), (pos.imag, fns[1]))):
                    res[..., row + i] = part - fn[..., 0]
                    rate[..., row + i] = -fn[..., 1]
                    gamma[..., row + i] = (g.real, g.imag)[i] + fn[..., 2]
                vals += [(-arm_c.imag)[..., None], arm_c.real[..., None]]
                continue
            s = fns[0]  # a displacement: the weld's third row of §14 minus s(t)
            arm_p = turn[..., p] * d.parent_point[k]
            e = r[..., c] + arm_c - r[..., p] - arm_p
            edot = rdot[..., c] + 1j * wc * arm_c - rdot[..., p] - 1j * omega[..., p] * arm_p
            u = turn[..., p] * d.axis[k]
            n = 1j * u
            wp = omega[..., p]
            res[..., row] = _dot(u, e) - s[..., 0]
            rate[..., row] = -s[..., 1]
            gamma[..., row] = (wp ** 2 * (_dot(u, e) - _dot(u, arm_p)) - 2 * wp * _dot(n, edot)
                               + wc ** 2 * _dot(u, arm_c) + s[..., 2])
            vals += [x[..., None] for x in (u.real, u.imag, -_dot(n, arm_c), -u.real,
                                            -u.imag, _dot(n, e + arm_p))]

    def constraints(self, y: np.ndarray, t=None):
        """Φ (…, n_rows), G = ∂Φ/∂q (…, n_rows, 3 n_b) and γ (…, n_rows) at states y and
        times t (needed with drives): G q̈ = γ is Φ̈ = 0, γ = −(dG/dt) q̇ − Φ_tq q̇ − Φ_tt
        (−Ġ q̇ for a joint's row)."""
        res, G, gamma, _rate = self._constraints(y, t)
        return res, G, gamma

    def _constraints(self, y: np.ndarray, t=None):
        """:meth:`constraints` and the rows' explicit rates ∂Φ/∂t (…, n_rows)."""
        res, vals, gamma, rate = self._parts(y, t)
        rows, cols = self.entries
        G = np.broadcast_to(self.fixed, y.shape[:-1] + self.fixed.shape).copy()
        G[..., rows, cols] = vals  # within a row the columns differ: no sums needed
        return res, G[..., :3 * self.n_bodies], gamma, rate

    def solve(self, y: np.ndarray, t=None):
        """q̈ (…, 3 n_b) and λ (…, n_rows) from the saddle system at states y (and times
        t, with drives), with the sign convention M q̈ = F + Gᵀλ (so λ is the force on the
        child; a drive's, the torque or force it applies): the system solved is
        [[M, Gᵀ], [G, 0]] [q̈; −λ] = [F; γ]."""
        qddot, lam, _G = self._solve(y, t)
        return qddot, lam

    def _solve(self, y: np.ndarray, t=None):
        """:meth:`solve` and G."""
        _res, G, gamma = self.constraints(y, t)
        nq = self.nq
        lead = y.shape[:-1]
        A = np.broadcast_to(self.saddle, lead + self.saddle.shape).copy()
        A[..., :nq, nq:] = np.swapaxes(G, -1, -2)
        A[..., nq:, :nq] = G
        b = np.broadcast_to(self.load, lead + self.load.shape).copy()
        b[..., nq:] = gamma
        if self.applied is not None:  # the force elements' generalised forces
            b[..., :nq] += self.applied_forces(y, t)[0].reshape(lead + (nq,))
        x = np.linalg.solve(A, b[..., None])[..., 0]
        return x[..., :nq], -x[..., nq:], G

    def power(self, y: np.ndarray, lam: np.ndarray, G: np.ndarray) -> np.ndarray:
        """Each drive's power (…, n_d) (W): λ·(G q̇) over its rows, the work rate of the
        force or torque it applies on the bodies' motion (= λ θ̇(t), λ ṡ(t), λ·(ẋ, ẏ)(t) on
        the constraint)."""
        nq = self.nq
        rates = np.einsum("...rq,...q->...r", G, y[..., nq:2 * nq])
        d = self.drives
        out = np.zeros(y.shape[:-1] + (len(d),))
        for k in range(len(d)):
            rows = d.rows(k)
            out[..., k] = np.sum(lam[..., rows] * rates[..., rows], axis=-1)
        return out

    def applied_forces(self, y: np.ndarray, t=None):
        """The force elements' (Q_x, Q_y, Q_φ) per body (…, n_b, 3), the power they
        dissipate and the power the loads put in (…) at states y and time t
        (:mod:`mbsim.kernels.rigid_forces`), a hinge's θ = φ_c − φ_p + its initial whole
        turns."""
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
                                   theta, rate, t)

    def rhs(self, y: np.ndarray, t=None) -> np.ndarray:
        """dy/dt = [q̇, q̈, Ẇ_drives, Ẇ_dissipated] at a state y (6 n_b + n_d (+ 1 with
        force elements),) and time t (needed with drives and loads)."""
        qddot, lam, G = self._solve(y, t)
        nq = self.nq
        parts = [y[nq:2 * nq], qddot]
        if len(self.drives):
            parts.append(self.power(y, lam, G))
        if self.applied is not None:
            _q, dissipated, put_in = self.applied_forces(y, t)
            if self.has_loads:
                parts.append([put_in])
            parts.append([dissipated])
        return np.concatenate(parts)

    def violation(self, Y: np.ndarray, t=None) -> np.ndarray:
        """The largest constraint violation (m) at states Y (…) and times t (needed with
        drives): |Φ| of the position rows, a slider's |sin(φ_c − φ_p − angle)| and a driven
        angle's |φ_c − φ_p − θ(t)| times its child's reach (how far its farthest point is
        off)."""
        res, _v, _g, _r = self._parts(Y, t)
        gap = np.abs(res)
        locked = self.row2 >= 0
        gap[..., self.row2[locked]] *= self.reach[locked]
        d = self.drives
        for k, kind in enumerate(d.kind):
            if kind == "angle":
                gap[..., int(d.row[k])] *= d.reach[k]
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
        angle]; a drive's λ slots its rows' λ (the torque or force it applies), μ 0."""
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
        for k, drive in enumerate(getattr(model, "drives", ())[:len(self.drives)]):
            # HWP's λ of a drive is the same torque or force (§14a), its μ ≈ 0
            lslots, mslots = layout.constraint_slots(drive.name)
            z[:, list(lslots)] = lam[:, self.drives.rows(k)]
            z[:, list(mslots)] = 0.0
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
             n_rows: int, n_bodies: int, rods: _Joints, drives: _Drives = _Drives()) -> tuple:
    """G's constant entries (n_rows, 3 n_b + 3) and the (rows, columns) of the others, in
    the order :meth:`RigidDae._parts` gives them (each quantity for all joints of a type,
    then drive by drive)."""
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
    for k, kind in enumerate(drives.kind):  # §14a
        r, c, p = int(drives.row[k]), int(drives.child[k]), int(drives.parent[k])
        if kind == "angle":  # ±1 on the φ columns
            fixed[r, 3 * c + 2] = 1.0
            fixed[r, 3 * p + 2] = -1.0
        elif kind == "path":  # I on the centre, (R a)⊥ on φ
            fixed[r, 3 * c], fixed[r + 1, 3 * c + 1] = 1.0, 1.0
            rows += [np.array([r]), np.array([r + 1])]
            cols += [np.array([3 * c + 2]), np.array([3 * c + 2])]
        else:  # a displacement: the weld's along-row
            rows += [np.array([r])] * 6
            cols += [np.array([3 * c + i]) for i in range(3)] + \
                [np.array([3 * p + i]) for i in range(3)]
    return fixed, (np.concatenate(rows).astype(np.int64), np.concatenate(cols).astype(np.int64))


def _drive_table(model: Model, index: dict, first_row: int, q0: np.ndarray) -> tuple:
    """The drives as DAE rows from ``first_row`` on (:class:`_Drives`), the problems the DAE
    has with them, and the number of rows; ``q0`` (n_b, 3) the initial (x, y, φ)."""
    from mbsim.elements.timefn import evaluate

    nb = len(model.bodies)
    cols: dict = {k: [] for k in ("kind", "row", "child", "parent", "child_point",
                                  "parent_point", "axis", "turns", "reach", "programs")}
    problems = []
    row = first_row
    t0 = float(model.simulation.t_start)
    for d in getattr(model, "drives", ()):
        where = f"drives.{d.name}"
        axis, turns, cp, pp = 1.0 + 0j, 0.0, 0j, 0j
        if d.kind == "path":
            c, p = index[d.body], nb
            cp = complex(*d.point)
            reach = 1.0
        else:
            jt = model.joints[model.joint_index(d.joint)]
            c = index[jt.child]
            p = nb if jt.parent == GROUND else index[jt.parent]
            reach = _farthest(model.bodies[c])
            if d.kind == "angle":
                if not isinstance(jt, Revolute):
                    problems.append(Problem(
                        f"drive {d.name!r} drives the angle of joint {jt.name!r}, which is "
                        "not a hinge between rigid bodies", "drive a hinge's angle, or a "
                        "slider's displacement", path=where))
                    continue
                rel = q0[c, 2] - (0.0 if p == nb else q0[p, 2])
                theta0 = evaluate(np.asarray(d.programs[0], float), 0, t0)[0]
                turns = 2 * math.pi * round((theta0 - rel) / (2 * math.pi))
            else:
                if not isinstance(jt, Prismatic) or jt.fixed or jt.rod_length > 0:
                    problems.append(Problem(
                        f"drive {d.name!r} drives the displacement of joint {jt.name!r}, "
                        "which is not a slider or a pin-slot", "drive a slider's or "
                        "pin-slot's displacement", path=where))
                    continue
                cp, pp = complex(*jt.child_point), complex(*jt.parent_point)
                axis = complex(*jt.axis) / abs(complex(*jt.axis))
        for key, value in (("kind", d.kind), ("row", row), ("child", c), ("parent", p),
                           ("child_point", cp), ("parent_point", pp), ("axis", axis),
                           ("turns", turns), ("reach", reach),
                           ("programs", tuple(np.asarray(x, float) for x in d.programs))):
            cols[key].append(value)
        row += 2 if d.kind == "path" else 1
    table = _Drives(
        kind=tuple(cols["kind"]), row=np.array(cols["row"], dtype=np.int64),
        child=np.array(cols["child"], dtype=np.int64),
        parent=np.array(cols["parent"], dtype=np.int64),
        child_point=np.array(cols["child_point"], complex),
        parent_point=np.array(cols["parent_point"], complex),
        axis=np.array(cols["axis"], complex), turns=np.array(cols["turns"], float),
        reach=np.array(cols["reach"], float), programs=tuple(cols["programs"]))
    return table, problems, row - first_row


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
    drives, problems, n_drive_rows = _drive_table(model, index, n_rows, q0)
    if problems:
        raise MbsimError(in_file(model, problems))
    n_rows += n_drive_rows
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
        y0=np.concatenate([q0.ravel(), v0.ravel(), np.zeros(len(drives))]
                      + ([np.zeros(1)] if forces is not None and forces.loads else [])
                      + ([np.zeros(1)] if forces else [])),
        applied=forces,
        drives=drives, t0=float(model.simulation.t_start),
        **dict(zip(("fixed", "entries"), _entries(hinges, slides, row2, row3, n_rows, nb, rods,
                                                  drives))))
    return _checked(dae, model)


def _checked(dae: RigidDae, model: Model) -> RigidDae:
    """Check the initial state against the constraints (Φ = 0, G q̇ = 0, a slider's
    relative rotation at its angle, not half a turn off) and G's rank; keep the hinges'
    whole turns (the model's relative angle minus φ_c − φ_p) as ``offset``; the drives'
    rows at t_start (Φ = 0, G q̇ + ∂Φ/∂t = 0) too."""
    y0 = dae.y0
    res, G, _g, explicit = dae._constraints(y0, dae.t0)
    pos, vel, phi, spin = dae.bodies(y0)
    scale = 1 + float(np.abs(pos).max(initial=0.0))
    vscale = 1 + float(np.abs(vel).max(initial=0.0)) + float(np.abs(spin).max(initial=0.0))
    rates = G @ y0[dae.nq:2 * dae.nq] + explicit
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
    d = dae.drives
    for k, drive in enumerate(getattr(model, "drives", ())[:len(d)]):
        rows_k = d.rows(k)
        gap, slip = np.abs(res[rows_k]).max(), np.abs(rates[rows_k]).max()
        if d.kind[k] == "angle":
            gap, slip = gap * d.reach[k], slip * d.reach[k]
        if gap > CONSISTENT * scale or slip > CONSISTENT * vscale:
            problems.append(Problem(
                f"the initial state does not follow drive {drive.name!r} at t = {dae.t0:g} s "
                f"(position gap {gap:.3g}, rate {slip:.3g})",
                "give a consistent initial state (the loader makes one from a model file: "
                "run it from its YAML)", path=f"drives.{drive.name}"))
    if problems:
        raise MbsimError(in_file(model, problems))
    if dae.n_rows:
        w = np.sqrt(dae.diagonal())
        sv = np.linalg.svd(G / np.where(w > 0, w, 1.0), compute_uv=False)
        if dae.n_rows > dae.nq or sv[-1] <= SINGULAR * sv[0]:
            whose, what = ("joints' and drives'", " or drive") if len(d) else ("joints'", "")
            raise MbsimError(in_file(model, [Problem(
                f"the {whose} {dae.n_rows} constraints are dependent at the initial state "
                f"(a redundant joint{what}, or a linkage at a dead point): the DAE's saddle "
                f"system is singular", f"remove the redundant joint{what} or start away "
                "from the dead point", path="joints")]))
    return RigidDae(**{**dae.__dict__, "offset": offset})
