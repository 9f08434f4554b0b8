"""The HWP scheme: Hamilton's weak principle time elements (the seed paper), Newton per step.

Its marcher is :class:`mbsim.solver.hwp.HWPMarcher` (the compiled loop
:func:`mbsim.kernels.hwp.march`); this module declares what it is and reads its counters.
"""
from __future__ import annotations

from mbsim.schemes import composition as compositions
from mbsim.schemes.base import SIMULATION_TOLERANCE, Option, Scheme, SchemeOptionError

# More than this fraction of steps retried in sub-steps is warned about: a retry now and then
# (a close pass through an awkward configuration) is harmless, but when one step in a
# hundred needs one, Newton from the predictor is failing routinely, the mark of a dt
# longer than the motion's time scale (and of a run slower than at a shorter dt).
SUBSTEP_FRACTION = 0.01
SUMMATIONS = ("compensated", "plain")


class HWP(Scheme):
    name = "hwp"
    description = "Hamilton's weak principle in maximum coordinates."
    label = "HWP"
    # the rest of what it needs is in the model's simulation settings
    options = (
        Option("order", "Order of accuracy: 2 (the paper's step), 4 or 6 (a symmetric "
               "composition of that step: 5 or 9 sub-steps a step, each exact in energy "
               "and constraints).", None, kind="choice", choices=("2", "4", "6"),
               default_text="2"),
        Option("composition", "The composition a step is made of (instead of --order's "
               "default): " + "; ".join(f"{c.name} (order {c.order}, {c.reference})"
                                        for c in compositions.COMPOSITIONS.values()) + ".",
               None, kind="choice", choices=tuple(compositions.COMPOSITIONS),
               default_text="by --order"),
        Option("summation", "How a composition's sub-steps add up the positions and "
               "momenta: compensated (Kahan's summation of what each sub-step's rounding "
               "loses, derivation §18.7: the energy stays at round-off over 10^7 sub-steps; "
               "9-16 % more time) or plain (each sub-step's end rounded, as order 2 "
               "does: the energy walks by about 1e-12 over 10^7 sub-steps).", None,
               kind="choice", choices=SUMMATIONS, default_text="compensated at order 4 and 6"),
    )
    predictor = ("polynomial extrapolation through the last solutions (up to four: cubic, "
                 "so that from O(dt^4) a step converges in two Newton iterations); at order 4 "
                 "and 6 each sub-step through its own, the later ones as an increment on "
                 "the sub-step before")
    dense_output = ("cubic Hermite of each joint's angle and rate over the step (where "
                    "sections are located, in the compiled loop and after the fact); at "
                    "order 4 and 6 the quintic Hermite through the step and the one before")
    implementation = {"predictor": "mbsim.kernels.hwp:march",
                      "dense_output": "mbsim.kernels.hermite:hermite5",
                      "marcher": "mbsim.solver.hwp:HWPMarcher"}
    fixed_step = True
    tolerance = SIMULATION_TOLERANCE
    iterative = True
    exact_constraints = False
    resumable = True
    checkpoint = ("floats: the predictor history (4, nz), joint angles and rates, the "
                  "compiled loop's counters; ints: step index, history length")

    def check_options(self, given=None) -> dict:
        """As every scheme's; a composition of another order than a given ``order`` is
        refused, and a composition sets the order (over the option's default)."""
        options = super().check_options(given)
        name = options["composition"]
        if name is not None:
            order = compositions.COMPOSITIONS[name].order
            told = (given or {}).get("order")
            if told is not None and int(told) != order:
                raise SchemeOptionError(f"composition {name!r} is of order {order}, not "
                                        f"{told}: give one of them", "composition")
            options["order"] = str(order)
        if options.get("summation") == "compensated" and \
                compositions.get(options["order"], name).stages == 1:
            raise SchemeOptionError("compensated summation is for orders 4 and 6: order 2 is "
                                    "the paper's step, kept as it is (plain)", "summation")
        return options

    def composition(self, options=None) -> "compositions.Composition":
        """The composition a step is made of with ``options`` (one sub-step: order 2)."""
        o = self.check_options(options)
        return compositions.get(o["order"], o["composition"])

    def exact(self, options=None, model=None) -> str:
        """Energy balance and constraints at every (sub-)step's end, every element type:
        potentials that are not quadratic by their discrete gradients, at every order
        (derivation §18.3)."""
        return ("energy balance (total - input + dissipated = E(0)) and every joint's "
                "constraints f and g, to round-off at every step end, for every element type "
                "(discrete gradients for the non-quadratic potentials) and at every order; "
                "trajectory, multipliers and section points to the order's accuracy")

    def order(self, options=None):
        """2: constant states and linear variations per time element; 4 or 6 composed."""
        return self.composition(options).order

    def title(self, options=None) -> str:
        c = self.composition(options)
        return self.label if c.stages == 1 else f"{self.label} order {c.order} ({c.name})"

    def _marcher(self, model, order=None, composition=None, summation=None):
        from mbsim.solver.hwp import HWPMarcher

        return HWPMarcher(model, order=order, composition=composition, summation=summation)

    def summary_lines(self, c: dict, model) -> list[str]:
        steps = c.get("steps", 0)
        mean = c.get("iterations", 0) / steps if steps else 0.0
        retried = c.get("substepped_steps") or c.get("pivoted_steps")
        lines = [f"steps {steps:,}; Newton iterations mean {mean:.2f} per step"
                 f"{' (including retries and sub-steps)' if retried else ''}, max "
                 f"{c.get('max_iterations', 0)} in one solve; Jacobians "
                 f"{c.get('jacobians', 0):,}"]
        if c.get("stages", 1) > 1:
            lines.insert(0, f"order {c['order']}: each step the {c['composition']} composition "
                            f"of {c['stages']} exact sub-steps (energy, constraints and the "
                            f"budget kept sub-step by sub-step; {c.get('summation', 'plain')} "
                            f"summation of the states)")
        if c.get("substepped_steps"):
            lines.append(f"{c['substepped_steps']:,} steps did not converge at dt and were "
                         f"retried in {c['substeps']:,} sub-steps (a smaller dt may be faster)")
        if c.get("pivoted_steps"):
            lines.append(f"{c['pivoted_steps']:,} steps were solved again with the pivoting "
                         f"dense LU after the tree elimination broke down on them")
        if c.get("roundoff_steps") and c.get("stages", 1) > 1:
            lines.append(f"{c['roundoff_steps']:,} steps had sub-steps stopped at the round-off "
                         f"floor (a composition solves its sub-steps to "
                         f"{min(model.simulation.tolerance, 1e-14):g}); they are converged")
        elif c.get("roundoff_steps"):
            lines.append(f"warning: {c['roundoff_steps']:,} steps stopped at the attainable "
                         f"accuracy (float64 round-off times the step's conditioning) before "
                         f"reaching tolerance {model.simulation.tolerance:g}; their residuals "
                         f"are converged. Below about 1e-14, or with extreme mass or length "
                         f"ratios, this is expected; a looser --tolerance silences it")
        return lines

    def run_warnings(self, summary, model, file: str) -> list:
        """``warning:`` rows (Problems) when what the run measured says dt was too long.

        The largest turn of a joint in one step (the compiled loop's C_MAXTURN) above
        :data:`mbsim.model.timescale.MAX_TURN_PER_STEP`, and sub-stepping in more than
        SUBSTEP_FRACTION of the steps. Each gives the measured number and a dt to try.
        """
        from mbsim.errors import Problem
        from mbsim.model.timescale import MAX_TURN_PER_STEP, nice_dt

        c = summary.counters
        dt = model.simulation.dt
        found = []  # (message, the dt it suggests)
        turn = c.get("max_turn", 0.0)
        if turn > MAX_TURN_PER_STEP:
            joint = c.get("max_turn_of") or model.joints[c.get("max_turn_joint", 0)].name
            kind = "joint" if joint in {j.name for j in model.joints} else "body"
            found.append((f"warning: {kind} '{joint}' turned {turn:.3g} rad in one step of dt = "
                          f"{dt:g} s (the most in the run); above {MAX_TURN_PER_STEP:g} rad per "
                          f"step the steps cannot follow the motion although energy and rod "
                          f"lengths stay exact", dt * MAX_TURN_PER_STEP / turn))
        steps, retried = c.get("steps", 0), c.get("substepped_steps", 0)
        if steps and retried > SUBSTEP_FRACTION * steps:
            each = c.get("substeps", 0) / retried
            found.append((f"warning: {retried:,} of {steps:,} steps "
                          f"({100 * retried / steps:.2g}%) did not converge at dt = {dt:g} s "
                          f"and were retried in {each:.3g} sub-steps each on average: the "
                          f"motion is faster than dt resolves", dt / each))
        wound = []
        if c.get("wound_spring"):  # the terms take θ − θ₀ in [−π, π) (derivation §17)
            wound.append(Problem(
                f"warning: torsional spring '{c['wound_spring']}' was wound "
                f"{c['wound_turn']:.3g} rad from its rest angle, more than half a turn: not "
                "supported (its torque and energy jump to the other branch there); the "
                "results after that are wrong", "keep the hinge within half a turn of the "
                "spring's rest_angle (a stiffer spring, a rest angle nearer the motion)",
                file=file))
        if not found:
            return wound
        # one suggestion for all: the shortest dt any of them asks for
        hint = f"run again with --dt {nice_dt(min(d for _m, d in found)):g} or shorter"
        return [Problem(message, hint, file=file) for message, _d in found] + wound


SCHEME = HWP()
