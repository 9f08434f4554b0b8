"""The assembled residual as the paper's Table 1 shows it: which element adds which term.

Each element type writes its own terms symbolically (``rows`` in its module of
:mod:`mbsim.elements`, beside the numeric terms they mirror); this module collects them.
Notation: ``x⁺`` is a value at t_{n+1}, ``x`` at t_n, ``x̄ = (x + x⁺)/2``; the rows
``δx[b]``, ``δy[b]`` are body b's momentum balance and ``δp[b]``, ``δq[b]`` its kinematic
relation, as in the paper; ``f[j]``, ``g[j]`` are hinge j's constraints (``f`` as the kernels
enforce it, |d⁺|² − L², not the paper's difference form; see ``hinge_residual``).
"""
from __future__ import annotations

from collections import OrderedDict

from mbsim.assembly.graph import Graph
from mbsim.elements.registry import TYPES

BODY, JOINT, FORCE = "Body", "Joint", "Force"
COLUMN = {"body": BODY, "joint": JOINT, "force": FORCE, "drive": JOINT}


def terms(graph: Graph) -> "OrderedDict[str, list[tuple[str, str, str]]]":
    """Row name → [(column, element name, term)]: per body its δξ rows then its δρ rows (a
    point mass: δx, δy, δp, δq), then the f and g rows."""
    order = [graph.rows[k] for b in graph.model.bodies
             for k in sum(graph.layout.coordinates(b.name), ())]
    order += [r for r in graph.rows if r[0] in "fg"]
    table: OrderedDict = OrderedDict((row, []) for row in order)
    for t, s in zip(TYPES, graph.elements):
        column = COLUMN[t.kind]
        for e in range(len(s[0])):
            element = t.label(graph, e) if t.label is not None else t.name
            for row, text in t.rows(graph, s, e):
                table[row].append((column, element, text))
    return table


def _counts(graph: Graph) -> str:
    """"2 point masses × 4 + 2 hinges × 2": each slot-owning type's instances and slots."""
    layout, parts = graph.layout, []
    for t in TYPES:
        names = layout.instances.get(t.name, ())
        if names:
            xi, _rho = layout.coordinates(names[0])
            lam, _mu = layout.constraint_slots(names[0])
            parts.append(f"{len(names)} {t.noun or t.name} × {2 * len(xi) + 2 * len(lam)}")
    return " + ".join(parts)


def render(graph: Graph) -> str:
    """A plain-text table: one block per equation, one line per contributing term."""
    lines = [f"{graph.model.name}: {graph.nz} equations in {graph.nz} unknowns "
             f"({_counts(graph)})",
             "unknowns: " + ", ".join(graph.unknowns),
             "notation: a⁺ at t_{n+1}, a at t_n, ā = (a + a⁺)/2; every row = 0", ""]
    width = max(len(r) for r in graph.rows)
    lines.append(f"{'Equation':<{width}}  {'Column':<6}  {'Element':<12}  Term")
    lines.append("-" * (width + 60))
    for row, entries in terms(graph).items():
        for i, (col, element, text) in enumerate(entries):
            lines.append(f"{row if i == 0 else '':<{width}}  {col:<6}  {element:<12}  {text}")
    return "\n".join(lines)
