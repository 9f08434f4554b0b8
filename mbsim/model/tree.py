"""The tree of a scene: which bodies hang from what, how far, and where they hang.

Model-level facts (NumPy only), used by the assembly for its natural scales, by gravity
for the zero of its potential and by the reference solver for its tree.
"""
from __future__ import annotations

import math

import numpy as np

from mbsim.errors import Problem
from mbsim.model.types import GROUND, Model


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


def path_lengths(model: Model, free: float = 0.0) -> np.ndarray:
    """For each body, the summed length from its ground pivot to its centre of mass (m),
    the longest the chain can reach; a free body and the chain below it count from
    ``free``."""
    index = {b.name: i for i, b in enumerate(model.bodies)}
    out = np.zeros(len(model.bodies))
    out[free_bodies(model)] = free
    for jt in model.joints:  # parents first
        inner, outer = reach(jt)
        base = 0.0 if jt.parent == GROUND else out[index[jt.parent]]
        out[index[jt.child]] = base + inner + outer if inner else base + outer
    return out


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
    for jt in model.joints:  # parents first
        if hasattr(jt, "length"):  # format 1's rod: exactly the lowest place
            at = np.array(jt.at if jt.at is not None else (0.0, 0.0), dtype=np.float64)
            base = at if jt.parent == GROUND else low[index[jt.parent]]
            low[index[jt.child]] = base + jt.length * ghat
            continue
        # a hinge at points: its point can be no lower than |parent point| below the
        # parent's lowest centre, the child's centre no lower than |child point| below it
        # (a lower bound of the heights, so the potential is never negative)
        inner, outer = reach(jt)
        base = (np.array(jt.parent_point, dtype=np.float64) if jt.parent == GROUND
                else low[index[jt.parent]] + inner * ghat)
        low[index[jt.child]] = base + outer * ghat
    return low
