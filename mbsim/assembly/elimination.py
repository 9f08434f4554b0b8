"""A fixed elimination plan for the step Jacobian: sparse LU without run-time pivoting.

The step's Jacobian has the shape of the mechanism: a body's rows touch only its own slots,
its joints' multipliers and, through the joint terms, its neighbours. Factoring it densely
costs O(nz³) per step (576 multiply-adds for the double pendulum, 72 million for a 100-link
chain); in the order below it costs 153 and 18,773, with no fill beyond the tree.

The plan is made once per model, here, from the *structure* alone: each element type
declares where its Jacobian block has entries (:func:`pattern`, mirroring the kernels'
``*_jacobian`` functions; a test checks the kernels write nowhere else), the elimination
order is chosen (:func:`order`), and the fill is worked out symbolically (:func:`plan`).
The compiled kernels (:func:`mbsim.kernels.hwp.plan_factor`) then replay it on the numbers.

Order: the bodies from the leaves to the root, each followed by the hinge that carries it
(then the bodies no joint holds, the drives' rows, a loop's closing rows).
For body b the pivots are its kinematic rows δρ_b on its displacements ξ_b (entry 1) and
its momentum rows δξ_b on its momenta ρ_b (entry 1), then hinge j's f_j on λ_j and g_j on μ_j,
whose pivots come from eliminating the body (the saddle-point block of the multipliers
is zero until then). The pivots are structurally nonzero for any state; without row
exchanges, this is not a pivoting LU, so the kernels fall back to the dense pivoting one
for any step the plan fails on (and count those steps).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from mbsim.assembly.graph import Graph, free_bodies
from mbsim.model.tree import loop_closures
from mbsim.elements.registry import TYPES


# Models of at least this many unknowns keep the factors compact (see Plan): below, the
# (nz, nz) array fits the caches and the factors in it need no position lookups. Chains of
# point masses, ms a step at dt 0.01, the array against compact: 300 links (1,800
# unknowns) 0.81 against 0.91; 500 (3,000) 2.5 against 2.2; 700 (4,200) 6.2 against 3.8;
# 1,000 (6,000) 10.3 against 6.1 (benchmarks/bench_chain.py: 9.2 against 5.8; 3,000 links
# 50 against 33).
COMPACT_MIN = 2400


@dataclass(frozen=True)
class Plan:
    """Elimination plan of an (nz, nz) Jacobian, as int64 arrays for the kernels.

    Pivot k is entry (prow[k], pcol[k]). Its column below it has entries in rows
    ``lrow[lptr[k]:lptr[k+1]]`` (the multipliers L, stored in place); its row to the right
    in columns ``ucol[uptr[k]:uptr[k+1]]`` (U). ``zrow``, ``zcol`` list every entry of the
    factors (the Jacobian's pattern and its fill): the entries to clear before assembly.

    A large model's plan (:func:`compacted`, COMPACT_MIN) also keeps its factors compact:
    the kernels assemble the Jacobian straight into values[a], the entry (zrow[a],
    zcol[a]), listed by row and column, and the factorization and every solve work on those
    contiguous values alone: ``pslot`` (the pivots), ``lslot`` and ``uslot`` (L's and U's
    entries, in lrow's and ucol's order) and ``fslot`` (for each pivot, each L row and each
    U column, the entry the elimination updates) are positions in them, and ``wtab`` is the
    write table of :func:`writes`: for each entry the element terms write, in their order,
    its key zrow·nz + zcol and its position, closed by the key −1 (all empty otherwise). In
    the (nz, nz) array, 288 MB for a 1000-link chain of which the factors use 0.1 %, every
    entry the solves touched was a cache miss: 400 µs a solve there, 126 µs compact;
    assembling there and moving the entries out cost 0.58 ms a Jacobian, straight into the
    values 0.09 ms (:mod:`mbsim.kernels.compact_jacobian`).
    """

    prow: np.ndarray
    pcol: np.ndarray
    lptr: np.ndarray
    lrow: np.ndarray
    uptr: np.ndarray
    ucol: np.ndarray
    zrow: np.ndarray
    zcol: np.ndarray
    pslot: np.ndarray
    lslot: np.ndarray
    uslot: np.ndarray
    fslot: np.ndarray
    wtab: np.ndarray

    def arrays(self) -> tuple:
        """The arrays in the order the kernels take them, then two workspaces: the compact
        factors' values (and after them a bin for entries outside the plan), empty unless
        the positions were worked out (:func:`compacted`); then ``wtab`` and the write
        table's cursor (its position, and whether a write missed it)."""
        compact = self.pslot.shape[0] > 0
        return (self.prow, self.pcol, self.lptr, self.lrow, self.uptr, self.ucol,
                self.zrow, self.zcol, self.pslot, self.lslot, self.uslot, self.fslot,
                np.zeros(self.zrow.shape[0] + 1 if compact else 0), self.wtab,
                np.zeros(2, dtype=np.int64))

    @property
    def multiply_adds(self) -> int:
        """Multiply-adds of one factorization (the dense LU takes about nz³/3)."""
        nl = np.diff(self.lptr)
        nu = np.diff(self.uptr)
        return int(np.sum(nl * nu))


def pattern(g: Graph) -> np.ndarray:
    """Where the step Jacobian can be nonzero (nz, nz) bool: the union of element blocks,
    each element type's ``pattern`` (:mod:`mbsim.elements`) over its instances."""
    P = np.zeros((g.nz, g.nz), dtype=bool)
    for t, s in zip(TYPES, g.elements):
        for r, c in t.pattern(s):
            P[r, c] = True
    return P


def order(g: Graph) -> tuple[np.ndarray, np.ndarray]:
    """Pivot rows and columns: bodies leaves first, each followed by its hinge (see module)."""
    rows: list[int] = []
    cols: list[int] = []
    layout = g.layout

    def coordinates(name):  # δρ on ξ, then δξ on ρ
        for ix, ip in zip(*layout.coordinates(name)):
            rows.extend((ip, ix))
            cols.extend((ix, ip))

    def constraints(name):  # f on λ, g on μ (a joint's, or a body's own: a director's)
        for il, im in zip(*layout.constraint_slots(name)):
            rows.extend((il, im))
            cols.extend((il, im))

    closing = loop_closures(g.model)
    for jt in reversed([j for j in g.model.joints if j.name not in closing]):
        coordinates(jt.child)
        constraints(jt.child)
        constraints(jt.name)
    for b in free_bodies(g.model):  # bodies held by forces only come last
        coordinates(g.model.bodies[b].name)
        constraints(g.model.bodies[b].name)
    for d in getattr(g.model, "drives", ()):  # a drive's rows once all coordinates are gone
        constraints(d.name)
    for name in closing:  # a loop's closing constraints last (the pivots may need exchanges)
        constraints(name)
    return np.array(rows, dtype=np.int64), np.array(cols, dtype=np.int64)


def fewest_fill(g: Graph, P: np.ndarray | None = None,
                start: tuple | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The same pivots as :func:`order` (each coordinate's δρ on ξ and δξ on ρ, each
    constraint's f on λ and g on μ) in the order of least work: greedy Markowitz, the
    pivot whose elimination costs the fewest multiply-adds ((column count − 1) × (row count
    − 1) among the rows and columns not yet eliminated) first, with one rule that keeps the
    pivots sound: a constraint's pivot waits until every coordinate its row touches is
    eliminated, with its momentum, so that it is the Schur complement of whole bodies (the tree
    order's pivots too are such). Ties go to :func:`order`'s order. On a four-bar this
    cuts the work of a factorization by 40 % (2,954 → 1,763 multiply-adds) and on a chain
    of 100 bars by 22 %; on a tree of point masses the tree order is already near the
    least (the caller keeps the cheaper). ``P`` (the :func:`pattern`) and ``start`` (the
    :func:`order`) when the caller has them already."""
    import heapq

    P = pattern(g) if P is None else P
    n = g.nz
    xr = 2 * g.layout.n_xi  # the ξ and ρ slots come first (Layout)
    prow, pcol = order(g) if start is None else start
    row_of, col_of = prow.tolist(), pcol.tolist()
    rows = [set(np.flatnonzero(P[i]).tolist()) for i in range(n)]  # alive columns
    cols = [set(np.flatnonzero(P[:, j]).tolist()) for j in range(n)]  # alive rows
    row_pivot = {r: k for k, r in enumerate(row_of)}
    col_pivot = {c: k for k, c in enumerate(col_of)}
    waits = [0] * n  # a constraint pivot: how many of its rows' coordinates remain
    waiting_on: list = [[] for _ in range(xr)]
    nxi = g.layout.n_xi
    for k, (r, c) in enumerate(zip(row_of, col_of)):
        if c >= xr:  # every coordinate its row touches, with its momentum
            for j in {q % nxi for q in rows[r] if q < xr}:
                for q in (j, j + nxi):
                    waits[k] += 1
                    waiting_on[q].append(k)
    version = [0] * n

    def cost(k):
        return (len(cols[col_of[k]]) - 1) * (len(rows[row_of[k]]) - 1)

    heap = [(cost(k), k, 0) for k in range(n) if waits[k] == 0]
    heapq.heapify(heap)
    out_r, out_c = [], []
    done = [False] * n
    while heap:
        _cost, k, v = heapq.heappop(heap)
        if done[k] or v != version[k]:
            continue
        r, c = row_of[k], col_of[k]
        done[k] = True
        out_r.append(r)
        out_c.append(c)
        below = [i for i in cols[c] if i != r]
        right = [j for j in rows[r] if j != c]
        for i in below:  # the fill; the pivot's row and column leave
            rows[i].update(right)
            rows[i].discard(c)
        for j in right:
            cols[j].update(below)
            cols[j].discard(r)
        changed = {col_pivot[j] for j in right} | {row_pivot[i] for i in below}
        if c < xr:  # a coordinate or momentum gone: the constraints waiting on it
            for k2 in waiting_on[c]:
                waits[k2] -= 1
                changed.add(k2)
        for k2 in changed:
            if not done[k2] and waits[k2] == 0:
                version[k2] += 1
                heapq.heappush(heap, (cost(k2), k2, version[k2]))
    if len(out_r) != n:
        raise ValueError("the constraints' pivots never became eligible")
    return np.array(out_r, dtype=np.int64), np.array(out_c, dtype=np.int64)


def plan(g: Graph) -> Plan:
    """The elimination plan of ``g``'s step Jacobian: :func:`order`, then :func:`symbolic`
    (format 2: the cheaper of that and :func:`fewest_fill`); for an order whose pivots are
    structurally zero (a closed loop's closing constraints can be), the empty plan: every
    step then uses the pivoting dense LU. With COMPACT_MIN unknowns or more, the factors are
    kept compact (:func:`compacted`)."""
    p = _plan(g)
    return compacted(p, g) if g.nz >= COMPACT_MIN and p.prow.shape[0] else p


def _plan(g: Graph) -> Plan:
    P = pattern(g)
    start = order(g)
    try:
        tree = symbolic(g, *start, P=P)
    except ValueError:
        if not loop_closures(g.model):
            raise  # a tree's order is always sound: this is a bug, not a loop
        empty = np.zeros(0, dtype=np.int64)
        zr, zc = np.nonzero(P)
        return _int64_plan(empty, empty, np.zeros(1, dtype=np.int64), empty,
                       np.zeros(1, dtype=np.int64), empty, zr, zc)
    if g.model.format_version < 2:  # format 1 keeps its order: results bit for bit
        return tree
    try:
        least = symbolic(g, *fewest_fill(g, P, start), P=P)
    except ValueError:  # no order of least work here: the tree's is sound, keep it
        return tree
    return least if least.multiply_adds < tree.multiply_adds else tree


def symbolic(g: Graph, prow: np.ndarray, pcol: np.ndarray,
             P: np.ndarray | None = None) -> Plan:
    """Symbolic LU of ``g``'s Jacobian pattern (``P``, when the caller has it) with pivots
    (prow[k], pcol[k]): the fill."""
    n = g.nz
    if sorted(prow.tolist()) != list(range(n)) or sorted(pcol.tolist()) != list(range(n)):
        raise ValueError("elimination order does not cover every row and column once")
    A = (pattern(g) if P is None else P)[np.ix_(prow, pcol)]  # structure in pivot order
    lptr, uptr = [0], [0]
    lrow: list[int] = []
    ucol: list[int] = []
    for k in range(n):
        if not A[k, k]:
            raise ValueError(f"pivot {k} ({g.rows[prow[k]]} on {g.unknowns[pcol[k]]}) is "
                             "structurally zero")
        below = np.flatnonzero(A[k + 1:, k]) + k + 1
        right = np.flatnonzero(A[k, k + 1:]) + k + 1
        for i in below:
            A[i, right] = True  # fill
        lrow += prow[below].tolist()
        ucol += pcol[right].tolist()
        lptr.append(len(lrow))
        uptr.append(len(ucol))
    zr, zc = np.nonzero(A)
    return _int64_plan(prow, pcol, lptr, lrow, uptr, ucol, prow[zr], pcol[zc])


def _int64_plan(prow, pcol, lptr, lrow, uptr, ucol, zrow, zcol) -> Plan:
    """The plan of these arrays, as int64, without compact positions (:func:`compacted`
    adds them)."""
    i64 = lambda v: np.ascontiguousarray(v, dtype=np.int64)  # noqa: E731
    empty = np.zeros(0, dtype=np.int64)
    return Plan(*map(i64, (prow, pcol, lptr, lrow, uptr, ucol, zrow, zcol)), empty, empty,
                empty, empty, empty)


def compacted(p: Plan, g: Graph | None = None) -> Plan:
    """``p`` with the positions its compact factors need (see :class:`Plan`), worked out
    with numpy (a 3000-link chain has 700,000 of them): :func:`plan` does so for models of
    COMPACT_MIN unknowns or more, whose Jacobian is then assembled and factored in the
    compact values. With ``g`` (the model of ``p``) also the write table of its terms
    (:func:`writes`); without, the table is empty and the kernels assemble every
    Jacobian in the (nz, nz) array and move its entries (the same values, slower)."""
    prow, pcol, lptr, lrow, uptr, ucol = p.prow, p.pcol, p.lptr, p.lrow, p.uptr, p.ucol
    n = int(max(np.max(p.zrow, initial=-1), np.max(p.zcol, initial=-1))) + 1
    keys = np.unique(p.zrow * n + p.zcol)  # the entries by row, then column

    def slot(r, c):
        return np.searchsorted(keys, r * n + c).astype(np.int64)

    nl, nu = np.diff(lptr), np.diff(uptr)
    k_of_l = np.repeat(np.arange(prow.shape[0]), nl)  # each L entry's pivot
    k_of_u = np.repeat(np.arange(prow.shape[0]), nu)
    # for pivot k, each of its L entries with each of its U entries, in the kernel's order
    sizes = nu[k_of_l]
    a_of_f = np.repeat(np.arange(lrow.shape[0]), sizes)
    within = np.arange(int(sizes.sum())) - np.repeat(np.cumsum(sizes) - sizes, sizes)
    b_of_f = np.repeat(uptr[k_of_l], sizes) + within
    zrow = keys // n
    wk = np.zeros(0, dtype=np.int64)
    if g is not None:
        wr, wc = writes(g)
        wk = wr * n + wc
    ws = np.searchsorted(keys, wk)
    inside = ws < keys.shape[0]
    inside[inside] = keys[ws[inside]] == wk[inside]  # (one outside the plan: never written)
    wtab = np.full(2 * (int(inside.sum()) + 1), -1, dtype=np.int64)  # (closed by key −1)
    wtab[0:2 * int(inside.sum()):2] = wk[inside]
    wtab[1:2 * int(inside.sum()):2] = ws[inside]
    return replace(p, zrow=zrow, zcol=keys % n, pslot=slot(prow, pcol),
                   lslot=slot(lrow, pcol[k_of_l]),
                   uslot=slot(prow[k_of_u], ucol), fslot=slot(lrow[a_of_f], ucol[b_of_f]),
                   wtab=wtab)


class _Writes:
    """Stands in for the Jacobian array while the terms run in Python: records each entry
    written (``J[r, c] += v`` reads it, then writes it), in order."""

    def __init__(self):
        self.rows: list = []
        self.cols: list = []

    def __getitem__(self, rc):
        return 0.0

    def __setitem__(self, rc, v):
        self.rows.append(int(rc[0]))
        self.cols.append(int(rc[1]))


def writes(g: Graph) -> tuple[np.ndarray, np.ndarray]:
    """The entries (rows, columns) the element terms' Jacobian writes, in the order they
    write them (:mod:`mbsim.kernels._assembled`'s ``add_jacobian``: the types in registry
    order, each over its instances), found by running the terms in Python once at the
    model's initial state and step (a 1000-link chain: 54,000 writes in 0.03 s). A term
    whose branches depend on the state may write other entries on another step: the
    kernels check each write against the table, and a Jacobian with a write it does not
    expect is assembled again in the (nz, nz) array (:mod:`mbsim.kernels.compact_jacobian`);
    a term that fails here leaves the table empty."""
    rec = _Writes()
    sim = g.model.simulation
    z = np.array(g.z0, dtype=np.float64)
    try:
        with np.errstate(all="ignore"):
            for t, s in zip(TYPES, g.elements):
                if t.jacobian is not None:
                    for e in range(s[0].shape[0]):
                        t.jacobian(e, s, z, z, sim.t_start, sim.dt, rec)
    except Exception:  # noqa: BLE001  (a term that runs compiled only: no table)
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    return np.array(rec.rows, dtype=np.int64), np.array(rec.cols, dtype=np.int64)
