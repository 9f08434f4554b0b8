"""Norms, energy change, envelopes and animation frames on data with known answers."""
from __future__ import annotations

import numpy as np
import pytest

from mbsim.errors import MbsimError
from mbsim.post.energy import envelope, fractional_change
from mbsim.post.frames import Frames, frame_times
from mbsim.post.norms import Difference, interpolate_positions, position_difference


class FakeResults:
    """Just what position_difference reads: bodies, time, body(name, key)."""

    def __init__(self, t, orbits):
        self.bodies = tuple(orbits)
        self.time = t
        self._orbits = orbits

    def body(self, name, key):
        r, v = self._orbits[name](self.time)
        return r if key == "position" else v


def circle(radius, w, phase=0.0):
    def orbit(t):
        a = w * t + phase
        r = radius * np.column_stack([np.cos(a), np.sin(a)])
        v = radius * w * np.column_stack([-np.sin(a), np.cos(a)])
        return r, v
    return orbit


def test_hermite_positions_are_4th_order():
    t = np.linspace(0.0, 10.0, 201)  # h = 0.05
    r, v = circle(2.0, 1.5)(t)
    at = np.linspace(0.01, 9.99, 777)
    exact = circle(2.0, 1.5)(at)[0]
    err = np.abs(interpolate_positions(t, r, v, at) - exact).max()
    assert err < 2.0 * 1.5 ** 4 * 0.05 ** 4 / 384 * 1.01


def test_rms_of_a_constant_and_a_known_difference():
    t = np.linspace(0.0, 4.0, 401)
    a = FakeResults(t, {"p": circle(1.0, 2.0), "q": circle(3.0, 1.0)})
    # B: p shifted by a phase (|Δr| = 2 sin(δ/2), constant), sampled on another grid
    tb = np.linspace(0.0, 5.0, 333)
    delta = 0.01
    b = FakeResults(tb, {"p": circle(1.0, 2.0, delta), "q": circle(3.0, 1.0)})
    diff = position_difference(a, b)
    assert diff.span == (0.0, 4.0)
    rms = diff.rms()
    assert rms["p"] == pytest.approx(2 * np.sin(delta / 2), rel=1e-6)
    assert rms["q"] < 1e-7  # interpolation only
    np.testing.assert_allclose(diff.running_rms()["p"], 2 * np.sin(delta / 2), rtol=1e-6)
    ends, win = diff.windowed_rms(1.5)
    np.testing.assert_allclose(ends, [1.5, 3.0])
    np.testing.assert_allclose(win["p"], 2 * np.sin(delta / 2), rtol=1e-6)
    part = position_difference(a, b, until=2.0)
    assert part.span == (0.0, 2.0)


def test_running_and_windowed_rms_of_a_ramp():
    # |Δr| = t: running RMS sqrt(t^2 / 3), window [a, b] RMS sqrt((b^3 − a^3) / (3 (b − a)))
    t = np.linspace(0.0, 6.0, 6001)
    diff = Difference(t, {"x": t ** 2})
    # trapezoid: relative error h^2 / (4 t^2) in the RMS
    np.testing.assert_allclose(diff.running_rms()["x"][200:], t[200:] / np.sqrt(3), rtol=1e-5)
    ends, win = diff.windowed_rms(2.0)
    a, b = ends - 2.0, ends
    np.testing.assert_allclose(win["x"], np.sqrt((b ** 3 - a ** 3) / (3 * (b - a))), rtol=1e-6)
    assert diff.maximum()["x"] == pytest.approx(6.0)


def test_no_shared_body_or_time():
    t = np.linspace(0.0, 1.0, 11)
    with pytest.raises(ValueError, match="share no body"):
        position_difference(FakeResults(t, {"p": circle(1, 1)}),
                            FakeResults(t, {"q": circle(1, 1)}))
    with pytest.raises(ValueError, match="share no time"):
        position_difference(FakeResults(t, {"p": circle(1, 1)}),
                            FakeResults(t + 5.0, {"p": circle(1, 1)}))


def test_fractional_energy_change():
    t = np.arange(5.0)
    e = np.array([2.0, 2.0, 2.002, 1.996, 2.001])
    ch = fractional_change(t, e)
    assert ch.e0 == 2.0 and ch.maximum == pytest.approx(0.002) and ch.t_max == 3.0
    with pytest.raises(MbsimError, match="E\\(0\\) = 0 J"):
        fractional_change(t, np.zeros(5), source="rest.h5")


def test_envelope_keeps_peaks():
    t = np.arange(100000.0)
    y = np.full_like(t, 1e-12)
    y[[123, 54321, 99998]] = [1.0, 2.0, 3.0]
    te, ye = envelope(t, y, 500)
    assert len(ye) == 500 and sorted(ye)[-3:] == [1.0, 2.0, 3.0]
    assert set(te[ye > 0.5]) == {123.0, 54321.0, 99998.0}


def test_frames_sample_not_every_step():
    times = frame_times(0.0, 500.0, fps=20, speed=5.0, max_frames=400)
    assert len(times) == 400 and times[1] - times[0] == pytest.approx(0.25)
    assert len(frame_times(0.0, 10.0, fps=10, speed=1.0)) == 101


def test_frame_rod_ends():
    pos = np.array([[[1.0, -1.0], [2.0, -3.0]]])
    frames = Frames(np.zeros(1), pos, [(-1, 0), (0, 1)], np.array([[0.0, 0.5]]))
    np.testing.assert_array_equal(frames.ends(0), [[[0.0, 0.5], [1.0, -1.0]],
                                                   [[1.0, -1.0], [2.0, -3.0]]])
