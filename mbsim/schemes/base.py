"""The time-scheme contract: what a scheme declares, and the checks every scheme shares.

A *scheme* is how a model is advanced in time (HWP, the reference ODE, ...). It is a small,
light object: importing it costs nothing (no numba, no scipy), so ``mbsim run --help`` lists
the schemes at once. Its *marcher* (:mod:`mbsim.solver.base`) does the work; the scheme says
what the marcher is, and everything outside asks the scheme instead of its name.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Optional

__all__ = ["Scheme", "Option", "SchemeOptionError", "SIMULATION_TOLERANCE"]

# Scheme.tolerance: a study's tolerance sets the model's simulation.tolerance (Newton)
SIMULATION_TOLERANCE = "tolerance"
# Option.kind: how a command line reads the value (mbsim.cli.run maps each to a click type)
KINDS = ("float", "positive", "rtol", "choice")


class SchemeOptionError(ValueError):
    """An option a scheme does not take, or a value it refuses; ``option`` names it."""

    def __init__(self, message: str, option: str):
        super().__init__(message)
        self.option = option


@dataclass(frozen=True)
class Option:
    """One option of a scheme: name, one-line help, default and the values it takes.

    ``default`` None: unset unless given (and then not recorded in the results file);
    ``default_text`` says what the marcher does then. ``kind``: one of :data:`KINDS`;
    ``choice`` takes one of ``choices``.
    """

    name: str
    help: str
    default: Any = None
    kind: str = "float"
    choices: tuple = ()
    default_text: str = ""

    def describe_default(self) -> str:
        return self.default_text if self.default is None else f"{self.default:g}" if \
            isinstance(self.default, float) else str(self.default)

    def clean(self, value: Any) -> Any:
        """The value as the marcher takes it; :class:`SchemeOptionError` when refused."""
        if value is None:
            return None
        if self.kind == "choice":
            if value not in self.choices:
                raise SchemeOptionError(f"{self.name}: {value!r} is not one of "
                                        f"{', '.join(self.choices)}", self.name)
            return value
        try:
            x = float(value)
        except (TypeError, ValueError):
            raise SchemeOptionError(f"{self.name}: {value!r} is not a number",
                                    self.name) from None
        if not math.isfinite(x):
            raise SchemeOptionError(f"{self.name}: {value!r} is not a finite number", self.name)
        if self.kind in ("positive", "rtol") and not x > 0:
            raise SchemeOptionError(f"{self.name}: must be > 0, got {value!r}", self.name)
        return value


class Scheme:
    """Base class of the time schemes. The rules a scheme obeys:

    1. It is one module of :mod:`mbsim.schemes` defining ``SCHEME``, an instance of a
       subclass of this class, and one line of :data:`mbsim.schemes.registry.MODULES`.
       Importing it imports neither numba nor scipy: the marcher is imported by
       :meth:`_marcher` only.
    2. ``name`` is unique, lower case, and is what ``--method`` takes and ``@method`` stores;
       ``description`` is one line (``--method`` help); ``label`` is the short name of tables
       and figures.
    3. :meth:`order` returns its order of accuracy for the given options (a number), or None
       when it has no fixed one (a variable-order integrator); a study's Richardson estimate
       and its dt^p guide use it, and refuse a scheme that returns None.
    4. ``predictor`` and ``dense_output`` say how a step is started and how the state is
       known inside a step (where section crossings are located); ``implementation`` names
       the functions that do it (``module:name``), checked by the tests.
    5. ``options`` lists every option the marcher takes. :meth:`check_options` refuses an
       unknown one by name, listing those it takes, and returns every option with its
       default filled in; :meth:`recorded` is what the results file stores as attributes.
    6. ``fixed_step``: whether ``dt`` is its time step (True; dt warnings apply, a study
       sweeps ``--dt`` and can extrapolate) or only the spacing of its samples (False).
       ``tolerance``: what a study's tolerance of a setting sets:
       :data:`SIMULATION_TOLERANCE` (the model's Newton tolerance), an option's name
       (e.g. ``rtol``) or ``""`` (none). ``iterative``: its counters' ``iterations`` count
       Newton iterations. ``exact_constraints``: the state is on the constraint manifold by
       construction (violation identically zero).
    7. ``resumable``: whether its marcher's ``checkpoint()`` returns the marching state
       (``checkpoint`` describes what it holds) and ``restore()`` continues from it bit for
       bit; if not, ``checkpoint`` and ``resume_hint`` say why and what to do instead.
    8. :meth:`check_model` raises :class:`mbsim.errors.MbsimError` for a model the scheme
       cannot march (before any marcher is built).
    9. :meth:`marcher` (not to be overridden) checks the options and returns the marcher of
       :mod:`mbsim.solver.base`'s contract, its ``method`` set to ``name``.
    10. :meth:`summary_lines` and :meth:`run_warnings` turn the counters its marcher
        measures into the lines of ``mbsim run``'s summary and its warnings.
    """

    name: str = ""
    description: str = ""
    label: str = ""
    options: tuple[Option, ...] = ()
    predictor: str = ""
    dense_output: str = ""
    implementation: dict = {}  # what -> "module:function" (predictor, dense output, marcher)
    fixed_step: bool = True
    tolerance: str = ""
    iterative: bool = False
    exact_constraints: bool = False
    resumable: bool = False
    checkpoint: str = ""
    resume_hint: str = ""

    # -- declarations ----------------------------------------------------------------------
    def order(self, options: Optional[dict] = None) -> Optional[float]:  # pragma: no cover
        """Order of accuracy with ``options`` (defaults if None), or None if not fixed."""
        raise NotImplementedError

    def title(self, options: Optional[dict] = None) -> str:
        """The legend of its runs in a figure (default: ``label``)."""
        return self.label

    def option_names(self) -> tuple[str, ...]:
        return tuple(o.name for o in self.options)

    def exact(self, options: Optional[dict] = None, model=None) -> str:
        """One line: which invariants its runs keep to round-off and which they do not (the
        results file's ``@exact``). Default: none claimed."""
        return "nothing claimed: energy and constraints as far as the scheme's error"

    # -- options ---------------------------------------------------------------------------
    def check_options(self, given: Optional[dict] = None) -> dict:
        """Every option, cleaned, defaults filled in; unknown names raise, by name."""
        given = dict(given or {})
        known = {o.name: o for o in self.options}
        for key in given:
            if key not in known:
                takes = (f"it takes {', '.join(known)}" if known else "it takes none")
                raise SchemeOptionError(f"method {self.name!r} has no option {key!r}: {takes}",
                                        key)
        return {name: o.clean(given.get(name, o.default)) for name, o in known.items()}

    def recorded(self, options: Optional[dict]) -> dict:
        """The options stored as the results file's root attributes (the set ones)."""
        return {k: v for k, v in self.check_options(options).items() if v is not None}

    # -- models and marchers ---------------------------------------------------------------
    def check_model(self, model) -> None:
        """Raise MbsimError if this scheme cannot march ``model`` (default: it can)."""

    def marcher(self, model, **options):
        """The marcher of ``model`` with ``options`` (checked, defaults filled in)."""
        marcher = self._marcher(model, **self.check_options(options))
        marcher.method = self.name
        return marcher

    def _marcher(self, model, **options):  # pragma: no cover - interface
        raise NotImplementedError

    # -- reporting -------------------------------------------------------------------------
    def summary_lines(self, counters: dict, model) -> list[str]:
        """Lines of the run summary about what the marcher counted (default: none)."""
        return []

    def run_warnings(self, summary, model, file: str) -> list:
        """``warning:`` Problems the run's counters call for (default: none)."""
        return []

    def __repr__(self) -> str:
        return f"<scheme {self.name}>"
