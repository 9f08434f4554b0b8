"""Format 2 (rigid bodies, hinges at points): step times of the compiled HWP loop, measured
here, for the targets of the mechanisms issue.

    python benchmarks/bench_rigid.py    # compound pendulum, two bars, four-bar, slider-crank,
                                        # cart-pole, Watt's linkage, 100-bar chain

It prints µs per step of ``HWPMarcher.advance`` (kernels loaded, one warm-up step), best of
``--repeats``, with the energy change and largest constraint violation of the run. The
four-bar beside Exudyn's at the same dt: bench_four_bar.py.
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np

from mbsim.model.loader import load_model
from mbsim.solver.hwp import HWPMarcher

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def chain(n: int) -> str:
    lines = ["mbsim: 2", f"name: bars{n}", "gravity: [0, -9.807]", "bodies:"]
    lines += [f"  b{i}: {{type: bar, mass: 1, length: 0.1}}" for i in range(n)]
    lines += ["joints:",
              "  j0: {type: hinge, parent: ground, at: [0, 0], child: b0, child_point: a}"]
    lines += [f"  j{i}: {{type: hinge, parent: b{i - 1}, parent_point: b, child: b{i}, "
              f"child_point: a}}" for i in range(1, n)]
    lines += ["initial:", "  j0: {angle: -60 deg, rate: 0}",
              "simulation: {t_end: 1, dt: 0.001}"]
    return "\n".join(lines) + "\n"


def per_step(model, steps: int, repeats: int) -> tuple[float, float, float]:
    best = np.inf
    for _ in range(repeats):
        m = HWPMarcher(model)
        m.prepare()
        m.advance(1)
        t = time.perf_counter()
        chunk, _crossings, _status = m.advance(steps)
        best = min(best, (time.perf_counter() - t) / max(m.step - 1, 1))
    e = m.graph.energy(chunk.position, chunk.velocity, chunk.z)[2]
    return best, float(np.max(np.abs(e - e[0])) / abs(e[0])), float(chunk.violation.max())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    def model(name):
        return load_model(os.path.join(ROOT, "models", name))

    cases = [("compound pendulum", model("compound_pendulum.yaml"), 20000),
             ("two bars", model("double_bar_pendulum.yaml"), 10000),
             ("four-bar (a loop)", model("four_bar.yaml"), 10000),
             ("slider-crank (a loop)", model("slider_crank.yaml"), 10000),
             ("cart-pole (a slider)", model("cart_pole.yaml"), 10000),
             ("Watt's linkage", model("watt_linkage.yaml"), 10000),
             ("100-bar chain", load_model("bars100.yaml", text=chain(100)), 1000)]
    print(f"{'case':<22} {'nz':>6} {'µs/step':>10} {'ΔE/E (chunk)':>14} {'violation (m)':>14}")
    for name, model, steps in cases:
        us, de, viol = per_step(model, steps, args.repeats)
        nz = HWPMarcher(model).graph.nz
        print(f"{name:<22} {nz:>6} {us * 1e6:>10.2f} {de:>14.2e} {viol:>14.2e}")


if __name__ == "__main__":
    main()
