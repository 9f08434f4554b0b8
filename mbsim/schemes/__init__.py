"""Time schemes as objects: each declares its name, order, predictor, dense output, options,
checkpoint and marcher (:class:`~mbsim.schemes.base.Scheme`); :mod:`mbsim.schemes.registry`
is the one list of them. Code outside asks a scheme; it never branches on a method's name.
"""
from mbsim.schemes.base import SIMULATION_TOLERANCE, Option, Scheme, SchemeOptionError
from mbsim.schemes.registry import DEFAULT, find, get, names, register, schemes, unregister

__all__ = ["Scheme", "Option", "SchemeOptionError", "SIMULATION_TOLERANCE", "DEFAULT", "find",
           "get", "names", "register", "schemes", "unregister"]
