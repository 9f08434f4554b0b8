"""No command loses a file, takes a number it cannot honour, or trips on a near-empty file.

Every writing command: nothing existing is overwritten without --force; an input is never
an output (also through a link); outputs that are not regular files or whose names are too
long are refused before any work; a write that fails leaves the old file as it was. Every
float option refuses nan and inf; integer options are bounded. Files with 0 or 1 samples
get a message. Ctrl-C and SIGTERM give exit 130 and 143 with one line.
"""
from __future__ import annotations

import errno
import hashlib
import os
import shutil
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from mbsim.cli.main import cli, commands

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DP = os.path.join(ROOT, "models", "double_pendulum.yaml")


def invoke(*args):
    """Run mbsim in-process; ``result.output`` holds stdout and stderr."""
    return CliRunner().invoke(cli, [str(a) for a in args])


def digest(path) -> str:
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def refused(*args, words=(), code=None):
    """The command fails cleanly (exit 1 or 2, no traceback) and says ``words``."""
    result = invoke(*args)
    assert result.exit_code in ((1, 2) if code is None else (code,)), result.output
    assert isinstance(result.exception, SystemExit), repr(result.exception)
    assert "Traceback" not in result.output
    for w in words:
        assert w in result.output, result.output
    return result.output


def ok(*args):
    result = invoke(*args)
    assert result.exit_code == 0, result.output + repr(result.exception)
    return result.output


def leftovers(folder) -> list:
    """Temporary files of an interrupted write (there must be none)."""
    return [n for n in os.listdir(folder) if ".part" in n]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("outputs")
    model = d / "model.yaml"
    shutil.copy(DP, model)
    ok("run", model, "-o", d / "v.h5", "--t-end", 2, "-q")
    return d


@pytest.fixture
def d(run_dir, tmp_path):
    """A fresh folder holding model.yaml and v.h5 (a 2 s run)."""
    for name in ("model.yaml", "v.h5"):
        shutil.copy(run_dir / name, tmp_path / name)
    return tmp_path


# -- nothing existing is overwritten without --force -------------------------------------

WRITERS = {  # command line writing OUT (an existing file), reading {d}/v.h5 or model.yaml
    "poincare": ["poincare", "{d}/v.h5", "-o", "{out}.png"],
    "poincare --csv": ["poincare", "{d}/v.h5", "-o", "{d}/fresh.png", "--csv", "{out}.csv"],
    "phase": ["phase", "{d}/v.h5", "-o", "{out}.png"],
    "phase --csv": ["phase", "{d}/v.h5", "-o", "{d}/fresh.png", "--csv", "{out}.csv"],
    "energy": ["energy", "{d}/v.h5", "-o", "{out}.png"],
    "compare": ["compare", "{d}/v.h5", "{d}/v.h5", "-o", "{out}.png"],
    "plot": ["plot", "{d}/v.h5", "joints.elbow.angle", "-o", "{out}.png"],
    "animate": ["animate", "{d}/v.h5", "-o", "{out}.gif", "--max-frames", "3"],
    "study -o": ["study", "{d}/model.yaml", "-o", "{out}.csv", "--t-end", "0.1", "-q"],
    "study --plot": ["study", "{d}/model.yaml", "--plot", "{out}.png", "--t-end", "0.1", "-q"],
    "run": ["run", "{d}/model.yaml", "-o", "{out}.h5", "-q", "--t-end", "0.1"],
    "new": ["new", "-o", "{out}.yaml"],
}


def _args(template, d, out):
    return [a.format(d=d, out=out) for a in template]


@pytest.mark.parametrize("name", list(WRITERS))
def test_an_existing_file_is_not_overwritten_without_force(d, name):
    args = _args(WRITERS[name], d, d / "old")
    target = args[args.index("-o" if "--csv" not in args else "--csv") + 1] \
        if "--plot" not in args else args[args.index("--plot") + 1]
    with open(target, "wb") as f:
        f.write(b"precious")
    refused(*args, words=("exists", "--force"), code=1)
    assert open(target, "rb").read() == b"precious"
    assert not leftovers(d)


@pytest.mark.parametrize("name", ["poincare --csv", "phase", "plot", "new"])
def test_force_overwrites_a_file_that_is_not_an_input(d, name):
    args = _args(WRITERS[name], d, d / "old")
    target = args[args.index("--csv" if "--csv" in args else "-o") + 1]
    with open(target, "wb") as f:
        f.write(b"old")
    ok(*args, "--force")
    assert open(target, "rb").read() != b"old" and os.path.getsize(target) > 100
    assert not leftovers(d)


