"""March a chunk of a sweep's members and reduce each to what its sweep file records.

:func:`run_chunk` is what a worker does with a chunk (member indices): build each member's
model (:meth:`mbsim.model.sweep.Sweep.member_model`), group the members whose element arrays
are the same (a grid over initial angles: one group), march each group in compiled calls of
:class:`mbsim.solver.batch.MemberBatch` (every member exactly as ``mbsim run`` would march
it), and reduce the samples of every call, vectorised over the group's members and samples
(:class:`Reducer`). Python runs once per call of a group (a block of members over
:data:`CALL_STEPS` steps), never per step.

Every member is sampled at every step (its records see every step, whatever the base model's
``output.every``). A member whose every record is settled (it has flipped) stops at the end of
the call in which it settled.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from mbsim.assembly.graph import build, carried_masses, rebuilt
from mbsim.errors import MbsimError
from mbsim.kernels.hermite import hermite
from mbsim.model.sweep import Sweep
from mbsim.solver.base import initial_points
from mbsim.solver.batch import MemberBatch, structure_key

# member status codes (the results file's /status): pending until its chunk is written
PENDING, FINISHED, SETTLED, FAILED, INVALID, BOUNDED = 0, 1, 2, 3, 4, 5
STATUS_NAMES = {PENDING: "pending", FINISHED: "finished", SETTLED: "stopped early (settled)",
                FAILED: "failed", INVALID: "invalid",
                BOUNDED: "settled at the start (its energy cannot flip it)"}
CALL_STEPS = 64  # steps per compiled call of a group: how early a settled member stops
BLOCK = 512  # members marched together (memory: BLOCK x CALL_STEPS samples of z)


@dataclass
class ChunkResult:
    """What a chunk's members gave: ``index`` (n,) member indices; ``status`` (n,) codes;
    ``message`` (n,) str (failed or invalid members); ``t_stop`` (n,) the time each reached;
    ``records`` name → array (n, …); ``steps`` member-steps taken; ``wall`` s."""

    index: np.ndarray
    status: np.ndarray
    message: list
    t_stop: np.ndarray
    records: dict
    steps: int = 0
    wall: float = 0.0


def final_names(sweep: Sweep) -> dict:
    """The arrays a ``final`` record gives (name suffix → trailing shape)."""
    nj, nb = len(sweep.model.joints), len(sweep.model.bodies)
    return {"time": (), "angle": (nj,), "rate": (nj,), "position": (nb, 2),
            "velocity": (nb, 2)}


def record_arrays(sweep: Sweep) -> dict:
    """Every per-member array of a sweep's results: name → (trailing shape, unit)."""
    out = {}
    for r in sweep.records:
        if r.kind == "final":
            units = {"time": "s", "angle": "rad", "rate": "rad/s", "position": "m",
                     "velocity": "m/s"}
            for item, shape in final_names(sweep).items():
                out[f"{r.name}/{item}"] = (shape, units[item])
        elif r.kind == "trajectory":
            nj = len(sweep.model.joints)
            out[f"{r.name}/time"] = ((r.samples,), "s")
            out[f"{r.name}/angle"] = ((r.samples, nj), "rad")
            out[f"{r.name}/rate"] = ((r.samples, nj), "rad/s")
        else:
            out[r.name] = ((), r.unit)
    return out


class Stopped(Exception):
    """``should_stop()`` said so between two compiled calls: the chunk is abandoned."""


