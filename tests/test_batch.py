"""Members of one model marched together (mbsim.solver.batch) are bit for bit their own runs.

Each member is compared with :class:`HWPMarcher` on the member's own model (what ``mbsim
run`` does): every sample's unknowns, angles, rates, iterations and violation, the counters,
the crossings and the status. Cheap: 20 double pendulums over 2 s (10 s with sections).
"""
from __future__ import annotations

import os

import numpy as np
import pytest

from mbsim.kernels import hwp as K
from mbsim.model.loader import load_model
from mbsim.solver.batch import MemberBatch, member_init
from mbsim.solver.base import FAILED, FINISHED
from mbsim.solver.hwp import CROSSING_BUFFER, HWPMarcher

PATH = os.path.join(os.path.dirname(__file__), "..", "models", "double_pendulum.yaml")
SOURCE = open(PATH).read()
M = 20


def member(i: int, *, t_end=2.0, dt=0.01, sections: str = "", angles=None, **sim):
    """Member ``i``: the seed double pendulum from its own angles (deg) and elbow rate
    (edited in the file's text), ``sections`` appended to the file's."""
    a, b = (5.0 + 8.0 * i, 40.0 - 7.0 * i) if angles is None else angles
    w = 0.1 * (i % 5)
    text = SOURCE.replace("shoulder: {angle: 30 deg, rate: 0}",
                          f"shoulder: {{angle: {a} deg, rate: 0}}")
    text = text.replace("elbow:    {angle: 30 deg, rate: 0}",
                        f"elbow:    {{angle: {b} deg, rate: {w}}}")
    assert text.count(" deg, rate: ") == 2
    return load_model(PATH, text=text + sections).with_simulation(t_end=t_end, dt=dt, **sim)


def single(model, **scheme):
    """The member's own run, all of it: (chunk arrays, crossings arrays, status, counters)."""
    marcher = HWPMarcher(model, **scheme)
    parts, crossings = [], []
    while True:
        chunk, cr, status = marcher.advance(64)
        parts.append(chunk)
        crossings.append(cr)
        if status.done:
            break
    cat = {f: np.concatenate([getattr(c, f) for c in parts])
           for f in ("time", "z", "tracked", "tracked_rate", "iterations", "violation")}
    cr = tuple(np.concatenate([getattr(c, f) for c in crossings])
               for f in ("section", "time", "angle", "rate"))
    return cat, cr, status, marcher._counters.copy()


def batch_all(batch: MemberBatch, k: int):
    """Advance ``batch`` to the end ``k`` samples at a time; per member the joined arrays
    (as :func:`single` names them) and crossings, and the chunks' codes."""
    rows = [{f: [] for f in ("time", "z", "tracked", "tracked_rate", "iterations",
                             "violation")} for _ in range(batch.M)]
    crossings = [[] for _ in range(batch.M)]
    while True:
        c = batch.advance(k)
        for m in range(batch.M):
            n = c.n[m]
            for f, a in (("time", c.t), ("z", c.z), ("tracked", c.theta),
                         ("tracked_rate", c.omega), ("iterations", c.iterations),
                         ("violation", c.violation)):
                rows[m][f].append(a[m, :n])
            crossings[m].append(c.crossings[m])
        if not c.n.any():
            break
    out = [{f: np.concatenate(v) for f, v in r.items()} for r in rows]
    cr = [tuple(np.concatenate([getattr(x, f) for x in cs])
                for f in ("section", "time", "angle", "rate")) for cs in crossings]
    return out, cr


def assert_same(got, want, what):
    for f, a in want.items():
        assert a.dtype == got[f].dtype and np.array_equal(a, got[f]), f"{what}: {f} differs"


@pytest.fixture(scope="module")
def models():
    return [member(i) for i in range(M)]


@pytest.fixture(scope="module")
def order2(models):
    b = MemberBatch.from_models(models)
    return b, batch_all(b, 1000)


def test_members_are_their_own_runs_bit_for_bit(models, order2):
    b, (got, _) = order2
    assert b.finished.all() and not b.failed.any()
    for m, model in enumerate(models):
        want, _, status, counters = single(model)
        assert status.state == FINISHED and len(want["time"]) == 200
        assert_same(got[m], want, f"member {m}")
        assert np.array_equal(b.counters[m], counters), m
        assert b.status(m).state == FINISHED
    # the members do differ (another initial state each)
    assert not np.array_equal(got[0]["z"], got[1]["z"])


