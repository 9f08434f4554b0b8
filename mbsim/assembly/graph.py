"""The HWP residual graph of a model: coordinate slots, elements and their arrays.

Bodies are nodes that own coordinate slots (a planar point mass owns x, y and p, q: only
what the scene needs); hinges are edges that own a displacement constraint f, a momentum
constraint g and their multipliers λ, μ; gravity is a generalized-force term on each body.
:func:`build` turns a resolved :class:`mbsim.model.types.Model` into a :class:`Graph`: the
plain arrays the compiled kernels (:mod:`mbsim.kernels.hwp`) work on, the names of every
unknown and residual row, the natural scales used to make the Newton tolerance relative,
and the initial unknown vector.

The slot layout is documented in :mod:`mbsim.kernels.hwp`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mbsim.elements.base import gather
from mbsim.elements.registry import TYPES
from mbsim.model.tree import free_bodies, path_lengths  # noqa: F401 (free_bodies: API)
from mbsim.model.types import GROUND, Model


class Layout:
    """Slots of the unknown vector z, allocated from what every element type declares
    (:class:`mbsim.elements.base.Slots`), in registry order: the ξ of every body instance,
    then their ρ, then the λ of every constraint, then their μ; and, apart from z, the
    tracked coordinates (joint angles). The one place that knows the layout: element types
    look their slots up here when they build their tables (``build(model, layout)``).

    For format 1 (point masses, then hinges) this is ``z[2b + k]`` ξ, ``z[2nb + 2b + k]`` ρ,
    ``z[4nb + j]`` λ and ``z[4nb + nj + j]`` μ, as documented in :mod:`mbsim.kernels.hwp`.
    """

    def __init__(self, model: Model):
        declared = [(t, t.slots(model)) for t in TYPES if t.slots is not None]
        self.n_xi = sum(len(d.names) * len(d.coordinates) for _t, d in declared)
        self.n_constraints = sum(d.constraints_of(k) for _t, d in declared
                                 for k in range(len(d.names)))
        self.nz = 2 * self.n_xi + 2 * self.n_constraints
        self.n_tracked = 0
        self._xi: dict = {}  # instance name -> its ξ slots (its ρ slots are n_xi further)
        self._lam: dict = {}  # instance name -> its λ slots (its μ: n_constraints further)
        self._tracked: dict = {}  # instance name -> its tracked-coordinate slots
        unknowns: list = [[], [], [], []]  # ξ, ρ, λ, μ names in slot order
        rows: list = [[], [], [], []]
        xi = lam = 0
        for _t, d in declared:
            for k, name in enumerate(d.names):
                n = len(d.coordinates)
                nc = d.constraints_of(k)
                self._xi[name] = tuple(range(xi, xi + n))
                xi += n
                unknowns[0] += [f"{c}[{name}]" for c in d.coordinates]
                unknowns[1] += [f"{c}[{name}]" for c in d.momenta]
                rows[0] += [f"δ{c}[{name}]" for c in d.coordinates]
                rows[1] += [f"δ{c}[{name}]" for c in d.momenta]
                self._lam[name] = tuple(range(lam, lam + nc))
                lam += nc
                tag = [""] if nc == 1 else [str(i + 1) for i in range(nc)]
                unknowns[2] += [f"λ{i}[{name}]" for i in tag]
                unknowns[3] += [f"μ{i}[{name}]" for i in tag]
                rows[2] += [f"f{i}[{name}]" for i in tag]
                rows[3] += [f"g{i}[{name}]" for i in tag]
                self._tracked[name] = tuple(range(self.n_tracked, self.n_tracked + d.tracked))
                self.n_tracked += d.tracked
        self.unknowns = tuple(unknowns[0] + unknowns[1] + unknowns[2] + unknowns[3])
        self.rows = tuple(rows[0] + rows[1] + rows[2] + rows[3])
        self._bodies = [b.name for b in model.bodies]
        self._joints = [j.name for j in model.joints]
        self._index = {name: i for i, name in enumerate(self._bodies)}
        self._coordinates = {name: (xi, tuple(i + self.n_xi for i in xi))
                             for name, xi in self._xi.items()}
        base = 2 * self.n_xi
        self._constraints = {name: (tuple(base + i for i in lam),
                                    tuple(base + i + self.n_constraints for i in lam))
                             for name, lam in self._lam.items()}
        self.instances = {t.name: d.names for t, d in declared}  # type name -> instance names

    def types(self) -> dict:
        """Instance name -> the name of its element type (the types that own slots)."""
        return {n: t for t, names in self.instances.items() for n in names}

    # by instance name
    def coordinates(self, name: str) -> tuple[tuple, tuple]:
        """The ξ slots and the ρ slots of instance ``name`` (a body)."""
        return self._coordinates[name]

    def constraint_slots(self, name: str) -> tuple[tuple, tuple]:
        """The λ slots and the μ slots of instance ``name`` (a joint)."""
        return self._constraints[name]

    def tracked(self, name: str) -> tuple:
        """The tracked-coordinate slots (joint angles) of instance ``name``."""
        return self._tracked[name]

    # by position in the model's lists (format 1's bodies and joints)
    def body(self, name: str) -> int:
        return self._index[name]

    def xi(self, b: int) -> tuple:
        return self.coordinates(self._bodies[b])[0]

    def rho(self, b: int) -> tuple:
        return self.coordinates(self._bodies[b])[1]

    def multipliers(self, j: int) -> tuple[int, int]:
        """λ and μ of joint ``j`` (a joint with one constraint)."""
        lam, mu = self.constraint_slots(self._joints[j])
        return lam[0], mu[0]


@dataclass(frozen=True)
class Scene:
    """What the element types' ``scales`` read, by ξ slot (n_ξ,): ``length``, the summed
    rod length from ground (m); ``carried``, the mass hanging from the body, itself
    included (kg); and the scene's ``speed`` (m/s) and |g| (m/s²)."""

    length: np.ndarray
    carried: np.ndarray
    speed: float
    gravity: float


