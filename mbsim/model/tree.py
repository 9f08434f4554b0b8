"""The tree of a scene: which bodies hang from what, and where they hang (rod hinges of format
1, and hinges at points of format 2).

Model-level facts (NumPy only), used by the assembly for its natural scales, by gravity
for the zero of its potential and by the reference solver for its tree.
"""
from __future__ import annotations

import numpy as np

from mbsim.errors import Problem
from mbsim.model.types import GROUND, Model, Prismatic, Revolute


def free_bodies(model: Model) -> list[int]:
    """Indices of the bodies no joint holds (held by forces only)."""
    held = {jt.child for jt in model.joints}
    return [i for i, b in enumerate(model.bodies) if b.name not in held]


def joint_parents(model: Model):
    """The tree of joints: ``(parent, child_body, problems, orphans)``.

    ``parent`` (n,) int64: the earlier joint whose child is joint j's parent body, −1 for
    ground (and for an orphan); ``child_body`` (n,) int64: joint j's child's body index;
    ``problems``: a body that is the child of two joints (not an open tree); ``orphans``:
    the joints whose parent body is not the child of an earlier joint (the caller says why).
    """
    n = len(model.joints)
    parent = np.full(n, -1, dtype=np.int64)
    child_body = np.zeros(n, dtype=np.int64)
    problems, orphans = [], []
    joint_of_body: dict[str, int] = {}
    for j, joint in enumerate(model.joints):
        if joint.child in joint_of_body:
            problems.append(Problem(
                f"body {joint.child!r} is already the child of joint "
                f"{model.joints[joint_of_body[joint.child]].name!r}",
                "the reference solver handles open trees only (no closed loops)",
                path=f"joints.{joint.name}"))
        joint_of_body[joint.child] = j
        child_body[j] = model.body_index(joint.child)
        if joint.parent == GROUND:
            continue
        if joint.parent in joint_of_body:
            parent[j] = joint_of_body[joint.parent]
        else:
            orphans.append(j)
    return parent, child_body, problems, orphans


def reach(joint) -> tuple[float, float]:
    """How far a joint carries its child (m): from the parent's centre of mass (or ground
    point) to the joint, and from the joint to the child's centre of mass. Format 1's rod:
    (0, length); a hinge at points: the distances of its two points from the centres."""
    if hasattr(joint, "length"):
        return 0.0, float(joint.length)
    inner = 0.0 if joint.parent == GROUND else math.hypot(*joint.parent_point)
    return inner, math.hypot(*joint.child_point)


def loop_closures(model: Model) -> list[str]:
    """The joints that close a loop: those whose child already hangs from an earlier joint
    (the loader lists the tree's joints parents first and the closing ones after them)."""
    held, closing = set(), []
    for jt in model.joints:
        if jt.child in held:
            closing.append(jt.name)
        held.add(jt.child)
    return closing


def path_lengths(model: Model, free: float = 0.0) -> np.ndarray:
    """For each body, the summed rod length from its ground pivot (m); a free body and
    the chain below it count from ``free``."""
    index = {b.name: i for i, b in enumerate(model.bodies)}
    out = np.zeros(len(model.bodies))
    out[free_bodies(model)] = free
    slide = model.initial.slide
    for j, jt in enumerate(model.joints):  # parents first
        base = 0.0 if jt.parent == GROUND else out[index[jt.parent]]
        out[index[jt.child]] = base + _reach(jt) + (abs(slide[j]) if slide else 0.0)
    return out


def _reach(jt) -> float:
    """How far joint ``jt`` puts its child (its centre of mass) from its parent's, at most:
    a rod's length; for a joint at points (format 2), the distance from the parent's centre
    of mass to its point (none for ground) plus the child's point's from the child's (a
    slider's displacement comes on top)."""
    if isinstance(jt, (Revolute, Prismatic)):
        near = 0.0 if jt.parent == GROUND else float(np.hypot(*jt.parent_point))
        return near + float(np.hypot(*jt.child_point)) + getattr(jt, "rod_length", 0.0)
    return jt.length


def hanging_positions(model: Model) -> np.ndarray:
    """Each body's position (nb, 2) when every rod hangs along gravity (m): the zero of the
    potential energy, so that energy is never negative. A free body has no lowest place:
    its potential is zero at its start."""
    index = {b.name: i for i, b in enumerate(model.bodies)}
    nb = len(model.bodies)
    gravity = np.array(model.gravity, dtype=np.float64)
    gnorm = float(np.hypot(*gravity))
    ghat = gravity / gnorm if gnorm > 0.0 else np.zeros(2)
    pos0 = np.asarray(model.initial.position, dtype=np.float64).reshape(nb, 2)
    free = free_bodies(model)
    low = np.zeros((nb, 2))
    low[free] = pos0[free]
    turn = {}  # a rigid body's hanging orientation, as (cos φ, sin φ)
    closing = set(loop_closures(model))  # their child hangs from its tree joint already
    for jt in model.joints:  # parents first
        if jt.name in closing:
            continue
        if isinstance(jt, (Revolute, Prismatic)):
            low[index[jt.child]] = _hang(jt, low, turn, index, ghat)
            continue
        at = np.array(jt.at if jt.at is not None else (0.0, 0.0), dtype=np.float64)
        base = at if jt.parent == GROUND else low[index[jt.parent]]
        low[index[jt.child]] = base + jt.length * ghat
    return low


def _hang(jt, low, turn, index, ghat) -> np.ndarray:
    """The centre of mass of a hinge's child (format 2) hanging from its parent's point,
    that point straight above it (turned so, its orientation goes into ``turn``): for bars
    hinged end to end, the lowest pose. (With points off a body's axis, a reference pose
    that need not be the lowest: the potential is then zero elsewhere, which only shifts
    the energy by a constant.)"""
    def at(name, point):  # a body point in the hanging pose
        c, s = turn.get(name, (1.0, 0.0))
        a, b = point
        return low[index[name]] + np.array([c * a - s * b, s * a + c * b])

    pivot = (np.array(jt.parent_point, dtype=np.float64) if jt.parent == GROUND
             else at(jt.parent, jt.parent_point))
    a, b = jt.child_point
    r = float(np.hypot(a, b))
    if isinstance(jt, Prismatic) and jt.rod_length > 0.0:  # a rod: its point-mass child below
        return pivot + jt.rod_length * ghat
    if isinstance(jt, Prismatic) and jt.locked:  # a slider: at the line's point, its turn
        c0, s0 = turn.get(jt.parent, (1.0, 0.0)) if jt.parent != GROUND else (1.0, 0.0)
        phi = float(np.arctan2(s0, c0)) + jt.angle
        c, s = float(np.cos(phi)), float(np.sin(phi))
        turn[jt.child] = (c, s)
        return pivot - np.array([c * a - s * b, s * a + c * b])
    if r > 0.0 and np.any(ghat):  # turn the body so that −point points along gravity
        phi = np.arctan2(ghat[1], ghat[0]) - np.arctan2(-b, -a)
        turn[jt.child] = (float(np.cos(phi)), float(np.sin(phi)))
    return pivot + r * ghat
