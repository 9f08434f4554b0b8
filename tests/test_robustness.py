"""Interrupted and killed runs: the file says so, holds what was flushed, and resumes to the
same result as a run that never stopped."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np

from mbsim.results.resume import open_h5

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CHAOTIC = os.path.join(ROOT, "models", "double_pendulum_chaotic.yaml")
MBSIM = [sys.executable, "-c", "from mbsim.cli.main import cli; cli()"]


def _samples(path: str) -> int:
    try:
        with open_h5(path) as f:
            return int(f["time"].shape[0])
    except (OSError, KeyError):
        return 0


def _start_long_run(out: str) -> subprocess.Popen:
    """A chaotic run far longer than the test; returns once samples are on disk."""
    proc = subprocess.Popen(MBSIM + ["run", CHAOTIC, "-o", out, "--t-end", "1e6", "--every",
                                     "10"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, cwd=ROOT)
    deadline = time.time() + 120
    while _samples(out) < 2:
        assert proc.poll() is None, proc.communicate()
        assert time.time() < deadline, "the run wrote nothing"
        time.sleep(0.05)
    return proc


def _flush_gaps(out: str, seconds: float = 2.0) -> float:
    """Watch a running file and return the longest wait between two growths (s)."""
    last_n, last_t, worst = _samples(out), time.time(), 0.0
    end = time.time() + seconds
    while time.time() < end:
        time.sleep(0.02)
        n = _samples(out)
        if n > last_n:
            worst = max(worst, time.time() - last_t)
            last_n, last_t = n, time.time()
    return max(worst, time.time() - last_t)


def _run(*args) -> subprocess.CompletedProcess:
    return subprocess.run(MBSIM + list(args), capture_output=True, text=True, cwd=ROOT)


def _same_as_uninterrupted(path: str, tmp_path, t_end: float) -> None:
    ref = str(tmp_path / "straight.h5")
    r = _run("run", CHAOTIC, "-o", ref, "--t-end", repr(t_end), "--every", "10", "-q")
    assert r.returncode == 0, r.stderr
    with h5py.File(path, "r") as a, h5py.File(ref, "r") as b:
        assert a.attrs["status"] == "complete"
        for key in ("time", "bodies/lower/position", "joints/elbow/rate", "energy/total",
                    "sections/right-to-left/time", "sections/right-to-left/elbow/angle"):
            # bit for bit: the checkpoint holds the whole marching state
            np.testing.assert_array_equal(a[key][:], b[key][:], err_msg=key)
        assert a["summary"].attrs["steps"] == b["summary"].attrs["steps"]


def test_sigint_stops_marks_and_resumes(tmp_path):
    out = str(tmp_path / "int.h5")
    proc = _start_long_run(out)
    assert _flush_gaps(out) < 1.0  # the file is never more than ~1 s of wall time behind
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert "interrupted at t =" in stderr and "--resume" in stderr
    assert "Traceback" not in stderr + stdout
    with h5py.File(out, "r") as f:  # closed properly: a plain open works
        assert f.attrs["status"] == "interrupted"
        reached = float(f["time"][-1])
    t_end = round(reached + 20.0, 2)
    r = _run("run", "--resume", out, "--t-end", repr(t_end), "-q")
    assert r.returncode == 0, r.stderr
    _same_as_uninterrupted(out, tmp_path, t_end)


def test_sigkill_leaves_a_readable_file_that_resumes(tmp_path):
    out = str(tmp_path / "killed.h5")
    proc = _start_long_run(out)
    time.sleep(0.5)
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    with open_h5(out) as f:
        assert f.attrs["status"] == "running"  # it never got to say otherwise
        n = f["time"].shape[0]
        assert n > 2 and np.all(np.diff(f["time"][:]) > 0)
        reached = float(f["time"][n - 1])
    t_end = round(reached + 20.0, 2)
    r = _run("run", "--resume", out, "--t-end", repr(t_end), "-q")
    assert r.returncode == 0, r.stderr
    _same_as_uninterrupted(out, tmp_path, t_end)


def test_resume_refuses_what_it_cannot_continue(tmp_path):
    done = str(tmp_path / "done.h5")
    assert _run("run", CHAOTIC, "-o", done, "--t-end", "1", "-q").returncode == 0
    r = _run("run", "--resume", done)
    assert r.returncode != 0 and "is complete" in r.stderr and "--t-end" in r.stderr
    r = _run("run", "--resume", done, "--dt", "0.001")
    assert r.returncode != 0 and "cannot change on --resume" in r.stderr
    ode = str(tmp_path / "ode.h5")
    assert _run("run", CHAOTIC, "-o", ode, "--t-end", "1", "--method", "reference",
                "-q").returncode == 0
    r = _run("run", "--resume", ode, "--t-end", "2")
    assert r.returncode == 1 and "cannot be resumed" in r.stderr
    r = _run("run", "--resume", str(tmp_path / "missing.h5"))
    assert r.returncode == 1 and "no such results file" in r.stderr
    assert "Traceback" not in r.stderr


def test_extending_a_complete_run_equals_a_longer_run(tmp_path):
    out = str(tmp_path / "ext.h5")
    assert _run("run", CHAOTIC, "-o", out, "--t-end", "30", "--every", "10",
                "-q").returncode == 0
    r = _run("run", "--resume", out, "--t-end", "60", "-q")
    assert r.returncode == 0, r.stderr
    _same_as_uninterrupted(out, tmp_path, 60.0)


def test_sigterm_stops_and_marks_the_file(tmp_path):
    out = str(tmp_path / "term.h5")
    proc = _start_long_run(out)
    proc.send_signal(signal.SIGTERM)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 143 and "Traceback" not in stderr
    with h5py.File(out, "r") as f:
        assert f.attrs["status"] == "interrupted" and "signal 15" in f.attrs["message"]
