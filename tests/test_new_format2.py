"""``mbsim new bars | four-bar | slider-crank``: format-2 starter files that validate and
run, the linkages the same mechanisms as models/ has, a bar chain's swing angles where the
file says."""
from __future__ import annotations

import dataclasses
import math
import os

import numpy as np
import pytest
from click.testing import CliRunner

from mbsim.cli.main import cli
from mbsim.model.loader import load_model

MODELS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "models")


def new(tmp_path, *args):
    out = tmp_path / "new.yaml"
    result = CliRunner().invoke(cli, ["new", *args, "-o", str(out)])
    assert result.exit_code == 0, result.output
    return out


@pytest.mark.parametrize("kind,model", [("four-bar", "four_bar.yaml"),
                                        ("slider-crank", "slider_crank.yaml")])
def test_a_linkage_starter_is_the_models_mechanism(kind, model, tmp_path):
    """The same bodies, joints and solved initial state as the shipped model (only the
    name and the comments differ), and it runs."""
    got = load_model(new(tmp_path, kind))
    want = load_model(os.path.join(MODELS, model))
    fields = ("gravity", "bodies", "joints", "initial", "simulation")
    for f in fields:
        assert getattr(got, f) == getattr(want, f), f
    assert got.name == "new"
    result = CliRunner().invoke(cli, ["run", str(tmp_path / "new.yaml"), "-o",
                                      str(tmp_path / "r.h5"), "--t-end", "0.1", "-q"])
    assert result.exit_code == 0, result.output


def test_a_bar_chain_swings_each_bar_from_hanging(tmp_path):
    m = load_model(new(tmp_path, "bars", "--links", "3", "--length", "40 cm",
                       "--mass", "500 g", "--angle", "30 deg,0.2"))
    assert [b.type for b in m.bodies] == ["bar"] * 3
    assert all(b.mass == 0.5 and math.isclose(b.inertia, 0.5 * 0.4 ** 2 / 12) for b in m.bodies)
    # the first bar 30° from hanging (φ = −60°), the second 0.2 rad more, the third in line
    np.testing.assert_allclose(m.initial.orientation,
                               [math.radians(-60), math.radians(-60) + 0.2,
                                math.radians(-60) + 0.2], atol=1e-15)
    tip = np.array(m.initial.position[0]) + 0.2 * np.array([math.cos(m.initial.orientation[0]),
                                                            math.sin(m.initial.orientation[0])])
    np.testing.assert_allclose(tip, [0.4 * math.sin(math.radians(30)),
                                     -0.4 * math.cos(math.radians(30))], atol=1e-15)


def test_a_linkage_starter_refuses_size_options(tmp_path):
    result = CliRunner().invoke(cli, ["new", "four-bar", "--mass", "2"])
    assert result.exit_code == 2 and "--mass" in result.output
    assert "edit the file" in result.output
