"""Frames for an animation: which instants to draw and where every rod end is.

An animation never draws every step: frames are taken at a fixed frame rate of the movie,
``speed`` simulated seconds per second of movie, and the bodies' positions there are
interpolated (cubic Hermite on stored positions and velocities).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mbsim.post.norms import interpolate_positions


@dataclass(frozen=True)
class Frames:
    """Everything needed to draw each frame.

    Attributes
    ----------
    time : (F,) ndarray
        Simulated time of each frame (s).
    position : (F, nb, 2) ndarray
        Body positions (m), bodies in file order.
    rods : list of (int, int)
        Rod ends as indices: a body index, or −1 − k for the k-th ground pivot.
    pivots : (P, 2) ndarray
        Ground pivots (m).
    """

    time: np.ndarray
    position: np.ndarray
    rods: list
    pivots: np.ndarray

    def ends(self, f: int) -> np.ndarray:
        """(R, 2, 2) rod end points in frame ``f``."""
        nb = self.position.shape[1]
        pts = np.concatenate([self.position[f], self.pivots])
        idx = np.array([[p if p >= 0 else nb - 1 - p for p in rod] for rod in self.rods],
                       dtype=int).reshape(-1, 2)
        return pts[idx]


def frame_times(t0: float, t1: float, fps: float, speed: float,
                max_frames: int | None = None) -> np.ndarray:
    """Frame instants from t0 to t1 (s): ``speed`` simulated seconds per movie second.

    With ``max_frames``, at most that many (the span is cut, not the frame spacing).
    """
    step = speed / fps
    n = int(np.floor((t1 - t0) / step + 1e-9)) + 1
    if max_frames is not None:
        n = min(n, max_frames)
    return t0 + step * np.arange(n)


def topology(model, bodies) -> tuple[list, np.ndarray]:
    """Rods as index pairs (see :class:`Frames`) and ground pivots, from a model."""
    index = {name: i for i, name in enumerate(bodies)}
    rods, pivots = [], []
    for joint in model.joints:
        if joint.parent == "ground":
            pivots.append(joint.at or (0.0, 0.0))
            parent = -len(pivots)
        else:
            parent = index[joint.parent]
        rods.append((parent, index[joint.child]))
    return rods, np.array(pivots, dtype=float).reshape(-1, 2)


def sample_frames(results, times: np.ndarray) -> Frames:
    """Frames at ``times`` (inside the file's span) of an open results file."""
    t = results.time
    times = np.clip(times, t[0], t[-1])
    pos = np.stack([interpolate_positions(t, results.body(b, "position"),
                                          results.body(b, "velocity"), times)
                    for b in results.bodies], axis=1)
    rods, pivots = topology(results.model(), results.bodies)
    return Frames(times, pos, rods, pivots)
