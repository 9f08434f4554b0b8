"""The reference scheme: the minimum-coordinate ODE of an open tree, by a scipy integrator.

Its marcher is :class:`mbsim.solver.reference.ReferenceMarcher`; this module declares what
it is. It is also the baseline of :mod:`mbsim.solver.study` (imported there by object).
"""
from __future__ import annotations

from mbsim.schemes.base import Option, Scheme

# The integrators it can step and their orders of accuracy (scipy's ``order`` of each
# OdeSolver: the order of the solution propagated, not of the error estimator); LSODA
# switches between Adams (order 1–12) and BDF (1–5) methods, so it has no fixed order.
INTEGRATOR_ORDERS = {"DOP853": 8, "RK45": 5, "Radau": 5, "LSODA": None}
DEFAULT_INTEGRATOR = "DOP853"
DEFAULT_RTOL = 1e-12


class Reference(Scheme):
    name = "reference"
    description = ("the minimum-coordinate ODE of the chain, by scipy (open chains and "
                   "trees; free bodies and spring-dampers; trees of rigid bodies on hinges; "
                   "loops and sliders of rigid bodies as an index-1 DAE).")
    label = "reference ODE"
    options = (
        Option("rtol", "Relative tolerance of the integrator.", DEFAULT_RTOL, kind="rtol"),
        Option("atol", "Absolute tolerance of the integrator (rad, rad/s).", None,
               kind="positive", default_text="1e-2 rtol"),
        Option("integrator", "scipy integrator stepped.", DEFAULT_INTEGRATOR, kind="choice",
               choices=tuple(INTEGRATOR_ORDERS)),
    )
    predictor = "none of its own: the integrator's (explicit stages, or Newton's start)"
    dense_output = ("the integrator's dense output over each step (section crossings located "
                    "on it by brentq)")
    implementation = {"dense_output": "scipy.integrate:OdeSolver",
                      "marcher": "mbsim.solver.reference:ReferenceMarcher"}
    fixed_step = False  # its steps are adaptive; dt only spaces the samples
    tolerance = "rtol"
    iterative = False
    exact_constraints = True  # but the DAE of loops and sliders: its drift is reported
    resumable = False
    checkpoint = "none: the integrator's internal state is not saved"
    resume_hint = "run the model again (the reference ODE is cheap to redo)"

    def order(self, options=None):
        """The integrator's order (DOP853 8, RK45 5, Radau 5), None for LSODA."""
        return INTEGRATOR_ORDERS[self.check_options(options)["integrator"]]

    def exact(self, options=None, model=None) -> str:
        return ("the joints of open trees, by their minimum coordinates; loops and sliders "
                "(the DAE) drift and report it; energy to the integrator's tolerance only")

    def title(self, options=None) -> str:
        return f"{self.label} ({self.check_options(options)['integrator']})"

    def check_model(self, model) -> None:
        """Only open trees of hinged point masses, and free bodies with nothing hinged to
        them, or rigid bodies on hinges at points and prismatic joints (an open tree hanging
        from ground, or loops and sliders: the DAE) (raises MbsimError otherwise)."""
        from mbsim.solver import reference

        reference.check_tree(model)

    def _marcher(self, model, **options):
        from mbsim.solver.reference import ReferenceMarcher

        return ReferenceMarcher(model, **options)

    def summary_lines(self, c: dict, model) -> list[str]:
        return [f"integrator steps {c.get('steps', 0):,}; right-hand side evaluations "
                f"{c.get('nfev', 0):,}"]


SCHEME = Reference()