def elements(model: Model, layout: Layout) -> tuple:
    """Every element type's struct of arrays for ``model``, in registry order (the ``E`` of
    the kernels); contiguous, so their types are the same for every model."""
    return tuple(tuple(np.ascontiguousarray(a) for a in t.build(model, layout)) for t in TYPES)


@dataclass(frozen=True)
class Graph:
    """Arrays and labels of one model's HWP residual.

    Attributes
    ----------
    layout : the slots of z (:class:`Layout`)
    zscale, rscale : (nz,) float64, natural size of each unknown and residual row
    unknowns, rows : tuple of str, names of the slots ("x[upper]", ...) and rows ("δx[upper]")
    z0 : (nz,) float64, the unknowns at t_start (multipliers zero)
    elements : tuple, every element type's struct of arrays in registry order (the kernels'
        ``E``; see :mod:`mbsim.elements.base`)
    """

    model: Model
    layout: Layout
    zscale: np.ndarray
    rscale: np.ndarray
    unknowns: tuple
    rows: tuple
    z0: np.ndarray
    elements: tuple = ()

    @property
    def nb(self) -> int:
        return len(self.model.bodies)

    @property
    def nj(self) -> int:
        return len(self.model.joints)

    @property
    def nz(self) -> int:
        return self.layout.nz

    @property
    def n_tracked(self) -> int:
        return self.layout.n_tracked

    def tracked0(self) -> tuple[np.ndarray, np.ndarray]:
        """The tracked coordinates and their rates at t_start (n_tracked,), by their slots:
        what each type's ``tracked_initial`` sets (a rigid body's orientation and spin, a
        slider's displacement and angle, …), else a joint's angle and rate."""
        m, layout = self.model, self.layout
        theta = np.zeros(layout.n_tracked)
        omega = np.zeros(layout.n_tracked)
        hooked = set()  # instances whose type sets its own (ElementType.tracked_initial)
        for t, s in zip(TYPES, self.elements):
            if t.tracked_initial is not None:
                t.tracked_initial(m, layout, s, theta, omega)
                hooked.update(layout.instances.get(t.name, ()))
        for j, jt in enumerate(m.joints):  # the others: a joint's angle and rate
            if jt.name not in hooked:
                for slot in layout.tracked(jt.name)[:1]:
                    theta[slot], omega[slot] = m.initial.angle[j], m.initial.rate[j]
        return theta, omega

    def tracked_slot(self, name: str) -> int:
        """The (first) tracked slot of a joint or body, −1 if it has none."""
        slots = self.layout.tracked(name)
        return slots[0] if slots else -1

    def joint_tracked(self) -> np.ndarray:
        """The tracked slot of every joint (nj,), model order."""
        return np.array([self.tracked_slot(jt.name) for jt in self.model.joints],
                        dtype=np.int64)

    # slot helpers (format 1's bodies and joints by position)
    def xi(self, b: int) -> slice:
        s = self.layout.xi(b)
        return slice(s[0], s[-1] + 1)

    def rho(self, b: int) -> slice:
        s = self.layout.rho(b)
        return slice(s[0], s[-1] + 1)

    def lam(self, j: int) -> int:
        return self.layout.multipliers(j)[0]

    def mu(self, j: int) -> int:
        return self.layout.multipliers(j)[1]

    def _typed(self):
        return zip(TYPES, self.elements)

    def state(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions and velocities of every body (…, nb, 2) from unknowns z (…, nz)."""
        parts = [(t.state(s, z), self.layout.instances[t.name]) for t, s in self._typed()
                 if t.state is not None and len(s[0])]
        if len(parts) == 1 and list(parts[0][1]) == [b.name for b in self.model.bodies]:
            return parts[0][0]  # one body type, in the model's order (format 1)
        pos = np.empty(z.shape[:-1] + (self.nb, 2))
        vel = np.empty_like(pos)
        for (r, v), names in parts:
            rows = [self.layout.body(n) for n in names]
            pos[..., rows, :] = r
            vel[..., rows, :] = v
        return pos, vel

    def multipliers(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """λ and μ of every joint (…, nj) from unknowns z (…, nz)."""
        slots = np.array([self.layout.multipliers(j) for j in range(self.nj)],
                         dtype=np.int64).reshape(self.nj, 2)
        return gather(z, slots[:, 0]), gather(z, slots[:, 1])

    def violation(self, z: np.ndarray) -> float:
        """The largest constraint violation (m) of any joint at unknowns z (nz,)."""
        worst = 0.0
        for t, s in self._typed():
            if t.violation is not None and len(s[0]):
                worst = max(worst, float(t.violation(s, z).max(initial=0.0)))
        return worst

    def energy(self, position: np.ndarray, velocity: np.ndarray, z=None):
        """Kinetic, potential and total energy (J) of states ``position``, ``velocity``
        (…, nb, 2) — and, for bodies with more than a position (a rigid body's director),
        the unknowns ``z`` (…, nz) they were taken from: the sums of every element type's
        ``kinetic`` (from positions and velocities by ξ slot) or ``kinetic_z`` (from z) and
        ``potential``.

        Gravity's potential is zero with every rod hanging along gravity, so it is never
        negative and E(0) is non-zero for any moving start. Returns three arrays (…).
        """
        lead = np.shape(position)[:-2]
        if self.layout.n_xi == 2 * self.nb:  # point masses only: ξ is the positions
            n = 2 * self.nb
            x = np.asarray(position).reshape(lead + (n,))
            v = np.asarray(velocity).reshape(lead + (n,))
        else:  # the centre of mass of each body in the first two of its ξ slots
            if z is None:
                raise ValueError("the energy of bodies with orientation needs the unknowns z")
            x = z[..., : self.layout.n_xi]
            v = np.zeros(lead + (self.layout.n_xi,))
            for b, body in enumerate(self.model.bodies):
                v[..., list(self.layout.coordinates(body.name)[0][:2])] = velocity[..., b, :]
        kinetic = potential = None
        for t, s in self._typed():
            if not len(s[0]):
                continue
            if t.kinetic_z is not None and z is not None:  # from ρ: what the proof keeps
                k = t.kinetic_z(s, z)
                kinetic = k if kinetic is None else kinetic + k
            elif t.kinetic is not None:
                k = t.kinetic(s, x, v)
                kinetic = k if kinetic is None else kinetic + k
            if t.potential is not None:
                u = t.potential(s, x)
                potential = u if potential is None else potential + u
        zero = np.zeros(lead)
        kinetic = zero if kinetic is None else kinetic
        potential = zero if potential is None else potential
        return kinetic, potential, kinetic + potential


def build(model: Model) -> Graph:
    """Assemble the residual graph of ``model``: the layout, every element type's struct of
    arrays, the natural scales and the initial unknowns."""
    layout = Layout(model)
    E = elements(model, layout)
    return rebuilt(Graph(model, layout, np.empty(0), np.empty(0), (), (), np.empty(0), E),
                   model)


def rebuilt(graph: Graph, model: Model) -> Graph:
    """:func:`build` of ``model``, a model of ``graph``'s mechanism that differs from it in
    its initial state only (a sweep's members over ``initial.*`` keys): the layout and the
    element arrays are reused (no element type's arrays depend on the initial state), the
    natural scales (the speed of the initial motion) and the initial unknowns recomputed.
    A tenth of the cost of a build for the double pendulum; tests/test_sweep.py checks it
    gives what build gives."""
    layout, E = graph.layout, graph.elements
    zscale = np.empty(layout.nz)
    rscale = np.empty_like(zscale)
    scene = _scene(model, layout, E)
    z0 = np.zeros(layout.nz)
    for t, s in zip(TYPES, E):
        if t.scales is not None:
            t.scales(s, scene, zscale, rscale)
        if t.initial is not None:
            t.initial(model, layout, s, z0)
    return Graph(model, layout, zscale, rscale, layout.unknowns, layout.rows, z0, E)


def carried_masses(model: Model) -> np.ndarray:
    """The mass hanging from each body, itself included (kg, model order): what the rod to
    it carries."""
    index = {b.name: i for i, b in enumerate(model.bodies)}
    carried = np.array([b.mass for b in model.bodies], dtype=np.float64)
    for jt in reversed(model.joints):
        if jt.parent != GROUND:
            carried[index[jt.parent]] += carried[index[jt.child]]
    return carried


def _scene(model: Model, layout: Layout, E: tuple) -> Scene:
    """Natural scales: lengths from the chain, a speed from gravity and the initial motion,
    masses carried by each rod. They make the Newton tolerance relative and equilibrate the
    Jacobian for extreme mass and length ratios."""
    nb = len(model.bodies)
    gravity = np.array(model.gravity, dtype=np.float64)
    # a free body's length scale: the longest a force element declares (a spring's length)
    lforce = max([float(t.length(s)) for t, s in zip(TYPES, E) if t.length is not None],
                 default=0.0)
    lpath = path_lengths(model, lforce if lforce > 0.0 else 1.0)
    lref = float(lpath.max(initial=0.0))
    vel0 = np.asarray(model.initial.velocity, dtype=np.float64).reshape(nb, 2)
    vref = math.sqrt(float(np.hypot(*gravity)) * lref) + float(np.abs(vel0).max(initial=0.0))
    if vref == 0.0:  # no gravity and at rest: nothing moves; any positive scale will do
        vref = lref / max(model.simulation.t_end - model.simulation.t_start, 1e-300)
        if model.format_version == 2 and model.forces:  # unless a force element moves it:
            from mbsim.model.timescale import element_scales  # the length at its rate

            rates = [sc.rate for sc, _path in element_scales(model)]
            vref = max(vref, lref * max(rates, default=0.0))
    carried = carried_masses(model)
    by_xi = np.zeros(layout.n_xi, dtype=np.int64)
    for b in range(nb):
        by_xi[list(layout.xi(b))] = b
    return Scene(lpath[by_xi], carried[by_xi], vref, float(np.hypot(*gravity)))


# Constraint rows whose scaled Jacobian has a singular value below this fraction of the
# largest are (nearly) dependent: the mechanism is at or next to a singular position.
DEPENDENT_RATIO = 1e-5
DIAGNOSE_MAX_NZ = 3000  # above this, the dense diagnosis costs more than it tells


def dependent_joints(graph: Graph, z: np.ndarray, ratio: float = DEPENDENT_RATIO,
                     time: float = 0.0) -> tuple:
    """The joints whose constraints are (nearly) dependent at the unknowns ``z``: at a
    singular position (a linkage's change point, two guides that line up) the rows of
    ∂f/∂ξ lose rank and a step's Jacobian becomes singular. From the scaled f rows'
    Jacobian (the element terms, uncompiled: this runs once, after a failure), the joints
    with a large share in the left singular vector of its smallest singular value, largest
    share first; empty when the rows are independent (the failure has another cause) or the
    model is too large to diagnose densely. ``time``: the time ``z`` is at (a drive's row
    depends on it)."""
    layout = graph.layout
    nz, nxi, nc = layout.nz, layout.n_xi, layout.n_constraints
    if nc == 0 or nz > DIAGNOSE_MAX_NZ:
        return ()
    J = np.zeros((nz, nz))
    for t, s in zip(TYPES, graph.elements):
        if t.jacobian is not None:
            for e in range(len(s[0])):
                t.jacobian(e, s, z, z, time, 0.0, J)  # Δt = 0: the f rows are all it needs
    rows = slice(2 * nxi, 2 * nxi + nc)
    G = J[rows, :nxi] * graph.zscale[:nxi][None, :] / graph.rscale[rows][:, None]
    u, sv, _vt = np.linalg.svd(G, full_matrices=False)
    if not sv.size or sv[-1] > ratio * sv[0]:
        return ()
    share = np.abs(u[:, -1])
    joints = {jt.name for jt in graph.model.joints}
    out: list = []
    for k in np.argsort(-share):
        if share[k] < 0.1 * share.max():
            break
        name = layout.rows[2 * nxi + k].partition("[")[2][:-1]
        if name in joints and name not in out:
            out.append(name)
    return tuple(out)
