"""Semantic checks and resolution of format 2 (``mbsim: 2``): rigid bodies, bars and point
masses joined by hinges at points, in open trees.

The schema has checked the shape; this checks what it means: names and points resolve,
each body is the child of at most one joint, the joints form trees that reach ground (or a
free body), free bodies have an initial pose. Then the initial state follows from the
hinges' angles, parents first (:meth:`_Checker2.initial_state`).

Conventions: the scene frame has x right, y up; a rigid body's angle φ is its local x axis
from the scene's x axis, counter-clockwise; its point (a, b) sits at r + R(φ) (a, b), r its
centre of mass; a hinge's angle is φ_child − φ_parent (φ of ground = 0).
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from mbsim.errors import MbsimError
from mbsim.model.semantics import JOINT_FORM, _Checker
from mbsim.model.types import (GROUND, Body, InitialState, Model, Output, Revolute,
                               RigidBody, Section, Simulation)
from mbsim.model.validation import suggest
from mbsim.model.yamlsource import Source

RIGID = ("rigid", "bar")
Vec = tuple[float, float]


def resolve_model_2(source: Source, data: dict[str, Any]) -> Model:
    """Check defaulted SI format-2 ``data`` (from ``source``) and build the :class:`Model`.

    Raises
    ------
    MbsimError
        With every problem found.
    """
    checker = _Checker2(source, data)
    order = checker.check()
    if checker.problems:
        raise MbsimError(checker.problems)
    initial = checker.initial_state(order)
    if checker.closures:
        initial = close_loops(checker, order, initial)
        order = order + checker.closures
    return _build(checker, source, data, order, initial)


# Closing a loop: Newton on the free joint angles to this accuracy (m), at most this often.
CLOSE_TOL = 1e-14
CLOSE_ITERATIONS = 50
# Closing constraints are independent when the smallest singular value of their Jacobian
# (with respect to the tree's joint angles) is above this fraction of the largest.
RANK_TOL = 1e-8


def close_loops(checker, order: list[str], initial: InitialState) -> InitialState:
    """Solve the tree joints' angles and rates so that every loop-closing joint closes.

    The free joints are those with ``solve: true`` in ``initial`` and the tree joints not
    mentioned there; the others are held as given. Gauss–Newton with the least change of
    the free angles (Δθ = −Jᵀ (J Jᵀ)⁻¹ c, J by central differences), then the rates by the
    least change that makes the loop velocities vanish (linear in the rates). Raises
    MbsimError naming the joints when the loop cannot be closed near the guesses.
    """
    entries = checker.data.get("initial", {})
    raw = checker.raw.get("initial", {}) or {}
    theta = {n: initial.angle[i] for i, n in enumerate(order)}
    rate = {n: initial.rate[i] for i, n in enumerate(order)}
    free = [n for n in order if n not in raw or entries.get(n, {}).get("solve", False)]
    bodies = list(checker.bodies)
    scale = max([1.0] + [math.hypot(*checker._point(b, p)) for b in bodies
                         for p in checker.points(b).values()
                         if checker.bodies[b]["type"] in RIGID])

    def gaps(th, w):
        state = checker.initial_state(order, {n: (th[n], w[n]) for n in order})
        out = []
        for name in checker.closures:
            pos, vel = _hinge_ends(checker, name, state, bodies)
            out.append((pos, vel))
        c = np.array([p for p, _v in out]).ravel()
        v = np.array([v for _p, v in out]).ravel()
        return c, v

    loop = ", ".join(sorted(set(free) | set(checker.closures), key=list(checker.joints).index))
    if not free:
        c, _v = gaps(theta, rate)
        if np.max(np.abs(c)) <= CLOSE_TOL * scale:
            _check_rank(checker, order, theta, rate, gaps, scale)
            return _with_closures(checker, order, theta, rate, bodies)
        raise MbsimError([checker.source.problem(
            ("joints", checker.closures[0]), f"the loop does not close at the angles given "
            f"({np.max(np.abs(c)):.3g} m apart), and no joint of it may move",
            "mark the joints whose angles are guesses with 'solve: true' in 'initial'")])
    for _ in range(CLOSE_ITERATIONS):
        c, _v = gaps(theta, rate)
        if np.max(np.abs(c)) <= CLOSE_TOL * scale:
            break
        J = _gap_jacobian(gaps, theta, rate, free)
        try:
            step = -J.T @ np.linalg.solve(J @ J.T, c)
        except np.linalg.LinAlgError:
            step = np.full(len(free), np.nan)
        if not np.all(np.isfinite(step)):
            break
        for k, n in enumerate(free):
            theta[n] += float(step[k])
    c, _v = gaps(theta, rate)
    if not np.max(np.abs(c)) <= CLOSE_TOL * scale * 10:
        if np.all(np.isfinite(list(theta.values()))):
            _check_rank(checker, order, theta, rate, gaps, scale)  # redundant: say so
        raise MbsimError([checker.source.problem(
            ("joints", checker.closures[0]), f"the loop of joints {loop} cannot be closed "
            f"near the angles given ({np.max(np.abs(c)):.3g} m apart after "
            f"{CLOSE_ITERATIONS} Newton steps, or a singular position)",
            "check the lengths and points (can the linkage be assembled at all?), and give "
            "guesses nearer the intended pose")])
    _check_rank(checker, order, theta, rate, gaps, scale)
    _c, v0 = gaps(theta, rate)
    A = np.empty((v0.size, len(free)))
    for k, n in enumerate(free):
        w = dict(rate)
        w[n] += 1.0
        A[:, k] = gaps(theta, w)[1] - v0
    dw = -A.T @ np.linalg.lstsq(A @ A.T, v0, rcond=None)[0]
    for k, n in enumerate(free):
        rate[n] += float(dw[k])
    return _with_closures(checker, order, theta, rate, bodies)


def _gap_jacobian(gaps, theta, rate, names) -> np.ndarray:
    """∂(closing gaps)/∂θ for the joints ``names``, by central differences."""
    h = 1e-6
    columns = []
    for n in names:
        up, down = dict(theta), dict(theta)
        up[n] += h
        down[n] -= h
        columns.append((gaps(up, rate)[0] - gaps(down, rate)[0]) / (2 * h))
    return np.array(columns).T


def _check_rank(checker, order, theta, rate, gaps, scale) -> None:
    """The loop-closing constraints must be independent at the start: the Jacobian of the
    closing gaps with respect to every tree joint angle has full row rank. It does not when a
    joint repeats another (redundant: two hinges at the same points) or the linkage sits at a
    dead point (a singular position): name the joints and say what to do."""
    J = _gap_jacobian(gaps, theta, rate, order)
    sv = np.linalg.svd(J, compute_uv=False) if J.size else np.zeros(0)
    rank = int(np.sum(sv > RANK_TOL * max(float(sv.max(initial=0.0)), scale)))
    if rank < J.shape[0]:
        joints = ", ".join(checker.closures)
        raise MbsimError([checker.source.problem(
            ("joints", checker.closures[0]), f"the joints closing the loops ({joints}) do not "
            f"constrain independently at the start ({rank} of {J.shape[0]} constraint rows): "
            "a joint repeats another (redundant), or the linkage is at a dead point",
            "remove the redundant joint (two hinges at the same points hold nothing more), "
            "or start the linkage away from its dead point")])


def _hinge_ends(checker, name: str, state: InitialState, bodies: list) -> tuple:
    """A loop-closing hinge's gap: P_child − P_parent and its rate, in the pose ``state``."""
    joint = checker.joints[name]
    ends = []
    for body, point in ((joint["child"], joint["child_point"]),
                        (joint["parent"], joint.get("parent_point"))):
        if body == GROUND:
            ends.append(((float(joint["at"][0]), float(joint["at"][1])), (0.0, 0.0)))
            continue
        i = bodies.index(body)
        arm = rotate(state.orientation[i], checker._point(body, point))
        turn = cross(state.spin[i], arm)
        r, v = state.position[i], state.velocity[i]
        ends.append(((r[0] + arm[0], r[1] + arm[1]), (v[0] + turn[0], v[1] + turn[1])))
    (pc, vc), (pp, vp) = ends
    return (pc[0] - pp[0], pc[1] - pp[1]), (vc[0] - vp[0], vc[1] - vp[1])


