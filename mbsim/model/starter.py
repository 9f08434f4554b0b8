"""Starter mechanism files for ``mbsim new``: commented, valid, ready to run."""
from __future__ import annotations

import re
from typing import Sequence

NAME_RE = re.compile(r"^[A-Za-z0-9_.-]+$")
# Up to this many links the section lists the joints it records; a longer chain leaves
# `record` out (its default: every joint), which keeps a 1000-link file within the loader's
# node limit.
RECORD_LIST_LINKS = 10


DT_LINE = "  dt: 0.01                # s"
MAX_DT = 0.01  # s: a starter's longest step (a few links' pendulum swings)


def _resolved_dt(text: str) -> str:
    """The chain's text with a dt its own dt check accepts: at most MAX_DT and at least
    timescale.STEPS_PER_PERIOD steps per period of its fastest small oscillation (the top
    rods of a long chain carry its weight, so its transverse waves are fast: 0.032 s at 1,000
    links, where dt 0.01 is 3 steps a period and the motion wrong, however exact the energy).
    A text the loader refuses (a bad unit given to `mbsim new`) keeps MAX_DT."""
    from mbsim.errors import MbsimError
    from mbsim.model.loader import load_model
    from mbsim.model.timescale import STEPS_PER_PERIOD, fastest_mode, nice_dt

    try:
        mode = fastest_mode(load_model("chain.yaml", text=text))
    except MbsimError:
        return text
    if mode is None or mode.period / STEPS_PER_PERIOD >= MAX_DT:
        return text
    dt = nice_dt(mode.period / STEPS_PER_PERIOD)
    line = (f"  dt: {dt:g}".ljust(27) + f"# s: ≥ {STEPS_PER_PERIOD} steps per period of the "
            f"fastest small oscillation ({mode.period:.3g} s)")
    return text.replace(DT_LINE, line, 1)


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

    Its dt is 0.01 s, or shorter for a long chain (:func:`_resolved_dt`).
    """
    angles = [angle] if isinstance(angle, str) else list(angle)
    name, bodies, joints = _names(links, angles, name, "chain")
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
        DT_LINE,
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
    return _resolved_dt("\n".join(lines) + "\n")



def bars_text(links: int, *, mass: str = "1 kg", length: str = "1 m",
              angle: Sequence[float] = (30.0,), name: str = "") -> str:
    """A planar chain of ``links`` uniform bars (format 2), hinged end to end and to a ground
    pivot at [0, 0]. ``angle``: the first joints' swing from hanging, in degrees (the
    file gives hinge angles relative to the parent: the first −90° + swing, the others the
    swing of each bar relative to the one above)."""
    name, bodies, joints = _names(links, angle, name, "bars")
    lines = [
        f"# A chain of {links} uniform bar{'s' if links > 1 else ''} hinged end to end, "
        "hanging from a pivot (format 2).",
        *_HEADER,
        "mbsim: 2                  # format 2: rigid bodies and joints at points",
        f"name: {name}",
        f"description: A chain of {links} bars",
        "gravity: [0, -9.807]      # m/s^2; x to the right, y up",
        "",
        "# A bar's ends are its points 'a' (-L/2, 0) and 'b' (+L/2, 0); its inertia is m L^2/12.",
        "bodies:",
        *(f"  {b}: {{type: bar, mass: {mass.strip()}, length: {length.strip()}}}"
          for b in bodies),
        "",
        "# A hinge holds the child's point at the parent's point (or at `at` on ground).",
        "joints:",
    ]
    for i, (j, b) in enumerate(zip(joints, bodies)):
        parent = ("parent: ground, at: [0, 0]" if i == 0
                  else f"parent: {bodies[i - 1]}, parent_point: b")
        lines.append(f"  {j}: {{type: hinge, {parent}, child: {b}, child_point: a}}")
    lines += [
        "",
        "# A hinge's angle is the child's rotation relative to its parent's (ground: the x",
        "# axis), counter-clockwise: -90 deg hangs the first bar straight down.",
        "initial:",
        *(f"  {j}: {{angle: {_exact((-90.0 if i == 0 else 0.0) + a)} deg, rate: 0}}"
          for i, (j, a) in enumerate(zip(joints, angle))),
        *(f"  {j}: {{angle: {-90 if i == 0 else 0} deg, rate: 0}}"
          for i, j in enumerate(joints) if i >= len(angle)),
        "",
        "simulation: {t_end: 10, dt: 0.001, tolerance: 1.0e-12}   # s, s, relative",
    ]
    return "\n".join(lines) + "\n"


def _names(links: int, angles: Sequence, name: str, kind: str) -> tuple:
    """A chain's checked name and its bodies' and joints' names (b1…, j1…)."""
    if links < 1:
        raise ValueError("a chain needs at least one link")
    if len(angles) > links:
        raise ValueError(f"{len(angles)} angles for {links} joints")
    name = name if name and NAME_RE.match(name) else f"{kind}-{links}"
    return (name, [f"b{i}" for i in range(1, links + 1)],
            [f"j{i}" for i in range(1, links + 1)])