def run_chunk(sweep: Sweep, index: np.ndarray, *, parallel: bool = False,
              should_stop=None) -> ChunkResult:
    """March members ``index`` of ``sweep`` to their ends (or until settled) and reduce.

    ``should_stop`` (polled between compiled calls) abandons the chunk by raising
    :class:`Stopped`: a signal handler that only sets a flag, so that no exception is ever
    raised inside a compiled call."""
    import time

    t0 = time.perf_counter()
    index = np.asarray(index, dtype=np.int64)
    n = index.size
    status = np.zeros(n, dtype=np.int8)
    message = [""] * n
    t_stop = np.full(n, np.nan)
    arrays = {name: np.full((n,) + shape, np.nan) for name, (shape, _u) in
              record_arrays(sweep).items()}
    groups: dict = {}
    template = None  # members over initial.* keys share the first one's mechanism
    for k, member in enumerate(index):
        try:
            model = sweep.member_model(int(member))
        except MbsimError as exc:
            status[k] = INVALID
            message[k] = "; ".join(p.message for p in exc.problems)
            continue
        if template is not None:
            graph, key = rebuilt(template, model), b""
        else:
            graph = build(model)
            key = b"" if sweep.initial_only else structure_key(graph, model)
            template = graph if sweep.initial_only else None
        groups.setdefault(key, []).append((k, model, graph))
    steps = 0
    bound = flip_energy(sweep)
    if bound is not None:  # members whose energy cannot take a watched joint out: no march
        for key, members in groups.items():
            keep = []
            # a group's members share their element arrays: masses, lengths and gravity
            least = bound(members[0][1], members[0][2]) if members else 0.0
            for k, model, graph in members:
                e0 = float(graph.energy(*graph.state(graph.z0[None, :]), graph.z0[None, :])[2][0])
                if e0 < least * (1.0 - BOUND_MARGIN):
                    status[k] = BOUNDED
                    t_stop[k] = model.simulation.t_start
                    message[k] = (f"energy {e0:.6g} J is below the least, {least:.6g} J, "
                                  "that takes a watched joint out of its range: it never "
                                  "flips (energy is conserved to round-off)")
                else:
                    keep.append((k, model, graph))
            groups[key] = keep
    for members in groups.values():
        if not members:
            continue
        for start in range(0, len(members), BLOCK):
            block = members[start:start + BLOCK]
            steps += _march_block(sweep, block, status, message, t_stop, arrays, parallel,
                                  index, should_stop)
    return ChunkResult(index, status, message, t_stop, arrays, steps,
                       time.perf_counter() - t0)


# a member is bounded only with this margin below the least flipping energy (relative): the
# scheme keeps the energy to about 1e-13 over the run
BOUND_MARGIN = 1e-9


def flip_energy(sweep: Sweep):
    """For a sweep whose every record is a flip and whose members may stop early, a
    function of a member's model and Graph giving the least energy (J, the potential zero hanging
    along gravity, as the Graph's energy) at which a watched joint can reach either end of
    its record's range; None where no such bound holds.

    Format 1 only (point masses on hinges, a tree) with gravity straight down and no force
    or drive: a joint's angle is absolute (from straight down), so the potential is
    V = g Σ_k l_k M_k (1 − cos θ_k), M_k the mass the joint carries, each term free of the
    others. Holding joint J at angle b, V is least with every other link hanging:
    g l_J M_J (1 − cos b). Energy is conserved, so a member of less energy than the least
    such V over the watched joints and both ends never leaves the range (docs/sweep.md)."""
    if not sweep.settles or not all(r.kind == "flip" for r in sweep.records):
        return None
    m = sweep.model
    if m.format_version != 1 or m.forces or m.drives or m.gravity[0] != 0 or m.gravity[1] >= 0:
        return None
    records = [r for r in sweep.records if r.kind == "flip"]

    def least(model, graph) -> float:
        g = -model.gravity[1]
        carried = carried_masses(model)
        body = {b.name: i for i, b in enumerate(model.bodies)}
        joint_of = dict(zip(graph.joint_tracked(), model.joints))  # tracked slot -> joint
        out = np.inf
        for r in records:
            for slot in r.joints:
                jt = joint_of[slot]
                for b in (r.low, r.high):
                    out = min(out, g * jt.length * carried[body[jt.child]] * (1.0 - math.cos(b)))
        return out

    return least


