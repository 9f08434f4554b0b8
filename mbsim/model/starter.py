"""Starter mechanism files for ``mbsim new``: commented, valid, ready to run."""
from __future__ import annotations

import re
from typing import Sequence

NAME_RE = re.compile(r"^[A-Za-z0-9_.-]+$")
# Up to this many links the section lists the joints it records; a longer chain leaves
# `record` out (its default: every joint), which keeps a 1000-link file within the loader's
# node limit.
RECORD_LIST_LINKS = 10


def chain_text(links: int, *, mass: str = "1 kg", length: str = "1 m",
               angle: str | Sequence[str] = "30 deg", name: str = "") -> str:
    """A planar chain of ``links`` point masses hanging from a ground pivot at [0, 0].

    Parameters
    ----------
    links
        Number of bodies (and hinges), >= 1.
    mass, length, angle
        Every body's mass, every rod's length, and the initial angle of the first joint (a
        string) or of the first ``len(angle)`` joints in order (a sequence, at most
        ``links``; the others start at 0): numbers (SI) or unit strings as the format
        accepts them (``"500 g"``, ``"30 deg"``).
    name
        The mechanism name; default ``chain-<links>``.
    """
    if links < 1:
        raise ValueError("a chain needs at least one link")
    angles = [angle] if isinstance(angle, str) else list(angle)
    if len(angles) > links:
        raise ValueError(f"{len(angles)} angles for {links} joints")
    name = name if name and NAME_RE.match(name) else f"chain-{links}"
    bodies = [f"b{i}" for i in range(1, links + 1)]
    joints = [f"j{i}" for i in range(1, links + 1)]
    lines = [
        f"# A chain of {links} point mass{'es' if links > 1 else ''} on rigid massless rods,"
        " hanging from a pivot.",
        "# Written by `mbsim new`. Check it with `mbsim validate FILE`, run it with",
        "# `mbsim run FILE`. The format: docs/format.md, or `mbsim schema`.",
        "# Numbers are SI (m, kg, s, rad); a string with a unit also works: '30 deg', '500 mm'.",
        "# Editor completion: `mbsim schema > mechanism.schema.json`, then make the first line",
        "# `# yaml-language-server: $schema=mechanism.schema.json`.",
        "mbsim: 1                  # format version",
        f"name: {name}",
        f"description: A {links}-link planar chain",
        "space: planar             # x to the right, y up",
        "gravity: [0, -9.807]      # m/s^2",
        "",
        "bodies:                   # point masses, by name",
    ]
    mass, length = mass.strip(), length.strip()
    lines += [f"  {b}: {{mass: {mass}}}" for b in bodies]
    lines += [
        "",
        "# A hinge joins parent (ground or a body) and child by a rod of `length`.",
        "# Its angle is measured from straight down, counter-clockwise positive.",
        "joints:",
    ]
    for i, (j, b) in enumerate(zip(joints, bodies)):
        parent = "ground, at: [0, 0]" if i == 0 else bodies[i - 1]
        lines.append(f"  {j}: {{parent: {parent}, child: {b}, length: {length}}}")
    lines += [
        "",
        "# Initial state per joint (angle, rate); joints not listed start at 0, 0.",
        "# Or per body: {position: [x, y], velocity: [vx, vy]}.",
        "initial:" if angles else "initial: {}",
        *(f"  {j}: {{angle: {a.strip()}, rate: 0}}" for j, a in zip(joints, angles)),
        "",
        "simulation:",
        "  t_end: 10               # s",
        "  dt: 0.01                # s",
        "  tolerance: 1.0e-10      # relative Newton tolerance",
        "",
        "output: {every: 1}        # keep every step",
        "",
        "# Poincare section: record the other joints whenever j1 swings through the bottom."
        if links <= RECORD_LIST_LINKS else
        "# Poincare section: record every joint whenever j1 swings through the bottom.",
        "sections:",
        "  bottom:",
        f"    joint: {joints[0]}",
        "    angle: 0",
        "    direction: decreasing",
    ]
    if 1 < links <= RECORD_LIST_LINKS:
        lines.append(f"    record: [{', '.join(joints[1:])}]")
    return "\n".join(lines) + "\n"

