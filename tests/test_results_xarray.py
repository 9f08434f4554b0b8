"""The results file read without mbsim: every group opens in xarray (h5netcdf) as labelled
arrays, with ``time`` (and ``component``) as coordinates and the values mbsim's reader gives.
"""
from __future__ import annotations

import os
import re

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from mbsim.cli.main import cli
from mbsim.results import layout as L
from mbsim.results.reader import open_results

xr = pytest.importorskip("xarray")
pytest.importorskip("h5netcdf")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DP = os.path.join(ROOT, "models", "double_pendulum.yaml")
# two bodies, two joints and two sections, one recording both joints
SECTIONS = """sections:
  right-to-left: {joint: shoulder, angle: 0, direction: decreasing, record: [elbow]}
  elbow-up: {joint: elbow, angle: 0, direction: both, record: [shoulder, elbow]}
"""


def invoke(*args):
    result = CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)
    assert result.exit_code == 0, result.output
    return result.output


def _model(folder) -> str:
    text = open(DP).read()
    path = os.path.join(folder, "dp2.yaml")
    with open(path, "w") as fh:
        fh.write(text[:text.index("sections:")] + SECTIONS)
    return path


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    d = tmp_path_factory.mktemp("xr")
    out = d / "dp.h5"
    invoke("run", _model(d), "-o", out, "--t-end", "10", "-q")
    return str(out)


def _open(path, group=None):
    return xr.open_dataset(path, engine="h5netcdf", group=group)


def _groups(path) -> list[str]:
    """Every group of the file that holds datasets, by walking the links (not the layout)."""
    out = set()

    def walk(group):
        for name, obj in group.items():
            if isinstance(obj, h5py.Group):
                walk(obj)
            elif group.name != "/checkpoint":
                out.add(group.name.strip("/"))
    with h5py.File(path, "r") as f:
        walk(f)
    return sorted(out)


def _check_time_series(path, res):
    """The time-series groups against the reader: dims, coordinates and values."""
    def table(kind, name):  # the datasets the instance's element type declares
        return {k: q for k, (q, _source) in L.outputs(kind, res.types.get(name, "")).items()}

    groups = {f"bodies/{b}": (table("body", b), lambda k, b=b: res.body(b, k))
              for b in res.bodies}
    groups.update({f"joints/{j}": (table("joint", j), lambda k, j=j: res.joint(j, k))
                   for j in res.joints})
    groups["energy"] = (L.ENERGY, res.energy)
    groups["solver"] = (L.SOLVER, lambda k: res.series(f"solver.{k}")[0])
    for group, (table, read) in groups.items():
        with _open(path, group) as ds:
            assert set(ds.data_vars) == set(table), group
            np.testing.assert_array_equal(ds["time"].values, res.time, err_msg=group)
            for key, q in table.items():
                da = ds[key]
                assert da.dims == q.dims, f"{group}/{key}"
                assert da.attrs["units"] == q.units and da.attrs["long_name"]
                np.testing.assert_array_equal(da.values, read(key), err_msg=f"{group}/{key}")
            if "component" in ds.dims:
                assert list(ds["component"].values) == list(L.COMPONENTS)
    return groups


def test_every_group_opens_labelled_with_the_readers_values(results):
    with open_results(results) as res:
        checked = set(_check_time_series(results, res))
        for name in res.sections:
            sec = res.section(name)
            with _open(results, f"sections/{name}") as ds:
                assert dict(ds.sizes) == {"time": len(sec)} and list(ds.coords) == ["time"]
                np.testing.assert_array_equal(ds["time"].values, sec.time)
                assert ds["time"].attrs["units"] == "s"
            for j in sec.record:
                with _open(results, f"sections/{name}/{j}") as ds:
                    assert {k: v.dims for k, v in ds.data_vars.items()} == {
                        k: q.dims for k, q in L.SECTION_JOINT.items()}
                    np.testing.assert_array_equal(ds["time"].values, sec.time)
                    np.testing.assert_array_equal(ds["angle"].values, sec.angle_of[j])
                    np.testing.assert_array_equal(ds["rate"].values, sec.rate_of[j])
                checked.add(f"sections/{name}/{j}")
            checked.add(f"sections/{name}")
        assert len(res.sections) == 2 and len(res.section("elbow-up").record) == 2
        with _open(results) as ds:  # the root: the scales themselves
            assert set(ds.coords) == {"time", "component"} and not ds.data_vars
            np.testing.assert_array_equal(ds["time"].values, res.time)
            assert list(ds["component"].values) == ["x", "y"]
        # nothing with datasets was left out (bar the checkpoint, below)
        assert set(_groups(results)) == checked | {""}
        # the scales linked into the groups are not quantities of the file
        assert not [p for p in res.dataset_paths() if p.rsplit("/", 1)[-1] in L.SCALES]


