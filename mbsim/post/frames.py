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
    # body-frame points drawn as dots (every named point of a rigid body) and as hinges
    # (the child point of each hinge at points): [(body index, (a, b)), ...]
    points: list = dc_field(default_factory=list)
    hinges: list = dc_field(default_factory=list)

    def place(self, f: int, pairs) -> np.ndarray:
        """(K, 2) scene positions in frame ``f`` of body-frame points ``[(b, (a, b)), ...]``
        (a point mass has no angle: its point is its position)."""
        if not len(pairs):
            return np.zeros((0, 2))
        b = np.array([i for i, _ in pairs], dtype=int)
        p = np.array([q for _, q in pairs], dtype=float)
        phi = self.angle[f, b] if self.angle is not None else np.full(len(b), np.nan)
        c, s = np.cos(phi), np.sin(phi)
        arm = np.stack([c * p[:, 0] - s * p[:, 1], s * p[:, 0] + c * p[:, 1]], axis=-1)
        return self.position[f, b] + np.where(np.isnan(phi)[:, None], 0.0, arm)

    def ends(self, f: int) -> np.ndarray:
        """(R, 2, 2) rod end points in frame ``f``, then the rigid bodies' outline segments
        (a bar from end to end, a rigid body from its centre to each of its points)."""
        nb = self.position.shape[1]
        pts = np.concatenate([self.position[f], self.pivots])
        idx = np.array([[p if p >= 0 else nb - 1 - p for p in rod] for rod in self.rods],
                       dtype=int).reshape(-1, 2)
        pairs = [(b, p) for b, segments in self.outlines.items() for pq in segments
                 for p in pq]
        return np.concatenate([pts[idx], self.place(f, pairs).reshape(-1, 2, 2)])

    def link_length(self) -> float:
        """The shortest rod or outline segment (m; 0 when there is none): the scale the
        markers are drawn to, so that they do not hide the links."""
        ends = self.ends(0)
        lengths = np.hypot(*(ends[:, 1] - ends[:, 0]).T) if len(ends) else np.zeros(0)
        lengths = lengths[lengths > 1e-12]
        return float(lengths.min()) if len(lengths) else 0.0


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
        centres = (tuple(getattr(joint, "child_point", ())) == (0.0, 0.0)
                   and (joint.parent == "ground" or tuple(joint.parent_point) == (0.0, 0.0)))
        if getattr(joint, "rod_length", 0.0) > 0.0 and centres:  # a rod of format 2 between
            if joint.parent == "ground":  # centres (point masses, or one on ground): a rod
                pivots.append(joint.parent_point)
                parent = -len(pivots)
            else:
                parent = index[joint.parent]
            rods.append((parent, index[joint.child]))
            continue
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
    for i, body in _rigid(model, bodies):
        points = dict(body.points)
        if body.type == "bar":
            out[i] = [(points["a"], points["b"])]
        else:
            out[i] = [((0.0, 0.0), p) for p in points.values()] or [((0.0, 0.0), (0.0, 0.0))]
    return out


def marked_points(model, bodies) -> tuple[list, list]:
    """The body-frame points to mark: every named point of each rigid body, and the child
    point of each hinge at points, as ``[(body index, (a, b)), ...]`` (see :class:`Frames`)."""
    index = {name: i for i, name in enumerate(bodies)}
    points = [(i, p) for i, body in _rigid(model, bodies) for p in dict(body.points).values()]
    hinges = [(index[j.child], j.child_point) for j in model.joints
              if hasattr(j, "child_point")]
    return points, hinges


def _rigid(model, bodies):
    """(index, body) of the rigid bodies (those with an inertia) among ``bodies``."""
    for i, name in enumerate(bodies):
        body = model.bodies[model.body_index(name)]
        if hasattr(body, "inertia"):
            yield i, body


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
    points, hinges = marked_points(model, results.bodies)
    angle = None
    if shapes:  # the angle by cubic Hermite on the stored angle and rate, as the positions
        angle = np.full((len(times), len(results.bodies)), np.nan)
        for b in shapes:
            name = results.bodies[b]
            phi = results.body(name, "angle")[:, None]
            w = results.body(name, "angular_rate")[:, None]
            angle[:, b] = interpolate_positions(t, phi, w, times)[:, 0]
    return Frames(times, pos, rods, pivots, angle, shapes, points, hinges)