# -- an output is never an input, even with --force ---------------------------------------

@pytest.mark.parametrize("args", [
    ["poincare", "{d}/v.h5", "-o", "{d}/p.png", "--csv", "{d}/link", "--force"],
    ["phase", "{d}/v.h5", "-o", "{d}/link.png", "--force"],
    ["energy", "{d}/v.h5", "-o", "{d}/link.png", "--force"],
    ["plot", "{d}/v.h5", "joints.elbow.angle", "-o", "{d}/link.png", "--force"],
    ["animate", "{d}/v.h5", "-o", "{d}/link.gif", "--force"],
    ["compare", "{d}/v.h5", "{d}/v.h5", "-o", "{d}/link.png", "--force"],
    ["study", "{d}/model.yaml", "-o", "{d}/yaml-link", "--force", "--t-end", "0.1"],
    ["run", "{d}/model.yaml", "-o", "{d}/yaml-link", "--force", "--t-end", "0.1"],
])
@pytest.mark.parametrize("link", ["symlink", "hardlink"])
def test_an_input_is_never_an_output(d, args, link):
    args = [a.format(d=d) for a in args]
    make = os.symlink if link == "symlink" else os.link
    for name in ("link", "link.png", "link.gif"):
        make(d / "v.h5", d / name)
    make(d / "model.yaml", d / "yaml-link")
    before = digest(d / "v.h5"), digest(d / "model.yaml")
    refused(*args, words=("is an input of this command", "not even with --force"), code=1)
    assert (digest(d / "v.h5"), digest(d / "model.yaml")) == before
    assert not leftovers(d)


def test_the_issue_cases_keep_their_inputs(d):
    before = digest(d / "v.h5"), digest(d / "model.yaml")
    refused("poincare", d / "v.h5", "-o", d / "p.png", "--csv", d / "v.h5", "--force",
            words=("input",))
    # a CSV named like a results file or a mechanism file is a slip, not a wish
    refused("poincare", d / "v.h5", "-o", d / "p.png", "--csv", d / "model.yaml",
            words=("exists", "--force"), code=1)
    refused("poincare", d / "v.h5", "-o", d / "p.png", "--csv", d / "model.yaml", "--force",
            words=("writes CSV",), code=2)
    refused("study", d / "model.yaml", "-o", d / "other.h5", words=("writes CSV",), code=2)
    refused("run", d / "model.yaml", "-o", d / "model.yaml", "--force", words=("input",))
    assert (digest(d / "v.h5"), digest(d / "model.yaml")) == before
    assert not (d / "p.png").exists() and not (d / "other.h5").exists()


def test_two_outputs_may_not_be_one_file(d):
    os.symlink(d / "points.csv", d / "map.png")  # dangling: neither exists yet
    refused("poincare", d / "v.h5", "-o", d / "map.png", "--csv", d / "points.csv",
            words=("are the same file",), code=1)
    assert not (d / "points.csv").exists()


# -- outputs that are not regular files, names that are too long ---------------------------

@pytest.mark.parametrize("args", [
    ["new", "-o", "/dev/null"],
    ["run", "{d}/model.yaml", "-o", "/dev/null", "--force"],
    ["run", "{d}/model.yaml", "-o", "/dev/full", "--force"],
    ["energy", "{d}/v.h5", "-o", "{d}/fifo.png", "--force"],
    ["study", "{d}/model.yaml", "-o", "{d}/fifo.csv", "--force"],
    ["energy", "{d}/v.h5", "-o", "{d}/folder.png", "--force"],
])
def test_outputs_that_are_not_regular_files_are_refused(d, args):
    os.mkfifo(d / "fifo.png")
    os.mkfifo(d / "fifo.csv")
    os.mkdir(d / "folder.png")
    if not os.path.exists("/dev/full") and "/dev/full" in args:
        pytest.skip("no /dev/full here")
    folder = "folder" in " ".join(args)  # click says so itself, as a usage error
    refused(*[a.format(d=d) for a in args],
            words=("is a directory",) if folder else ("not a regular file",),
            code=2 if folder else 1)