def test_every_axis_has_the_declared_scale(results):
    with h5py.File(results, "r") as f:
        for path in ("bodies/upper/position", "bodies/lower/velocity", "joints/elbow/mu",
                     "energy/total", "solver/iterations",
                     "sections/elbow-up/shoulder/rate"):
            ds = f[path]
            for axis, dim in enumerate(ds.dims):
                assert len(dim) == 1 and dim.label, (path, axis)
            assert ds.dims[0][0] == (f["sections/elbow-up/time"]
                                     if path.startswith("sections") else f["time"])
        # one object under several names, not copies
        assert f["bodies/upper/time"] == f["time"] == f["solver/time"]
        assert f["bodies/upper/component"] == f["component"]
        assert f["sections/elbow-up/elbow/time"] == f["sections/elbow-up/time"]


def test_summary_and_checkpoint_groups_open(results):
    with _open(results, "summary") as ds:
        assert not ds.dims and ds.attrs["steps"] == 1000
    # mbsim's own, without scales: its axes get phony dims (named as netCDF-C names them)
    with xr.open_dataset(results, engine="h5netcdf", group="checkpoint",
                         phony_dims="sort") as ds:
        assert all(d.startswith("phony_dim_") for d in ds.dims)
        assert set(ds.data_vars) == {"floats", "ints", "driver", "sections", "sha256"}


def test_a_resumed_file_opens_the_same_way(tmp_path):
    from mbsim.model.loader import load_model
    from _models import interrupted_run

    out = str(tmp_path / "int.h5")
    model = load_model(_model(tmp_path)).with_simulation(t_end=100.0)
    interrupted_run(out, model)
    invoke("run", "--resume", out, "-q")
    with open_results(out) as res:
        assert res.complete and res.time[-1] == 100.0
        _check_time_series(out, res)
        with _open(out, "sections/elbow-up/shoulder") as ds:
            np.testing.assert_array_equal(ds["angle"].values,
                                          res.section("elbow-up").angle_of["shoulder"])


def test_the_netcdf_c_library_reads_the_same_dims(results):
    """netCDF-C (netCDF4-python) resolves the scales the same way, when it is installed."""
    pytest.importorskip("netCDF4")
    for group in ("bodies/lower", "joints/shoulder", "sections/elbow-up/elbow"):
        with _open(results, group) as a, \
                xr.open_dataset(results, engine="netcdf4", group=group) as b:
            assert dict(a.sizes) == dict(b.sizes) and set(a.coords) == set(b.coords)
            for k in a.data_vars:
                assert a[k].dims == b[k].dims
                np.testing.assert_array_equal(a[k].values, b[k].values)


def test_the_readme_snippet_runs(results, tmp_path, monkeypatch):
    readme = open(os.path.join(ROOT, "README.md"), encoding="utf-8").read()
    part = readme[readme.index("## Results files"):]
    part = part[:part.index("\n## ", 1)]
    code = re.search(r"```python\n(.*?)```", part, re.S).group(1)
    assert 'xr.open_dataset("dp.h5", engine="h5netcdf", group="bodies/lower")' in code
    os.symlink(results, tmp_path / "dp.h5")
    monkeypatch.chdir(tmp_path)
    scope: dict = {}
    exec(compile(code, "README.md", "exec"), scope)  # noqa: S102 - our own README
    with open_results(results) as res:
        np.testing.assert_array_equal(scope["x"].values, res.body("lower")[:, 0])
        np.testing.assert_array_equal(scope["x"]["time"].values, res.time)
