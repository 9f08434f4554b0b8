"""Frames for an animation: which instants to draw and where every rod end is.

An animation never draws every step: frames are taken at a fixed frame rate of the movie,
``speed`` simulated seconds per second of movie, and the bodies' positions there are
interpolated (cubic Hermite on stored positions and velocities).
"""
from __future__ import annotations

from dataclasses import dataclass
from dataclasses import field as dc_field
from typing import Optional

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
    # rigid bodies (format 2): each body's angle per frame (F, nb) (NaN for a point mass)
    # and its outline, segments between body-frame points: body index -> [(p, q), ...]
    angle: Optional[np.ndarray] = None
    outlines: dict = dc_field(default_factory=dict)

    def ends(self, f: int) -> np.ndarray:
        """(R, 2, 2) rod end points in frame ``f``, then the rigid bodies' outline segments
        (a bar from end to end, a rigid body from its centre to each of its points)."""
        nb = self.position.shape[1]
        pts = np.concatenate([self.position[f], self.pivots])
        idx = np.array([[p if p >= 0 else nb - 1 - p for p in rod] for rod in self.rods],
                       dtype=int).reshape(-1, 2)
        segments = [pts[idx]]
        for b, pairs in self.outlines.items():
            c, s = np.cos(self.angle[f, b]), np.sin(self.angle[f, b])
            turn = np.array([[c, -s], [s, c]])
            for p, q in pairs:
                segments.append((self.position[f, b] + np.array([p, q]) @ turn.T)[None])
        return np.concatenate(segments)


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
    """Rods as index pairs (see :class:`Frames`) and ground pivots, from a model (a hinge
    at points draws no rod: its bodies are drawn by their outlines, :func:`outlines`)."""
    index = {name: i for i, name in enumerate(bodies)}
    rods, pivots = [], []
    for joint in model.joints:
        if not hasattr(joint, "length"):  # a hinge at points: its ground point, no rod
            if joint.parent == "ground":
                pivots.append(joint.parent_point)
            continue
        if joint.parent == "ground":
            pivots.append(joint.at or (0.0, 0.0))
            parent = -len(pivots)
        else:
            parent = index[joint.parent]
        rods.append((parent, index[joint.child]))
    return rods, np.array(pivots, dtype=float).reshape(-1, 2)


def outlines(model, bodies) -> dict:
    """Body index -> outline segments in its own frame: a bar from end 'a' to end 'b', any
    other rigid body from its centre of mass to each of its points."""
    out = {}
    for i, name in enumerate(bodies):
        body = model.bodies[model.body_index(name)]
        points = dict(getattr(body, "points", ()))
        if not hasattr(body, "inertia"):
            continue
        if body.type == "bar":
            out[i] = [(points["a"], points["b"])]
        else:
            out[i] = [((0.0, 0.0), p) for p in points.values()] or [((0.0, 0.0), (0.0, 0.0))]
    return out


def sample_frames(results, times: np.ndarray) -> Frames:
    """Frames at ``times`` (inside the file's span) of an open results file."""
    t = results.time
    times = np.clip(times, t[0], t[-1])
    pos = np.stack([interpolate_positions(t, results.body(b, "position"),
                                          results.body(b, "velocity"), times)
                    for b in results.bodies], axis=1)
    model = results.model()
    rods, pivots = topology(model, results.bodies)
    shapes = outlines(model, results.bodies)
    angle = None
    if shapes:  # the angle by cubic Hermite on the stored angle and rate, as the positions
        angle = np.full((len(times), len(results.bodies)), np.nan)
        for b in shapes:
            name = results.bodies[b]
            phi = results.body(name, "angle")[:, None]
            w = results.body(name, "angular_rate")[:, None]
            angle[:, b] = interpolate_positions(t, phi, w, times)[:, 0]
    return Frames(times, pos, rods, pivots, angle, shapes)