def _march_block(sweep, block, status, message, t_stop, arrays, parallel, index,
                 should_stop=None) -> int:
    rows = np.array([k for k, _m, _g in block], dtype=np.int64)
    models = [m for _k, m, _g in block]
    graphs = [g for _k, _m, g in block]
    n = len(block)
    lyap = next((r for r in sweep.records if r.kind == "lyapunov"), None)
    if lyap is not None:  # a twin per member, started d0 away (mbsim.model.sweep.twin)
        twins = [sweep.member_model(int(index[k]), twin=lyap) for k in rows]
        models = models + twins
        graphs = graphs + [rebuilt(g, t) for g, t in zip(graphs, twins)]
    batch = _Block(graphs[0], models, graphs, order=sweep.order, parallel=parallel)
    red = Reducer(sweep, graphs[0], n, batch)
    steps = 0
    while True:
        if should_stop is not None and should_stop():
            raise Stopped()
        out = batch.advance(CALL_STEPS)
        steps += int(out.samples[:n].sum())
        red.see(_head(out, n))
        if lyap is not None:
            red.renormalise(lyap)
        settled = red.settled() & batch.active[:n]
        if settled.any():
            batch.deactivate(np.concatenate([settled] * (len(models) // n)))
        if not batch.active[:n].any():
            break
    codes = batch.codes
    for i, k in enumerate(rows):
        if codes[i] != 0:
            status[k] = FAILED
            st = batch.status(i)
            message[k] = f"{st.message} ({st.remedy})" if st.remedy else st.message
        else:
            status[k] = SETTLED if red.stopped[i] else FINISHED
    t_stop[rows] = red.t_last
    for name, value in red.results().items():
        arrays[name][rows] = value
    return steps


def _head(s, n):
    """The first ``n`` members' part of a call's samples."""
    return _Samples(**{k: (v[:n] if isinstance(v, np.ndarray) else v)
                       for k, v in s.__dict__.items()})


class Reducer:
    """The records of a block of members, updated from each call's samples (vectorised over
    members and samples: Python once a call)."""

    def __init__(self, sweep: Sweep, graph, m: int, batch):
        """The records of the first ``m`` members of ``batch`` (the others are twins)."""
        self.sweep, self.graph, self.batch = sweep, graph, batch
        self.m = m
        self.t0 = batch.batch.t_start[:m].copy()
        self.lyap = np.zeros(m)  # sum of log(d / d0) over the renormalisations
        kinds = {r.kind for r in sweep.records}
        series = {r.series[0] for r in sweep.records if r.series}
        self.energy = "energy-error" in kinds or "energy" in series
        batch.positions = self.energy or "final" in kinds or "bodies" in series
        first = _head(batch.initial(), m)
        self.t_last = first.t[:, 0].copy()
        self.e0 = self._energy(first)[2][:, 0]
        self.scale = np.abs(self.e0)
        self.worst = np.zeros(m)
        self.viol = first.violation[:, 0].copy()
        self.stopped = np.zeros(m, dtype=bool)
        self.flip = {r.name: np.full(m, np.nan) for r in sweep.records if r.kind == "flip"}
        self.count = {r.name: np.zeros(m) for r in sweep.records if r.kind == "section-points"}
        self.stat = {}
        self.last = first
        self.seen = np.zeros(m, dtype=np.int64)  # samples seen per member (the initial: 0)
        cols = graph.joint_tracked()
        self.traj = {r.name: (r, np.full((m, r.samples), np.nan),
                              np.full((m, r.samples, len(cols)), np.nan),
                              np.full((m, r.samples, len(cols)), np.nan))
                     for r in sweep.records if r.kind == "trajectory"}
        self._keep(first)
        for r in sweep.records:
            if r.kind in ("min", "max", "mean"):
                v = self._series(r, first)[:, 0]
                self.stat[r.name] = [v.copy(), np.ones(m)] if r.kind == "mean" else v.copy()
            if r.kind == "flip":  # a start outside the range has flipped at t_start
                th = first.theta[:, 0][:, list(r.joints)]
                out = ((th < r.low) | (th > r.high)).any(axis=1)
                self.flip[r.name][out] = first.t[out, 0]
            if r.kind == "section-points":
                self.count[r.name] += first.crossings[:, r.section]

    def _energy(self, s):
        """(kinetic, potential, total) of a call's samples, computed once per call."""
        if getattr(s, "energy", None) is None:
            s.energy = self.graph.energy(s.position, s.velocity, s.z)
        return s.energy

    def _series(self, r, s):
        group, item, i, c = r.series
        if group == "joints":
            slot = self.graph.joint_tracked()[i]
            return (s.theta if item == "angle" else s.omega)[:, :, slot]
        if group == "bodies":
            return (s.position if item == "position" else s.velocity)[:, :, i, c]
        if group == "energy":
            k, p, tot = self._energy(s)
            return {"kinetic": k, "potential": p, "total": tot}[item]
        return s.iterations if item == "iterations" else s.violation

    def see(self, s) -> None:
        """Fold in a call's samples ``s`` (arrays (m, K, …), ``s.samples`` valid per member,
        the members' previous samples in :attr:`last`)."""
        n = s.samples
        if not n.any():
            return
        K = s.t.shape[1]
        valid = np.arange(K)[None, :] < n[:, None]
        got = n > 0
        rows = np.nonzero(got)[0]
        at = np.maximum(n - 1, 0)
        self.t_last[got] = s.t[rows, at[got]]
        if self.energy:
            bal = self._energy(s)[2] - s.input + s.dissipated
            dev = np.where(valid, np.abs(bal - self.e0[:, None]), 0.0)
            self.worst = np.maximum(self.worst, dev.max(axis=1))
            ends = np.arange(self.m), at
            flowed = np.maximum(np.abs(s.dissipated[ends]), np.abs(s.input[ends]))
            self.scale = np.maximum(self.scale, np.where(got, flowed, 0.0))
        self.viol = np.maximum(self.viol, np.where(valid, s.violation, 0.0).max(axis=1))
        for r in self.sweep.records:
            if r.kind == "flip":
                self._flip(r, s, valid)
            elif r.kind == "section-points":
                self.count[r.name] += s.crossings[:, r.section]
            elif r.kind in ("min", "max", "mean"):
                v = self._series(r, s)
                if r.kind == "min":
                    self.stat[r.name] = np.minimum(self.stat[r.name],
                                                   np.where(valid, v, np.inf).min(axis=1))
                elif r.kind == "max":
                    self.stat[r.name] = np.maximum(self.stat[r.name],
                                                   np.where(valid, v, -np.inf).max(axis=1))
                else:
                    acc = self.stat[r.name]
                    acc[0] += np.where(valid, v, 0.0).sum(axis=1)
                    acc[1] += n
        self._keep(s)
        self.last = _last_of(s, self.last, at, got)

    def _keep(self, s) -> None:
        """A trajectory record's samples: member sample j (0: the start) at j // every
        when j is a multiple of every."""
        K = s.t.shape[1]
        j = self.seen[:, None] + np.arange(K)[None, :]
        valid = np.arange(K)[None, :] < s.samples[:, None]
        cols = self.graph.joint_tracked()
        for r, t, th, w in self.traj.values():
            mi, ki = np.nonzero(valid & (j % r.every == 0) & (j // r.every < r.samples))
            slot = j[mi, ki] // r.every
            t[mi, slot] = s.t[mi, ki]
            th[mi, slot] = s.theta[mi, ki][:, cols]
            w[mi, slot] = s.omega[mi, ki][:, cols]
        self.seen += s.samples

    def _flip(self, r, s, valid):
        """The first time any of the record's joints leaves [low, high]: the first sample
        outside, then the crossing located on the step's cubic Hermite (angles and rates at
        both ends) by bisection."""
        todo = np.isnan(self.flip[r.name])
        if not todo.any():
            return
        cols = list(r.joints)
        th = s.theta[:, :, cols]  # (m, K, nw)
        out = ((th < r.low) | (th > r.high)) & valid[:, :, None]
        hit = out.any(axis=2) & todo[:, None]
        members = np.nonzero(hit.any(axis=1))[0]
        if not members.size:
            return
        k = hit[members].argmax(axis=1)
        # the step's start: the sample before (the previous call's last at k = 0)
        prev_t = np.where(k > 0, s.t[members, np.maximum(k - 1, 0)], self.last.t[members, 0])
        prev_th = np.where((k > 0)[:, None], s.theta[members, np.maximum(k - 1, 0)][:, cols],
                           self.last.theta[members, 0][:, cols])
        prev_w = np.where((k > 0)[:, None], s.omega[members, np.maximum(k - 1, 0)][:, cols],
                          self.last.omega[members, 0][:, cols])
        t1 = s.t[members, k]
        th1 = s.theta[members, k][:, cols]
        w1 = s.omega[members, k][:, cols]
        h = t1 - prev_t
        best = np.full(members.size, np.inf)
        for j in range(len(cols)):
            for level, above in ((r.high, True), (r.low, False)):
                crossed = (th1[:, j] > level) if above else (th1[:, j] < level)
                if not crossed.any():
                    continue
                frac = _first_crossing(prev_th[:, j], th1[:, j], prev_w[:, j], w1[:, j], h,
                                       level, above)
                best = np.where(crossed, np.minimum(best, frac), best)
        self.flip[r.name][members] = prev_t + np.clip(best, 0.0, 1.0) * h

    def renormalise(self, record) -> None:
        """Benettin's two close trajectories: each twin (rows m … 2m−1 of the batch)
        against its member, at the end of a call: the distance d in the tracked angles and
        rates, log(d / d0) summed, and the twin moved back along the difference to d0 (its
        unknowns too; its predictor restarts from that state)."""
        b = self.batch.batch
        m, d0 = self.m, record.perturbation
        f, t = slice(0, m), slice(m, 2 * m)
        live = ~b.failed[f] & ~b.failed[t]
        dth, dw = b.theta[t] - b.theta[f], b.omega[t] - b.omega[f]
        d = np.sqrt((dth * dth).sum(axis=1) + (dw * dw).sum(axis=1))
        ok = live & (d > 0) & np.isfinite(d)
        self.lyap[ok] += np.log(d[ok] / d0)
        self.lyap[b.failed[t]] = np.nan  # a twin lost: no estimate
        scale = np.where(ok, d0 / np.where(ok, d, 1.0), 1.0)[:, None]
        rows = np.nonzero(ok)[0]
        b.theta[m + rows] = b.theta[rows] + dth[rows] * scale[rows]
        b.omega[m + rows] = b.omega[rows] + dw[rows] * scale[rows]
        zf = b.hist[rows, 0]
        b.hist[m + rows, 0] = zf + (b.hist[m + rows, 0] - zf) * scale[rows]
        b.hist[m + rows, 1:] = 0.0
        b.n_hist[m + rows] = 1

    def settled(self) -> np.ndarray:
        """Members every record of which is settled (only when the sweep stops early)."""
        if not self.sweep.settles:
            return np.zeros(self.m, dtype=bool)
        done = np.ones(self.m, dtype=bool)
        for values in self.flip.values():
            done &= ~np.isnan(values)
        self.stopped |= done & self.batch.active[:self.m]
        return done

    def results(self) -> dict:
        out = {}
        for r in self.sweep.records:
            if r.kind == "flip":
                out[r.name] = self.flip[r.name]
            elif r.kind == "section-points":
                out[r.name] = self.count[r.name]
            elif r.kind == "energy-error":
                out[r.name] = np.where(self.scale > 0, self.worst / np.where(
                    self.scale > 0, self.scale, 1.0), self.worst)
            elif r.kind == "violation":
                out[r.name] = self.viol
            elif r.kind == "mean":
                total, count = self.stat[r.name]
                out[r.name] = total / count
            elif r.kind in ("min", "max"):
                out[r.name] = self.stat[r.name]
            elif r.kind == "trajectory":
                _r, t, th, w = self.traj[r.name]
                out[f"{r.name}/time"], out[f"{r.name}/angle"], out[f"{r.name}/rate"] = t, th, w
            elif r.kind == "lyapunov":
                span = self.t_last - self.t0
                out[r.name] = np.where(span > 0, self.lyap / np.where(span > 0, span, 1.0),
                                       np.nan)
            elif r.kind == "final":
                s = self.last
                cols = self.graph.joint_tracked()
                out[f"{r.name}/time"] = s.t[:, 0]
                out[f"{r.name}/angle"] = s.theta[:, 0][:, cols]
                out[f"{r.name}/rate"] = s.omega[:, 0][:, cols]
                out[f"{r.name}/position"] = s.position[:, 0]
                out[f"{r.name}/velocity"] = s.velocity[:, 0]
        return out


def _last_of(s, last, at, got):
    """Each member's last sample so far (arrays (m, 1, …))."""
    from copy import copy

    new = copy(last)
    for name in ("t", "theta", "omega", "position", "velocity", "z"):
        if getattr(s, name) is None or getattr(last, name) is None:
            continue
        cur = getattr(last, name).copy()
        arr = getattr(s, name)
        cur[got, 0] = arr[np.nonzero(got)[0], at[got]]
        setattr(new, name, cur)
    return new


def _first_crossing(y0, y1, w0, w1, h, level, above, iterations=60):
    """The fraction in [0, 1] of the step of length ``h`` where the cubic Hermite through
    (y0, slope w0) and (y1, slope w1) — :func:`mbsim.kernels.hermite.hermite`, the
    interpolant the marcher's sections use — reaches ``level`` (y0 on the inside, y1 past
    it): bisection on its sign, vectorised over members (the sections' scalar
    :func:`mbsim.kernels.crossing.locate` would be a Python loop per flip)."""
    lo = np.zeros_like(y0)
    hi = np.ones_like(y0)
    sign = 1.0 if above else -1.0
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        past = sign * (hermite(y0, y1, w0, w1, h, mid * h)[0] - level) > 0
        hi = np.where(past, mid, hi)
        lo = np.where(past, lo, mid)
    return hi


class _Samples:
    """A call's samples of a block of members: arrays (m, K, …) and ``samples`` (m,)."""

    def __init__(self, **arrays):
        self.__dict__.update(arrays)


class _Block:
    """A block of members of one structure, marched together by
    :class:`mbsim.solver.batch.MemberBatch` (one compiled call a chunk), its samples in the
    arrays (m, K, …) the :class:`Reducer` takes."""

    def __init__(self, graph, models, graphs, *, order=2, parallel=False):
        self.graph = graph
        # every step sampled: the members' models say output.every 1 (Sweep.template)
        self.batch = MemberBatch.from_models(models, graphs=graphs, order=order,
                                             parallel=parallel)
        b = self.batch  # the members' start, before any advance
        self._z0, self._theta0, self._omega0 = b.hist[:, 0].copy(), b.theta.copy(), b.omega.copy()
        self._graphs = graphs
        self._models = models
        self.nsec = len(models[0].sections)
        self.positions = True  # bodies' positions and velocities wanted (the Reducer says)

    @property
    def active(self):
        b = self.batch
        return b.active & ~b.finished & ~b.failed

    @property
    def codes(self):
        return np.where(self.batch.failed, 1, 0)

    def initial(self):
        m = self.batch.M
        z = self._z0[:, None, :]
        pos, vel = self.graph.state(z)
        return _Samples(t=self.batch.t_start[:, None].copy(),
                        theta=self._theta0[:, None, :], omega=self._omega0[:, None, :],
                        position=pos, velocity=vel, z=z,
                        iterations=np.zeros((m, 1)),
                        violation=np.array([[g.violation(z0)] for g, z0 in
                                            zip(self._graphs, self._z0)]),
                        dissipated=np.zeros((m, 1)), input=np.zeros((m, 1)),
                        samples=np.ones(m, dtype=np.int64),
                        crossings=self._initial_points())

    def _initial_points(self) -> np.ndarray:
        """Each member's section points at t_start, per section (m, n_sections): a time
        section's point there, by :func:`mbsim.solver.base.initial_points` (the rule a
        run's first sample follows), so a count is the run's."""
        counts = np.zeros((self.batch.M, self.nsec))
        if not any(s.is_time for s in self._models[0].sections):
            return counts
        nt = self.graph.n_tracked
        for i, (model, t0) in enumerate(zip(self._models, self.batch.t_start)):
            first = SimpleNamespace(time=np.array([t0]), angle=np.zeros((1, nt)),
                                    rate=np.zeros((1, nt)))
            counts[i] = np.bincount(initial_points(model, first).section,
                                    minlength=self.nsec)[:self.nsec]
        return counts

    def advance(self, k):
        c = self.batch.advance(k)
        if (c.n < k).any():
            invalid = np.arange(k)[None, :] >= c.n[:, None]  # rows past a member's samples
            for a in (c.t, c.z, c.theta, c.omega, c.violation, c.budget):
                a[invalid] = 0.0  # undefined there: zeros keep the reductions quiet
        pos, vel = self.graph.state(c.z) if self.positions else (None, None)
        counts = np.zeros((self.batch.M, self.nsec))
        for i, cr in enumerate(c.crossings):
            if len(cr.section):
                counts[i] = np.bincount(cr.section, minlength=self.nsec)[:self.nsec]
        return _Samples(t=c.t, theta=c.theta, omega=c.omega, position=pos, velocity=vel,
                        z=c.z, iterations=c.iterations, violation=c.violation,
                        dissipated=c.budget[:, :, 0], input=c.budget[:, :, 1],
                        samples=c.n, crossings=counts)

    def deactivate(self, mask):
        self.batch.deactivate(mask)

    def status(self, i):
        return self.batch.status(i)
