"""Format 2, the stacked layout of a large model's file (issue 15): a dataset per element
type and quantity, not per body and joint, so set-up is O(types) HDF5 objects and a short
run's file stays near its data; read, plotted, killed and resumed like format 1, which is
still read (and resumed, into format 2) for a large model written before it."""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from mbsim.cli.main import cli
from mbsim.model.loader import load_model
from mbsim.model.starter import chain_text
from mbsim.results import layout as L
from mbsim.results.reader import open_h5, open_results

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LINKS = 17  # 34 bodies and joints: past layout.STACKED_ABOVE


def invoke(*args):
    result = CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)
    assert result.exit_code == 0, result.output
    return result.output


def _chain(folder, links=LINKS, t_end="0.5") -> str:
    path = os.path.join(folder, f"chain{links}.yaml")
    with open(path, "w") as fh:
        text = chain_text(links).replace("t_end: 10 ", f"t_end: {t_end} ")
        # dt 0.01 (the starter's is shorter for long chains): the sample counts below
        fh.write(re.sub(r"(?m)^  dt: .*$", "  dt: 0.01", text))
    return path


def _datasets(path) -> dict:
    out = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda name, obj: out.__setitem__(name, obj.size * obj.dtype.itemsize)
                     if isinstance(obj, h5py.Dataset) else None)
    return out


def test_a_300_link_chain_is_a_few_datasets_within_twice_its_data(tmp_path):
    out = tmp_path / "c300.h5"
    invoke("run", _chain(tmp_path, 300), "-o", out, "--t-end", "0.02", "-q")
    stored = _datasets(out)
    # O(element types), not O(links): format 1 made 2,406 (and 600 more for the section)
    assert len(stored) < 40, sorted(stored)
    assert out.stat().st_size <= 2 * sum(stored.values())
    with h5py.File(out, "r") as f:
        assert f.attrs["format_version"] == 2 and f.attrs["layout"] == "stacked"
        assert f["bodies/point_mass/position"].shape == (3, 300, 2)
        assert f["joints/rod_hinge/angle"].shape == (3, 300)
    with open_results(out) as res:
        assert res.n == 3 and len(res.dataset_paths()) == 300 * 2 + 300 * 4 + 7
        with h5py.File(out, "r") as f:
            np.testing.assert_array_equal(res.body("b7", "velocity"),
                                          f["bodies/point_mass/velocity"][:, 6])
            np.testing.assert_array_equal(res.joint("j300", "mu"), f["joints/rod_hinge/mu"][:, -1])


@pytest.fixture(scope="module")
def stacked(tmp_path_factory):
    d = tmp_path_factory.mktemp("stacked")
    out = d / "chain.h5"
    invoke("run", _chain(d), "-o", out, "-q")
    return str(out)


def test_the_reader_gives_each_instance_as_format_1_did(stacked, tmp_path):
    with open_results(stacked) as res, h5py.File(stacked, "r") as f:
        assert res.stacked and res.bodies == tuple(f"b{i}" for i in range(1, LINKS + 1))
        assert list(f["bodies"]) == ["point_mass"] and list(f["joints"]) == ["rod_hinge"]
        for i, b in enumerate(res.bodies):
            np.testing.assert_array_equal(res.body(b), f["bodies/point_mass/position"][:, i])
        values, units, long_name = res.series("joints.j3.angle")
        np.testing.assert_array_equal(values, f["joints/rod_hinge/angle"][:, 2])
        assert units == "rad" and "j3" in long_name
        assert res.series("bodies.b2.velocity.y")[0].shape == (res.n,)
        sec = res.section("bottom")
        assert len(sec) > 0 and sec.record == res.joints
        np.testing.assert_array_equal(sec.rate_of["j5"], f["sections/bottom/rate"][:, 4])
    text = invoke("info", stacked)
    assert "17 in all" in text
    invoke("plot", stacked, "joints.j17.angle", "bodies.b17.position.x", "-o",
           tmp_path / "p.png")
    invoke("poincare", stacked, "--degrees", "-o", tmp_path / "map.png")


def test_every_group_opens_in_xarray_labelled(stacked):
    xr = pytest.importorskip("xarray")
    pytest.importorskip("h5netcdf")
    with open_results(stacked) as res:
        for kind, t, group, names in L.stacked_groups(res.bodies, res.joints, res.types):
            dim = L.INSTANCE_DIM[kind]
            with xr.open_dataset(stacked, engine="h5netcdf", group=group) as ds:
                assert list(ds[dim].values) == list(names)
                np.testing.assert_array_equal(ds["time"].values, res.time)
                for key, (q, _source) in L.outputs(kind, t).items():
                    da = ds[key]
                    assert da.dims == L.stacked_quantity(kind, q).dims
                    assert da.attrs["units"] == q.units
                    get = res.body if kind == "body" else res.joint
                    np.testing.assert_array_equal(da.sel({dim: names[-1]}).values,
                                                  get(names[-1], key))
        sec = res.section("bottom")
        with xr.open_dataset(stacked, engine="h5netcdf", group="sections/bottom") as ds:
            assert ds["angle"].dims == ("time", "joint")
            np.testing.assert_array_equal(ds["angle"].sel(joint="j1").values, sec.angle_of["j1"])
            np.testing.assert_array_equal(ds["time"].values, sec.time)


