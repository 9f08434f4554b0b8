"""The Jacobian of a large model assembled straight into its plan's compact values.

The element terms write ``J[r, c] += v`` (:mod:`mbsim.elements`); :mod:`mbsim.kernels._assembled`
sums them into whatever ``J`` it is given. The kernels give it a :class:`CompactJacobian`,
a small struct passed by value: with ``dense`` it is the (nz, nz) array itself (small
models, the pivoting fallback: the same arithmetic as on the array); for a plan that keeps
its factors compact (:data:`mbsim.assembly.elimination.COMPACT_MIN` unknowns or more) its
``J[r, c]`` is ``V[slot]``, the plan's compact value of entry (r, c), and the (nz, nz)
array is not touched. The slot comes from the plan's *write table*
(:func:`mbsim.assembly.elimination.writes`): the entries the terms write, in the order they
write them, each with its slot, worked out once in Python. A cursor walks it; each write
compares its entry with the one the table expects, with no search. A write the table
does not expect (a term whose branches depend on the state, a table left empty) goes to a
bin and is flagged, and the caller assembles that Jacobian again in the array
(:func:`mbsim.kernels.hwp._refresh_jacobian`). Entry (r, c) is summed in the order the
terms write it either way: the same values as the array's, bit for bit.

One type for every path and one call site, so the terms are compiled once (a cold first
run 59 s, as before). Measured otherwise: a second type beside the plain array (a second
copy of every term in :func:`mbsim.kernels.hwp.newton` and in every kernel that links it)
82 s; one type with a search per missed write inlined at each of the terms' writes 84 s;
one type without it, but the pivoting fallback keeping its own copy of the terms, 67 s.
Not a jitclass: the kernels that use it run without reference counting. Its item access
is an ordinary ``@overload`` (the ``inline="always"`` kind dropped stores under numba 0.68).
"""
from __future__ import annotations

import operator

from numba import types
from numba.core import cgutils, config
from numba.core.imputils import impl_ret_borrowed
from numba.extending import intrinsic, make_attribute_wrapper, models, overload, register_model

class CompactJacobianType(types.Type):
    def __init__(self):
        super().__init__(name="CompactJacobian")


compact_jacobian_type = CompactJacobianType()
_F64 = types.Array(types.float64, 1, "C")
_I64 = types.Array(types.int64, 1, "C")
_MEMBERS = (("D", types.Array(types.float64, 2, "C")), ("V", _F64), ("wtab", _I64),
            ("cursor", _I64), ("n", types.int64), ("dense", types.boolean))


@register_model(CompactJacobianType)
class _Model(models.StructModel):
    def __init__(self, dmm, fe_type):
        super().__init__(dmm, fe_type, list(_MEMBERS))


for _name, _ in _MEMBERS:
    make_attribute_wrapper(CompactJacobianType, _name, _name)


@intrinsic
def _compact_jacobian(typingctx, D, V, wtab, cursor, n, dense):
    """``J``: with ``dense``, the (n, n) array ``D`` itself (``J[r, c]`` is ``D[r, c]``);
    else the compact values ``V`` (the last one a bin) with the plan's write table ``wtab``
    (key r·n + c and slot of each write, in order, then the key −1) and ``cursor``
    (position, and 1 once a write missed the table; both set to 0 before the terms run);
    ``n`` the number of unknowns."""
    sig = compact_jacobian_type(D, V, wtab, cursor, types.int64, types.boolean)

    def codegen(context, builder, sig, args):
        st = cgutils.create_struct_proxy(sig.return_type)(context, builder)
        st.D, st.V, st.wtab, st.cursor = args[:4]
        st.n = context.cast(builder, args[4], sig.args[4], types.int64)
        st.dense = context.cast(builder, args[5], sig.args[5], types.boolean)
        return impl_ret_borrowed(context, builder, sig.return_type, st._getvalue())

    return sig, codegen


@overload(operator.getitem)
def _getitem(J, idx):
    if isinstance(J, CompactJacobianType):
        def impl(J, idx):
            r, c = idx
            if J.dense:
                return J.D[r, c]
            k = J.cursor[0]
            slot = J.wtab[2 * k + 1] if J.wtab[2 * k] == r * J.n + c else J.V.shape[0] - 1
            return J.V[slot]
        return impl


@overload(operator.setitem)
def _setitem(J, idx, v):
    if isinstance(J, CompactJacobianType):
        def impl(J, idx, v):
            r, c = idx
            if J.dense:
                J.D[r, c] = v
            else:
                cursor = J.cursor
                k = cursor[0]
                if J.wtab[2 * k] == r * J.n + c:
                    J.V[J.wtab[2 * k + 1]] = v
                    cursor[0] = k + 1
                else:  # not the entry the table expects: the caller assembles again, dense
                    cursor[1] = 1
        return impl


class _Plain:
    """:func:`compact_jacobian` for Python callers (NUMBA_DISABLE_JIT): the same rules."""

    def __init__(self, D, V, wtab, cursor, n, dense):
        self.D, self.V, self.wtab, self.cursor, self.n, self.dense = D, V, wtab, cursor, n, dense

    def __getitem__(self, rc):
        if self.dense:
            return self.D[rc]
        k = self.cursor[0]
        r, c = rc
        hit = self.wtab[2 * k] == r * self.n + c
        return self.V[self.wtab[2 * k + 1] if hit else self.V.shape[0] - 1]

    def __setitem__(self, rc, v):
        if self.dense:
            self.D[rc] = v
            return
        k = self.cursor[0]
        r, c = rc
        if self.wtab[2 * k] == r * self.n + c:
            self.V[self.wtab[2 * k + 1]] = v
            self.cursor[0] = k + 1
        else:
            self.cursor[1] = 1


compact_jacobian = _Plain if config.DISABLE_JIT else _compact_jacobian
