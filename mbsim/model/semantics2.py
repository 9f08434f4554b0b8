"""Semantic checks and resolution of format 2 (``mbsim: 2``): rigid bodies, bars and point
masses joined by hinges, sliders, pin-slots, welds and rods at points, in trees and loops
(a point mass held at its centre: a hinge with a point-mass end is a pin, ``Prismatic``
with ``locked=False, fixed=True``; a rod is a ``Prismatic`` with a ``rod_length``).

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
from mbsim.model.semantics import BODY_FORM, JOINT_FORM, _Checker, section
from mbsim.model.types import (GROUND, Body, InitialState, Model, Output, Prismatic,
                               Revolute, RigidBody, Simulation)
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
    """Solve the tree joints' coordinates and rates so that every loop-closing joint closes.

    A joint's coordinates are a hinge's angle, a slider's displacement, a pin-slot's both
    (:meth:`_Checker2.coordinates`). The free ones are those of joints with ``solve: true``
    in ``initial`` and of tree joints not mentioned there; the others are held as given.
    Gauss–Newton with the least change of the free coordinates (Δθ = −Jᵀ (J Jᵀ)⁻¹ c, J by
    central differences), then the rates by the least change that makes the loop velocities
    vanish (linear in the rates). Raises MbsimError naming the joints when the loop cannot
    be closed near the guesses.
    """
    entries = checker.data.get("initial", {})
    raw = checker.raw.get("initial", {}) or {}
    theta, rate = checker.tree_coordinates(order, initial)
    driven = getattr(checker, "driven", {})
    free = [c for c in theta if c not in driven
            and (c[0] not in raw or entries.get(c[0], {}).get("solve", False))]
    bodies = list(checker.bodies)
    scale = max([1.0] + [math.hypot(*checker._point(b, p)) for b in bodies
                         for p in checker.points(b).values()
                         if checker.bodies[b]["type"] in RIGID])

    def gaps(th, w):
        state = checker.initial_state(order, checker.given(th, w))
        out = [_closure_gap(checker, name, state, bodies, scale) for name in checker.closures]
        c = np.array([g for pos, _v in out for g in pos])
        v = np.array([g for _p, vel in out for g in vel])
        return c, v

    joints = sorted({n for n, _k in free} | set(checker.closures),
                    key=list(checker.joints).index)
    loop = ", ".join(joints)
    what = ("angles" if all(k == "angle" for _n, k in theta)
            else "angles and displacements")
    if not free:
        c, _v = gaps(theta, rate)
        if np.max(np.abs(c)) <= CLOSE_TOL * scale:
            _check_rank(checker, theta, rate, gaps, scale)
            return _with_closures(checker, order, theta, rate, bodies)
        raise MbsimError([checker.source.problem(
            ("joints", checker.closures[0]), f"the loop does not close at the {what} "
            f"given ({np.max(np.abs(c)):.3g} m apart), and no joint of it may move",
            f"mark the joints whose {what} are guesses with 'solve: true' "
            "in 'initial'")])
    guess, guess_rate = dict(theta), dict(rate)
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
            _check_rank(checker, theta, rate, gaps, scale)  # redundant: say so
        raise MbsimError([checker.source.problem(
            ("joints", checker.closures[0]), f"the loop of joints {loop} cannot be closed "
            f"near the {what} given ({np.max(np.abs(c)):.3g} m apart after "
            f"{CLOSE_ITERATIONS} Newton steps, or a singular position)",
            "check the lengths and points (can the linkage be assembled at all?), and give "
            "guesses nearer the intended pose")])
    _check_rank(checker, theta, rate, gaps, scale)
    _c, v0 = gaps(theta, rate)
    A = np.empty((v0.size, len(free)))
    for k, n in enumerate(free):
        w = dict(rate)
        w[n] += 1.0
        A[:, k] = gaps(theta, w)[1] - v0
    dw = -A.T @ np.linalg.lstsq(A @ A.T, v0, rcond=None)[0]
    for k, n in enumerate(free):
        rate[n] += float(dw[k])
    checker.assembled = [(n, key, guess[n, key], theta[n, key], guess_rate[n, key],
                          rate[n, key]) for n, key in free]
    return _with_closures(checker, order, theta, rate, bodies)


def describe_assembly(model) -> list[str]:
    """What closing the loops changed, one line per coordinate that moved (``validate`` and
    ``run`` print them): the guess, the solved value and the change, and the rate's."""
    out = []
    for joint, key, guess, solved, rate0, rate1 in model.assembled:
        if key == "angle":
            f, runit = (lambda v: f"{math.degrees(v):.6g}°"), "rad/s"
        else:
            f, runit = (lambda v: f"{v:.6g} m"), "m/s"
        moved = solved - guess
        line = f"{joint}.{key} {f(guess)} → {f(solved)} (moved {'+' if moved >= 0 else '−'}"
        line += f"{f(abs(moved))})"
        if rate1 != rate0:
            line += f", rate {rate0:.6g} → {rate1:.6g} {runit}"
        out.append(line)
    return out


