"""The element registry: the generated assembly is current, every type declares its parts."""
from __future__ import annotations

import os

import numpy as np

from _models import seed_double_pendulum, tree_model
from mbsim.assembly.graph import build
from mbsim.elements.registry import TYPES
from mbsim.kernels import generate


def test_the_generated_assembly_is_current():
    """mbsim/kernels/_assembled.py is what the registry generates (run
    ``python -m mbsim.kernels.generate`` after adding or changing an element type)."""
    assert open(generate.PATH).read() == generate.source()


def test_every_model_has_the_same_array_types():
    """One compiled signature for every model: the structs of arrays of a model without
    joints, with joints and with a branched tree have the same dtypes and ranks."""
    def kinds(g):
        return [[(a.dtype, a.ndim) for a in s] for s in g.elements]

    a = build(seed_double_pendulum())
    b = build(tree_model([1.0, 2.0, 3.0], [1.0, 1.0, 1.0], [-1, 0, 0], [0.1, 0.2, 0.3]))
    assert kinds(a) == kinds(b)
    assert len(a.elements) == len(TYPES)
    for s in a.elements:
        assert all(x.flags.c_contiguous for x in s)


def test_element_terms_run_uncompiled():
    """The terms are plain Python: called on NumPy arrays they give the compiled residual."""
    from mbsim.kernels import hwp as K

    g = build(seed_double_pendulum())
    rng = np.random.default_rng(3)
    zn = g.z0 + 0.1 * rng.standard_normal(g.nz)
    z = zn + 0.01 * rng.standard_normal(g.nz)
    R = np.zeros(g.nz)
    for t, s in zip(TYPES, g.elements):
        for e in range(len(s[0])):
            t.residual(e, s, z, zn, 0.0, 0.01, R)
    Rk = np.empty(g.nz)
    K.residual(z, zn, 0.0, 0.01, g.elements, Rk)
    np.testing.assert_array_equal(R, Rk)


def test_the_shipped_schema_is_generated_from_the_fragments():
    """schemas/mechanism.schema.json is schema_base.json with every element type's fragment
    (run ``python -m mbsim.model.schemagen`` after changing one)."""
    from mbsim.model import schemagen

    # the repository's copy (an installed mbsim has no schemas/ folder beside it)
    shipped = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                           "schemas", "mechanism.schema.json")
    assert open(shipped, encoding="utf-8").read() == schemagen.source()


def test_no_module_outside_an_element_names_the_generated_loops():
    """The kernels call the generated assembly, never an element type's terms directly."""
    import mbsim.kernels.hwp as K

    src = open(K.__file__).read()
    for t in TYPES:
        assert f"{t.name}_residual" not in src and f"{t.name}_jacobian" not in src
