"""`mbsim run` and the results file it writes."""
from __future__ import annotations

import datetime as dt
import os

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from mbsim.cli.main import cli, commands

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MODELS = os.path.join(ROOT, "models")
DP = os.path.join(MODELS, "double_pendulum.yaml")


def invoke(*args):
    result = CliRunner().invoke(cli, list(args), catch_exceptions=False)
    return result, result.output


@pytest.fixture(scope="module")
def dp_file(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "dp.h5"
    result, text = invoke("run", DP, "-o", str(out), "--t-end", "20")
    assert result.exit_code == 0, text
    return out, text


def test_summary_names_the_run(dp_file):
    _, text = dp_file
    assert "steps 2,000; Newton iterations mean" in text
    assert "of real time" in text
    assert "fractional energy change" in text and "constraint violation" in text
    assert "section right-to-left:" in text


def test_results_layout(dp_file):
    out, _ = dp_file
    with h5py.File(out, "r") as f:
        a = f.attrs
        assert a["format"] == "mbsim-results" and a["format_version"] == 1
        assert a["status"] == "complete" and a["method"] == "hwp"
        dt.datetime.fromisoformat(a["created"])
        assert a["model"] == open(DP).read()
        assert list(a["bodies"]) == ["upper", "lower"]
        n = f["time"].shape[0]
        assert n == 2001 and f["time"][-1] == 20.0
        assert f["bodies/upper/position"].shape == (n, 2)
        for path in ("bodies/lower/velocity", "joints/elbow/angle", "joints/elbow/rate",
                     "joints/shoulder/lambda", "joints/shoulder/mu", "energy/kinetic",
                     "energy/potential", "energy/total", "solver/iterations",
                     "solver/constraint_violation"):
            ds = f[path]
            assert ds.shape[0] == n, path
            assert ds.attrs["units"] and ds.attrs["long_name"], path
            assert ds.dims[0][0] == f["time"], path  # /time is the dimension scale
        assert f["time"].attrs["units"] == "s"
        sec = f["sections/right-to-left"]
        k = sec["time"].shape[0]
        assert k >= 3 and sec["elbow/angle"].shape == (k,) and sec["elbow/rate"].shape == (k,)
        assert sec.attrs["joint"] == "shoulder" and sec.attrs["direction"] == "decreasing"
        # positions are consistent with the joint angles the file also holds
        th = f["joints/shoulder/angle"][:]
        np.testing.assert_allclose(f["bodies/upper/position"][:, 0], 5 * np.sin(th), atol=1e-9)
        s = f["summary"].attrs
        assert s["steps"] == 2000 and s["t_reached"] == 20.0
        assert s["energy_change"] < 1e-10


def test_refuses_to_overwrite_without_force(dp_file):
    out, _ = dp_file
    result, text = invoke("run", DP, "-o", str(out), "--t-end", "1")
    assert result.exit_code == 1 and "--force" in text and "Traceback" not in text
    result, _ = invoke("run", DP, "-o", str(out), "--t-end", "1", "--force", "-q")
    assert result.exit_code == 0


def test_reference_method_writes_the_same_layout(tmp_path):
    out = tmp_path / "ode.h5"
    result, text = invoke("run", DP, "-o", str(out), "--t-end", "5", "--method", "reference",
                          "--every", "10")
    assert result.exit_code == 0, text
    with h5py.File(out, "r") as f:
        assert f.attrs["method"] == "reference" and f.attrs["rtol"] == 1e-12
        assert f["time"].shape == (51,) and f["bodies/lower/position"].shape == (51, 2)


@pytest.mark.parametrize("args, expect", [
    (["--dt", "0"], "Invalid value for '--dt'"),
    (["--dt", "-1"], "Invalid value for '--dt'"),
    (["--t-end", "-5"], "t_end"),
    (["--dt", "30", "--t-end", "10"], "longer than the run"),
    (["--method", "rk4"], "Invalid value for '--method'"),
    (["--every", "0"], "Invalid value for '--every'"),
    (["-o", "/nonexistent/dir/x.h5"], "cannot write"),
])
def test_bad_arguments_are_usage_errors(tmp_path, args, expect):
    result, text = invoke("run", DP, *args) if "-o" in args else \
        invoke("run", DP, "-o", str(tmp_path / "x.h5"), *args)
    assert result.exit_code in (1, 2) and expect in text, text
    assert "Traceback" not in text


def test_bad_model_file_is_reported_not_raised(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("mbsim: 1\nname: x\nbodies:\n  a: {mass: -1}\njoints:\n"
                   "  j: {parent: ground, child: a, length: 1}\n")
    result, text = invoke("run", str(bad), "-o", str(tmp_path / "x.h5"))
    assert result.exit_code == 1 and "bad.yaml:4:" in text and "bodies.a.mass" in text
    assert not (tmp_path / "x.h5").exists()


def test_failed_run_leaves_a_readable_file_that_says_so(tmp_path):
    model = tmp_path / "stiff.yaml"
    model.write_text(open(DP).read().replace("tolerance: 1.0e-10",
                                             "tolerance: 1.0e-10\n  max_iterations: 1"))
    out = tmp_path / "failed.h5"
    result, text = invoke("run", str(model), "-o", str(out), "--t-end", "1")
    assert result.exit_code == 1
    assert "did not converge" in text and "try:" in text and "Traceback" not in text
    with h5py.File(out, "r") as f:
        assert f.attrs["status"] == "failed"
        assert "did not converge" in f.attrs["message"]
        assert f["time"].shape == (1,)  # the initial state is there


def test_interrupted_run_is_marked(tmp_path):
    from mbsim.model.loader import load_model
    from mbsim.results.writer import ResultsWriter
    from mbsim.solver.driver import simulate

    model = load_model(DP).with_simulation(t_end=2000.0)
    out = tmp_path / "int.h5"
    with ResultsWriter(str(out), model, method="hwp") as w:
        summary = simulate(model, w, should_stop=lambda: True)
        assert summary.status.state == "interrupted"
        w.finish("interrupted", summary.status.message, summary.as_dict())
    with h5py.File(out, "r") as f:
        assert f.attrs["status"] == "interrupted"
        assert 0 < f["time"][-1] < 2000.0


def test_every_model_runs_a_few_steps(tmp_path):
    from mbsim.model.loader import load_model
    from mbsim.model.tree import loop_closures

    for name in sorted(os.listdir(MODELS)):
        if not name.endswith(".yaml"):
            continue
        loop = bool(loop_closures(load_model(os.path.join(MODELS, name))))
        for method in ("hwp", "reference"):
            out = tmp_path / f"{name}.{method}.h5"
            result, text = invoke("run", os.path.join(MODELS, name), "-o", str(out),
                                  "--t-end", "0.5", "--method", method, "-q")
            # every shipped model runs by both (the reference gets springs as Q = Jᵀ F),
            # but a closed loop, which the minimum-coordinate reference refuses by name
            if method == "reference" and loop:
                assert result.exit_code == 1 and "no closed loops" in text, text
                continue
            assert result.exit_code == 0, (name, method, text)
            with h5py.File(out, "r") as f:
                assert f.attrs["status"] == "complete"


def test_graph_prints_the_table():
    result, text = invoke("graph", DP)
    assert result.exit_code == 0
    assert "12 equations in 12 unknowns" in text
    for row in ("δx[upper]", "δq[lower]", "f[elbow]", "g[shoulder]"):
        assert row in text


def test_every_command_has_help():
    result, text = invoke("--help")
    assert result.exit_code == 0
    for name, command in commands().items():
        r, t = invoke(name, "--help")
        assert r.exit_code == 0 and "Usage" in t, name
    assert {"validate", "schema", "new", "run", "graph"} <= set(commands())


def test_output_guard_refuses_a_file_too_large(tmp_path):
    import re

    out = tmp_path / "big.h5"
    result, text = invoke("run", DP, "-o", str(out), "--t-end", "1e7")
    assert result.exit_code == 1 and "--max-size 4 GB" in text and "--every 54" in text
    assert not out.exists()
    result, text = invoke("run", DP, "-o", str(out), "--t-end", "1000", "--max-size", "3MB")
    assert result.exit_code == 1, text
    every = re.search(r"--every (\d+)", text).group(1)  # the suggestion fits
    result, text = invoke("run", DP, "-o", str(out), "--t-end", "1000", "--max-size", "3MB",
                          "--every", every, "-q")
    assert result.exit_code == 0 and out.stat().st_size < 3e6
    result, text = invoke("run", DP, "-o", str(out), "--max-size", "lots")
    assert result.exit_code == 2 and "not a size" in text


def test_a_model_without_sections_runs_and_resumes(tmp_path):
    model = tmp_path / "plain.yaml"
    model.write_text("mbsim: 1\nname: plain\ngravity: [0, -9.807]\nbodies: {a: {mass: 1}}\n"
                     "joints: {j: {parent: ground, child: a, length: 1}}\n"
                     "initial: {j: {angle: 10 deg}}\n")
    out = tmp_path / "plain.h5"
    for args in (["run", str(model), "-o", str(out), "--t-end", "1", "-q"],
                 ["run", "--resume", str(out), "--t-end", "2", "-q"]):
        result, text = invoke(*args)
        assert result.exit_code == 0, text
    with h5py.File(out, "r") as f:
        assert f.attrs["status"] == "complete" and f["time"][-1] == 2.0
