"""Real processes on one results file: one writer at a time, readers never in the way."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np

from mbsim.results.reader import open_h5

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DP = os.path.join(ROOT, "models", "double_pendulum.yaml")
CHAOTIC = os.path.join(ROOT, "models", "double_pendulum_chaotic.yaml")
MBSIM = [sys.executable, "-c", "from mbsim.cli.main import cli; cli()"]


def _run(*args) -> subprocess.CompletedProcess:
    return subprocess.run(MBSIM + [str(a) for a in args], capture_output=True, text=True,
                          cwd=ROOT, timeout=120)


def _samples(path) -> int:
    try:
        with open_h5(str(path)) as f:
            return int(f["time"].shape[0])
    except (OSError, KeyError):
        return 0


# How long a live run may take to write its first samples: on a fresh install the
# subprocess may compile the kernels itself (40-55 s cold on this machine's 2 cores, longer
# while the suite runs beside it): 60 s failed a CI run once.
FIRST_SAMPLES_S = 240


def _wait_for_samples(proc, path, n=2) -> None:
    deadline = time.time() + FIRST_SAMPLES_S
    while _samples(path) < n:
        assert proc.poll() is None, proc.communicate()
        assert time.time() < deadline, "the run wrote nothing"
        time.sleep(0.05)


def test_a_second_writer_and_a_resume_are_refused_while_a_run_writes(tmp_path):
    out = tmp_path / "live.h5"
    live = subprocess.Popen(MBSIM + ["run", CHAOTIC, "-o", str(out), "--t-end", "1e6",
                                     "--every", "10"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        _wait_for_samples(live, out)
        for args in (["run", DP, "-o", out, "--force", "--t-end", "1", "-q"],
                     ["run", "--resume", out, "-q"]):
            r = _run(*args)
            assert r.returncode == 1, r.stderr
            assert f"process {live.pid}" in r.stderr and "is writing this file" in r.stderr
            assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
            assert live.poll() is None  # the live run goes on
        assert not os.path.exists(str(out) + ".resuming")
        grown = _samples(out)
        _wait_for_samples(live, out, grown + 1)  # ... and keeps writing
    finally:
        live.send_signal(signal.SIGINT)
        stdout, stderr = live.communicate(timeout=60)
    assert live.returncode == 130 and "Traceback" not in stderr
    with h5py.File(out, "r") as f:  # closed properly, not corrupted
        assert f.attrs["status"] == "interrupted" and f["time"].shape[0] > 2
    assert sorted(os.listdir(tmp_path)) == ["live.h5"]  # the lock file is gone
    r = _run("run", "--resume", out, "--t-end", float(f_time_end(out)) + 1, "-q")
    assert r.returncode == 0, r.stderr  # the lock was released: the next writer may go


def f_time_end(path) -> float:
    with h5py.File(path, "r") as f:
        return round(float(f["time"][-1]), 2)


HOLD = """
import sys, time, h5py
f = h5py.File(sys.argv[1], "r", swmr=True)
print("open", flush=True)
while not __import__("os").path.exists(sys.argv[2]):
    time.sleep(0.02)
f.close()
"""
INFO_LOOP = """
import sys, os, io, contextlib
from mbsim.cli.main import cli
ok = bad = 0
while not os.path.exists(sys.argv[2]):
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            cli(["info", sys.argv[1]], standalone_mode=False)
            ok += 1
        except SystemExit as exc:
            bad += exc.code != 0
print(ok, bad, flush=True)
"""


def test_readers_during_the_finish_do_not_stop_the_run(tmp_path):
    out, ref, stop = tmp_path / "read.h5", tmp_path / "ref.h5", tmp_path / "stop"
    args = ["--t-end", "20000", "--every", "100", "-q"]
    writer = subprocess.Popen(MBSIM + ["run", DP, "-o", str(out)] + args,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                              cwd=ROOT)
    _wait_for_samples(writer, out)
    holder = subprocess.Popen([sys.executable, "-c", HOLD, str(out), str(stop)],
                              stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline().strip() == "open"
    assert writer.poll() is None  # the reader is in before the run ends
    info = subprocess.Popen([sys.executable, "-c", INFO_LOOP, str(out), str(stop)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=ROOT)
    try:
        stdout, stderr = writer.communicate(timeout=120)
        assert holder.poll() is None  # the reader held the file through the finish
    finally:
        stop.touch()
    holder.communicate(timeout=30)
    info_out, info_err = info.communicate(timeout=60)
    assert writer.returncode == 0, stderr
    assert "Traceback" not in stderr + info_err, info_err
    assert int(info_out.split()[0]) > 0  # mbsim info read it during the run
    r = _run("run", DP, "-o", ref, *args)  # the same run, undisturbed
    assert r.returncode == 0, r.stderr
    with h5py.File(out, "r") as a, h5py.File(ref, "r") as b:
        assert a.attrs["status"] == "complete" and "summary" in a
        assert a["summary"].attrs["steps"] == b["summary"].attrs["steps"]
        paths = []
        b.visititems(lambda p, o: paths.append(p) if isinstance(o, h5py.Dataset)
                     and not p.startswith("checkpoint") else None)
        assert len(paths) > 15
        for p in paths:
            np.testing.assert_array_equal(a[p][()], b[p][()], err_msg=p)


def test_force_over_a_file_a_reader_holds_open(tmp_path):
    out, stop = tmp_path / "held.h5", tmp_path / "stop"
    assert _run("run", DP, "-o", out, "--t-end", "1", "-q").returncode == 0
    holder = subprocess.Popen([sys.executable, "-c", HOLD, str(out), str(stop)],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "open"
        r = _run("run", DP, "-o", out, "--force", "--t-end", "2", "-q")
        assert r.returncode == 0, r.stderr
    finally:
        stop.touch()
        holder.communicate(timeout=30)
    assert holder.returncode == 0
    with h5py.File(out, "r") as f:
        assert f.attrs["status"] == "complete" and f["time"][-1] == 2.0
