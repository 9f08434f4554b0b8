"""The element types, by name: the only list of them.

Order matters twice: it is the order of the loops in the generated
:mod:`mbsim.kernels._assembled` (so of the additions into each residual row), and the order
of the structs of arrays in :attr:`mbsim.assembly.graph.Graph.elements`. A new type is one
module and one line here, then ``python -m mbsim.kernels.generate``.
"""
from __future__ import annotations

from importlib import import_module

# one line per type: its module in mbsim.elements, which defines TYPE
MODULES = (
    "point_mass",
    "rigid_body",
    "gravity",
    "rod_hinge",
    "revolute",
    "prismatic",
    "spring_damper",
    "torsional_spring",
    "axial_spring",
    "drag",
    "drive",
    "load",
)

TYPES = tuple(import_module(f"mbsim.elements.{name}").TYPE for name in MODULES)

BY_NAME = {t.name: t for t in TYPES}


def index(name: str) -> int:
    """Position of type ``name`` in :data:`TYPES` (and in ``Graph.elements``)."""
    return [t.name for t in TYPES].index(name)
