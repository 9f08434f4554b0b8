"""Is ``dt`` short enough for the motion? Time scales of a model, estimated before a run.

HWP conserves energy exactly and keeps the rods at their lengths at any ``dt``, so a step far
longer than the motion's time scale still "succeeds", with a result that looks right and is
not. This module estimates, from the model alone, how fast the tree can move:

* the small-oscillation frequencies about the hanging equilibrium: the generalised eigen-
  problem ``K v = ω² M v`` of the minimum-coordinate form linearised there (the derivation
  is in ``docs/derivation.md``, section 8; the elements' scales in 8a);
* the initial joint rates ``|θ̇₀|``;
* a bound on the rate each joint can ever reach with the initial energy;
* the time scales of the force elements: every element type may say what its entries set
  (``ElementType.timescales``, e.g. an axial oscillation or a decay time); this module
  names no type.

and :func:`dt_warnings` turns them into ``warning:`` rows (:class:`mbsim.errors.Problem`).
NumPy only: the model layer does not import numba.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from mbsim.elements.base import Scale
from mbsim.errors import Problem
from mbsim.model.types import GROUND, Model

# Fewer steps than this per period of the fastest small oscillation is too coarse. HWP is
# the implicit midpoint rule on a linear oscillator: it turns by 2·atan(ω dt/2) per step
# instead of ω dt, a relative frequency error of (ω dt)²/12: 0.8% at 20 steps per period,
# 3.3% at 10, 13% at 5; at fewer than 2 the motion is aliased (the scheme cannot turn by
# more than π per step) and is wrong outright while energy and rods stay exact.
STEPS_PER_PERIOD = 20
# Largest angle a joint may turn in one step (rad), before a run (from its rates) and after
# one (measured in the compiled loop). At 0.5 rad the midpoint rule's 2·atan(Δθ/2) lags a
# uniform turn by 2%; and a swing that passes the 20-steps-per-period test peaks at
# amplitude × 2π/20 rad per step, under 0.5 for amplitudes up to 90°, so this limit fires
# on motion faster than the small-oscillation estimate (whirling, large gravity, chaos),
# not again on what that test accepted.
MAX_TURN_PER_STEP = 0.5
# Most decay times τ a step may span (Δt/τ), for damping (an element's "decay" scale). The
# midpoint rule on u̇ = −u/τ multiplies u by (1 − z/2)/(1 + z/2) = exp(−2·atanh(z/2)) per
# step, z = Δt/τ: the decay rate is off by 2·atanh(z/2)/z − 1 ≈ z²/12, the same error as the
# oscillation's at z = ω Δt, so the same limit: z ≤ 2π/20 = 0.31, 0.8%. At z = 2 the factor
# is 0, beyond it negative (the speed flips sign every step), tending to −1: A-stable, so it
# never blows up, but a step of many τ hardly damps at all while the energy budget stays exact.
MAX_STEP_PER_DECAY = 2.0 * math.pi / STEPS_PER_PERIOD


@dataclass(frozen=True)
class Mode:
    """A small-oscillation mode: ω (rad/s) and the joint with the largest angle in it."""

    omega: float
    joint: str
    number: int  # 1 = the slowest

    @property
    def period(self) -> float:
        return 2.0 * math.pi / self.omega


def _tree(model: Model):
    """Per joint (model order): child mass, parent mass (0: ground), subtree mass S_j, and
    ``path[j, k]``: joint k is on the path from ground to joint j (k = j included)."""
    n = len(model.joints)
    mass = {b.name: b.mass for b in model.bodies}
    holder = {jt.child: i for i, jt in enumerate(model.joints)}
    parent = np.array([-1 if jt.parent == GROUND else holder[jt.parent]
                       for jt in model.joints], dtype=np.int64)
    path = np.eye(n, dtype=bool)
    for j in range(n):  # parents first: the parent's row is complete
        if parent[j] >= 0:
            path[j] |= path[parent[j]]
    child_mass = np.array([mass[jt.child] for jt in model.joints])
    parent_mass = np.array([0.0 if jt.parent == GROUND else mass[jt.parent]
                            for jt in model.joints])
    subtree = path.T.astype(float) @ child_mass  # S_j: the masses at and below j's child
    return child_mass, parent_mass, subtree, path


def hanging_matrices(model: Model) -> tuple[np.ndarray, np.ndarray]:
    """``(M, K)`` of the tree linearised about its hanging equilibrium (every rod along g).

    ``M_jk = m_jk L_j L_k`` with ``m_jk`` the subtree mass of the deeper of j, k when one
    lies on the other's path from ground (else 0), and ``K = diag(|g| S_j L_j)``.
    """
    _mc, _mp, subtree, path = _tree(model)
    length = np.array([jt.length for jt in model.joints])
    related = path | path.T
    deeper = np.where(path, subtree[:, None], subtree[None, :])  # path[j,k]: j is deeper
    m = np.where(related, deeper, 0.0)
    g = math.hypot(*model.gravity)
    return m * np.outer(length, length), np.diag(g * subtree * length)


def modes(model: Model) -> list[Mode]:
    """The small-oscillation modes about the hanging equilibrium, slowest first ([] without
    gravity: nothing restores a displaced rod, so there is no oscillation)."""
    M, K = hanging_matrices(model)
    if not np.any(K):
        return []
    # K v = ω² M v with M = C Cᵀ (SPD): (C⁻¹ K C⁻ᵀ) w = ω² w, v = C⁻ᵀ w
    C = np.linalg.cholesky(M)
    Ci = np.linalg.inv(C)
    w2, w = np.linalg.eigh(Ci @ K @ Ci.T)
    v = Ci.T @ w
    names = [jt.name for jt in model.joints]
    return [Mode(math.sqrt(max(float(w2[i]), 0.0)), names[int(np.argmax(np.abs(v[:, i])))],
                 i + 1) for i in range(len(w2))]


DENSE_UP_TO = 64  # joints: fastest_mode's eigenproblem dense (else sparse, by Lanczos)


def fastest_mode(model: Model) -> Optional[Mode]:
    """The fastest of :func:`modes` (its ``number`` is the count of modes), or None without
    gravity, in O(n) for a chain instead of all n modes of the dense M (0.3-4 s for 1000
    links on a shared 2-core machine: multithreaded LAPACK).

    ``M = L S L`` with ``L = diag(length)`` and ``S = Pᵀ diag(m) P`` (``m`` the joints'
    child masses, ``P[i, j]``: j on the path to i, unit lower triangular in parents-first
    order), and ``P⁻¹ = I − E`` (``E[i, parent(i)] = 1``), so ``S⁻¹ = (I − E) diag(1/m)
    (I − E)ᵀ`` is sparse (a parent, its children and their siblings). With ``K = diag(k)``
    and ``W = diag(√k / length)``, ``K v = ω² M v`` is ``(W S⁻¹ W) z = ω² z``, ``v = z/√k``:
    the fastest mode is the largest eigenpair of the sparse ``W S⁻¹ W``.
    """
    joints = model.joints
    n = len(joints)
    g = math.hypot(*model.gravity)
    if not n or g == 0.0:
        return None
    mass = {b.name: b.mass for b in model.bodies}
    holder = {jt.child: i for i, jt in enumerate(joints)}
    parent = np.array([-1 if jt.parent == GROUND else holder[jt.parent] for jt in joints],
                      dtype=np.int64)
    if np.any(parent >= np.arange(n)):  # not parents first: the dense form
        return modes(model)[-1]
    child = np.array([mass[jt.child] for jt in joints], dtype=float)
    length = np.array([jt.length for jt in joints], dtype=float)
    subtree = child.copy()
    for j in range(n - 1, -1, -1):  # children after their parents
        if parent[j] >= 0:
            subtree[parent[j]] += subtree[j]
    k = g * subtree * length
    if not (np.all(k > 0) and np.all(child > 0)):
        return modes(model)[-1]
    from scipy import sparse

    rows = np.arange(n)
    held = parent >= 0
    q = sparse.csr_matrix((np.r_[np.ones(n), -np.ones(int(held.sum()))],
                           (np.r_[rows, rows[held]], np.r_[rows, parent[held]])), shape=(n, n))
    w = sparse.diags(np.sqrt(k) / length)
    t = (w @ q @ sparse.diags(1.0 / child) @ q.T @ w).tocsc()
    if n <= DENSE_UP_TO:
        lam, z = np.linalg.eigh(t.toarray())
        lam, z = lam[-1:], z[:, -1:]
    else:
        from scipy.sparse.linalg import ArpackNoConvergence, eigsh

        try:  # a fixed start: the same answer every run
            lam, z = eigsh(t, k=1, which="LA", v0=np.random.default_rng(15).random(n))
        except ArpackNoConvergence:
            return modes(model)[-1]
    v = z[:, 0] / np.sqrt(k)
    return Mode(math.sqrt(max(float(lam[0]), 0.0)), joints[int(np.argmax(np.abs(v)))].name, n)


def element_scales(model: Model) -> list[tuple[Scale, tuple]]:
    """The time scales every force entry sets (its type's ``timescales``), each with the key
    path it comes from (``("forces", name, key)``), in file order; then those of the other
    collections' entries (``(collection, name, key)``)."""
    from mbsim.elements.registry import BY_NAME

    masses = {b.name: b.mass for b in model.bodies}
    out = []
    for entry in model.forces:
        hook = BY_NAME[entry.element].timescales
        for scale in hook(entry, masses) if hook else ():
            out.append((scale, ("forces", entry.name, scale.key)))
    # the entries of the other collections (their types' own hooks), in file order
    for t in BY_NAME.values():
        if t.collection in (None, "forces") or t.timescales is None:
            continue
        for entry in getattr(model, t.collection, ()):
            for scale in t.timescales(entry, masses):
                out.append((scale, (t.collection, entry.name, scale.key)))
    return out


@dataclass(frozen=True)
class Estimate:
    """The elements' fastest rate of one kind, at the body where their scales add up most."""

    rate: float  # ω (rad/s): √(Σ ω_e²), or 1/τ (1/s): Σ 1/τ_e, over the scales on ``body``
    scale: Scale  # the largest of them (the warning points at its key)
    path: tuple  # that key's path, ("forces", name, key)
    body: str  # "" for a scale that moves no body (it stands alone)
    count: int  # how many scales add up there

    @property
    def what(self) -> str:
        if self.count == 1:
            return self.scale.what
        return (f"the {self.count} elements' {self.scale.kind}s on body '{self.body}' together "
                f"(an upper bound), the fastest {self.scale.what}")


def element_estimate(model: Model, kind: str) -> Optional[Estimate]:
    """The fastest ``kind`` ("oscillation", "decay") the force entries set, or None.

    Per body, the scales acting on it add up, ω² (stiffnesses add) or 1/τ (dampings add):
    with the masses M, vᵀ K v ≤ Σ_e k_e |Δv_e|² ≤ Σ_e ω_e² (m_a|v_a|² + m_b|v_b|²), so the
    largest ω² is at most the largest of these sums (``docs/derivation.md`` §8a), and equal
    to it for one body, or a pair, alone on one element.
    """
    power = 2 if kind == "oscillation" else 1
    groups: dict = {}
    for scale, path in element_scales(model):
        if scale.kind == kind:
            for body in scale.bodies or (path,):
                groups.setdefault(body, []).append((scale, path))
    best = None
    for body, members in groups.items():
        rate = sum(s.rate ** power for s, _path in members) ** (1.0 / power)
        if best is None or rate > best.rate:
            scale, path = max(members, key=lambda m: m[0].rate)
            best = Estimate(rate, scale, path, body if isinstance(body, str) else "",
                            len(members))
    return best


def rate_bounds(model: Model) -> np.ndarray:
    """Per joint, the largest rate |θ̇_j| (rad/s) the initial energy allows, ever.

    The kinetic energy is at most E(0) minus the potential's minimum (every rod hanging
    along g): ``T_max = T(0) + V(0) − V_min``. The child c and parent p (a body, or ground)
    of joint j move with ``v_c − v_p = L_j θ̇_j e_j``, and ``½ m_c |v_c|² + ½ m_p |v_p|²`` is
    least, for that difference, at ``½ μ_j L_j² θ̇_j²`` (μ_j the reduced mass, m_c for a
    ground parent); it is part of T, so ``|θ̇_j| ≤ √(2 T_max / (μ_j L_j²))``. V is gravity's
    on the tree only: with force elements (their potential energy, a free body's fall)
    this is an estimate, not a bound (``docs/derivation.md`` §8a).
    """
    child_mass, parent_mass, subtree, _path = _tree(model)
    mass = {b.name: b.mass for b in model.bodies}
    kinetic = 0.5 * sum(mass[b.name] * (v[0] ** 2 + v[1] ** 2)
                        for b, v in zip(model.bodies, model.initial.velocity))
    g = np.asarray(model.gravity, dtype=float)
    theta = np.asarray(model.initial.angle, dtype=float)
    length = np.array([jt.length for jt in model.joints])
    # V − V_min = Σ_j S_j L_j (|g| − g·u_j), u_j = (sin θ_j, −cos θ_j)
    g_along = g[0] * np.sin(theta) - g[1] * np.cos(theta)
    potential = float(np.sum(subtree * length * np.maximum(np.hypot(*g) - g_along, 0.0)))
    reduced = np.where(parent_mass > 0,
                       child_mass * parent_mass / (child_mass + parent_mass), child_mass)
    return np.sqrt(2.0 * (kinetic + potential) / (reduced * length ** 2))


def nice_dt(limit: float) -> float:
    """The largest 1, 2 or 5 × 10^k not above ``limit`` (a dt to suggest)."""
    e = math.floor(math.log10(limit))
    for f in (5.0, 2.0, 1.0):
        if f * 10.0 ** e <= limit * (1 + 1e-12):
            return float(f"{f * 10.0 ** e:.1g}")
    return float(f"{10.0 ** (e - 1) * 5:.1g}")  # pragma: no cover - f = 1 always fits


def dt_warnings(model: Model, *, dt_from: Optional[str] = None) -> list[Problem]:
    """``warning:`` rows when ``model.simulation.dt`` is too long for the model's motion.

    At most one per kind: the fastest oscillation, the tree's small oscillations and the
    elements' (fewer than STEPS_PER_PERIOD steps per period), the shortest decay time of an
    element (more than MAX_STEP_PER_DECAY of it per step), the fastest initial joint rate
    (more than MAX_TURN_PER_STEP rad per step), and, only when none of these fired, the
    energy's rate bound (the same limit). A model of format 2 (rigid bodies, hinges at
    points) gets the elements' and the initial joint rates' rows only: the tree's modes and
    the energy bound are of format 1's point masses on rods, not estimated there yet.
    Rows point at ``simulation.dt``, the element's key
    (``forces.<name>.<key>``) or the joint's initial rate in the model's file;
    ``dt_from`` (e.g. ``"--dt"``) says where dt came from instead of ``simulation.dt``.
    """
    dt = model.simulation.dt
    where = _where(model, dt_from)
    said = f"dt = {dt:g} s" + (f" (from {dt_from})" if dt_from else "")
    rows = []
    per_period = 2.0 * math.pi / STEPS_PER_PERIOD
    # the small-oscillation and energy estimates are of format 1's hinged tree (point
    # masses on rods); format 2 (rigid bodies, hinges at points) has only the rate check
    rods = model.format_version == 1
    fastest = fastest_mode(model) if model.joints and rods else None
    fast = [fastest] if fastest is not None else []  # [the fastest]: its number says of how many
    swift = element_estimate(model, "oscillation")
    wrong = (f"below {STEPS_PER_PERIOD} steps per period the motion is wrong although "
             + ("energy and rod lengths stay" if model.joints else "the energy stays")
             + " exact")
    if swift and (not fast or swift.rate >= fast[-1].omega):
        if swift.rate * dt > per_period:
            period = 2.0 * math.pi / swift.rate
            rows.append(where(swift.path, f"warning: {said} gives {period / dt:.2g} steps per "
                              f"period of {swift.what}: period {period:.3g} s, ω = "
                              f"{swift.rate:.3g} rad/s; {wrong}",
                              f"use dt ≤ {nice_dt(period / STEPS_PER_PERIOD):g} s"))
    elif fast and fast[-1].omega * dt > per_period:
        mode = fast[-1]
        which = ("the small oscillation" if mode.number == 1 else
                 f"the fastest small oscillation (mode {mode.number} of {mode.number})")
        rows.append(where(("simulation", "dt"),
                          f"warning: {said} gives {mode.period / dt:.2g} steps per period of "
                          f"{which}, mostly joint '{mode.joint}': period {mode.period:.3g} s, "
                          f"ω = {mode.omega:.3g} rad/s; {wrong}",
                          f"use dt ≤ {nice_dt(mode.period / STEPS_PER_PERIOD):g} s"))
    brief = element_estimate(model, "decay")
    if brief and brief.rate * dt > MAX_STEP_PER_DECAY:
        tau = 1.0 / brief.rate
        rows.append(where(brief.path, f"warning: {said} is {dt / tau:.2g} decay times of "
                          f"{brief.what}: τ = {tau:.3g} s; above {MAX_STEP_PER_DECAY:.2g} "
                          f"decay times per step the damped motion is wrong (past 2 the "
                          f"relative speed flips sign every step instead of decaying) although "
                          f"the energy budget stays exact",
                          f"use dt ≤ {nice_dt(MAX_STEP_PER_DECAY * tau):g} s"))
    if not model.joints:  # the rest are the joints' rates
        return rows
    names = [jt.name for jt in model.joints]
    rates = np.abs(np.asarray(model.initial.rate, dtype=float))
    j = int(np.argmax(rates))
    if rates[j] * dt > MAX_TURN_PER_STEP:
        rows.append(where(("initial", names[j]),
                          f"warning: joint '{names[j]}' starts at {rates[j]:.3g} rad/s, "
                          f"{rates[j] * dt:.3g} rad per step of {said}; above "
                          f"{MAX_TURN_PER_STEP:g} rad per step the steps cannot follow the "
                          f"turning although energy and rod lengths stay exact",
                          f"use dt ≤ {nice_dt(MAX_TURN_PER_STEP / rates[j]):g} s"))
        return rows
    if rows or not rods:  # the bound is looser than either: only when neither fired
        return rows
    bound = rate_bounds(model)
    j = int(np.argmax(bound))
    if bound[j] * dt > MAX_TURN_PER_STEP:
        rows.append(where(("initial",),
                          f"warning: with the initial energy joint '{names[j]}' can reach "
                          f"{bound[j]:.3g} rad/s, {bound[j] * dt:.3g} rad per step of {said}; "
                          f"above {MAX_TURN_PER_STEP:g} rad per step the steps cannot follow "
                          f"the turning although energy and rod lengths stay exact",
                          f"use dt ≤ {nice_dt(MAX_TURN_PER_STEP / bound[j]):g} s, or check "
                          f"that the joint stays slower: the bound is an upper one"))
    return rows


def _where(model: Model, dt_from: Optional[str]):
    """``(path, message, hint) → Problem`` at that place of the model's file, if known. The
    file is parsed again for its locations only when a warning is made (a 1000-link chain's
    takes a second)."""
    from mbsim.model.yamlsource import dotted, parse

    parsed = []  # [source or None], once parsed

    def located():
        if not parsed:
            source = None
            if model.source_text and model.source_path:
                try:
                    source = parse(model.source_path, model.source_text)
                except Exception:  # noqa: BLE001 - a location is a courtesy; the warning stands
                    source = None
            parsed.append(source)
        return parsed[0]

    def problem(path: tuple, message: str, hint: str) -> Problem:
        if dt_from and path[:1] == ("simulation",):
            return Problem(message, hint, file=model.source_path)
        source = located()
        if source is not None:
            return source.problem(path, message, hint)
        return Problem(message, hint, file=model.source_path,
                       path="" if path[:1] == ("simulation",) else dotted(path))

    return problem
