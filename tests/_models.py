"""Build :class:`mbsim.model.Model` objects in code for tests (no YAML involved).

Chains and trees of hinged point masses: joints are given parents first, as in the model.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from mbsim.model.types import (
    GROUND,
    Body,
    InitialState,
    Joint,
    Model,
    Output,
    Section,
    Simulation,
)

G = 9.807  # m/s^2, the seed paper's Table 2


def tree_model(
    masses: Sequence[float],
    lengths: Sequence[float],
    parents: Sequence[int],
    angles: Sequence[float],
    rates: Sequence[float] | None = None,
    *,
    gravity: tuple[float, float] = (0.0, -G),
    pivot: tuple[float, float] = (0.0, 0.0),
    t_end: float = 1.0,
    dt: float = 0.01,
    every: int = 1,
    t_start: float = 0.0,
    sections: Sequence[Section] = (),
    name: str = "test",
) -> Model:
    """A tree: body ``b{i}`` hangs from joint ``j{i}`` whose parent is body ``parents[i]``.

    Parameters
    ----------
    masses, lengths, angles, rates : (n,) sequences
        Per joint i (= per body i): child mass (kg), rod length (m), angle θ (rad, from −y,
        CCW) and rate (rad/s; default zeros).
    parents : (n,) sequence of int
        Index of the parent body (``< i``), or −1 for ground (pivot at ``pivot``).
    """
    n = len(masses)
    rates = [0.0] * n if rates is None else list(rates)
    bodies = tuple(Body(f"b{i}", float(m)) for i, m in enumerate(masses))
    joints = tuple(
        Joint(f"j{i}", GROUND if p < 0 else f"b{p}", f"b{i}", float(length),
              at=tuple(pivot) if p < 0 else None)
        for i, (p, length) in enumerate(zip(parents, lengths)))
    pos = np.zeros((n, 2))
    vel = np.zeros((n, 2))
    for i, (p, length, th, w) in enumerate(zip(parents, lengths, angles, rates)):
        base_p = np.asarray(pivot, float) if p < 0 else pos[p]
        base_v = np.zeros(2) if p < 0 else vel[p]
        pos[i] = base_p + length * np.array([np.sin(th), -np.cos(th)])
        vel[i] = base_v + length * w * np.array([np.cos(th), np.sin(th)])
    initial = InitialState(tuple(map(float, angles)), tuple(map(float, rates)),
                           tuple(map(tuple, pos.tolist())), tuple(map(tuple, vel.tolist())))
    return Model(name=name, gravity=tuple(map(float, gravity)), bodies=bodies, joints=joints,
                 initial=initial,
                 simulation=Simulation(t_end=t_end, dt=dt, tolerance=1e-10, max_iterations=20,
                                       t_start=t_start),
                 output=Output(every=every), sections=tuple(sections))


def single_pendulum(mass: float = 1.0, length: float = 1.0, angle: float = 0.0,
                    rate: float = 0.0, **kw) -> Model:
    """One bob on one rod from the origin."""
    return tree_model([mass], [length], [-1], [angle], [rate], **kw)


def seed_double_pendulum(angles: Sequence[float] = (np.radians(30), np.radians(30)),
                         rates: Sequence[float] = (0.0, 0.0), **kw) -> Model:
    """The seed paper's Table 2: masses 2 and 1 kg, rods 5 and 2 m, g = 9.807 m/s² down."""
    return tree_model([2.0, 1.0], [5.0, 2.0], [-1, 0], angles, rates, **kw)


def section(joint: str = "j0", angle: float = 0.0, direction: str = "both",
            record: Sequence[str] = ("j0",), name: str = "s") -> Section:
    """A Poincaré section on ``joint`` at ``angle`` (rad)."""
    return Section(name, joint, float(angle), direction, tuple(record))


def run_marcher(marcher, n: int):
    """Advance ``marcher`` to the end, ``n`` samples at a time.

    Returns the concatenated chunk (initial sample first), the list of crossings per call
    and the final status.
    """
    from mbsim.solver.base import Chunk

    chunks, crossings = [marcher.initial_sample()], []
    while True:
        chunk, found, status = marcher.advance(n)
        chunks.append(chunk)
        crossings.append(found)
        if status.done:
            break
    def joined(f):
        parts = [getattr(c, f) for c in chunks]
        return None if any(p is None for p in parts) else np.concatenate(parts)

    cat = Chunk(*(joined(f) for f in Chunk.__dataclass_fields__))
    return cat, crossings, status


def interrupted_run(out: str, model: Model) -> None:
    """Write ``out`` as a run of ``model`` interrupted after its first chunk (both
    checkpoint slots written, ``@status = interrupted``), as Ctrl-C leaves it."""
    from mbsim.results.writer import ResultsWriter
    from mbsim.solver.driver import checkpoint, make_marcher, simulate

    marcher = make_marcher(model)
    calls = []
    with ResultsWriter(out, model, method="hwp",
                       checkpoint=checkpoint(marcher, 0, 0.0, 0.0)) as w:
        summary = simulate(model, w, marcher=marcher,
                           should_stop=lambda: calls.append(1) or len(calls) >= 1)
        w.finish("interrupted", summary.status.message, summary.as_dict())


def central_differences(f, z, rel=1e-6):
    """∂f/∂z (len f(z), len z) by central differences, step ``rel`` · max(1, |z_k|)."""
    cols = []
    for k in range(len(z)):
        h = rel * max(1.0, abs(z[k]))
        zp, zm = z.copy(), z.copy()
        zp[k] += h
        zm[k] -= h
        cols.append((f(zp) - f(zm)) / (2 * h))
    return np.stack(cols, axis=1)
