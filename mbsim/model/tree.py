"""The tree of a format-1 scene: which bodies hang from what, and where they hang.

Model-level facts (NumPy only), used by the assembly for its natural scales and by gravity
for the zero of its potential.
"""
from __future__ import annotations

import numpy as np

from mbsim.model.types import GROUND, Model


def free_bodies(model: Model) -> list[int]:
    """Indices of the bodies no joint holds (held by forces only)."""
    held = {jt.child for jt in model.joints}
    return [i for i, b in enumerate(model.bodies) if b.name not in held]


def path_lengths(model: Model, free: float = 0.0) -> np.ndarray:
    """For each body, the summed rod length from its ground pivot (m); a free body and
    the chain below it count from ``free``."""
    index = {b.name: i for i, b in enumerate(model.bodies)}
    out = np.zeros(len(model.bodies))
    out[free_bodies(model)] = free
    for jt in model.joints:  # parents first
        base = 0.0 if jt.parent == GROUND else out[index[jt.parent]]
        out[index[jt.child]] = base + jt.length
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
        at = np.array(jt.at if jt.at is not None else (0.0, 0.0), dtype=np.float64)
        base = at if jt.parent == GROUND else low[index[jt.parent]]
        low[index[jt.child]] = base + jt.length * ghat
    return low
