"""The force elements of format 2 for the references (``--method reference``): continuous
forces in absolute body coordinates q_b = (x_b, y_b, φ_b), written from the mechanics, never
from the HWP terms (the discrete gradients of ``docs/derivation.md`` §9, §17), so that the
references check them.

Each element gives every body a generalised force (Q_x, Q_y, Q_φ) = (F, τ): the force on
its centre of mass and the torque about it (a force F at the body point P = r + R(φ) a has
the generalised force (F, (R a) × F), since ∂P/∂φ = (R a)⊥), and dissipates a power ≥ 0:

* ``spring-damper`` (points P_a, P_b; d = P_b − P_a, e = d/|d|): T = k(|d| − L₀) + c ḋ·e,
  −T e at P_b, +T e at P_a; power c (ḋ·e)².
* ``torsional-spring`` at a hinge with relative angle θ (the reference's own, unwrapped) and
  rate θ̇: the torque T = −k(θ − θ₀) − c θ̇ on the child, −T on the parent; power c θ̇². On
  the open tree of §12 θ is a coordinate of the state: the generalised force on it is T
  itself (the pair of torques has Q_θj = T and nothing on the other joints).
* ``axial-spring`` along a slider or pin-slot, s = u·(P_c − O) (u = R(φ_p) u₀,
  O = r_p + R(φ_p) b), ṡ = φ̇_p n·e + u·ė with e = P_c − O, n = u⊥:
  Q = −(k(s − s₀) + c ṡ) ∂s/∂q, ∂s/∂r_c = u, ∂s/∂φ_c = u·(R_c a)⊥, ∂s/∂r_p = −u,
  ∂s/∂φ_p = n·e − u·(R_p b)⊥; power c ṡ².
* ``drag``: −c ṙ on the centre, −c_θ φ̇ on φ; power c |ṙ|² + c_θ φ̇².
* ``load``: the force F(t) (scene frame, or F_x R(φ)x̂ + F_y R(φ)ŷ in the body's) at its
  point and the torque τ(t): (F, (R a) × F + τ); it puts in the power F·Ṗ + τ φ̇.

:class:`Applied` evaluates them all at once, for any leading axes (NumPy).
"""
from __future__ import annotations

import numpy as np

from mbsim.model.types import GROUND, RigidBody

__all__ = ["Applied", "applied"]


def _rot(phi, a):
    """R(φ) a for φ (…) and a (2,): (…, 2)."""
    c, s = np.cos(phi), np.sin(phi)
    return np.stack([c * a[0] - s * a[1], s * a[0] + c * a[1]], axis=-1)


def _perp(v):
    return np.stack([-v[..., 1], v[..., 0]], axis=-1)


def _dot(a, b):
    return np.sum(a * b, axis=-1)