def test_order_4_members_are_their_own_runs(models):
    b = MemberBatch.from_models(models[:6], order=4)
    got, _ = batch_all(b, 1000)
    for m, model in enumerate(models[:6]):
        want, _, _, counters = single(model, order=4)
        assert_same(got[m], want, f"member {m}, order 4")
        assert np.array_equal(b.counters[m], counters), m


def test_chunk_boundaries_change_nothing(models, order2):
    _, (want, _) = order2
    got, _ = batch_all(MemberBatch.from_models(models), 7)
    for m in range(M):
        assert_same(got[m], want[m], f"member {m}, K = 7")


def test_serial_and_parallel_agree(models, order2):
    _, (want, _) = order2
    b = MemberBatch.from_models(models, parallel=False)
    got, _ = batch_all(b, 1000)
    for m in range(M):
        assert_same(got[m], want[m], f"member {m}, serial")


def test_failed_members_report_their_runs_status_and_the_others_finish(models):
    # steps of 100 s and 50 s of a 5 m pendulum (period 4.5 s) from 170°: even split into 64
    # sub-steps, Newton does not converge
    bad = {3: dict(dt=100.0, t_end=200.0, angles=(170, 170)),
           11: dict(dt=50.0, t_end=300.0, angles=(170, 170))}
    ms = [member(m, **bad[m]) if m in bad else model for m, model in enumerate(models)]
    b = MemberBatch.from_models(ms)
    b.deactivate(np.arange(M) == 17)  # settled, say: skipped from now on
    got, _ = batch_all(b, 50)
    for m, model in enumerate(ms):
        if m == 17:
            assert len(got[m]["time"]) == 0 and b.step[m] == 0
            continue
        want, _, status, counters = single(model)
        assert_same(got[m], want, f"member {m}")
        assert np.array_equal(b.counters[m], counters), m
        assert b.status(m) == status, m
        assert (status.state == FAILED) == (m in bad)
    assert b.failed.tolist() == [m in bad for m in range(M)]
    assert b.code[3] == K.NEWTON_MAXITER
    assert "did not converge in the step from t = 0 s (step 1 of 2)" in b.status(3).message
    assert "(step 1 of 6)" in b.status(11).message


def test_crossings_are_the_runs_own(models):
    # an angle section (the file's) and a time section every 0.05 s, over 10 s: 200 points a
    # member; in a buffer of 18 rows, drained and called again (INTERRUPT_BUFFER) 11 times
    strobe = "  strobe: {every: 0.05 s, phase: 0.013 s, record: [elbow]}\n"
    ms = [member(m, t_end=10.0, sections=strobe) for m in range(0, M, 2)]
    wants = [single(model) for model in ms]
    for rows in (1, CROSSING_BUFFER):  # (18 rows; a single run's 4096: never full)
        b = MemberBatch.from_models(ms, crossing_rows=rows)
        got, cr = batch_all(b, 1000)
        for m, (want, want_cr, _, counters) in enumerate(wants):
            assert_same(got[m], want, f"member {m}")
            assert len(want_cr[1]) > 200 and (want_cr[0] == 0).sum() >= 1
            for a, w in zip(cr[m], want_cr):
                assert a.dtype == w.dtype and np.array_equal(a, w), m
            # a step that found the buffer full is taken again after the drain, and its
            # Jacobians counted again (as in a single run whose buffer fills): one each here
            same = np.arange(K.N_COUNTERS) != K.C_JAC
            assert np.array_equal(b.counters[m, same], counters[same]), m
            again = b.counters[m, K.C_JAC] - counters[K.C_JAC]
            assert again == (11 if rows == 1 else 0), (m, again)


def test_members_of_other_mechanisms_are_refused(models):
    other = load_model(PATH, text=SOURCE.replace("length: 2}", "length: 2.5}"))
    with pytest.raises(ValueError, match="member 1 .* cannot join the batch of "
                                         "double-pendulum: the .* elements"):
        MemberBatch.from_models([models[0], other])
    g = HWPMarcher(models[0]).graph
    z0, zscale, rscale, th, w = member_init(g)
    with pytest.raises(ValueError, match="z0"):
        MemberBatch(models[0], g, [(z0[:-1], zscale, rscale, th, w)])