def describe_drives(model) -> list[str]:
    """What each drive of ``model`` holds, and the coordinate and rate it starts from, e.g.
    "motor: angle of crank_pin = 0° + ∫ rate (rate 20 rad/s at t = 0 s)"."""
    from mbsim.elements import timefn

    t0 = model.simulation.t_start
    out = []
    for d in model.drives:
        v = [timefn.evaluate(p, 0, t0)[:2] for p in d.programs]
        if d.kind == "path":
            out.append(f"{d.name}: point ({d.point[0]:g}, {d.point[1]:g}) of {d.body} on "
                       f"x(t) = {timefn.describe(d.spec['x'], 'm')}, y(t) = "
                       f"{timefn.describe(d.spec['y'], 'm')}; at t = {t0:g} s at "
                       f"({v[0][0]:.6g}, {v[1][0]:.6g}) m, moving ({v[0][1]:.6g}, "
                       f"{v[1][1]:.6g}) m/s")
            continue
        unit, rate_unit = ("rad", "rad/s") if d.kind == "angle" else ("m", "m/s")
        (key, spec), = d.spec.items()
        how = (f"= its start + ∫ {timefn.describe(spec, rate_unit)} dt" if d.mode == "rate"
               else f"= {timefn.describe(spec, unit)}")
        out.append(f"{d.name}: {d.kind} of {d.joint} {how}; at t = {t0:g} s {v[0][0]:.6g} "
                   f"{unit}, rate {v[0][1]:.6g} {rate_unit}")
    return out


def _gap_jacobian(gaps, theta, rate, names) -> np.ndarray:
    """∂(closing gaps)/∂θ for the coordinates ``names``, by central differences."""
    h = 1e-6
    columns = []
    for n in names:
        up, down = dict(theta), dict(theta)
        up[n] += h
        down[n] -= h
        columns.append((gaps(up, rate)[0] - gaps(down, rate)[0]) / (2 * h))
    return np.array(columns).T


def _check_rank(checker, theta, rate, gaps, scale) -> None:
    """The loop-closing constraints must be independent at the start: the Jacobian of the
    closing gaps with respect to every tree coordinate has full row rank. It does not when a
    joint repeats another (redundant: two hinges at the same points, two parallel slider
    guides) or the linkage sits at a dead point (a singular position): name the joints and
    say what to do."""
    J = _gap_jacobian(gaps, theta, rate, list(theta))
    sv = np.linalg.svd(J, compute_uv=False) if J.size else np.zeros(0)
    rank = int(np.sum(sv > RANK_TOL * max(float(sv.max(initial=0.0)), scale)))
    if rank < J.shape[0]:
        joints = ", ".join(checker.closures)
        raise MbsimError([checker.source.problem(
            ("joints", checker.closures[0]), f"the joints closing the loops ({joints}) do not "
            f"constrain independently at the start ({rank} of {J.shape[0]} constraint rows): "
            "a joint repeats another (redundant), or the linkage is at a dead point",
            "remove the redundant joint (two hinges at the same points, or two sliders on "
            "parallel guides, hold nothing more than one), or start the linkage away from "
            "its dead point")])


def _ends(checker, joint: dict, state: InitialState, bodies: list) -> list:
    """Per end (child, parent) of ``joint``: the scene position and velocity of its point
    (the parent's: ``parent_point``, or ``at`` on ground) and the body's φ, ω, r, v (ground:
    zeros)."""
    out = []
    for body, point in ((joint["child"], joint["child_point"]),
                        (joint["parent"], joint.get("parent_point"))):
        if body == GROUND:
            at = (float(joint["at"][0]), float(joint["at"][1]))
            out.append((at, (0.0, 0.0), 0.0, 0.0, (0.0, 0.0), (0.0, 0.0)))
            continue
        i = bodies.index(body)
        arm = rotate(state.orientation[i], checker._point(body, point))
        turn = cross(state.spin[i], arm)
        r, v = state.position[i], state.velocity[i]
        out.append(((r[0] + arm[0], r[1] + arm[1]), (v[0] + turn[0], v[1] + turn[1]),
                    state.orientation[i], state.spin[i], r, v))
    return out


def _closure_gap(checker, name: str, state: InitialState, bodies: list,
                 scale: float) -> tuple:
    """A loop-closing joint's gaps and their rates in the pose ``state``: a hinge's
    P_child − P_parent; a slider's or pin-slot's distance n·(P_child − O) of the child's
    point from the line, a slider's or weld's rotation error scale · sin(φ_c − φ_p − φ₀)
    (m), and a weld's offset along the line u·(P_child − O)."""
    joint = checker.joints[name]
    (pc, vc, phc, wc, _rc, _vc), (pp, vp, php, wp, _rp, _vp) = _ends(checker, joint, state,
                                                                   bodies)
    dx, dy = pc[0] - pp[0], pc[1] - pp[1]
    dvx, dvy = vc[0] - vp[0], vc[1] - vp[1]
    if joint["type"] == "hinge":
        return (dx, dy), (dvx, dvy)
    if joint["type"] == "rod":  # |e| − L, and its rate e·ė/|e|
        ln = math.hypot(dx, dy)
        return (ln - float(joint["length"]),), ((dx * dvx + dy * dvy) / ln,)
    (off, off_rate), (along, along_rate) = _on_line(checker, name, php, wp, (dx, dy),
                                                    (dvx, dvy))
    pos, vel = [off], [off_rate]
    if joint["type"] in ("slider", "weld"):
        err = phc - php - float(joint.get("angle", 0.0))
        pos.append(scale * math.sin(err))
        vel.append(scale * math.cos(err) * (wc - wp))
    if joint["type"] == "weld":  # held along the line too
        pos.append(along)
        vel.append(along_rate)
    return tuple(pos), tuple(vel)