def _with_closures(checker, order, theta, rate, bodies) -> InitialState:
    """The state of the solved tree, with each loop-closing joint's angle and rate (the
    relative rotation of its bodies, in (−π, π]) appended."""
    state = checker.initial_state(order, {n: (theta[n], rate[n]) for n in order})
    angle, w = list(state.angle), list(state.rate)
    for name in checker.closures:
        joint = checker.joints[name]
        phi = [0.0 if b == GROUND else state.orientation[bodies.index(b)]
               for b in (joint["child"], joint["parent"])]
        spin = [0.0 if b == GROUND else state.spin[bodies.index(b)]
                for b in (joint["child"], joint["parent"])]
        angle.append(math.remainder(phi[0] - phi[1], 2 * math.pi))
        w.append(spin[0] - spin[1])
    return dataclasses.replace(state, angle=tuple(angle), rate=tuple(w))


def body_points(body: dict) -> dict[str, Vec]:
    """A body's named points in its frame (m): a bar's ends 'a', 'b' first, then its own."""
    points: dict[str, Vec] = {}
    if body.get("type") == "bar":
        half = body["length"] / 2.0
        points = {"a": (-half, 0.0), "b": (half, 0.0)}
    for name, xy in (body.get("points") or {}).items():
        points.setdefault(name, (float(xy[0]), float(xy[1])))
    return points