KILLED = """
import os, signal, sys
import mbsim.solver.driver as D
from mbsim.model.loader import load_model
from mbsim.results.writer import ResultsWriter
D.CHUNK_STEPS = 10  # small chunks: several are written before the kill
model = load_model(sys.argv[1])
marcher = D.make_marcher(model)
calls = []
def stop():
    calls.append(1)
    if len(calls) == 3:
        os.kill(os.getpid(), signal.SIGKILL)
    return False
with ResultsWriter(sys.argv[2], model, method="hwp", stacked={stacked},
                   checkpoint=D.checkpoint(marcher, 0, 0.0, 0.0)) as w:
    D.simulate(model, w, marcher=marcher, should_stop=stop)
"""


def _killed(model_path, out, stacked: bool) -> None:
    r = subprocess.run([sys.executable, "-c", KILLED.replace("{stacked}", str(stacked)),
                        model_path, str(out)], capture_output=True, text=True, cwd=ROOT,
                       timeout=240)
    assert r.returncode == -signal.SIGKILL, r.stderr


@pytest.mark.parametrize("stacked", [True, False], ids=["format-2", "format-1"])
def test_a_killed_large_run_reads_and_resumes_bit_for_bit(stacked, tmp_path):
    """SWMR: a stacked file killed mid-run opens and resumes; so does format 1's layout
    of the same large model (a file written before format 2), into format 2."""
    model_path = _chain(tmp_path)
    out = tmp_path / "killed.h5"
    _killed(model_path, out, stacked)
    with open_h5(str(out)) as f:
        assert f.attrs["status"] == "running" and f.attrs["format_version"] == (
            2 if stacked else 1)
    with open_results(out) as res:
        assert 2 < res.n < 50 and res.warning and res.body("b3").shape == (res.n, 2)
    invoke("run", "--resume", out, "-q")
    whole = tmp_path / "whole.h5"
    invoke("run", model_path, "-o", whole, "-q")
    with open_results(out) as a, open_results(whole) as b:
        assert a.complete and a.stacked and a.n == b.n == 51
        np.testing.assert_array_equal(a.time, b.time)
        for p in ("bodies/b9/position", "joints/j17/lambda", "solver/iterations"):
            np.testing.assert_array_equal(a.series(p)[0], b.series(p)[0], err_msg=p)
        # the energy is summed per chunk (10 steps in the killed run): round-off apart
        np.testing.assert_allclose(a.energy(), b.energy(), rtol=1e-15, atol=0)
        np.testing.assert_array_equal(a.section().angle_of["j4"], b.section().angle_of["j4"])


def test_a_damaged_stacked_file_is_refused_by_name(stacked, tmp_path):
    import shutil

    from mbsim.errors import MbsimError

    for name, tamper, words in [
        ("names", lambda f: f["bodies/point_mass/body"].__setitem__(0, "b2"),
         "bodies/point_mass/body lists"),
        ("shape", lambda f: (f.__delitem__("joints/rod_hinge/rate"),
                             f.create_dataset("joints/rod_hinge/rate", data=np.zeros(3))),
         "joints/rod_hinge/rate has shape"),
        ("groups", lambda f: f.move("bodies/point_mass", "bodies/other"), "/bodies holds"),
    ]:
        path = tmp_path / f"{name}.h5"
        shutil.copy(stacked, path)
        with h5py.File(path, "r+") as f:
            tamper(f)
        with pytest.raises(MbsimError, match=words):
            open_results(path)


def test_a_small_model_is_still_written_in_format_1(tmp_path):
    model = load_model(os.path.join(ROOT, "models", "double_pendulum.yaml"))
    assert not L.stacked_for(len(model.bodies), len(model.joints))
    out = tmp_path / "dp.h5"
    invoke("run", os.path.join(ROOT, "models", "double_pendulum.yaml"), "-o", out,
           "--t-end", "0.1", "-q")
    with h5py.File(out, "r") as f:
        assert f.attrs["format_version"] == 1 and "layout" not in f.attrs
        assert f["bodies/upper/position"].shape == (11, 2)
