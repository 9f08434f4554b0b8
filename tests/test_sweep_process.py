"""mbsim sweep as processes: interrupted (SIGINT) or killed (SIGKILL) sweeps resume to the
same records; a real Dask scheduler with two worker processes, one killed mid-sweep, gives the
records of the embedded run (issue 15)."""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

MODELS = Path(__file__).resolve().parents[1] / "models"
MBSIM = [sys.executable, "-c", "import sys; from mbsim.cli.main import cli; sys.exit(cli())"]

# 48 chunks of 6 members, each member 2 s of the seed pendulum
SWEEP = """\
mbsim-sweep: 1
name: resume
model: double_pendulum.yaml
set: {simulation.t_end: 2 s}
grid:
  initial.shoulder.angle: {linspace: [-170 deg, 170 deg, 24]}
  initial.elbow.angle: {linspace: [-170 deg, 170 deg, 12]}
record:
  flip: {kind: flip}
  e: {kind: energy-error}
  end: {kind: final}
chunk: 6
"""


@pytest.fixture(scope="module")
def whole(tmp_path_factory):
    """The sweep run whole on the embedded default (a LocalCluster of a worker per core):
    what every other way of running it must give."""
    where = tmp_path_factory.mktemp("whole")
    shutil.copy(MODELS / "double_pendulum.yaml", where / "double_pendulum.yaml")
    (where / "sweep.yaml").write_text(SWEEP)
    run = sweep("sweep.yaml", "-q", "-o", "whole.h5", cwd=where)
    assert run.returncode == 0, run.stderr
    return contents(where / "whole.h5")


@pytest.fixture()
def where(tmp_path):
    shutil.copy(MODELS / "double_pendulum.yaml", tmp_path / "double_pendulum.yaml")
    (tmp_path / "sweep.yaml").write_text(SWEEP)
    return tmp_path


def sweep(*args, **kw):
    return subprocess.run(MBSIM + ["sweep", *map(str, args)], capture_output=True, text=True,
                          timeout=240, **kw)


def chunks_done(path) -> int:
    try:
        with h5py.File(path, "r", swmr=True) as f:
            return int(f["chunks/done"][:].sum())
    except (OSError, KeyError):
        return 0


def contents(path) -> dict:
    """Every dataset and every attribute but the ones that time the run."""
    out = {}
    with h5py.File(path, "r") as f:
        def visit(name, obj):
            if isinstance(obj, h5py.Dataset):
                out[name] = obj[...]
        f.visititems(visit)
        out["@"] = {k: (v.tolist() if isinstance(v, np.ndarray) else v)
                    for k, v in f.attrs.items()
                    if k not in ("created", "sweep_path", "model_path")
                    and not k.startswith("summary_")}
    return out


def same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        if k == "@":
            assert a[k] == b[k]
        elif a[k].dtype.kind == "f":
            assert np.array_equal(a[k], b[k], equal_nan=True), k
        else:
            assert np.array_equal(a[k], b[k]), k


def interrupted(where, sig, out):
    """Start the sweep, send ``sig`` once two chunks are in the file; the exit code."""
    p = subprocess.Popen(MBSIM + ["sweep", "sweep.yaml", "--serial", "-q", "-o", out],
                         cwd=where, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         # Ctrl-C reaches it even when the tests run in a background job
                         # (which starts its children with SIGINT ignored)
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 120
    while chunks_done(where / out) < 2 and p.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert p.poll() is None, "the sweep ended before it could be interrupted"
    p.send_signal(sig)
    p.communicate(timeout=60)
    return p.returncode


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL])
def test_an_interrupted_or_killed_sweep_resumes_to_the_same_file(where, whole, sig):
    code = interrupted(where, sig, "cut.h5")
    assert code == (130 if sig == signal.SIGINT else -signal.SIGKILL)
    with h5py.File(where / "cut.h5", "r", swmr=True) as f:  # readable, and says so
        done = int(f["chunks/done"][:].sum())
        assert 2 <= done < 48
        if sig == signal.SIGINT:
            assert f.attrs["status"] == "interrupted" and "--resume" in f.attrs["message"]
    resumed = sweep("--resume", "cut.h5", "--serial", cwd=where)
    assert resumed.returncode == 0, resumed.stderr
    assert f"({48 - done} to run)" in resumed.stderr
    same(contents(where / "cut.h5"), whole)
    if sig == signal.SIGKILL:
        again = sweep("--resume", "cut.h5", "--serial", cwd=where)
        assert again.returncode == 0 and "nothing to do" in again.stderr


def test_a_dask_cluster_of_two_workers_one_killed_gives_the_embedded_records(where, whole):
    pytest.importorskip("distributed")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    sched_file = where / "scheduler.json"
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler",
                               "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                               "--scheduler-file", sched_file], cwd=where, env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        deadline = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        import json

        address = json.loads(sched_file.read_text())["address"]
        for _ in range(2):
            procs.append(subprocess.Popen(
                [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nworkers",
                 "1", "--nthreads", "1", "--no-dashboard", "--no-nanny"], cwd="/", env=env,
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from distributed import Client

        with Client(address, timeout="30s") as c:
            c.wait_for_workers(2, timeout=60)
        run = subprocess.Popen(MBSIM + ["sweep", "sweep.yaml", "-q", "-o", "dask.h5",
                                        "--scheduler", address], cwd=where, env=env,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        while chunks_done(where / "dask.h5") < 2 and run.poll() is None:
            time.sleep(0.05)
        procs[1].kill()  # a worker lost mid-sweep: its chunk goes to the other
        _out, err = run.communicate(timeout=240)
        assert run.returncode == 0, err
        assert procs[1].wait(timeout=10) == -signal.SIGKILL
    finally:
        for p in procs:
            p.kill()
            p.wait(timeout=10)
    same(contents(where / "dask.h5"), whole)