def rotate(phi: float, p: Vec) -> Vec:
    """R(φ) p: p turned counter-clockwise by φ."""
    c, s = math.cos(phi), math.sin(phi)
    return (c * p[0] - s * p[1], s * p[0] + c * p[1])


def cross(omega: float, p: Vec) -> Vec:
    """ω × p in the plane: ω (−p_y, p_x)."""
    return (-omega * p[1], omega * p[0])


class _Checker2(_Checker):
    """The checks of format 2; :meth:`_Checker.check` runs them in the same order."""

    def _check_names(self) -> None:
        super()._check_names()
        for name, body in self.bodies.items():
            if body["type"] == "bar":
                for end in ("a", "b"):
                    if end in (self.raw["bodies"][name].get("points") or {}):
                        self.add(("bodies", name, "points", end), f"'{end}' is an end of "
                                 f"bar '{name}' (at {body_points(body)[end][0]:+g} m along "
                                 "it): a bar's ends are its points 'a' and 'b'",
                                 "give this point another name", key=True)

    def _check_forces(self) -> None:
        """No forces in format 2 yet; every body no joint holds is free."""
        if self.raw.get("forces"):
            self.add(("forces",), "forces are not supported in format 2 yet (the element "
                     "terms of format 2 are bodies and hinges)", "remove 'forces', or use "
                     "format 1 ('mbsim: 1') for springs between point masses", key=True)
        held = {j["child"] for j in self.joints.values()}
        self.free = {b for b in self.bodies if b not in held}

    def _check_joint(self, name: str, joint: dict) -> None:
        self._check_hinge(name, joint)

    def _check_hinge(self, name: str, joint: dict) -> None:
        parent, child = joint["parent"], joint["child"]
        path = ("joints", name)
        raw = self.raw["joints"][name]
        self._check_ends(path, parent, child)
        for key, body in (("parent", parent), ("child", child)):
            if body in self.bodies and self.bodies[body]["type"] not in RIGID:
                self.add(path + (key,), f"'{body}' is a point mass: a hinge of format 2 "
                         "joins rigid bodies and bars (a point mass has no orientation)",
                         f"make '{body}' 'type: rigid' or 'type: bar', or leave it free "
                         f"with 'initial.{body}: {{position: [x, y]}}'")
        if parent == GROUND:
            if "parent_point" in raw:
                self.add(path + ("parent_point",), "'parent_point' is only for a hinge "
                         "whose parent is a body", "give the fixed hinge point as 'at: "
                         "[x, y]' (in the scene frame) instead", key=True)
        else:
            if "at" in raw:
                self.add(path + ("at",), "'at' is only for a hinge whose parent is ground",
                         f"give the hinge point on '{parent}' as 'parent_point' (a point "
                         "name or [a, b] in its frame) instead", key=True)
            elif "parent_point" not in raw and parent in self.bodies:
                self.add(path, f"missing 'parent_point': where on '{parent}' the hinge is",
                         f"add 'parent_point: NAME' ({self._points_of(parent)}) or "
                         "'parent_point: [a, b]' (m, in its frame)", key=True)
        for key, body in (("parent_point", parent), ("child_point", child)):
            point = joint.get(key)
            if not isinstance(point, str) or body not in self.bodies:
                continue
            if self.bodies[body]["type"] in RIGID and point not in self.points(body):
                self.add(path + (key,), f"'{point}' is not a point of '{body}'",
                         suggest(point, self.points(body)) or self._points_of(body)
                         + f"; or give [a, b] (m, in the frame of '{body}')")

    def points(self, body: str) -> dict[str, Vec]:
        return body_points(self.bodies[body])

    def _points_of(self, body: str) -> str:
        names = list(self.points(body))
        if not names:
            return f"'{body}' has no named points: add them under 'bodies.{body}.points'"
        return f"points of '{body}': {', '.join(names)}"

    def _tree(self) -> list[str]:
        order = self._parents_first()
        in_order = set(order)
        holders: dict[str, list[str]] = {b: [] for b in self.bodies}
        for name, joint in self.joints.items():
            if joint["child"] in holders:
                holders[joint["child"]].append(name)
        for names in holders.values():
            names.sort(key=lambda n: n not in in_order)  # the joint placing the body first
        holder = {body: names[0] for body, names in holders.items() if names}
        placed = {self.joints[n]["child"] for n in order}
        self.closures = []  # loop-closing joints: their child is already in the tree
        for body, names in holders.items():
            for extra in names[1:]:
                parent = self.joints[extra]["parent"]
                if body in placed and (parent == GROUND or parent in placed):
                    self.closures.append(extra)
                    continue
                loop = self._loop_of(extra, body, holder)
                self.add(("joints", extra, "child"), f"body '{body}' is already the child "
                         f"of joint '{names[0]}': joints {', '.join(loop)} close a loop "
                         "that does not reach ground", "hang one of the loop's bodies from "
                         "ground (a joint with 'parent: ground')")
        self.closures.sort(key=list(self.joints).index)
        reported: set[str] = set()
        for name, joint in self.joints.items():
            if (name in in_order or name in reported or joint["parent"] not in self.bodies
                    or joint["parent"] == joint["child"]):  # a joint to itself: reported
                continue
            if any(name in names[1:] for names in holders.values()):
                continue  # a second holder: a loop closure, or reported above
            loop = self._loop_from(name, holder)
            if loop and loop[0] not in reported:
                reported.update(loop)
                self.add(("joints", loop[0]), "joints " + ", ".join(loop) + " form a loop "
                         "that never reaches ground", "one of the chain's joints needs "
                         "'parent: ground' (or a free body as its parent)", key=True)
        return order

    def _chain(self, body: str, holder: dict[str, str]) -> list[str]:
        """The joints from ``body`` up through each body's holder to ground or a free body."""
        chain: list[str] = []
        while body in holder and holder[body] not in chain:
            chain.append(holder[body])
            body = self.joints[holder[body]]["parent"]
        return chain

    def _loop_of(self, extra: str, body: str, holder: dict[str, str]) -> list[str]:
        """The joints of the loop that joint ``extra`` closes on ``body``, in file order."""
        one = [extra] + self._chain(self.joints[extra]["parent"], holder)
        two = self._chain(body, holder)
        shared = set(one) & set(two)
        loop = [j for j in one if j not in shared] + [j for j in two if j not in shared]
        return sorted(set(loop), key=list(self.joints).index)

    def _check_initial(self) -> None:
        raw = self.raw.get("initial", {}) or {}
        child_of = {j["child"]: n for n, j in self.joints.items()}
        for key, path, given in self._initial_entries():
            if key in self.joints:
                self._not_body_form(key, given)
            elif key in self.bodies:
                kind = self.bodies[key]["type"]
                if key in child_of:
                    self.add(path, f"'{key}' is held by joint '{child_of[key]}': its pose "
                             "follows from the joints' angles", f"give 'initial."
                             f"{child_of[key]}: {{angle, rate}}' instead (format 2 takes "
                             "the body form for free bodies only)", key=True)
                    continue
                if kind not in RIGID and given & set(JOINT_FORM):
                    wrong = sorted(given & set(JOINT_FORM))
                    self.add(path + (wrong[0],), f"'{key}' is a point mass: it has no "
                             f"orientation, so no {' and '.join(wrong)}", "give its position "
                             "and velocity only", key=True)
                if "position" not in given:
                    self.add(path, f"missing 'position' for free body '{key}'",
                             "body form needs 'position: [x, y]' (of its centre of mass)",
                             key=True)
                if kind in RIGID and "angle" not in given:
                    self.add(path, f"missing 'angle' for free {kind} body '{key}'",
                             "give its orientation, e.g. 'angle: 30 deg' (its x axis from "
                             "the scene's x axis, counter-clockwise)", key=True)
            else:
                self.add(path, f"'{key}' is neither a joint nor a body",
                         suggest(key, [*self.joints, *self.bodies])
                         or "name a joint (angle, rate) or a free body (position, velocity)",
                         key=True)
        # a joint naming an unknown child (reported) was likely meant to hold a free body
        lost = any(j["child"] not in self.bodies for j in self.joints.values())
        for body in self.free:
            if body not in raw and not lost:
                pose = "position: [x, y], angle: ..." if self.bodies[body]["type"] in RIGID \
                    else "position: [x, y]"
                self.add(("bodies", body), f"body '{body}' is free (no joint has it as its "
                         "child): give its initial pose", f"add 'initial.{body}: {{{pose}}}' "
                         f"(velocity and rate default to 0), or a joint with 'child: {body}'",
                         key=True)

    # -- initial state ------------------------------------------------------------------
    def _point(self, body: str, point: Any) -> Vec:
        if isinstance(point, str):
            return self.points(body)[point]
        return (float(point[0]), float(point[1]))

    def initial_state(self, order: list[str], given: dict | None = None) -> InitialState:
        """Poses and velocities of every body, parents first: for each hinge
        φ_c = φ_p + θ, ω_c = ω_p + θ̇, P = r_p + R(φ_p) p_p (ground: at),
        v_P = v_p + ω_p × R(φ_p) p_p, r_c = P − R(φ_c) p_c, v_c = v_P − ω_c × R(φ_c) p_c.
        ``given``: joint name -> (θ, θ̇) instead of the file's (the loop closing's guesses).
        """
        entries = dict(self.data.get("initial", {}))
        for name, (theta, theta_dot) in (given or {}).items():
            entries[name] = {"angle": theta, "rate": theta_dot}
        pos: dict[str, Vec] = {}
        vel: dict[str, Vec] = {}
        phi: dict[str, float] = {}
        omega: dict[str, float] = {}
        for body in self.free:
            entry = entries[body]
            pos[body] = (float(entry["position"][0]), float(entry["position"][1]))
            vel[body] = (float(entry["velocity"][0]), float(entry["velocity"][1]))
            phi[body] = float(entry.get("angle", 0.0))
            omega[body] = float(entry.get("rate", 0.0))
        angle: list[float] = []
        rate: list[float] = []
        for name in order:
            joint = self.joints[name]
            parent, child = joint["parent"], joint["child"]
            entry = entries.get(name, {})
            theta, theta_dot = float(entry.get("angle", 0.0)), float(entry.get("rate", 0.0))
            if parent == GROUND:
                phi_p, omega_p = 0.0, 0.0
                hinge, hinge_v = (float(joint["at"][0]), float(joint["at"][1])), (0.0, 0.0)
            else:
                phi_p, omega_p = phi[parent], omega[parent]
                arm = rotate(phi_p, self._point(parent, joint["parent_point"]))
                turn = cross(omega_p, arm)
                hinge = (pos[parent][0] + arm[0], pos[parent][1] + arm[1])
                hinge_v = (vel[parent][0] + turn[0], vel[parent][1] + turn[1])
            phi[child], omega[child] = phi_p + theta, omega_p + theta_dot
            arm = rotate(phi[child], self._point(child, joint["child_point"]))
            turn = cross(omega[child], arm)
            pos[child] = (hinge[0] - arm[0], hinge[1] - arm[1])
            vel[child] = (hinge_v[0] - turn[0], hinge_v[1] - turn[1])
            angle.append(theta)
            rate.append(theta_dot)
        return InitialState(angle=tuple(angle), rate=tuple(rate),
                            position=tuple(pos[b] for b in self.bodies),
                            velocity=tuple(vel[b] for b in self.bodies),
                            orientation=tuple(phi[b] for b in self.bodies),
                            spin=tuple(omega[b] for b in self.bodies))

    def revolute(self, name: str) -> Revolute:
        joint = self.joints[name]
        parent, child = joint["parent"], joint["child"]
        at = (self._point(parent, joint["parent_point"]) if parent != GROUND
              else (float(joint["at"][0]), float(joint["at"][1])))
        return Revolute(name=name, parent=parent, child=child, parent_point=at,
                        child_point=self._point(child, joint["child_point"]))


