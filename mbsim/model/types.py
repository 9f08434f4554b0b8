"""The resolved mechanism model: frozen, SI, fully defaulted.

This is what the loader (:mod:`mbsim.model.loader`) produces and what every later stage
(assembly, solver, results) consumes. Nothing here knows about YAML or JSON Schema.

Conventions (format version 1, planar scenes):

* The scene frame has x to the right and y up; gravity is a vector in that frame.
* A hinge joins ``parent`` (``"ground"`` or a body) to ``child`` by a rigid massless rod of
  ``length``. Its angle θ is the rod's direction from the parent point to the child, measured
  from straight down (−y), counter-clockwise positive, so
  ``child = pivot + length * (sin θ, −cos θ)`` and the rate is dθ/dt.
* ``joints`` are ordered so that every joint's parent body is the child of an earlier joint
  (a tree, ground first): a parent is always resolved before its children.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Optional

GROUND = "ground"


@dataclass(frozen=True)
class Body:
    """A planar point mass: two displacement and two momentum coordinates."""

    name: str
    mass: float  # kg
    type: str = "point-mass"


@dataclass(frozen=True)
class Joint:
    """A hinge: parent point and child joined by a rigid massless rod.

    ``at`` is the pivot in the scene frame when the parent is ground (m), else ``None``
    (the pivot is the parent body's position).
    """

    name: str
    parent: str  # a body name or GROUND
    child: str  # a body name
    length: float  # m
    at: Optional[tuple[float, float]] = None
    type: str = "hinge"


@dataclass(frozen=True)
class RigidBody:
    """A planar rigid body (format 2), in natural coordinates: its centre of mass r and a unit
    director d, the body's local x axis (the body's angle is atan2(d_y, d_x), counter-
    clockwise from the scene's x axis). A point with body-frame coordinates (a, b) is at
    r + a d + b R d, R the rotation by +90°.

    ``points`` are the named points in the body frame (m), centre of mass at the origin. A
    ``bar`` (``type``) is a uniform slender bar of length L: inertia m L²/12 and its ends
    ``a`` at (−L/2, 0) and ``b`` at (+L/2, 0).
    """

    name: str
    mass: float  # kg
    inertia: float  # kg m², about the centre of mass
    points: tuple[tuple[str, tuple[float, float]], ...] = ()
    type: str = "rigid"  # "rigid" | "bar", as written

    def point(self, name: str) -> tuple[float, float]:
        return dict(self.points)[name]


@dataclass(frozen=True)
class Revolute:
    """A hinge of format 2 (revolute joint): a point of ``child`` is held at a point of
    ``parent`` (a body, or ground: a fixed scene point); the relative rotation is free.

    ``parent_point`` is in the parent's body frame (m), or the scene point for ground;
    ``child_point`` in the child's body frame. Its coordinate is the relative angle
    φ_child − φ_parent (φ of ground = 0), continuous, and its rate.
    """

    name: str
    parent: str  # a body name or GROUND
    child: str  # a body name
    parent_point: tuple[float, float]  # m
    child_point: tuple[float, float]  # m
    type: str = "revolute"


@dataclass(frozen=True)
class Prismatic:
    """A slider (prismatic joint) or a pin-slot of format 2: the point ``child_point`` of
    ``child`` moves along the line through ``parent_point`` with unit direction ``axis``,
    both fixed in ``parent`` (its body frame; for ground, the scene frame).

    A slider (``locked``) also holds the relative rotation φ_child − φ_parent at ``angle``
    (rad); a pin-slot leaves it free. Its coordinate is the displacement
    s = (P_child − O)·u along the axis (m; O the line's point, u the axis, both as the
    parent carries them now) and its rate (m/s); a pin-slot's relative angle is its second.
    A weld (``fixed``, ``locked``) holds the point at ``parent_point`` and the rotation at
    ``angle``: the two bodies move as one.
    """

    name: str
    parent: str  # a body name or GROUND
    child: str  # a body name
    parent_point: tuple[float, float]  # m: the line's point (parent frame, or scene)
    axis: tuple[float, float]  # unit direction of the line (parent frame, or scene)
    child_point: tuple[float, float]  # m, child frame
    locked: bool = True  # slider (rotation locked) or pin-slot (rotation free)
    angle: float = 0.0  # rad: the slider's fixed relative rotation φ_child − φ_parent
    fixed: bool = False  # a weld: the point held at the line's point too (and locked)
    type: str = "prismatic"
    # a rod (> 0, m): instead of the line, the massless distance link |P_c − P_p| = rod_length
    # between child_point and parent_point (docs/derivation.md §15); axis, locked, angle,
    # fixed unused
    rod_length: float = 0.0


@dataclass(frozen=True)
class Section:
    """A Poincaré section: ``joint``'s angle crosses ``angle`` (mod 2π) in ``direction``
    (an angle section), or, with ``every`` > 0, the instants t_k = ``phase`` + k·``every``
    of the run, t_start ≤ t_k ≤ t_end (a time section, stroboscopic; ``joint`` is "")."""

    name: str
    joint: str
    angle: float  # rad
    direction: str  # "decreasing" | "increasing" | "both"
    record: tuple[str, ...]  # joint names whose angle and rate are recorded
    every: float = 0.0  # s: the period of a time section (0: an angle section)
    phase: float = 0.0  # s: a time section's times are phase + k·every

    @property
    def is_time(self) -> bool:
        return self.every > 0.0


@dataclass(frozen=True)
class Simulation:
    t_end: float  # s
    dt: float  # s
    tolerance: float  # relative Newton tolerance (see mbsim.solver)
    max_iterations: int
    t_start: float = 0.0  # s


@dataclass(frozen=True)
class Output:
    every: int  # keep every k-th step


@dataclass(frozen=True)
class InitialState:
    """A consistent initial state, in both joint and body form.

    Tuples are in model order: ``angle``/``rate`` follow ``Model.joints``;
    ``position``/``velocity`` follow ``Model.bodies``.
    """

    angle: tuple[float, ...]  # rad
    rate: tuple[float, ...]  # rad/s
    position: tuple[tuple[float, float], ...]  # m (a rigid body's: its centre of mass)
    velocity: tuple[tuple[float, float], ...]  # m/s
    # per body (Model.bodies order), format 2: orientation φ (rad, counter-clockwise from
    # the scene's x axis) and angular rate (rad/s); empty in format 1 (point masses only)
    orientation: tuple[float, ...] = ()
    spin: tuple[float, ...] = ()
    # per joint (Model.joints order), format 2: a prismatic joint's displacement along its
    # axis (m) and its rate (m/s); zeros for hinges (empty when the model has no slider)
    slide: tuple[float, ...] = ()
    slide_rate: tuple[float, ...] = ()


@dataclass(frozen=True)
class Drive:
    """A prescribed motion of format 2 (a rheonomic constraint; ``docs/derivation.md`` §16).

    ``kind`` ``"angle"``: hinge ``joint``'s angle φ_child − φ_parent follows θ(t) (rad);
    ``"displacement"``: slider or pin-slot ``joint``'s displacement follows s(t) (m);
    ``"path"``: the point ``point`` (body frame, m) of ``body`` follows (x(t), y(t)) (m).
    ``programs``: the time functions of the coordinate(s) as compiled by
    :func:`mbsim.elements.timefn.compile` (one, or x and y for a path); a motor in speed
    mode (``mode`` ``"rate"``) is held by the integral of its rate from t_start plus the
    initial coordinate, so its program is that integral's. ``spec``: the functions as the
    file gives them (SI), by key, for descriptions.
    """

    name: str
    kind: str  # "angle" | "displacement" | "path"
    programs: tuple = field(hash=False, compare=False)  # of float64 arrays
    joint: str = ""
    body: str = ""
    point: tuple[float, float] = (0.0, 0.0)
    mode: str = "position"  # "position" | "rate"
    spec: dict = field(default_factory=dict, hash=False, compare=False)


@dataclass(frozen=True)
class Element:
    """One entry of an element collection (``forces``): its name, its element type (the
    registry name, :mod:`mbsim.elements.registry`) and its parameters in SI, defaulted, as
    the type's schema fragment gives them (the type reads them when it builds its arrays)."""

    name: str
    element: str
    params: dict = field(hash=False, compare=True)


@dataclass(frozen=True)
class Model:
    """A validated, resolved mechanism in SI units."""

    name: str
    gravity: tuple[float, float]  # m/s^2
    bodies: tuple[Body, ...]
    joints: tuple[Joint, ...]
    initial: InitialState
    simulation: Simulation
    output: Output
    sections: tuple[Section, ...] = ()
    description: str = ""
    forces: tuple = ()  # Element, file order
    drives: tuple = ()  # Drive, file order (format 2)
    space: str = "planar"
    format_version: int = 1
    source_path: Optional[str] = None
    source_text: str = field(default="", repr=False)
    # things that are valid but probably not meant (mbsim.errors.Problem rows), e.g. an
    # angle of 120 with no unit, read as 120 rad
    warnings: tuple = field(default=(), repr=False, compare=False)
    # what closing the loops moved (format 2): (joint, coordinate key, guess, solved, rate
    # guessed, rate solved) per free coordinate of the tree, in SI (rad, m; rad/s, m/s)
    assembled: tuple = field(default=(), repr=False, compare=False)

    # -- lookups -----------------------------------------------------------------------
    def body_index(self, name: str) -> int:
        for i, b in enumerate(self.bodies):
            if b.name == name:
                return i
        raise KeyError(name)

    def joint_index(self, name: str) -> int:
        for i, j in enumerate(self.joints):
            if j.name == name:
                return i
        raise KeyError(name)

    def with_simulation(self, **changes) -> "Model":
        """A copy with some simulation settings changed (e.g. from the command line)."""
        return replace(self, simulation=replace(self.simulation, **changes))

    def with_output(self, **changes) -> "Model":
        return replace(self, output=replace(self.output, **changes))
