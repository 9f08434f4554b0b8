"""One section rule and one locator (mbsim.kernels.crossing) for the kernel, post and reference.

Each case is one interval of a joint's angle, given as a cubic Hermite (end angles and rates):
the kernel's ``find_crossings`` sees it as a step, the post's ``find_crossings`` as two stored
samples, and the reference's ``_find_crossings`` as a step whose dense output is that Hermite.
All three must find the same levels and place them at the same times.
"""
from __future__ import annotations

import types

import numpy as np
import pytest

from mbsim.kernels import crossing
from mbsim.kernels import hwp as K
from mbsim.kernels.hermite import hermite, hermite5
from mbsim.post import sections as post
from mbsim.solver import hwp as solver_hwp
from mbsim.solver import reference

TWO_PI = 2 * np.pi


def test_the_three_callers_use_the_one_rule_and_locator():
    assert K._levels_crossed.py_func is crossing.levels_crossed
    assert K._level_index.py_func is crossing.level_index
    assert K._locate.py_func is crossing.locate
    assert post.levels_crossed is reference.levels_crossed is crossing.levels_crossed
    assert post.locate is reference.locate is crossing.locate
    assert solver_hwp.DIRECTION is post.DIRECTION is reference.DIRECTION is crossing.DIRECTION
    assert post.DIRECTIONS == tuple(crossing.DIRECTION)


def by_kernel(th0, th1, w0, w1, h, angle, direction, before=None):
    """``before``: (θ, ω, length) of the step before, for the quintic (order 4, 6)."""
    c_sec, c_t = np.zeros(16, dtype=np.int64), np.zeros(16)
    c_th, c_w = np.zeros((16, 1)), np.zeros((16, 1))
    thm, wm, hm = (0.0, 0.0, 0.0) if before is None else before
    n = K.find_crossings(0.0, h, h, np.array([th0]), np.array([th1]), np.array([w0]),
                         np.array([w1]), np.array([0], dtype=np.int64), np.array([angle]),
                         np.array([crossing.DIRECTION[direction]], dtype=np.int64),
                         np.zeros(1), c_sec, c_t, c_th, c_w, 0, np.array([thm]),
                         np.array([wm]), hm)
    return np.sort(c_t[:n])


def by_post(th0, th1, w0, w1, h, angle, direction, before=None):
    """The interval as two samples, or after a third one, ``before``, on the quintic."""
    spec = post.SectionSpec("j", angle, direction)
    if before is None:
        i, s = post.find_crossings(np.array([0.0, h]), np.array([th0, th1]),
                                   np.array([w0, w1]), spec)
        assert np.all(i == 0)
        return s
    thm, wm, hm = before
    i, s = post.find_crossings(np.array([-hm, 0.0, h]), np.array([thm, th0, th1]),
                               np.array([wm, w0, w1]), spec, quintic=True)
    assert np.all(i == 1)  # (the interval before crosses nothing in these cases)
    return s


def by_reference(th0, th1, w0, w1, h, angle, direction):
    def dense(t):
        return np.array([hermite(th0, th1, w0, w1, h, t)[0]])

    fake = types.SimpleNamespace(_sections=[(0, angle, crossing.DIRECTION[direction])],
                                 _pending=[])
    grid_t = np.array([0.0, h])
    grid_y = np.array([[th0], [th1]])
    reference.ReferenceMarcher._find_crossings(fake, dense, grid_t, grid_y)
    return np.sort([c[1] for c in fake._pending])


def all_three(*case):
    return by_kernel(*case), by_post(*case), by_reference(*case)


def test_a_fast_spin_crosses_several_levels_in_one_interval():
    # θ from 0.3 rad to 0.3 + 3.4 turns in h = 0.5 s at a constant rate: levels 2πk, k = 1..3
    h, th0 = 0.5, 0.3
    th1 = th0 + 3.4 * TWO_PI
    w = (th1 - th0) / h
    expect = (TWO_PI * np.arange(1, 4) - th0) / w
    for direction in ("increasing", "both"):
        kernel, late, ref = all_three(th0, th1, w, w, h, 0.0, direction)
        np.testing.assert_allclose(kernel, expect, rtol=0, atol=1e-14)
        np.testing.assert_array_equal(late, kernel)  # the same rule, locator and interpolant
        np.testing.assert_allclose(ref, kernel, rtol=0, atol=1e-12)  # the reference's tolerance
    for got in all_three(th0, th1, w, w, h, 0.0, "decreasing"):
        assert len(got) == 0