@pytest.mark.parametrize("args", [
    ["energy", "{d}/v.h5", "-o", "{d}/{long}.png"],
    ["poincare", "{d}/v.h5", "-o", "{d}/p.png", "--csv", "{d}/{long}.csv"],
    ["run", "{d}/model.yaml", "-o", "{d}/{long}.h5"],
    ["new", "-o", "{d}/{long}.yaml"],
])
def test_names_longer_than_a_file_name_may_be_are_refused(d, args):
    refused(*[a.format(d=d, long="é" * 130) for a in args],  # 260 bytes in UTF-8
            words=("bytes long", "255"), code=1)
    assert os.listdir(d) == sorted(os.listdir(d)) and len(os.listdir(d)) == 2


def test_a_default_name_from_a_long_model_name_is_refused_before_running(d, monkeypatch):
    monkeypatch.chdir(d)
    long_name = "n" * 253  # <name>.h5 would be 256 bytes
    text = open(DP).read()
    model = d / "long.yaml"
    model.write_text(text.replace("name: double-pendulum", f"name: {long_name}"))
    assert long_name in model.read_text()
    # the model refuses names over 100 characters, so <name>.h5 always fits
    refused("run", model, "--t-end", "1e9", "--dt", "1e-3", words=("more than 100",), code=1)
    ok("run", DP, "-o", "short.h5", "--t-end", "0.1", "-q")
    with h5py.File(d / "short.h5", "r+") as f:  # a name from elsewhere may still be long
        f.attrs["name"] = long_name
    refused("energy", "short.h5", words=("bytes long", "-o"), code=1)  # <name>-energy.png
    assert sorted(os.listdir(d)) == ["long.yaml", "model.yaml", "short.h5", "v.h5"]


# -- a failed write leaves the old file whole ---------------------------------------------

def _full_disk(path, *args, **kwargs):
    with open(path, "wb") as f:
        f.write(b"half a fig")
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


@pytest.mark.parametrize("what", ["figure", "csv", "study csv"])
def test_a_full_disk_leaves_the_old_file(d, monkeypatch, what):
    from mbsim.post import figures, tables

    if what == "figure":
        monkeypatch.setattr(figures, "save", lambda fig, path: _full_disk(path))
        target, args = d / "old.png", ["energy", d / "v.h5", "-o", d / "old.png"]
    elif what == "csv":
        monkeypatch.setattr(tables, "write_csv", lambda path, *a, **k: _full_disk(path))
        target = d / "old.csv"
        args = ["phase", d / "v.h5", "-o", d / "p.png", "--csv", target]
    else:
        import csv

        monkeypatch.setattr(csv, "writer", lambda f: _full_disk(f.name))
        target = d / "old.csv"
        args = ["study", d / "model.yaml", "-o", target, "--t-end", "0.1", "-q"]
    target.write_bytes(b"the old one")
    out = refused(*args, "--force", words=("No space left on device", "free some space",
                                            "is unchanged"), code=1)
    assert target.read_bytes() == b"the old one", out
    assert not leftovers(d)


def test_ctrl_c_while_writing_leaves_the_old_file(d, monkeypatch):
    from mbsim.post import figures

    def interrupted(fig, path):
        open(path, "wb").write(b"partial")
        raise KeyboardInterrupt

    monkeypatch.setattr(figures, "save", interrupted)
    (d / "e.png").write_bytes(b"old")
    result = invoke("energy", d / "v.h5", "-o", d / "e.png", "--force")
    assert result.exit_code == 130, result.output
    assert "interrupted by SIGINT" in result.output and "Traceback" not in result.output
    assert (d / "e.png").read_bytes() == b"old" and not leftovers(d)


def test_a_written_file_gets_ordinary_permissions(d):
    ok("energy", d / "v.h5", "-o", d / "e.png")
    umask = os.umask(0)
    os.umask(umask)
    assert os.stat(d / "e.png").st_mode & 0o777 == 0o666 & ~umask


# -- numbers the CLI cannot honour --------------------------------------------------------

