"""The element types, by name: the only list of them.

Order matters twice: it is the order of the loops in the generated
:mod:`mbsim.kernels._assembled` (so of the additions into each residual row), and the order
of the structs of arrays in :attr:`mbsim.assembly.graph.Graph.elements`. A new type is one
module and one line here, then ``python -m mbsim.kernels.generate``.
"""
from __future__ import annotations

from mbsim.elements import gravity, point_mass, rod_hinge

TYPES = (
    point_mass.TYPE,
    gravity.TYPE,
    rod_hinge.TYPE,
)

BY_NAME = {t.name: t for t in TYPES}


def index(name: str) -> int:
    """Position of type ``name`` in :data:`TYPES` (and in ``Graph.elements``)."""
    return [t.name for t in TYPES].index(name)
