"""The Jacobian of a large model assembled straight into its plan's compact values.

The element terms write ``J[r, c] += v`` (:mod:`mbsim.elements`); :mod:`mbsim.kernels._assembled`
sums them into whatever ``J`` it is given. For a plan that keeps its factors compact
(:data:`mbsim.assembly.elimination.COMPACT_MIN` unknowns or more) the kernels give it a
:class:`CompactJacobian` instead of the (nz, nz) array: a small struct whose ``J[r, c]``
is ``V[slot]``, the plan's compact value of entry (r, c). The slot comes from the plan's
*write table* (:func:`mbsim.assembly.elimination.writes`): the entries the terms write, in
the order they write them, each with its slot, worked out once in Python. A cursor walks
it: a write whose entry is the one the table expects next (every write of a chain) costs a
comparison; any other (a term whose branches depend on the state, a table left empty) is
found in the plan's rows (``rptr``, ``col``: each row's columns, sorted) and the cursor
looks a few entries ahead to catch up. Either way entry (r, c) is ``V[slot]``, summed in
the order the terms write it: the same values as the array's, bit for bit.

A plain numba type (a struct of arrays, passed by value), not a jitclass: the kernels that
use it run without reference counting. Its item access is an ordinary ``@overload`` (the
``inline="always"`` kind dropped stores under numba 0.68).
"""
from __future__ import annotations

import operator

from numba import types
from numba.core import cgutils
from numba.core.imputils import impl_ret_borrowed
from numba.extending import (intrinsic, make_attribute_wrapper, models, overload,
                             register_jitable, register_model)

# how far past its position the cursor looks for a write it did not expect (a term that
# skipped some entries this time) before searching the row alone
LOOKAHEAD = 16


class CompactJacobianType(types.Type):
    def __init__(self):
        super().__init__(name="CompactJacobian")


compact_jacobian_type = CompactJacobianType()
_F64 = types.Array(types.float64, 1, "C")
_I64 = types.Array(types.int64, 1, "C")
_MEMBERS = (("V", _F64), ("rptr", _I64), ("col", _I64), ("wtab", _I64), ("cursor", _I64),
            ("n", types.int64))


@register_model(CompactJacobianType)
class _Model(models.StructModel):
    def __init__(self, dmm, fe_type):
        super().__init__(dmm, fe_type, list(_MEMBERS))


for _name, _ in _MEMBERS:
    make_attribute_wrapper(CompactJacobianType, _name, _name)


@intrinsic
def compact_jacobian(typingctx, V, rptr, col, wtab, cursor, n):
    """``J`` over the compact values ``V`` (the last one a bin for entries outside the
    plan), with the plan's rows ``rptr``, ``col``, write table ``wtab`` (key r·n + c and slot
    of each write, in order, then the key −1) and ``cursor`` (its first int64
    set to 0 before the terms run); ``n`` the number of unknowns."""
    sig = compact_jacobian_type(V, rptr, col, wtab, cursor, types.int64)

    def codegen(context, builder, sig, args):
        st = cgutils.create_struct_proxy(sig.return_type)(context, builder)
        st.V, st.rptr, st.col, st.wtab, st.cursor = args[:5]
        st.n = context.cast(builder, args[5], sig.args[5], types.int64)
        return impl_ret_borrowed(context, builder, sig.return_type, st._getvalue())

    return sig, codegen


@register_jitable
def _search(rptr, col, nbin, r, c):
    """The slot of entry (r, c) in the plan's rows (the bin ``nbin`` if it has none)."""
    for a in range(rptr[r], rptr[r + 1]):
        if col[a] == c:
            return a
    return nbin


@register_jitable
def _entry(J, r, c):
    """The slot of entry (r, c) for reading it: the table's next, or found in its row."""
    k = J.cursor[0]
    if J.wtab[2 * k] == r * J.n + c:
        return J.wtab[2 * k + 1]
    return _search(J.rptr, J.col, J.V.shape[0] - 1, r, c)


@register_jitable
def _store(J, r, c, v):
    """Write entry (r, c): at the table's next slot if it is this entry's (the cursor moves
    on), else at one a few entries ahead (the cursor moves past it: the entries between
    were not written this time), else wherever its row holds it."""
    wtab = J.wtab
    k = J.cursor[0]
    key = r * J.n + c
    if wtab[2 * k] == key:
        J.V[wtab[2 * k + 1]] = v
        J.cursor[0] = k + 1
        return
    for q in range(k + 1, min(k + 1 + LOOKAHEAD, wtab.shape[0] // 2)):
        if wtab[2 * q] == key:
            J.V[wtab[2 * q + 1]] = v
            J.cursor[0] = q + 1
            return
    J.V[_search(J.rptr, J.col, J.V.shape[0] - 1, r, c)] = v


@overload(operator.getitem)
def _getitem(J, idx):
    if isinstance(J, CompactJacobianType):
        def impl(J, idx):
            return J.V[_entry(J, idx[0], idx[1])]
        return impl


@overload(operator.setitem)
def _setitem(J, idx, v):
    if isinstance(J, CompactJacobianType):
        def impl(J, idx, v):
            _store(J, idx[0], idx[1], v)
        return impl