@pytest.mark.parametrize("args, words", [
    (["run", "{m}", "--tolerance", "inf"], ("--tolerance", "not a finite number")),
    (["run", "{m}", "--tolerance", "nan"], ("--tolerance", "not a finite number")),
    (["run", "{m}", "--dt", "nan"], ("--dt", "not a finite number")),
    (["run", "{m}", "--t-end", "inf"], ("--t-end", "not a finite number")),
    (["run", "{m}", "--t-end", "nan"], ("--t-end", "not a finite number")),
    (["run", "{m}", "--rtol", "nan"], ("--rtol", "not a finite number")),
    (["run", "{m}", "--rtol", "1e-20", "--method", "reference"], ("--rtol", "2.22e-14")),
    (["run", "{m}", "--rtol", "0.5", "--method", "reference"], ("--rtol", "0.1")),
    (["run", "{m}", "--every", str(2 ** 63 + 1)], ("--every", "1000000000000")),
    (["run", "{m}", "--every", "1" + "0" * 30], ("--every",)),
    (["run", "{m}", "--max-size", "1e400GB"], ("--max-size", "not a size")),
    (["study", "{m}", "--dt", "0.01,nan"], ("--dt", "not a finite number")),
    (["study", "{m}", "--dt", "inf"], ("--dt", "not a finite number")),
    (["study", "{m}", "--dt", "-0.01"], ("--dt", "positive")),
    (["study", "{m}", "--tolerance", "1e-8,inf"], ("--tolerance", "not a finite number")),
    (["study", "{m}", "--method", "reference", "--rtol", "1e-300"], ("--rtol", "2.22e-14")),
    (["study", "{m}", "--method", "reference", "--rtol", "nan"], ("--rtol", "finite")),
    (["study", "{m}", "--t-end", "inf"], ("--t-end", "not a finite number")),
    (["study", "{m}", "--repeats", "1" + "0" * 30], ("--repeats",)),
    (["poincare", "{h}", "--when", "shoulder=nan"], ("--when", "not a finite number")),
    (["poincare", "{h}", "--when", "shoulder=infdeg:decreasing"], ("--when", "finite")),
    (["compare", "{h}", "{h}", "--window", "nan", "-o", "{d}/c.png"], ("--window", "finite")),
    (["compare", "{h}", "{h}", "--window", "1e-300", "-o", "{d}/c.png"],
     ("--window", "shorter than the spacing", "0.01")),
    (["compare", "{h}", "{h}", "--window", "5", "-o", "{d}/c.png"], ("--window", "longer")),
    (["compare", "{h}", "{h}", "--window", "1"], ("--window", "add -o")),
    (["compare", "{h}", "{h}", "--from", "nan"], ("--from", "finite")),
    (["animate", "{h}", "--speed", "nan"], ("--speed", "finite")),
    (["animate", "{h}", "--speed", "inf"], ("--speed", "finite")),
    (["animate", "{h}", "--speed", "1e-300"], ("--speed", "1e-06")),
    (["animate", "{h}", "--from", "nan"], ("--from", "finite")),
    (["animate", "{h}", "--until", "inf"], ("--until", "finite")),
    (["animate", "{h}", "--trace", "inf"], ("--trace", "finite")),
    (["animate", "{h}", "--max-frames", "1" + "0" * 30], ("--max-frames",)),
    (["phase", "{h}", "--until", "nan"], ("--until", "finite")),
    (["energy", "{h}", "--from", "-inf"], ("--from", "finite")),
    (["plot", "{h}", "joints.elbow.angle", "--until", "nan"], ("--until", "finite")),
    (["new", "--length", "1e309"], ("--length", "not a finite number")),
    (["new", "--mass", "inf kg"], ("--mass",)),
    (["new", "--angle", "nan"], ("--angle", "not a finite number")),
])
def test_numbers_that_cannot_be_honoured_are_refused(d, monkeypatch, args, words):
    monkeypatch.chdir(d)
    args = [a.format(m=d / "model.yaml", h=d / "v.h5", d=d) for a in args]
    refused(*args, words=words)
    assert sorted(os.listdir(d)) == ["model.yaml", "v.h5"]  # nothing written


def test_every_float_option_refuses_nan():
    """No float option of any command is a bare float (which takes nan and inf)."""
    import click

    bare = [f"{name} {p.name}" for name, cmd in commands().items() for p in cmd.params
            if isinstance(p.type, click.types.FloatParamType)
            and not hasattr(p.type, "hint")]
    assert bare == []


def test_a_short_trace_does_not_blow_up(d):
    out = ok("animate", d / "v.h5", "-o", d / "a.gif", "--trace", "1e-9", "--max-frames", 3)
    assert "3 frames" in out


# -- results files with 0 or 1 samples ----------------------------------------------------

def _cut(path, n):
    """Keep the first n samples of every time series (as a run killed early leaves it)."""
    with h5py.File(path, "a") as f:
        def cut(name, obj):
            if isinstance(obj, h5py.Dataset) and obj.maxshape and obj.maxshape[0] is None \
                    and not name.startswith("checkpoint"):
                obj.resize(min(n, obj.shape[0]) if not name.startswith("sections") else 0,
                           axis=0)
        f.visititems(cut)


