"""A chain with a loop costs what the chain costs: the elimination plan of a bar chain whose
last bar is also hinged to ground grows linearly with the chain (the loop's closing rows
add a fixed cost, not fill across the matrix)."""
from __future__ import annotations

import math

import numpy as np

from mbsim.assembly.elimination import plan
from mbsim.assembly.graph import build
from mbsim.model.loader import load_model


def bars(n: int, close: bool) -> str:
    lines = ["mbsim: 2", "name: bars", "gravity: [0, -9.807]", "bodies:"]
    lines += [f"  b{i}: {{type: bar, mass: 1, length: 0.1}}" for i in range(n)]
    lines += ["joints:", "  j0: {type: hinge, parent: ground, at: [0, 0], child: b0, "
              "child_point: a}"]
    lines += [f"  j{i}: {{type: hinge, parent: b{i - 1}, parent_point: b, child: b{i}, "
              "child_point: a}" for i in range(1, n)]
    if close:  # hinge the last bar's end to ground where it is (the chain zig-zags)
        phi = math.radians(-60) + sum(0.5 if i % 2 else -0.3 for i in range(1, n))
        m = load_model("open.yaml", text=bars(n, False))
        end = np.array(m.initial.position[n - 1]) + 0.05 * np.array([math.cos(phi),
                                                                     math.sin(phi)])
        assert math.isclose(m.initial.orientation[n - 1], phi)
        lines.append(f"  close: {{type: hinge, parent: ground, at: [{float(end[0])!r}, "
                     f"{float(end[1])!r}], child: b{n - 1}, child_point: b}}")
    lines += ["initial:", "  j0: {angle: -60 deg, rate: 0}"]
    lines += [f"  j{i}: {{angle: {0.5 if i % 2 else -0.3}, rate: 0}}" for i in range(1, n)]
    return "\n".join(lines) + "\n"


def test_a_loop_adds_a_fixed_cost_to_the_chain():
    """The chain's factorization is linear in n, and the loop adds the same number of
    multiply-adds whatever n (measured 422 on 14,167, 28,742 and 57,892)."""
    cost, extra = {}, {}
    for n in (25, 50, 100):
        open_, closed = (plan(build(load_model("c.yaml", text=bars(n, c)))).multiply_adds
                         for c in (False, True))
        cost[n], extra[n] = open_, closed - open_
    assert cost[100] / cost[50] < 2.05 and cost[50] / cost[25] < 2.05
    assert max(extra.values()) <= 1.1 * min(extra.values()), extra
