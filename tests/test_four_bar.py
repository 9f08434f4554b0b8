"""A closed loop: the four-bar linkage of models/four_bar.yaml (crank-rocker, free under
gravity). Checked against things mbsim did not produce: the linkage's closed-form position
analysis (the coupler point C on circles about B and D), energy conservation, the joints."""
from __future__ import annotations

import os

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from mbsim.cli.main import cli
from mbsim.errors import MbsimError
from mbsim.model.loader import load_model

FILE = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "models",
                    "four_bar.yaml")
A, B, C, D = 0.2, 0.7, 0.5, 0.8  # crank, coupler, rocker, ground link (m)


def _point(r, phi, a):
    return r + a * np.stack([np.cos(phi), np.sin(phi)], axis=-1)


def test_the_loop_is_found_and_its_pose_solved():
    m = load_model(FILE)
    assert [j.name for j in m.joints] == ["A", "B", "D", "C"]  # the closing joint last
    assert m.initial.angle[0] == pytest.approx(np.pi / 2, abs=0) and m.initial.rate[0] == 6.0
    r = {b.name: np.array(m.initial.position[i]) for i, b in enumerate(m.bodies)}
    phi = {b.name: m.initial.orientation[i] for i, b in enumerate(m.bodies)}
    w = {b.name: m.initial.spin[i] for i, b in enumerate(m.bodies)}
    v = {b.name: np.array(m.initial.velocity[i]) for i, b in enumerate(m.bodies)}
    coupler_b = _point(r["coupler"], phi["coupler"], B / 2)
    rocker_b = _point(r["rocker"], phi["rocker"], C / 2)
    assert np.max(np.abs(coupler_b - rocker_b)) <= 1e-14  # C closes
    # and its velocity: v + ω × arm at both ends of C agree
    def vel(name, a):
        arm = a * np.array([np.cos(phi[name]), np.sin(phi[name])])
        return v[name] + w[name] * np.array([-arm[1], arm[0]])
    assert np.max(np.abs(vel("coupler", B / 2) - vel("rocker", C / 2))) <= 1e-12


def test_four_bar_follows_the_closed_form_and_keeps_energy_and_joints(tmp_path):
    out = tmp_path / "fb.h5"
    result = CliRunner().invoke(cli, ["run", FILE, "-o", str(out), "-q", "--dt", "1e-4",
                                      "--t-end", "10", "--every", "10"])
    assert result.exit_code == 0, result.output
    with h5py.File(out, "r") as f:
        e = f["energy/total"][:]
        assert np.max(np.abs(e - e[0])) / abs(e[0]) <= 1e-11  # 10^5 steps
        assert f["solver/constraint_violation"][:].max() <= 1e-12
        assert f["joints/A/angle"][-1] - f["joints/A/angle"][0] > 4 * np.pi  # it cranks
        # closed-form position analysis from the crank angle alone: C on the circles of
        # radius B about the crank's end and C about D; the branch nearest mbsim's
        crank = f["bodies/crank/angle"][:]
        tip = _point(np.zeros(2), crank, A)
        rocker_r, rocker_phi = f["bodies/rocker/position"][:], f["bodies/rocker/angle"][:]
        c_mbsim = _point(rocker_r, rocker_phi, C / 2)
        d = np.array([D, 0.0]) - tip
        dist = np.hypot(d[:, 0], d[:, 1])
        along = (B * B - C * C + dist * dist) / (2 * dist)
        across = np.sqrt(B * B - along * along)
        u = d / dist[:, None]
        n = np.stack([-u[:, 1], u[:, 0]], axis=1)
        c1 = tip + along[:, None] * u + across[:, None] * n
        c2 = tip + along[:, None] * u - across[:, None] * n
        gap = np.minimum(np.hypot(*(c1 - c_mbsim).T), np.hypot(*(c2 - c_mbsim).T))
        assert gap.max() <= 1e-12


def test_a_linkage_that_cannot_be_assembled_names_its_joints(tmp_path):
    text = open(FILE).read().replace("coupler: {type: bar, mass: 1.5, length: 0.7}",
                                     "coupler: {type: bar, mass: 1.5, length: 0.05}")
    with pytest.raises(MbsimError) as err:
        load_model(tmp_path / "short.yaml", text=text)
    message = str(err.value)
    assert "short.yaml:" in message and "joints.C" in message
    assert "the loop of joints B, D, C cannot be closed" in message
    assert "can the linkage be assembled" in message


def test_a_loop_without_free_joints_that_does_not_close_says_what_to_do(tmp_path):
    text = open(FILE).read().replace(", solve: true", "")
    with pytest.raises(MbsimError) as err:
        load_model(tmp_path / "held.yaml", text=text)
    assert "the loop does not close at the angles given" in str(err.value)
    assert "solve: true" in str(err.value)