def _exact(x: float) -> str:
    """``x`` as short as it reads back exactly ('-60', '11.459155902616466')."""
    short = f"{x:g}"
    return short if float(short) == x else repr(x)


_HEADER = (
    "# Written by `mbsim new`. Check it with `mbsim validate FILE`, run it with",
    "# `mbsim run FILE`. The format: docs/format.md, or `mbsim schema`.",
    "# Numbers are SI (m, kg, s, rad); a string with a unit also works: '30 deg', '500 mm'.",
)

FOUR_BAR = """# A four-bar linkage (crank-rocker), free under gravity (format 2): a crank hinged at
# A = (0, 0), a rocker hinged at D = (0.8 m, 0), a coupler joining their ends; the hinge C
# closes the loop. The crank's angle and rate are given exactly; the others are guesses
# (`solve: true`) that mbsim corrects so that C closes, and reports what it moved.
{header}
mbsim: 2
name: {name}
gravity: [0, -9.807]            # m/s^2; x to the right, y up

bodies:
  crank:   {{type: bar, mass: 0.5, length: 0.2}}
  coupler: {{type: bar, mass: 1.5, length: 0.7}}
  rocker:  {{type: bar, mass: 1.2, length: 0.5}}

joints:
  A: {{type: hinge, parent: ground, at: [0, 0], child: crank, child_point: a}}
  B: {{type: hinge, parent: crank, parent_point: b, child: coupler, child_point: a}}
  D: {{type: hinge, parent: ground, at: [0.8, 0], child: rocker, child_point: a}}
  C: {{type: hinge, parent: coupler, parent_point: b, child: rocker, child_point: b}}   # closes the loop

initial:
  A: {{angle: 90 deg, rate: 6 rad/s}}
  B: {{angle: -60 deg, rate: 0, solve: true}}
  D: {{angle: 100 deg, rate: 0, solve: true}}

simulation: {{t_end: 10, dt: 0.001, tolerance: 1.0e-12}}
"""

SLIDER_CRANK = """# A slider-crank (a piston engine's mechanism), free under gravity (format 2): a crank
# hinged at the origin, a rod from its end to a piston that slides along the x axis; the
# wrist pin closes the loop. The rod's angle and the piston's place are guesses.
{header}
mbsim: 2
name: {name}
gravity: [0, -9.807]            # m/s^2; x to the right, y up

bodies:
  crank:  {{type: bar, mass: 0.5, length: 0.1}}
  rod:    {{type: bar, mass: 1.0, length: 0.3}}
  piston: {{type: rigid, mass: 2.0, inertia: 0.002}}    # kg, kg m^2 about its centre

joints:
  crank_pin: {{type: hinge, parent: ground, at: [0, 0], child: crank, child_point: a}}
  big_end:   {{type: hinge, parent: crank, parent_point: b, child: rod, child_point: a}}
  # the piston's centre slides along the x axis, its rotation locked
  guide:     {{type: slider, parent: ground, at: [0, 0], axis: [1, 0], child: piston,
              child_point: [0, 0]}}
  wrist_pin: {{type: hinge, parent: piston, parent_point: [0, 0], child: rod,
              child_point: b}}      # closes the loop

initial:
  crank_pin: {{angle: 60 deg, rate: 20 rad/s}}
  big_end:   {{angle: -80 deg, solve: true}}
  guide:     {{displacement: 0.3 m, solve: true}}

simulation: {{t_end: 5, dt: 0.001, tolerance: 1.0e-12}}
"""


def mechanism_text(kind: str, name: str = "") -> str:
    """The starter file of a named mechanism: 'four-bar' or 'slider-crank'."""
    template = {"four-bar": FOUR_BAR, "slider-crank": SLIDER_CRANK}[kind]
    name = name if name and NAME_RE.match(name) else kind
    return template.format(header="\n".join(_HEADER), name=name)