def _on_line(checker, name: str, phi_p: float, omega_p: float, e: Vec, e_rate: Vec) -> tuple:
    """For a joint along a line of its parent (turned by φ_p, turning at ω_p), with
    e = P_child − O and its rate: (n·e, its rate) and (u·e, its rate), u the line's axis in
    the scene and n = R u (d/dt u = ω_p n, d/dt n = −ω_p u)."""
    ux, uy = rotate(phi_p, checker.axis(name))
    nx, ny = -uy, ux
    off, along = nx * e[0] + ny * e[1], ux * e[0] + uy * e[1]
    return ((off, -omega_p * along + nx * e_rate[0] + ny * e_rate[1]),
            (along, omega_p * off + ux * e_rate[0] + uy * e_rate[1]))


def _with_closures(checker, order, theta, rate, bodies) -> InitialState:
    """The state of the solved tree, with each loop-closing joint's coordinates appended:
    its relative rotation (in (−π, π]) and rate, and a slider's or pin-slot's displacement
    u·(P_child − O) and its rate."""
    state = checker.initial_state(order, checker.given(theta, rate))
    angle, w = list(state.angle), list(state.rate)
    slide, slide_rate = list(state.slide), list(state.slide_rate)
    for name in checker.closures:
        joint = checker.joints[name]
        (pc, vc, phc, wc, _r, _v), (pp, vp, php, wp, _r2, _v2) = _ends(checker, joint, state,
                                                                     bodies)
        s = sd = 0.0
        dx, dy = pc[0] - pp[0], pc[1] - pp[1]
        if joint["type"] == "rod":  # its direction from the parent's axis; its length
            dvx, dvy = vc[0] - vp[0], vc[1] - vp[1]
            ln2 = dx * dx + dy * dy
            angle.append(math.remainder(math.atan2(dy, dx) - php, 2 * math.pi))
            w.append((dx * dvy - dy * dvx) / ln2 - wp)
            slide.append(math.sqrt(ln2))
            slide_rate.append((dx * dvx + dy * dvy) / math.sqrt(ln2))
            continue
        angle.append(math.remainder(phc - php, 2 * math.pi))
        w.append(wc - wp)
        if joint["type"] != "hinge":  # the displacement along the line and its rate
            _off, (s, sd) = _on_line(checker, name, php, wp, (dx, dy),
                                     (vc[0] - vp[0], vc[1] - vp[1]))
        slide.append(s)
        slide_rate.append(sd)
    return dataclasses.replace(state, angle=tuple(angle), rate=tuple(w), slide=tuple(slide),
                               slide_rate=tuple(slide_rate))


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

    def check(self) -> list[str]:
        """:meth:`_Checker.check`, then the drives (:meth:`_check_drives`)."""
        order = super().check()
        self._check_drives()
        return order

    # the keys of a drive entry that give its motion, the coordinate each drives, the joint
    # types that have it, and whether it is a rate (a motor in speed mode)
    DRIVE_KEYS = {"angle": ("angle", False), "rate": ("angle", True),
                  "displacement": ("displacement", False),
                  "displacement_rate": ("displacement", True)}

    def _check_drives(self) -> None:
        """Each drive names a joint coordinate (a hinge's angle, a slider's or pin-slot's
        displacement) or a free body's point, and its time function; no coordinate has two
        drives, a drive does not hold a loop-closing joint, and what the file gives of the
        initial state agrees with the drives at t_start. The drives' values at t_start are
        then the initial coordinates (:meth:`drive_initial`)."""
        from mbsim.elements import timefn

        self.driven: dict = {}  # (joint, coordinate key) or body -> drive name
        self.drive_models: list = []
        t0 = float(self.data["simulation"]["t_start"])
        raw_initial = self.raw.get("initial", {}) or {}
        for name, d in (self.data.get("drives", {}) or {}).items():
            path = ("drives", name)
            if name in self.bodies or name in self.joints or name in self.forces:
                self.add(path, f"'{name}' is already the name of a "
                         f"{'body' if name in self.bodies else 'joint' if name in self.joints else 'force'}",
                         "names must be unique across bodies, joints, forces and drives",
                         key=True)
            motion = [k for k in (*self.DRIVE_KEYS, "x", "y") if k in d]
            if "joint" in d and "body" in d:
                self.add(path + ("body",), f"drive '{name}' names both a joint and a body",
                         "a drive moves one joint's coordinate ('joint' with 'angle', "
                         "'rate', 'displacement' or 'displacement_rate') or one body's "
                         "point ('body', 'point', 'x', 'y')", key=True)
                continue
            problems = []
            for key in motion:
                problems += timefn.check(d[key], path + (key,))
            for where, message, hint in problems:
                self.add(where, message, hint)
            if problems:
                continue
            if "joint" in d:
                self._check_joint_drive(name, d, path, motion, t0, raw_initial)
            elif "body" in d:
                self._check_path_drive(name, d, path, motion, t0, raw_initial)
            else:
                self.add(path, f"drive '{name}' names neither a joint nor a body",
                         "give 'joint: NAME' with its 'angle' (or 'rate', 'displacement', "
                         "'displacement_rate'), or 'body: NAME' with 'x' and 'y'", key=True)

    def _check_joint_drive(self, name, d, path, motion, t0, raw_initial) -> None:
        from mbsim.elements import timefn
        from mbsim.model.types import Drive

        joint = d["joint"]
        if joint not in self.joints:
            self.add(path + ("joint",), f"drive '{name}' names joint '{joint}', which does "
                     "not exist", suggest(joint, list(self.joints)) or
                     "name one of the joints in 'joints'")
            return
        wrong = [k for k in motion if k in ("x", "y")]
        if wrong:
            self.add(path + (wrong[0],), f"drive '{name}' drives joint '{joint}': '{wrong[0]}' "
                     "is for a body's path", "remove it (a joint drive gives 'angle', "
                     "'rate', 'displacement' or 'displacement_rate')", key=True)
            return
        if len(motion) != 1:
            self.add(path, f"drive '{name}' gives {' and '.join(motion) or 'no motion'}: a "
                     "drive prescribes one coordinate, by its value or its rate",
                     "give exactly one of 'angle', 'rate' (a hinge), 'displacement', "
                     "'displacement_rate' (a slider or pin-slot)", key=True)
            return
        key = motion[0]
        coord, is_rate = self.DRIVE_KEYS[key]
        kind = self.joints[joint]["type"]
        if coord not in self.coordinates(joint) or (coord == "angle" and kind != "hinge"):
            have = self.coordinates(joint)
            if kind == "hinge" and not have:
                why = (f"it holds point mass '{self.joints[joint]['child']}' at its "
                       "centre, and a point mass has no angle")
                todo = "drive a hinge between rigid bodies or bars"
            elif coord in have:  # a pin-slot's or a rod's angle: free, not drivable
                why = (f"a {kind}'s {coord} is free (drives move a hinge's angle and a "
                       "slider's or pin-slot's displacement)")
                todo = ("give 'displacement' or 'displacement_rate' (along the line)"
                        if "displacement" in have else "drive a hinge's angle instead")
            else:
                why = f"a {kind} has " + (" and ".join(have) if have else "no coordinate")
                todo = ("give " + " or ".join(
                    k for k, (c, _r) in self.DRIVE_KEYS.items() if c in have and
                    (c != "angle" or kind == "hinge")) if have and kind in
                    ("hinge", "slider", "pin-slot") else "drive a hinge, a slider or a pin-slot")
            self.add(path + (key,), f"drive '{name}' gives the {coord} of joint '{joint}': "
                     f"{why}", todo, key=True)
            return
        parent = self.joints[joint]["parent"]
        if coord == "angle" and self.is_point_mass(parent):
            self.add(path + (key,), f"drive '{name}' turns joint '{joint}', whose parent "
                     f"'{parent}' is a point mass: it has no orientation to measure the "
                     "angle from, nor to take the motor's reaction torque",
                     f"make '{parent}' a rigid body (a motor needs a body to push "
                     "against), or drive a hinge between rigid bodies or bars", key=True)
            return
        if (joint, coord) in self.driven:
            self.add(path + ("joint",), f"the {coord} of joint '{joint}' is already driven by "
                     f"drive '{self.driven[joint, coord]}': two drives on one coordinate "
                     "over-constrain it", "remove one of them, or add their motions in one "
                     "drive (a list of functions is their sum)")
            return
        if joint in getattr(self, "closures", []):
            self.add(path + ("joint",), f"joint '{joint}' closes a loop: its {coord} is not a "
                     "coordinate of the tree mbsim hangs the mechanism from",
                     "drive another joint of the loop (one whose child the loop reaches "
                     "first from ground)")
            return
        self.driven[joint, coord] = name
        entry = raw_initial.get(joint, {}) if isinstance(raw_initial.get(joint), dict) else {}
        given = self.data.get("initial", {}).get(joint, {})
        rate_key = self.RATE_OF[coord]
        if entry.get("solve"):
            self.add(("initial", joint, "solve"), f"joint '{joint}' is driven by drive "
                     f"'{name}': its {coord} is not free to solve", "remove 'solve: true'",
                     key=True)
        program = timefn.compile(d[key])
        if is_rate:
            start = float(given.get(coord, 0.0))
            rate_program = program
            program = timefn.plus(timefn.integrate(rate_program, t0), start)
        v0, dv0, _ = timefn.evaluate(program, 0, t0)
        unit = "rad" if coord == "angle" else "m"
        for k, value in ((coord, v0), (rate_key, dv0)):
            if k in entry and (not is_rate or k == rate_key):
                have = float(given[k])
                if abs(have - value) > 1e-9 * max(1.0, abs(value)):
                    u = unit + ("/s" if k == rate_key else "")
                    self.add(("initial", joint, k), f"initial {k} {have:.9g} {u} of joint "
                             f"'{joint}' contradicts drive '{name}', which gives "
                             f"{value:.9g} {u} at t = {t0:g} s",
                             f"remove 'initial.{joint}.{k}' (the drive sets it), or make the "
                             "drive start there (an offset, or a phase)")
        self.data.setdefault("initial", {}).setdefault(joint, {}).update(
            {coord: v0, rate_key: dv0})
        self.drive_models.append(Drive(name=name, kind=coord, programs=(program,),
                                       joint=joint, mode="rate" if is_rate else "position",
                                       spec={key: d[key]}))

    def _check_path_drive(self, name, d, path, motion, t0, raw_initial) -> None:
        from mbsim.elements import timefn
        from mbsim.model.types import Drive

        body = d["body"]
        if body not in self.bodies:
            self.add(path + ("body",), f"drive '{name}' names body '{body}', which does not "
                     "exist", suggest(body, list(self.bodies)) or
                     "name one of the bodies in 'bodies'")
            return
        holders = [n for n, j in self.joints.items() if j["child"] == body]
        if holders:
            self.add(path + ("body",), f"body '{body}' is held by joint '{holders[0]}': a "
                     "path drive moves a free body (its point follows x(t), y(t))",
                     f"drive joint '{holders[0]}' instead, or hang the body from the driven "
                     "one (a carrier)")
            return
        wrong = [k for k in motion if k not in ("x", "y")]
        if wrong or not {"x", "y"} <= set(motion):
            what = (f"'{wrong[0]}' is for a joint's coordinate" if wrong else
                    "a path needs both 'x' and 'y'")
            self.add(path + ((wrong[0],) if wrong else ()), f"drive '{name}' moves body "
                     f"'{body}' along a path: {what}", "give 'x' and 'y' (functions of "
                     "time, m; a constant holds that coordinate)", key=True)
            return
        if body in self.driven:
            self.add(path + ("body",), f"body '{body}' is already driven by drive "
                     f"'{self.driven[body]}'", "drive each body by one path")
            return
        given_point = d.get("point")
        if self.is_point_mass(body) and given_point is not None and (
                isinstance(given_point, str)
                or tuple(float(v) for v in given_point) != (0.0, 0.0)):
            self.add(path + ("point",), f"body '{body}' is a point mass: its point is its "
                     "centre", "remove 'point' (or make the body a rigid body with that "
                     "point)", key=True)
            return
        self.driven[body] = name
        point = self._point(body, d.get("point")) if not self.is_point_mass(body) \
            else (0.0, 0.0)
        programs = (timefn.compile(d["x"]), timefn.compile(d["y"]))
        (x0, vx, _), (y0, vy, _) = (timefn.evaluate(p, 0, t0) for p in programs)
        given = dict(self.data.get("initial", {}).get(body, {}))
        entry = raw_initial.get(body, {}) if isinstance(raw_initial.get(body), dict) else {}
        phi, omega = float(given.get("angle", 0.0)), float(given.get("rate", 0.0))
        arm = rotate(phi, point)
        turn = cross(omega, arm)
        pos = (x0 - arm[0], y0 - arm[1])
        vel = (vx - turn[0], vy - turn[1])
        for k, value in (("position", pos), ("velocity", vel)):
            if k in entry:
                have = [float(v) for v in given[k]]
                if max(abs(have[i] - value[i]) for i in range(2)) > 1e-9 * max(
                        1.0, abs(value[0]), abs(value[1])):
                    self.add(("initial", body, k), f"initial {k} [{have[0]:.9g}, "
                             f"{have[1]:.9g}] of body '{body}' contradicts drive '{name}', "
                             f"which puts it at [{value[0]:.9g}, {value[1]:.9g}] at t = "
                             f"{t0:g} s", f"remove 'initial.{body}.{k}' (the drive sets "
                             "it), or make the path start there")
        self.data.setdefault("initial", {}).setdefault(body, {}).update(
            position=list(pos), velocity=list(vel))
        self.drive_models.append(Drive(name=name, kind="path", programs=programs,
                                       body=body, point=tuple(point),
                                       spec={"x": d["x"], "y": d["y"]}))

    def _check_forces(self) -> None:
        """Each force entry by its element type's own checks (as format 1); every body no
        joint holds is free."""
        super()._check_forces()
        held = {j["child"] for j in self.joints.values()}
        self.free = {b for b in self.bodies if b not in held}

    def _check_joint(self, name: str, joint: dict) -> None:
        """A joint at points: its ends, where its points are; a slider's or pin-slot's
        axis and a pin-slot's free rotation."""
        self._check_at_points(name, joint)
        kind = joint["type"]
        if kind == "hinge":
            return
        path = ("joints", name)
        if kind == "rod":
            if not float(joint["length"]) > 0.0:
                self.add(path + ("length",), f"the length of rod '{name}' is "
                         f"{float(joint['length']):g} m: a rod needs a positive length",
                         "give the distance between its two points, e.g. 'length: 1 m' (to "
                         "hold the points together, use 'type: hinge')")
            return
        if kind == "weld":
            if "axis" in self.raw["joints"][name]:
                self.add(path + ("axis",), "a weld has no axis: it holds its child's point "
                         "at the parent's point", "remove 'axis', or make it 'type: slider' "
                         "to let the child slide along it", key=True)
            return
        if "axis" not in joint:
            self.add(path, f"missing 'axis': the direction of the {kind}'s line",
                     "add 'axis: [ux, uy]' (in the parent's frame; the scene's for ground)",
                     key=True)
        elif math.hypot(*joint["axis"]) == 0.0:
            self.add(path + ("axis",), f"the axis of {kind} '{name}' is zero: it has no "
                     "direction", "give the line's direction, e.g. 'axis: [1, 0]'")
        if kind == "pin-slot" and "angle" in self.raw["joints"][name]:
            self.add(path + ("angle",), "a pin-slot's rotation is free: it has no locked "
                     "'angle'", f"give its initial relative angle as 'initial.{name}: "
                     "{angle: ...}', or make it 'type: slider' to lock the rotation",
                     key=True)

    def _check_at_points(self, name: str, joint: dict) -> None:
        parent, child = joint["parent"], joint["child"]
        path = ("joints", name)
        raw = self.raw["joints"][name]
        kind = joint["type"]
        self._check_ends(path, parent, child)
        self._check_point_mass_ends(name, joint)
        where = {"hinge": "the hinge point", "rod": "the rod's end"}.get(kind,
                                                                         "a point of the line")
        if parent == GROUND:
            if "parent_point" in raw:
                self.add(path + ("parent_point",), f"'parent_point' is only for a {kind} "
                         f"whose parent is a body", f"give the fixed {where[4:]} as 'at: "
                         "[x, y]' (in the scene frame) instead", key=True)
        else:
            if "at" in raw:
                self.add(path + ("at",), f"'at' is only for a {kind} whose parent is ground",
                         f"give {where} on '{parent}' as 'parent_point' (a point "
                         "name or [a, b] in its frame) instead", key=True)
            elif ("parent_point" not in raw and parent in self.bodies
                  and not self.is_point_mass(parent)):
                self.add(path, f"missing 'parent_point': where on '{parent}' {where} is",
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

    def is_point_mass(self, body: str) -> bool:
        return body in self.bodies and self.bodies[body]["type"] not in RIGID

    def _check_point_mass_ends(self, name: str, joint: dict) -> None:
        """A point mass may be either end of a hinge (held at its centre: its point is
        [0, 0]) and the child of a pin-slot (a bead on the line); it has no orientation, so
        no slider or weld holds it (nothing to lock), and it carries no line."""
        kind = joint["type"]
        path = ("joints", name)
        for key, body in (("parent", joint["parent"]), ("child", joint["child"])):
            if not self.is_point_mass(body):
                continue
            if kind in ("slider", "weld") or (kind == "pin-slot" and key == "parent"):
                what = ("carries no line (it has no orientation)" if kind == "pin-slot"
                        else f"has no rotation for a {kind} to lock")
                remedy = ("make it 'type: pin-slot' (a bead on the line: for a point mass "
                          "a slider is one)" if kind == "slider" else
                          "make it 'type: hinge' (for a point mass a weld is one)"
                          if kind == "weld" else
                          f"make '{body}' 'type: rigid' or 'type: bar' to carry the line")
                self.add(path + (key,), f"'{body}' is a point mass: it {what}", remedy)
                continue
            pkey = f"{key}_point"
            point = joint.get(pkey)
            if point is None:
                continue
            if isinstance(point, str) or any(float(v) != 0.0 for v in point):
                self.add(path + (pkey,), f"'{body}' is a point mass: the {kind} holds it at "
                         f"its centre, so its point is [0, 0], not {point!r}",
                         f"write '{pkey}: [0, 0]'" + (" (or leave it out)" if key == "parent"
                                                     else "") + "; to hold it off its "
                         f"centre, make '{body}' 'type: rigid' with that point")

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
        for name in order:
            joint = self.joints[name]
            if joint["type"] == "rod" and not self.is_point_mass(joint["child"]) \
                    and joint["child"] in self.bodies:
                self.add(("joints", name, "child"), f"rod '{name}' holds "
                         f"{self.bodies[joint['child']]['type']} '{joint['child']}' in the "
                         "tree: the rod fixes where its point is, not how the body turns "
                         "about it (a coordinate the tree cannot place)", "hinge it "
                         "instead (a bar between the two points, hinged at both ends), or "
                         "let the rod close a loop (hold the body by another joint first)")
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
        # bodies a path drive moves: the drive gives their position and velocity
        driven = {d["body"] for d in (self.data.get("drives", {}) or {}).values()
                  if isinstance(d, dict) and "body" in d}
        for key, path, given in self._initial_entries():
            if key in self.joints:
                self._not_body_form(key, given)
                self._joint_form(key, path, given)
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
                if "position" not in given and key not in driven:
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
            if body not in raw and not lost and body not in driven:
                pose = "position: [x, y], angle: ..." if self.bodies[body]["type"] in RIGID \
                    else "position: [x, y]"
                self.add(("bodies", body), f"body '{body}' is free (no joint has it as its "
                         "child): give its initial pose", f"add 'initial.{body}: {{{pose}}}' "
                         f"(velocity and rate default to 0), or a joint with 'child: {body}'",
                         key=True)

    def _joint_form(self, name: str, path: tuple, given: set) -> None:
        """A joint's initial entry gives only its own coordinates: a hinge's angle, a
        slider's displacement, a pin-slot's both (and their rates)."""
        keys = self.coordinates(name)
        allowed = set(keys) | {self.RATE_OF[k] for k in keys} | {"solve"} | set(BODY_FORM)
        kind = self.joints[name]["type"]
        for wrong in sorted(given - allowed):
            if not keys and kind == "hinge":
                hint = (f"it holds point mass '{self.joints[name]['child']}' at its centre, "
                        "and a point mass has no angle: the joint has no coordinates; "
                        f"remove 'initial.{name}' (the pose follows from its parent's)")
            elif kind == "pin-slot" and wrong in ("angle", "rate"):
                hint = (f"it holds point mass '{self.joints[name]['child']}', which has no "
                        "angle: give 'displacement' and 'displacement_rate' only")
            elif kind == "weld":
                hint = (f"a weld has no coordinates (its relative angle is "
                        f"'joints.{name}.angle'): remove 'initial.{name}'")
            elif kind == "slider":
                hint = (f"a slider's rotation is locked: give its relative angle as "
                        f"'joints.{name}.angle', and its initial state as 'displacement' "
                        "and 'displacement_rate'")
            else:
                hint = f"give {' and '.join(keys)} (and the rates: " + ", ".join(
                    self.RATE_OF[k] for k in keys) + ")"
            self.add(path + (wrong,), f"'{name}' is a {kind}: it has no '{wrong}'", hint,
                     key=True)

    def _check_sections(self) -> None:
        """Sections cross and record hinge angles only so far (a slider's tracked
        coordinate is a displacement, not an angle)."""
        super()._check_sections()
        for name, section in self.data.get("sections", {}).items():
            path = ("sections", name)
            named = ([] if "every" in section else [(path + ("joint",), section["joint"])]) + [
                (path + ("record", i), j) for i, j in enumerate(section.get("record", []))]
            for where, joint in named:
                if (self.joints.get(joint, {}).get("type") == "hinge"
                        and not self.coordinates(joint)):
                    self.add(where, f"'{joint}' holds point mass "
                             f"'{self.joints[joint]['child']}', which has no angle: "
                             "sections cross and record hinge angles only",
                             "name a hinge whose child is a rigid body or a bar")
                elif self.joints.get(joint, {}).get("type", "hinge") != "hinge":
                    self.add(where, f"'{joint}' is a {self.joints[joint]['type']}: sections "
                             "cross and record hinge angles only so far",
                             "name a hinge here")

    # -- initial state ------------------------------------------------------------------
    def _point(self, body: str, point: Any) -> Vec:
        if point is None:  # a point mass's: its centre
            return (0.0, 0.0)
        if isinstance(point, str):
            return self.points(body)[point]
        return (float(point[0]), float(point[1]))

    # a joint's coordinates, by the key of its initial entry, and the key of each one's rate
    RATE_OF = {"angle": "rate", "displacement": "displacement_rate"}

    def coordinates(self, name: str) -> tuple[str, ...]:
        """The keys of joint ``name``'s coordinates: a hinge's angle, a slider's
        displacement (its rotation is locked), a pin-slot's both."""
        joint = self.joints[name]
        if self.is_point_mass(joint["child"]):  # it has no angle: a pin, a bead
            return {"hinge": (), "pin-slot": ("displacement",), "slider": ("displacement",),
                    "weld": (), "rod": ("angle",)}[joint["type"]]
        return {"hinge": ("angle",), "slider": ("displacement",), "rod": ("angle",),
                "pin-slot": ("displacement", "angle"), "weld": ()}[joint["type"]]

    def tree_coordinates(self, order: list[str], state: InitialState) -> tuple[dict, dict]:
        """The tree joints' coordinates and rates in ``state``, by (joint, key)."""
        theta, rate = {}, {}
        for j, name in enumerate(order):
            values = {"angle": (state.angle[j], state.rate[j]),
                      "displacement": (state.slide[j], state.slide_rate[j])}
            for key in self.coordinates(name):
                theta[name, key], rate[name, key] = values[key]
        return theta, rate

    def given(self, theta: dict, rate: dict) -> dict:
        """Initial entries (joint -> {key: value}) from coordinates and rates by (joint, key)."""
        out: dict = {}
        for (name, key), value in theta.items():
            out.setdefault(name, {})[key] = value
            out[name][self.RATE_OF[key]] = rate[name, key]
        return out

    def axis(self, name: str) -> Vec:
        """The unit direction of a slider's or pin-slot's line (its parent's frame)."""
        ux, uy = (float(v) for v in self.joints[name].get("axis", (1.0, 0.0)))
        norm = math.hypot(ux, uy)
        return (ux / norm, uy / norm)

    def initial_state(self, order: list[str], given: dict | None = None) -> InitialState:
        """Poses and velocities of every body, parents first. For a hinge
        φ_c = φ_p + θ, ω_c = ω_p + θ̇, P = r_p + R(φ_p) p_p (ground: at),
        v_P = v_p + ω_p × R(φ_p) p_p; for a slider or pin-slot P = O + s u (O, u the line's
        point and axis as the parent carries them), v_P = v_O + ω_p × (s u) + ṡ u, and
        φ_c = φ_p + φ₀ (a slider's locked angle; a pin-slot's θ); then r_c = P − R(φ_c) p_c,
        v_c = v_P − ω_c × R(φ_c) p_c. ``given``: joint name -> entries (angle, rate,
        displacement, displacement_rate) instead of the file's (the loop closing's guesses).
        """
        entries = dict(self.data.get("initial", {}))
        for name, values in (given or {}).items():
            entries[name] = values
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
        slide: list[float] = []
        slide_rate: list[float] = []
        for name in order:
            joint = self.joints[name]
            parent, child = joint["parent"], joint["child"]
            entry = entries.get(name, {})
            theta, theta_dot = float(entry.get("angle", 0.0)), float(entry.get("rate", 0.0))
            if joint["type"] in ("slider", "weld"):
                theta, theta_dot = float(joint.get("angle", 0.0)), 0.0
            s = float(entry.get("displacement", 0.0))
            s_dot = float(entry.get("displacement_rate", 0.0))
            if parent == GROUND:
                phi_p, omega_p = 0.0, 0.0
                hinge, hinge_v = (float(joint["at"][0]), float(joint["at"][1])), (0.0, 0.0)
            else:
                phi_p, omega_p = phi[parent], omega[parent]
                arm = rotate(phi_p, self._point(parent, joint.get("parent_point")))
                turn = cross(omega_p, arm)
                hinge = (pos[parent][0] + arm[0], pos[parent][1] + arm[1])
                hinge_v = (vel[parent][0] + turn[0], vel[parent][1] + turn[1])
            if joint["type"] == "rod":  # a point-mass child at the rod's far end
                psi, length = phi_p + theta, float(joint["length"])
                c, sn = math.cos(psi), math.sin(psi)
                w = omega_p + theta_dot
                pos[child] = (hinge[0] + length * c, hinge[1] + length * sn)
                vel[child] = (hinge_v[0] - length * w * sn, hinge_v[1] + length * w * c)
                phi[child], omega[child] = 0.0, 0.0
                angle.append(theta)
                rate.append(theta_dot)
                slide.append(length)
                slide_rate.append(0.0)
                continue
            if joint["type"] in ("slider", "pin-slot"):  # move along the line
                u = rotate(phi_p, self.axis(name))
                turn = cross(omega_p, (s * u[0], s * u[1]))
                hinge = (hinge[0] + s * u[0], hinge[1] + s * u[1])
                hinge_v = (hinge_v[0] + turn[0] + s_dot * u[0],
                           hinge_v[1] + turn[1] + s_dot * u[1])
            else:
                s = s_dot = 0.0
            if self.is_point_mass(child):  # its angle is 0: its joint's is −φ_p
                theta, theta_dot = -phi_p, -omega_p
            phi[child], omega[child] = phi_p + theta, omega_p + theta_dot
            arm = rotate(phi[child], self._point(child, joint["child_point"]))
            turn = cross(omega[child], arm)
            pos[child] = (hinge[0] - arm[0], hinge[1] - arm[1])
            vel[child] = (hinge_v[0] - turn[0], hinge_v[1] - turn[1])
            angle.append(theta)
            rate.append(theta_dot)
            slide.append(s)
            slide_rate.append(s_dot)
        return InitialState(angle=tuple(angle), rate=tuple(rate),
                            position=tuple(pos[b] for b in self.bodies),
                            velocity=tuple(vel[b] for b in self.bodies),
                            orientation=tuple(phi[b] for b in self.bodies),
                            spin=tuple(omega[b] for b in self.bodies),
                            slide=tuple(slide), slide_rate=tuple(slide_rate))

    def joint_model(self, name: str):
        """The model of joint ``name``: a :class:`Revolute` or a :class:`Prismatic`."""
        joint = self.joints[name]
        parent, child = joint["parent"], joint["child"]
        at = (self._point(parent, joint.get("parent_point")) if parent != GROUND
              else (float(joint["at"][0]), float(joint["at"][1])))
        point = self._point(child, joint["child_point"])
        if joint["type"] == "hinge" and (self.is_point_mass(child)
                                         or self.is_point_mass(parent)):
            # a pin: the point held on two perpendicular lines, n·(P_c − O) = 0 and
            # u·(P_c − O) = 0 (both linear at a point-mass end), no rotation row
            return Prismatic(name=name, parent=parent, child=child,
                             parent_point=at,
                             axis=(1.0, 0.0), child_point=point, locked=False, fixed=True)
        if joint["type"] == "hinge":
            return Revolute(name=name, parent=parent, child=child, parent_point=at,
                            child_point=point)
        if joint["type"] == "rod":
            return Prismatic(name=name, parent=parent, child=child, parent_point=at,
                             axis=(1.0, 0.0), child_point=point, locked=False,
                             rod_length=float(joint["length"]))
        return Prismatic(name=name, parent=parent, child=child, parent_point=at,
                         axis=self.axis(name), child_point=point,
                         locked=joint["type"] in ("slider", "weld"),
                         angle=float(joint.get("angle", 0.0)), fixed=joint["type"] == "weld")


def _body(name: str, body: dict):
    if body["type"] not in RIGID:
        return Body(name=name, mass=body["mass"], type=body["type"])
    inertia = (body["mass"] * body["length"] ** 2 / 12.0 if body["type"] == "bar"
               else body["inertia"])
    return RigidBody(name=name, mass=body["mass"], inertia=inertia,
                     points=tuple(body_points(body).items()), type=body["type"])


def _forces(data: dict) -> tuple:
    from mbsim.elements.registry import TYPES
    from mbsim.model.types import Element

    element = {t.type_name: t.name for t in TYPES if t.collection == "forces"}
    return tuple(Element(n, element[f["type"]], dict(f))
                 for n, f in (data.get("forces", {}) or {}).items())


def _build(checker, source: Source, data: dict, order: list[str],
           initial: InitialState) -> Model:
    sections = tuple(
        section(n, s, tuple(s["record"]) if "record" in s else
                tuple(n for n in order if data["joints"][n]["type"] == "hinge"
                      and checker.coordinates(n)))
        for n, s in data["sections"].items())
    sim = data["simulation"]
    return Model(
        name=data["name"], gravity=tuple(data["gravity"]),
        bodies=tuple(_body(n, b) for n, b in data["bodies"].items()),
        joints=tuple(checker.joint_model(n) for n in order), initial=initial,
        simulation=Simulation(t_end=sim["t_end"], dt=sim["dt"], tolerance=sim["tolerance"],
                              max_iterations=int(sim["max_iterations"]),
                              t_start=sim["t_start"]),
        output=Output(every=int(data["output"]["every"])), sections=sections,
        description=data["description"], space=data["space"], forces=_forces(data),
        drives=tuple(getattr(checker, "drive_models", ())),
        assembled=tuple(getattr(checker, "assembled", ())),
        format_version=2, source_path=source.file, source_text=source.text)
