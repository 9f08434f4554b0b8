"""The assembled residual as the paper's Table 1 shows it: which element adds which term.

Each element type has one function here that writes its terms symbolically, mirroring its
numeric terms in :mod:`mbsim.kernels.hwp` (``point_mass_*``, ``gravity_*``, ``hinge_*``).
Notation: ``x⁺`` is a value at t_{n+1}, ``x`` at t_n, ``x̄ = (x + x⁺)/2``; the rows
``δx[b]``, ``δy[b]`` are body b's momentum balance and ``δp[b]``, ``δq[b]`` its kinematic
relation, as in the paper; ``f[j]``, ``g[j]`` are hinge j's constraints (``f`` as the kernels
enforce it, |d⁺|² − L², not the paper's difference form; see ``hinge_residual``).
"""
from __future__ import annotations

from collections import OrderedDict

from mbsim.assembly.graph import Graph

BODY, JOINT, FORCE = "Body", "Joint", "Force"


def _num(v: float) -> str:
    return f"{v:.6g}"


def point_mass_rows(graph: Graph, b: int):
    name = graph.model.bodies[b].name
    m = _num(graph.mass[b])
    for c, mom in (("x", "p"), ("y", "q")):
        yield f"δ{c}[{name}]", f"{mom}⁺[{name}] − {mom}[{name}]"
        yield f"δ{mom}[{name}]", f"{c}⁺[{name}] − {c}[{name}] − Δt {mom}̄[{name}]/{m}"


def gravity_rows(graph: Graph, b: int):
    name = graph.model.bodies[b].name
    for k, c in enumerate(("x", "y")):
        mg = graph.mass[b] * graph.gravity[k]
        if mg != 0.0:
            yield f"δ{c}[{name}]", f"{'−' if mg > 0 else '+'} Δt·{_num(abs(mg))}"


def hinge_rows(graph: Graph, j: int):
    jt = graph.model.joints[j]
    lam, mu = f"λ[{jt.name}]", f"μ[{jt.name}]"
    c, mc = jt.child, _num(graph.mass[graph.jchild[j]])
    ground = graph.jparent[j] < 0
    p = jt.parent
    mp = None if ground else _num(graph.mass[graph.jparent[j]])

    def d(coord: str, when: str) -> str:
        if ground:
            a = graph.janchor[j][0 if coord == "x" else 1]
            off = "" if a == 0 else (f" − {_num(a)}" if a > 0 else f" + {_num(-a)}")
            return f"{coord}{when}[{c}]{off}" if not off else f"({coord}{when}[{c}]{off})"
        return f"({coord}{when}[{c}] − {coord}{when}[{p}])"

    def u(mom: str, when: str) -> str:
        if ground:
            return f"{mom}{when}[{c}]/{mc}"
        return f"({mom}{when}[{c}]/{mc} − {mom}{when}[{p}]/{mp})"

    for coord, mom in (("x", "p"), ("y", "q")):
        force = f"Δt (2{lam} {d(coord, '̄')} + {mu} {u(mom, '̄')})"
        yield f"δ{coord}[{c}]", f"− {force}"
        yield f"δ{mom}[{c}]", f"+ Δt {mu} {d(coord, '̄')}/{mc}"
        if not ground:
            yield f"δ{coord}[{p}]", f"+ {force}"
            yield f"δ{mom}[{p}]", f"− Δt {mu} {d(coord, '̄')}/{mp}"
    yield f"f[{jt.name}]", (f"{d('x', '⁺')}² + {d('y', '⁺')}² − L²   "
                            f"(L = {_num(graph.jlength[j])})")
    yield f"g[{jt.name}]", f"{d('x', '⁺')} {u('p', '⁺')} + {d('y', '⁺')} {u('q', '⁺')}"


def terms(graph: Graph) -> "OrderedDict[str, list[tuple[str, str, str]]]":
    """Row name → [(column, element name, term)]: per body δx, δy, δp, δq, then f, g per hinge."""
    order = [f"δ{c}[{b.name}]" for b in graph.model.bodies for c in ("x", "y", "p", "q")]
    order += [r for r in graph.rows if r[0] in "fg"]
    table: OrderedDict = OrderedDict((row, []) for row in order)
    for b, body in enumerate(graph.model.bodies):
        for row, text in point_mass_rows(graph, b):
            table[row].append((BODY, body.name, text))
        for row, text in gravity_rows(graph, b):
            table[row].append((FORCE, "gravity", text))
    for j, jt in enumerate(graph.model.joints):
        for row, text in hinge_rows(graph, j):
            table[row].append((JOINT, jt.name, text))
    return table


def render(graph: Graph) -> str:
    """A plain-text table: one block per equation, one line per contributing term."""
    lines = [f"{graph.model.name}: {graph.nz} equations in {graph.nz} unknowns "
             f"({graph.nb} point masses × 4 + {graph.nj} hinges × 2)",
             "unknowns: " + ", ".join(graph.unknowns),
             "notation: a⁺ at t_{n+1}, a at t_n, ā = (a + a⁺)/2; every row = 0", ""]
    width = max(len(r) for r in graph.rows)
    lines.append(f"{'Equation':<{width}}  {'Column':<6}  {'Element':<12}  Term")
    lines.append("-" * (width + 60))
    for row, entries in terms(graph).items():
        for i, (col, element, text) in enumerate(entries):
            lines.append(f"{row if i == 0 else '':<{width}}  {col:<6}  {element:<12}  {text}")
    return "\n".join(lines)