class Applied:
    """The force elements of a format-2 model, for the references (module docstring)."""

    def __init__(self, model):
        from mbsim.elements.spring_damper import body_point

        index = {b.name: i for i, b in enumerate(model.bodies)}
        self.nb = len(model.bodies)
        joints = {j.name: (k, j) for k, j in enumerate(model.joints)}
        self.springs, self.torsions, self.axials, self.drags = [], [], [], []
        self.loads = []  # (body, point, body frame?, programs of x, y, torque or None)
        for f in model.forces:
            p = f.params
            if f.element == "spring_damper":
                ends = []
                for end in p["between"]:
                    if end == GROUND:
                        ends.append((-1, np.asarray(p["at"], float)))
                        continue
                    body = model.bodies[index[end]]
                    pt = (body_point(body, (p.get("points") or {}).get(end, [0.0, 0.0]))
                          if isinstance(body, RigidBody) else (0.0, 0.0))
                    ends.append((index[end], np.asarray(pt, float)))
                self.springs.append((ends, p["stiffness"], p["rest_length"], p["damping"]))
            elif f.element == "torsional_spring":
                j, jt = joints[p["joint"]]
                self.torsions.append((j, index[jt.child],
                                      -1 if jt.parent == GROUND else index[jt.parent],
                                      p["stiffness"], p["rest_angle"], p["damping"]))
            elif f.element == "axial_spring":
                _j, jt = joints[p["joint"]]
                axis = np.asarray(jt.axis, float)
                self.axials.append((index[jt.child],
                                    -1 if jt.parent == GROUND else index[jt.parent],
                                    np.asarray(jt.child_point, float),
                                    np.asarray(jt.parent_point, float),
                                    axis / np.hypot(*axis), p["stiffness"], p["rest"],
                                    p["damping"]))
            elif f.element == "drag":
                self.drags.append((index[p["body"]], p["damping"], p["angular_damping"]))
            elif f.element == "load":
                from mbsim.elements import timefn
                from mbsim.elements.load import point

                self.loads.append((index[p["body"]], np.asarray(point(model, p), float),
                                   p.get("frame") == "body",
                                   tuple(timefn.compile(p[k]) if k in p else None
                                         for k in ("x", "y", "torque"))))
            else:  # pragma: no cover - every force type of format 2 is listed above
                raise ValueError(f"the reference does not model force '{f.name}'")

    def __bool__(self) -> bool:
        return bool(self.springs or self.torsions or self.axials or self.drags or self.loads)

    def forces(self, r, phi, rdot, omega, theta, theta_dot, t=None):
        """Generalised forces (…, n_b, 3) (N, N, N m), the power dissipated (…) (W) and the
        power the loads put in (…) (W) at time t (the loads' functions of time; None: no
        loads may be given) and the bodies' centres r, rates ṙ (…, n_b, 2), angles φ and
        rates φ̇ (…, n_b) (model order), with the joints' relative angles θ and rates θ̇
        (…, n_joints) (continuous)."""
        lead = np.shape(phi)[:-1]
        Q = np.zeros(lead + (self.nb, 3))
        power = np.zeros(lead)
        power_in = np.zeros(lead)

        def at(b, pt):
            """P, Ṗ and the arm R(φ) a of body b's point (ground: the fixed point)."""
            if b < 0:
                zero = np.zeros(lead + (2,))
                return zero + pt, zero, zero
            arm = _rot(phi[..., b], pt)
            return r[..., b, :] + arm, rdot[..., b, :] + omega[..., b, None] * _perp(arm), arm

        def push(b, force, arm):
            if b >= 0:
                Q[..., b, :2] += force
                Q[..., b, 2] += arm[..., 0] * force[..., 1] - arm[..., 1] * force[..., 0]

        for (ea, eb), k, rest, c in self.springs:
            pa, va, arm_a = at(*ea)
            pb, vb, arm_b = at(*eb)
            d, w = pb - pa, vb - va
            length = np.sqrt(_dot(d, d))
            unit = np.divide(d, length[..., None], out=np.zeros_like(d),
                             where=length[..., None] > 0)
            rate = _dot(w, unit)
            tension = k * (length - rest) + c * rate
            push(eb[0], -tension[..., None] * unit, arm_b)
            push(ea[0], tension[..., None] * unit, arm_a)
            power = power + c * rate * rate
        for j, child, parent, k, rest, c in self.torsions:
            torque = -k * (theta[..., j] - rest) - c * theta_dot[..., j]
            Q[..., child, 2] += torque
            if parent >= 0:
                Q[..., parent, 2] -= torque
            power = power + c * theta_dot[..., j] ** 2
        for child, parent, a, b, u0, k, rest, c in self.axials:
            pc, vc, arm_c = at(child, a)
            if parent < 0:
                u = np.zeros(lead + (2,)) + u0
                o, vo, arm_p = at(-1, b)
                wp = np.zeros(lead)
            else:
                u = _rot(phi[..., parent], u0)
                o, vo, arm_p = at(parent, b)
                wp = omega[..., parent]
            n = _perp(u)
            e, edot = pc - o, vc - vo
            s = _dot(u, e)
            sdot = wp * _dot(n, e) + _dot(u, edot)
            tension = k * (s - rest) + c * sdot
            Q[..., child, :2] -= tension[..., None] * u
            Q[..., child, 2] -= tension * _dot(u, _perp(arm_c))
            if parent >= 0:
                Q[..., parent, :2] += tension[..., None] * u
                Q[..., parent, 2] -= tension * (_dot(n, e) - _dot(u, _perp(arm_p)))
            power = power + c * sdot * sdot
        for b, c, ca in self.drags:
            Q[..., b, :2] -= c * rdot[..., b, :]
            Q[..., b, 2] -= ca * omega[..., b]
            power = power + c * _dot(rdot[..., b, :], rdot[..., b, :]) + ca * omega[..., b] ** 2
        for b, pt, body_frame, programs in self.loads:
            from mbsim.elements import timefn

            # the functions at t (a time per leading index, or one for all)
            fx, fy, tau = (np.zeros(lead) if p is None else
                           np.zeros(lead) + timefn.values(p, np.asarray(t, float))[0]
                           for p in programs)
            if body_frame:  # F = F_x e_x + F_y e_y of the body's axes
                c, sn = np.cos(phi[..., b]), np.sin(phi[..., b])
                fx, fy = c * fx - sn * fy, sn * fx + c * fy
            force = np.stack([fx, fy], axis=-1)
            _p, vel, arm = at(b, pt)
            push(b, force, arm)
            Q[..., b, 2] += tau
            power_in = power_in + _dot(force, vel) + tau * omega[..., b]
        return Q, power, power_in


def applied(model):
    """:class:`Applied` of ``model``'s force elements, or None when it has none."""
    a = Applied(model)
    return a if a else None
