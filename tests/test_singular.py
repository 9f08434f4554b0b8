"""Singular positions during a run: a parallelogram linkage passes its change points (all
links in line, the loop's constraints dependent there) on its branch; a mechanism that
starts exactly at one fails with a message naming the joints (not a bare singular
Jacobian)."""
from __future__ import annotations

import dataclasses
import os

import h5py
import numpy as np
from click.testing import CliRunner

from mbsim.assembly.graph import build, dependent_joints
from mbsim.cli.main import cli
from mbsim.model.loader import load_model
from mbsim.model.types import InitialState

FILE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "format2",
                    "parallelogram.yaml")


def test_a_parallelogram_passes_its_change_points_on_its_branch(tmp_path):
    out = tmp_path / "p.h5"
    result = CliRunner().invoke(cli, ["run", FILE, "-o", str(out), "-q", "--t-end", "5"])
    assert result.exit_code == 0, result.output
    with h5py.File(out, "r") as f:
        crank, rocker = f["bodies/crank/angle"][:], f["bodies/rocker/angle"][:]
        coupler = f["bodies/coupler/angle"][:]
        e = f["energy/total"][:]
        viol = f["solver/constraint_violation"][:]
    assert crank[-1] - crank[0] > 4 * np.pi  # it cranks through 4 change points at least
    # a parallelogram: crank and rocker parallel, the coupler level, at every sample
    assert np.abs(np.angle(np.exp(1j * (crank - rocker)))).max() < 1e-10
    assert np.abs(np.angle(np.exp(1j * coupler))).max() < 1e-10
    assert np.abs(e - e[0]).max() / abs(e[0]) < 1e-11 and viol.max() < 1e-12


def _in_line(model):
    """The parallelogram with every link along +x: a change point."""
    init = InitialState(angle=(0.0,) * 4, rate=(0.0,) * 4,
                        position=((0.25, 0.0), (0.9, 0.0), (1.05, 0.0)),
                        velocity=((0.0, 0.0),) * 3, orientation=(0.0,) * 3, spin=(0.0,) * 3,
                        slide=(0.0,) * 4, slide_rate=(0.0,) * 4)
    return dataclasses.replace(model, initial=init)


def test_a_failure_at_a_singular_position_names_the_joints():
    """The marcher's failure status at a state where the constraints are dependent names
    the joints (the file's pose is refused by the loader at a singular position, and a
    run passes near one: what is checked is how a failure there is reported)."""
    from mbsim.kernels import hwp as K
    from mbsim.solver.hwp import HWPMarcher

    model = load_model(FILE)
    assert dependent_joints(build(model), build(model).z0) == ()  # the file's pose: fine
    stuck = _in_line(model)
    assert set(dependent_joints(build(stuck), build(stuck).z0)) == {"A", "B", "C", "D"}
    marcher = HWPMarcher(stuck)
    for code in (K.SINGULAR, K.NEWTON_MAXITER):
        status = marcher._status(code)
        assert status.state == "failed" and status.code == "singular-position"
        assert "joints A, B, C, D" in status.message or all(
            j in status.message for j in "ABCD"), status.message
        assert "Grashof" in status.remedy
    status = HWPMarcher(model)._status(K.SINGULAR)  # independent: the generic message
    assert status.code == "singular-jacobian"
