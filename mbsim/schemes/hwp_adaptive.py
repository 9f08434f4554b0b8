"""HWP with adaptive steps: the same exact steps (order 2, 4 or 6), their length chosen by a
local error estimate (step doubling) against ``--rtol``/``--atol``.

Its marcher is :class:`mbsim.solver.hwp.HWPAdaptiveMarcher` (the compiled loop
:func:`mbsim.kernels.hwp.march_adaptive`). Every step is exact in energy and constraints
whatever its length, so varying it loses nothing the fixed steps keep.
"""
from __future__ import annotations

from mbsim.schemes.base import Option
from mbsim.schemes.hwp import HWP

DEFAULT_ORDER = "6"
DEFAULT_RTOL = 1e-8
# a run whose steps all reached the sample spacing with errors below this fraction of the
# tolerance was held back by it (run_warnings)
HELD_BACK = 0.01


class HWPAdaptive(HWP):
    name = "hwp-adaptive"
    description = ("HWP with adaptive steps: each step taken whole and as two halves, the "
                   "difference its error against --rtol/--atol (orders 2, 4, 6).")
    label = "HWP adaptive"
    options = (
        Option("order", "Order of accuracy: 2 (the paper's step), 4 or 6 (a symmetric "
               "composition of that step: 5 or 9 sub-steps a step, each exact in energy "
               "and constraints).", DEFAULT_ORDER, kind="choice", choices=("2", "4", "6")),
        HWP.options[1],
        HWP.options[2],
        Option("rtol", "Relative tolerance of the local error of a step (of each position "
               "and momentum, against its size).", DEFAULT_RTOL, kind="rtol"),
        Option("atol", "Absolute tolerance of the local error, in units of each unknown's "
               "natural size (a length, a momentum).", None, kind="positive",
               default_text="rtol"),
    )
    predictor = ("the same sub-step of the last accepted step, its increments scaled to the "
                 "new length (multipliers as they were)")
    dense_output = ("none needed: a step never passes a sample, so every sample is a step's "
                    "end; sections on the quintic Hermite through the two halves of a step")
    implementation = {"predictor": "mbsim.kernels.hwp:_composed",
                      "dense_output": "mbsim.kernels.hermite:hermite5",
                      "marcher": "mbsim.solver.hwp:HWPAdaptiveMarcher"}
    fixed_step = False  # dt (times --every) spaces the samples; the steps are its own
    tolerance = "rtol"
    resumable = True
    checkpoint = ("floats: the state z, the clock (time, next step, last steps' lengths), "
                  "the last step's sub-step states, joint angles and rates, counters, budget; "
                  "ints: samples done")

    def _marcher(self, model, order=None, composition=None, summation=None,
                 rtol=DEFAULT_RTOL, atol=None):
        from mbsim.solver.hwp import HWPAdaptiveMarcher

        return HWPAdaptiveMarcher(model, order=order, composition=composition,
                                  summation=summation, rtol=float(rtol),
                                  atol=None if atol is None else float(atol))

    def summary_lines(self, c: dict, model) -> list[str]:
        lines = super().summary_lines(c, model)
        steps = c.get("steps", 0)
        if steps:
            lines.append(f"adaptive steps: {steps:,} accepted (each whole and in two halves), "
                         f"{c.get('rejected_steps', 0):,} rejected; step {c.get('min_step', 0):.3g}"
                         f" … {c.get('max_step', 0):.3g} s; largest accepted error "
                         f"{c.get('max_error_ratio', 0):.2g} of the tolerance")
        return lines

    def run_warnings(self, summary, model, file: str) -> list:
        """A warning when the sample spacing held the steps back: every step was as long as
        dt·every and its error far below the tolerance (steps never pass a sample)."""
        from mbsim.errors import Problem

        c = summary.counters
        spacing = model.simulation.dt * model.output.every
        if c.get("steps") and c.get("max_step", 0) >= 0.999 * spacing and \
                c.get("max_error_ratio", 1.0) < HELD_BACK:
            return [Problem(
                f"warning: the steps were held to the sample spacing dt·every = {spacing:g} s "
                f"(a step never passes a sample): the largest error was "
                f"{c['max_error_ratio']:.2g} of what rtol allows, so longer steps would do",
                "give a coarser output (a larger --dt or --every) to let the steps grow",
                file=file)]
        return []


SCHEME = HWPAdaptive()
