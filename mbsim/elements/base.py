"""The element-type protocol: what one module declares about one element type.

An element type is one :class:`ElementType` value, ``TYPE``, in its own module of
:mod:`mbsim.elements`, listed once in :mod:`mbsim.elements.registry`. It owns:

* ``build(model, layout)``: its instances in the model as a *struct of arrays* ``(I, F)``:
  an int64 table (n, n_I) of the z-slots each instance reads and writes (looked up from
  ``layout``, :class:`mbsim.assembly.graph.Layout`, and stored per instance: the terms never
  compute an offset) and a float64 table (n, n_F) of its parameters, columns named by
  module constants. Two arrays per type, not one per field: numba passes every field of
  every array as its own argument to a non-inlined function (``newton``, once a step), and
  one array per field measured 13 % slower on the seed case. A model without instances
  gets the same arrays with length zero, so every model has the same array types and one
  compiled signature serves all.
* ``residual(e, s, z, zn, t, dt, R)`` and ``jacobian(e, s, z, zn, t, dt, J)``: plain Python on
  scalars and arrays, instance ``e`` of struct ``s``, *adding* its rows of the step residual
  R and its blocks of ∂R/∂z over the step from t (= t_n) to t + dt (a time-dependent
  element, a drive or a load, evaluates its functions of time there). They are compiled (inlined) by the generated
  :mod:`mbsim.kernels._assembled`; called from Python on NumPy arrays they are the same
  terms uncompiled (the twin the tests compare to the compact form of
  :mod:`mbsim.assembly.compact`).
* ``pattern(s)``: the (row, column) entries its Jacobian block may write (the elimination
  plan's input; a test checks the kernels write nowhere else).
* ``kinematics(e, s, z, zn, t, h, theta_prev, omega_prev, theta, omega)`` (joints only): the
  joint's angle and rate after a step, into its angle slot; returns its constraint
  violation (m).
* ``dissipation(e, s, z, zn, t, dt)`` (optional): work removed by the instance over the step
  (J, ≥ 0), summed into ``/energy/dissipated`` inside the compiled loop.
* ``work(e, s, z, zn, t, dt)`` (optional): work the instance (a drive, a load) puts into the
  system over the step (J, either sign), summed into ``/energy/input``. With its rows'
  contributions r_ξ, r_ρ to R it is (Δρ·r_ρ − Δξ·r_ξ)/Δt, which makes the budget exact
  (``docs/derivation.md`` §16).
* ``rows(graph, s, e)``: its terms as ``mbsim graph`` prints them, ``(row name, text)``
  pairs, under the name ``label(graph, e)`` (default: the type's name).
* ``schema``: its fragment of the mechanism schema: for a type of format 1 placed where
  ``mbsim/model/schema_base.json`` says ``{"x-element": NAME}``; for a type with a
  ``collection`` (e.g. ``"forces"``) the schema of one entry (``type: TYPE_NAME`` plus its
  parameters), under ``$defs/NAME`` and the collection's ``additionalProperties``.
  :mod:`mbsim.model.schemagen` writes ``schemas/mechanism.schema.json`` from them.
* ``check(checker, name, entry)``, ``bodies(entry)``: resolution checks of a collection
  entry (its bodies exist, …) and the bodies it acts on (a body no joint holds but a force
  acts on is *free*: its initial state is given in body form).
* ``reference``: how the minimum-coordinate reference solver (:mod:`mbsim.solver.reference`)
  treats it — ``"native"`` (the tree ODE models it: point mass, hinge, gravity), ``"force"``
  (a force the type computes itself, ``reference_force``, which the solver maps to
  generalised forces Q = Jᵀ F), or the message refusing models that use it.
* ``reference_force(s, x, v)`` (with ``reference = "force"``): the *continuous* force of
  its instances, written independently of its HWP terms (it is the check on them). ``x``,
  ``v`` (…, n_ξ): positions and velocities of every body by ξ slot (as ``potential`` reads
  them), any leading axes; returns ``(f, power)``: the force on every ξ slot (…, n_ξ) (N)
  and the power it dissipates (…,) (W, ≥ 0), integrated into ``/energy/dissipated``.
* ``timescales(entry, masses)`` (optional, collection entries): the time scales the entry
  sets, a list of :class:`Scale` (``masses``: body name → kg), which
  :func:`mbsim.model.timescale.dt_warnings` compares with ``dt`` (``docs/derivation.md`` §8a).

What it owns of the unknown vector z and how the scene starts and is scaled:

* ``slots(model)`` -> :class:`Slots`: its instances' names and, per instance, the names of
  its coordinates ξ and momenta ρ (a body), the number of constraints (each a displacement
  constraint f with multiplier λ and a momentum constraint g with μ) and of tracked
  coordinates (a joint angle: continuous, unwrapped, written as a rate too and usable by a
  section). :class:`mbsim.assembly.graph.Layout` allocates every type's slots from these, in
  registry order, and no code outside it computes an offset.
* ``initial(model, layout, s, z0)`` (optional): its part of the unknowns at t_start.
* ``scales(s, scene, zscale, rscale)`` (optional): the natural size of its unknowns and of its
  residual rows (they make the Newton tolerance relative), from ``scene``
  (:class:`mbsim.assembly.graph.Scene`: lengths, masses carried, a speed, by ξ slot).
* ``kinetic(s, x, v)`` (bodies) and ``potential(s, x)`` (optional): its energy per sample,
  from positions and velocities by ξ slot (…, n_ξ) (NumPy; a body's centre of mass is the
  first two of its ξ slots). A body whose energy needs more (a rigid body's director
  rate) gives ``kinetic_z(s, z)`` from the unknowns z (…, nz) instead.
* ``state(s, z)`` (bodies): the position and velocity (…, n, 2) of its instances.
* ``violation(s, z)`` (joints): how far each instance is from its constraint, (…, n), m.
* ``outputs``: its datasets in a results file, in its instance's group (``bodies/<name>``
  for a body, ``joints/<name>`` for a joint): key, units, long_name, dims (dimension scales,
  :mod:`mbsim.results.layout`) and the field of the marchers' ``Chunk`` it is written from
  (every scheme reports positions and velocities of bodies and angles, rates and
  multipliers of joints).

``kind`` is ``"body"``, ``"joint"`` or ``"force"`` (the paper's Table 1 columns), or
``"drive"`` (a rheonomic joint: its own group of outputs, ``drives/<name>``).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Optional


@dataclass(frozen=True)
class Slots:
    """What the instances of one type own of z (see the module docstring)."""

    names: tuple  # instance names, in the order of the type's struct of arrays
    coordinates: tuple = ()  # per instance: the names of its ξ components ("x", "y")
    momenta: tuple = ()  # per instance: the names of its ρ components ("p", "q")
    # per instance: f/g pairs (each with its λ and μ); a tuple when instances differ (a
    # slider's two, a pin-slot's one)
    constraints: int | tuple = 0
    tracked: int = 0  # per instance: tracked coordinates (joint angles)

    def constraints_of(self, k: int) -> int:
        """The f/g pairs of instance ``k``."""
        c = self.constraints
        return c if isinstance(c, int) else c[k]


@dataclass(frozen=True)
class Scale:
    """A time scale one element entry sets: how fast it can make the bodies move.

    ``kind`` ``"oscillation"``: ``rate`` is an angular frequency ω (rad/s), period 2π/ω;
    ``"decay"``: ``rate`` is 1/τ (1/s), τ the time in which it damps a speed by a factor e.
    ``what`` names the motion for a warning (e.g. "the axial oscillation of spring 'spring'
    ('bob' against ground)"); ``key`` is the entry's parameter it comes from, where the
    warning points; ``bodies`` the bodies it moves, whose scales add up (``docs/derivation.md``
    §8a: ω² ≤ the largest, over bodies, of the sum of ω_e² of the scales on the body).
    """

    kind: str  # "oscillation" | "decay"
    rate: float  # ω (rad/s) or 1/τ (1/s)
    what: str
    key: str
    bodies: tuple = ()


@dataclass(frozen=True)
class ElementType:
    name: str  # the registry key, a valid Python identifier (names the generated loop)
    kind: str  # "body" | "joint" | "force"
    build: Callable
    residual: Callable
    jacobian: Optional[Callable]  # None: the terms do not depend on z (no Jacobian block)
    pattern: Callable
    rows: Callable
    kinematics: Optional[Callable] = None
    dissipation: Optional[Callable] = None
    work: Optional[Callable] = None  # (e, s, z, zn, t, dt) -> J put in over the step
    potential: Optional[Callable] = None
    reference: str = "native"
    reference_force: Optional[Callable] = None  # (s, x, v) -> (f, power); reference "force"
    label: Optional[Callable] = None  # (graph, e) -> the instance's name in ``mbsim graph``
    schema: Optional[dict] = None  # its JSON Schema fragment (see mbsim.model.schemagen)
    collection: Optional[str] = None  # top-level key whose entries it is (e.g. "forces")
    type_name: str = ""  # its ``type:`` in a mechanism file (entries of a collection)
    check: Optional[Callable] = None  # (checker, name, entry) -> add problems; see semantics
    bodies: Optional[Callable] = None  # (entry) -> names of the bodies an entry acts on
    length: Optional[Callable] = None  # (s) -> a characteristic length (m), for scales
    timescales: Optional[Callable] = None  # (entry, masses) -> [Scale], for the dt check
    # Compile the terms inline into the kernels (fastest, but every inlined copy costs compile
    # time on a first run) or as functions of their own, compiled once and called per instance
    # (a type most models do not use: its zero-length loops cost nothing, its code little).
    inline: bool = True
    # plain functions its terms call (and the functions those call), compiled for them by
    # numba's register_jitable in the generated kernels: terms may call only these
    helpers: tuple = ()
    doc: str = ""
    slots: Optional[Callable] = None  # (model) -> Slots; None: owns no slot (a force)
    initial: Optional[Callable] = None  # (model, layout, s, z0) -> None
    # (model, layout, s, theta, omega) -> None: its tracked coordinates at t_start, for a
    # type whose tracked slots are not a joint's angle and rate (a slider's displacement)
    tracked_initial: Optional[Callable] = None
    scales: Optional[Callable] = None  # (s, scene, zscale, rscale) -> None
    kinetic: Optional[Callable] = None  # (s, x, v) -> (...,) J
    kinetic_z: Optional[Callable] = None  # (s, z) -> (...,) J: a body with more than r
    state: Optional[Callable] = None  # (s, z) -> position, velocity (..., n, 2)
    violation: Optional[Callable] = None  # (s, z) -> (..., n) m
    noun: str = ""  # its instances in ``mbsim graph``'s header ("point masses")
    # its datasets in a results file, one group per instance (bodies/<name>, joints/<name>):
    # (key, units, long_name with {name}, dims, the Chunk field it is taken from)
    outputs: tuple = ()
    # outputs computed from the unknowns rather than read from a Chunk field: source name ->
    # (s, z) -> (..., n, ...) for the type's n instances (a hinge's reaction from its λ)
    derived: dict = field(default_factory=dict)


def gather(a, slots):
    """``a[..., slots]`` for a slot table ``slots`` (n, k) of an element type: a view when the
    slots are one ascending run (every format-1 body's are), else a C-contiguous copy.

    Either way NumPy's later reductions see the memory layout they would see on a reshaped
    block of z: its matmul sums in an order that depends on the layout, so this keeps the
    energies bit for bit what the arrays' own reshapes give.
    """
    import numpy as np

    flat = slots.ravel()
    n = flat.shape[0]
    if n and flat[0] >= 0 and np.array_equal(flat, np.arange(flat[0], flat[0] + n)):
        return a[..., flat[0]:flat[0] + n].reshape(a.shape[:-1] + slots.shape)
    return np.ascontiguousarray(a[..., slots])


def empty_int(n: int, *tail: int):
    import numpy as np

    return np.zeros((n,) + tail, dtype=np.int64)


def empty_float(n: int, *tail: int):
    import numpy as np

    return np.zeros((n,) + tail, dtype=np.float64)