def _body(name: str, body: dict):
    if body["type"] not in RIGID:
        return Body(name=name, mass=body["mass"], type=body["type"])
    inertia = (body["mass"] * body["length"] ** 2 / 12.0 if body["type"] == "bar"
               else body["inertia"])
    return RigidBody(name=name, mass=body["mass"], inertia=inertia,
                     points=tuple(body_points(body).items()), type=body["type"])


def _build(checker, source: Source, data: dict, order: list[str],
           initial: InitialState) -> Model:
    sections = tuple(
        Section(name=n, joint=s["joint"], angle=s["angle"], direction=s["direction"],
                record=tuple(s["record"]) if "record" in s else tuple(order))
        for n, s in data["sections"].items())
    sim = data["simulation"]
    return Model(
        name=data["name"], gravity=tuple(data["gravity"]),
        bodies=tuple(_body(n, b) for n, b in data["bodies"].items()),
        joints=tuple(checker.revolute(n) for n in order), initial=initial,
        simulation=Simulation(t_end=sim["t_end"], dt=sim["dt"], tolerance=sim["tolerance"],
                              max_iterations=int(sim["max_iterations"]),
                              t_start=sim["t_start"]),
        output=Output(every=int(data["output"]["every"])), sections=sections,
        description=data["description"], space=data["space"], forces=(),
        format_version=2, source_path=source.file, source_text=source.text)