def test_the_direction_filter_and_a_curved_interval():
    # a swing down through 1 rad and back up within one interval (two crossings, one each way)
    h, th0, th1, w0, w1 = 1.0, 1.2, 1.1, -2.0, 2.0
    both = all_three(th0, th1, w0, w1, h, 1.0, "both")
    down = all_three(th0, th1, w0, w1, h, 1.0, "decreasing")
    up = all_three(th0, th1, w0, w1, h, 1.0, "increasing")
    # the level index does not change over the interval: no crossing counts, by the one rule
    for got in both + down + up:
        assert len(got) == 0
    # a swing from above to below 1 rad, curving: one crossing, decreasing
    th1, w1 = 0.7, -0.1
    kernel, late, ref = all_three(th0, th1, w0, w1, h, 1.0 - 4 * TWO_PI, "decreasing")
    assert len(kernel) == 1
    np.testing.assert_allclose(hermite(th0, th1, w0, w1, h, kernel[0])[0], 1.0, atol=1e-14)
    np.testing.assert_array_equal(late, kernel)
    np.testing.assert_allclose(ref, kernel, rtol=0, atol=1e-12)
    for got in all_three(th0, th1, w0, w1, h, 1.0, "increasing"):
        assert len(got) == 0


@pytest.mark.parametrize("direction", ["decreasing", "both"])
def test_a_crossing_exactly_at_a_sample(direction):
    # θ0 is the level 0.5 exactly and θ falls: the crossing is at the interval's start
    kernel, late, ref = all_three(0.5, 0.2, -0.3, -0.3, 1.0, 0.5, direction)
    for got in (kernel, late, ref):
        np.testing.assert_array_equal(got, [0.0])
    # the interval before it, ending exactly on the level from above, does not count it again
    for got in all_three(0.8, 0.5, -0.3, -0.3, 1.0, 0.5, direction):
        assert len(got) == 0


def test_rising_onto_a_level_at_a_sample_is_found_once_at_its_end():
    # θ rises to the level exactly at the end of the first interval, then on above it
    kernel, late, ref = all_three(0.2, 0.5, 0.3, 0.3, 1.0, 0.5, "increasing")
    np.testing.assert_allclose(kernel, [1.0], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(late, kernel)
    np.testing.assert_allclose(ref, [1.0], rtol=0, atol=1e-12)
    for got in all_three(0.5, 0.8, 0.3, 0.3, 1.0, 0.5, "increasing"):
        assert len(got) == 0


def test_on_the_quintic_through_the_step_before_the_kernel_and_post_agree():
    # θ = sin t sampled at −0.4, 0 and 0.5 s: the quintic through both intervals crosses
    # 0.3 rad where sin does to O(h⁶), and the kernel and the post place it the same
    f, df = np.sin, np.cos
    hm, h = 0.4, 0.5
    case = (f(0.0), f(h), df(0.0), df(h), h, 0.3, "increasing")
    before = (f(-hm), df(-hm), hm)
    kernel, late = by_kernel(*case, before=before), by_post(*case, before=before)
    assert len(kernel) == 1
    np.testing.assert_array_equal(late, kernel)
    cubic = by_kernel(*case)
    exact = np.arcsin(0.3)
    # measured: 1.8e-7 s on the quintic, 4.0e-5 s on the cubic of the step alone
    assert abs(kernel[0] - exact) < 1e-6 and \
        abs(cubic[0] - exact) > 50 * abs(kernel[0] - exact), (kernel, cubic)
    y, _ = hermite5(*case[:5], kernel[0], *before)
    np.testing.assert_allclose(y, 0.3, rtol=0, atol=1e-15)


def test_the_rule_on_arrays_is_the_rule_on_scalars():
    rng = np.random.default_rng(3)
    th0, th1 = rng.uniform(-20, 20, (2, 200))
    for code in crossing.DIRECTION.values():
        k0, k1 = crossing.level_index(th0, 0.4), crossing.level_index(th1, 0.4)
        first, count = crossing.levels_crossed(k0, k1, code)
        for q in range(200):
            f, c = K._levels_crossed(K._level_index(th0[q], 0.4), K._level_index(th1[q], 0.4),
                                     code)
            assert (f, c) == (first[q], count[q]) or c == count[q] == 0
            if count[q]:
                lv = crossing.section_level(0.4, first[q] + np.arange(count[q]))
                assert np.all((lv - th0[q]) * (lv - th1[q]) <= 0)  # levels lie between the ends