SAMPLE_COMMANDS = [["phase", "{f}", "-o", "{d}/x.png"], ["energy", "{f}", "-o", "{d}/x.png"],
                   ["plot", "{f}", "joints.elbow.angle", "-o", "{d}/x.png"],
                   ["animate", "{f}", "-o", "{d}/x.gif"],
                   ["compare", "{f}", "{d}/v.h5", "-o", "{d}/x.png"],
                   ["compare", "{d}/v.h5", "{f}"],
                   ["poincare", "{f}", "--when", "shoulder=0", "-o", "{d}/x.png"]]


@pytest.mark.parametrize("cmd", SAMPLE_COMMANDS, ids=lambda c: c[0])
@pytest.mark.parametrize("n, words", [(0, ("holds no samples yet", "before its first flush",
                                           "mbsim run --resume")),
                                      (1, ("holds only 1 sample", "at least 2"))])
def test_files_with_too_few_samples_get_a_message(d, cmd, n, words):
    f = d / f"cut{n}.h5"
    shutil.copy(d / "v.h5", f)
    _cut(f, n)
    refused(*[a.format(f=f, d=d) for a in cmd], words=(str(f),) + words, code=1)
    assert not (d / "x.png").exists() and not (d / "x.gif").exists()


def test_poincare_of_a_file_without_samples(d):
    f = d / "cut0.h5"
    shutil.copy(d / "v.h5", f)
    _cut(f, 0)
    refused("poincare", f, "-o", d / "x.png", words=("holds no samples yet",), code=1)
    assert "no samples" in ok("info", f)


def test_plot_ranges_ignore_nan(d):
    # the first sample of a λ or μ is NaN (it is not computed at the start)
    with h5py.File(d / "v.h5", "r") as f:
        lam = f["joints/shoulder/lambda"][:]
    assert np.isnan(lam[0])
    out = ok("plot", d / "v.h5", "joints.shoulder.lambda", "joints.elbow.mu", "-o",
             d / "p.png")
    ranges = [line for line in out.splitlines() if "…" in line]
    assert len(ranges) == 2 and "nan" not in " ".join(ranges).lower(), out
    assert f"{np.nanmin(lam):.6g} … {np.nanmax(lam):.6g}" in out


# -- mbsim new writes only what validates -------------------------------------------------

def test_new_writes_only_files_that_validate(d, monkeypatch):
    from mbsim.model import starter

    refused("new", "--length", "1e309", "-o", d / "n.yaml", words=("--length",))
    assert not (d / "n.yaml").exists()
    # whatever slips past the option checks, the text is validated before it is written
    monkeypatch.setattr(starter, "chain_text", lambda *a, **k: "mbsim: 1\nname: x\n")
    refused("new", "-o", d / "n.yaml", words=("would not validate",), code=1)
    assert not (d / "n.yaml").exists() and not leftovers(d)


# -- Ctrl-C and SIGTERM -------------------------------------------------------------------

def _mbsim_script():
    path = os.path.join(os.path.dirname(sys.executable), "mbsim")
    if not os.path.exists(path) or not os.path.exists("/proc/self/status"):
        pytest.skip("needs the mbsim console script and /proc")
    return path


def _handles_sigterm(pid) -> bool:
    """Whether the process has installed its SIGTERM handler (Python's default has none)."""
    try:
        with open(f"/proc/{pid}/status") as f:
            caught = next(int(line.split()[1], 16) for line in f if line.startswith("SigCgt"))
    except (OSError, StopIteration):
        return False
    return bool(caught >> (signal.SIGTERM - 1) & 1)


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
@pytest.mark.parametrize("delay", [0.0, 0.3])
def test_a_signal_during_start_up_exits_with_its_code(d, sig, code, delay):
    cmd = [_mbsim_script(), "phase", str(d / "v.h5"), "-o", str(d / "x.png")]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 20
    while not _handles_sigterm(proc.pid) and time.monotonic() < deadline \
            and proc.poll() is None:
        time.sleep(0.002)
    time.sleep(delay)  # 0: while importing; 0.3 s: inside the command's own imports
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    if proc.returncode == 0:
        pytest.skip("the command finished before the signal arrived")
    assert proc.returncode == code, err
    assert "Traceback" not in err and "Aborted" not in err
    assert f"interrupted by {sig.name}" in err and len(err.strip().splitlines()) == 1
    assert not (d / "x.png").exists() and not leftovers(d)
