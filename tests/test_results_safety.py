"""Results files that were tampered with, truncated or damaged: every command refuses them
with one message, no traceback, and leaves them byte for byte as they were; a resume that
fails never costs the old file."""
from __future__ import annotations

import hashlib
import os
import shutil
import time

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from mbsim.cli.main import cli

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DP = os.path.join(ROOT, "models", "double_pendulum.yaml")


def invoke(*args):
    # catch_exceptions=False: a traceback fails the test instead of being counted as exit 1
    result = CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)
    return result, result.output


def sha(path) -> str:
    with open(path, "rb") as fh:
        return hashlib.sha256(fh.read()).hexdigest()


@pytest.fixture(scope="module")
def interrupted(tmp_path_factory):
    """An interrupted HWP run of the double pendulum: both checkpoint slots written."""
    from mbsim.model.loader import load_model
    from _models import interrupted_run

    out = str(tmp_path_factory.mktemp("base") / "int.h5")
    model = load_model(DP).with_simulation(t_end=300.0)
    interrupted_run(out, model)
    with h5py.File(out, "r") as f:
        assert f.attrs["status"] == "interrupted" and 1 < f["time"].shape[0] < 30001
    return out


# -- the tampered-checkpoint suite -----------------------------------------------------------

def _replace(f, path, data):
    del f[path]
    f[path] = data


def _root_attr_cases():
    """(name, tamper) for every root attribute of the base file: a wrong value, a wrong
    type, NaN (numbers) and deleted."""
    numbers = {"dt": 0.02, "t_start": -1.0, "t_end": 1.0, "tolerance": 1e-3,
               "max_iterations": 7, "every": -5, "format_version": 99}
    texts = {"format": "other", "method": "reference", "status": "bogus", "model": None,
             "model_path": "/elsewhere.yaml", "name": "other", "created": "yesterday",
             "mbsim_version": "9.9", "finished": "not a date", "message": None}
    cases = []
    for key, wrong in numbers.items():
        cases += [(f"@{key}={wrong}", lambda f, k=key, v=wrong: f.attrs.__setitem__(k, v)),
                  (f"@{key}=str", lambda f, k=key: f.attrs.__setitem__(k, "abc")),
                  (f"@{key}=nan", lambda f, k=key: f.attrs.__setitem__(k, np.nan))]
    cases.append(("@every=2.5", lambda f: f.attrs.__setitem__("every", 2.5)))
    for key, wrong in texts.items():
        if key == "model":  # other masses
            cases.append(("@model=masses", lambda f: f.attrs.__setitem__(
                "model", f.attrs["model"].replace("mass: 2", "mass: 3"))))
        elif wrong is not None:  # (a different @message is not wrong: it is free text)
            cases.append((f"@{key}={wrong}", lambda f, k=key, v=wrong:
                          f.attrs.__setitem__(k, v)))
        cases.append((f"@{key}=int", lambda f, k=key: f.attrs.__setitem__(k, 7)))
    for key in ("bodies", "joints"):
        cases += [(f"@{key}=swapped", lambda f, k=key: f.attrs.__setitem__(
                      k, np.array(list(f.attrs[k])[::-1], dtype=h5py.string_dtype()))),
                  (f"@{key}=int", lambda f, k=key: f.attrs.__setitem__(k, [1, 2]))]
    for key in list(numbers) + list(texts) + ["bodies", "joints"]:
        cases.append((f"del @{key}", lambda f, k=key: f.attrs.__delitem__(k)))
    return cases


def _checkpoint_cases():
    cases = []
    for key in ("floats", "ints", "driver", "sections"):
        p = f"checkpoint/{key}"

        def wrong(f, p=p):
            a = f[p][()]
            a[:, 0] += 1
            f[p][...] = a
        cases += [(f"{key} value", wrong),
                  (f"{key} type", lambda f, p=p: _replace(f, p, f[p][()].astype(
                      np.int32 if f[p].dtype.kind == "f" else np.float64))),
                  (f"{key} NaN", lambda f, p=p: _replace(f, p, np.full(f[p].shape, np.nan))),
                  (f"{key} shape", lambda f, p=p: _replace(f, p, f[p][()][:, :-1])),
                  (f"{key} group", lambda f, p=p: (f.__delitem__(p), f.create_group(p))),
                  (f"del {key}", lambda f, p=p: f.__delitem__(p))]
    cases += [
        ("step negative", lambda f: f["checkpoint/ints"].__setitem__((slice(None), 0), -5)),
        ("samples past the file", lambda f: f["checkpoint/driver"].__setitem__(
            (slice(None), 0), 1e9)),
        ("sha256 value", lambda f: f["checkpoint/sha256"].__setitem__(
            slice(None), b"0" * 64)),
        ("sha256 type", lambda f: _replace(f, "checkpoint/sha256", np.zeros(2))),
        ("del sha256", lambda f: f.__delitem__("checkpoint/sha256")),
        ("@settings_sha256 value", lambda f: f["checkpoint"].attrs.__setitem__(
            "settings_sha256", "0" * 64)),
        ("@settings_sha256 type", lambda f: f["checkpoint"].attrs.__setitem__(
            "settings_sha256", 5)),
        ("del @settings_sha256", lambda f: f["checkpoint"].attrs.__delitem__(
            "settings_sha256")),
        ("checkpoint dataset", lambda f: _replace(f, "checkpoint", np.zeros(3))),
    ]
    return cases


def _redigested(change):
    """A tamper that also rewrites the slot digests, as one who knows the format would: the
    field checks, not the digest, must catch it."""
    def tamper(f):
        from mbsim.results.checkpoint import SLOT_ARRAYS, slot_digest

        change(f)
        g = f["checkpoint"]
        for slot in range(2):
            arrays = {k: g[k][slot] for k in SLOT_ARRAYS}
            g["sha256"][slot] = slot_digest(g.attrs["settings_sha256"], arrays)
    return tamper


def _set(path, index, value):
    return lambda f: f[path].__setitem__(index, value)


REDIGESTED = [
    ("re-digested step negative", _redigested(_set("checkpoint/ints", (slice(None), 0), -5))),
    ("re-digested history negative", _redigested(_set("checkpoint/ints", (slice(None), 1),
                                                      -1))),
    ("re-digested state NaN", _redigested(_set("checkpoint/floats", (slice(None), 3),
                                               np.nan))),
    ("re-digested samples past the file", _redigested(_set(
        "checkpoint/driver", (slice(None), 0), 1e9))),
    ("re-digested samples fractional", _redigested(_set(
        "checkpoint/driver", (slice(None), 0), 2.5))),
    ("re-digested time jumps", _redigested(_set("checkpoint/driver", (slice(None), 2),
                                                1e3))),
    ("re-digested negative error", _redigested(_set("checkpoint/driver", (slice(None), 1),
                                                    -1.0))),
    ("re-digested crossings past the file", _redigested(_set(
        "checkpoint/sections", (slice(None), 0), 10 ** 6))),
    ("time backwards", lambda f: f["time"].__setitem__(5, -1.0)),
]

GROUPS = ("time", "bodies", "joints", "energy", "solver", "sections", "checkpoint", "summary")
TAMPERS = (_root_attr_cases() + _checkpoint_cases() + REDIGESTED
           + [(f"del /{g}", lambda f, g=g: f.__delitem__(g)) for g in GROUPS]
           + [("del section time", lambda f: f.__delitem__("sections/right-to-left/time")),
              ("position strings", lambda f: _replace(
                  f, "bodies/upper/position",
                  np.full(f["bodies/upper/position"].shape, "x", dtype="S3")))])


@pytest.mark.parametrize("name, tamper", TAMPERS, ids=[n for n, _ in TAMPERS])
def test_a_tampered_file_is_refused_and_left_untouched(interrupted, tmp_path, name, tamper):
    path = str(tmp_path / "t.h5")
    shutil.copy(interrupted, path)
    with h5py.File(path, "r+") as f:
        tamper(f)
    before = sha(path)
    result, text = invoke("run", "--resume", path, "-q")
    assert result.exit_code == 1, text
    assert text.startswith("Error: ") and text.count("\n") == 1, text  # one message
    assert sha(path) == before
    assert sorted(os.listdir(tmp_path)) == ["t.h5"]  # no .resuming, no .lock left


def test_the_untampered_file_resumes(interrupted, tmp_path):
    path = str(tmp_path / "t.h5")
    shutil.copy(interrupted, path)
    result, text = invoke("run", "--resume", path, "-q")
    assert result.exit_code == 0, text
    with h5py.File(path, "r") as f:
        assert f.attrs["status"] == "complete" and f["time"][-1] == 300.0


def test_one_torn_slot_falls_back_to_the_other(interrupted, tmp_path):
    path = str(tmp_path / "t.h5")
    shutil.copy(interrupted, path)
    with h5py.File(path, "r+") as f:
        newest = int(np.argmax(f["checkpoint/driver"][:, 0]))
        f["checkpoint/floats"][newest, 0] += 1.0  # as a kill in the middle of a write
        older = int(f["checkpoint/driver"][1 - newest, 0])
    from mbsim.results.resume import Resumable
    from mbsim.solver.driver import checkpoint, make_marcher

    source = Resumable(path)
    source.choose(checkpoint(make_marcher(source.model), 0, 0.0, 0.0))
    assert source.samples == older
    source.close()


# -- truncated files, failing resumes --------------------------------------------------------

def test_a_truncated_file_is_refused_fast(interrupted, tmp_path):
    path = str(tmp_path / "t.h5")
    shutil.copy(interrupted, path)
    os.truncate(path, os.path.getsize(path) // 2)
    before = sha(path)
    for args in (["run", "--resume", path, "-q"], ["info", path]):
        start = time.perf_counter()
        result, text = invoke(*args)
        assert time.perf_counter() - start < 10
        assert result.exit_code == 1 and "truncated" in text, text
    assert sha(path) == before


def test_a_resume_that_fails_to_write_keeps_the_old_file(interrupted, tmp_path, monkeypatch):
    from mbsim.results import writer

    path = str(tmp_path / "t.h5")
    shutil.copy(interrupted, path)
    before = sha(path)

    def broken(self, source):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(writer.ResultsWriter, "_copy", broken)
    result, text = invoke("run", "--resume", path, "-q")
    assert result.exit_code == 1 and "No space left" in text, text
    assert sha(path) == before
    assert sorted(os.listdir(tmp_path)) == ["t.h5"]


def test_a_stale_resuming_file_is_replaced_with_a_note(interrupted, tmp_path):
    path = str(tmp_path / "t.h5")
    shutil.copy(interrupted, path)
    with open(path + ".resuming", "w") as fh:
        fh.write("left by a killed resume")
    result = CliRunner().invoke(cli, ["run", "--resume", path, "-q"], catch_exceptions=False)
    assert result.exit_code == 0, result.output
    assert "removed" in result.output and ".resuming" in result.output
    assert sorted(os.listdir(tmp_path)) == ["t.h5"]


# -- sections in model order -----------------------------------------------------------------

def test_sections_resume_in_model_order_not_alphabetical(tmp_path):
    text = open(DP).read()
    text = text[:text.index("sections:")] + (
        "sections:\n"
        "  zeta: {joint: shoulder, angle: 0, direction: decreasing, record: [elbow]}\n"
        "  alpha: {joint: elbow, angle: 0, direction: both, record: [shoulder, elbow]}\n")
    model = tmp_path / "za.yaml"
    model.write_text(text)
    part, whole = str(tmp_path / "part.h5"), str(tmp_path / "whole.h5")
    result, out = invoke("run", model, "-o", part, "--t-end", "30", "-q")
    assert result.exit_code == 0, out
    from mbsim.results.resume import Resumable
    from mbsim.solver.driver import checkpoint, make_marcher

    source = Resumable(part)  # the newest slot, with each count on its own section
    source.choose(checkpoint(make_marcher(source.model), 0, 0.0, 0.0))
    with h5py.File(part, "r") as f:
        assert source.samples == f["time"].shape[0] == 3001
        assert source.section_counts == {s: f[f"sections/{s}/time"].shape[0]
                                         for s in ("zeta", "alpha")}
    source.close()
    for args in (["run", "--resume", part, "--t-end", "60", "-q"],
                 ["run", model, "-o", whole, "--t-end", "60", "-q"]):
        result, out = invoke(*args)
        assert result.exit_code == 0, out
    with h5py.File(part, "r") as a, h5py.File(whole, "r") as b:
        counts = {s: b[f"sections/{s}/time"].shape[0] for s in ("zeta", "alpha")}
        assert counts["zeta"] != counts["alpha"]  # a mix-up would show
        for s in ("zeta/time", "zeta/elbow/angle", "alpha/time", "alpha/shoulder/rate"):
            np.testing.assert_array_equal(a[f"sections/{s}"][:], b[f"sections/{s}"][:], s)


# -- the output guard ------------------------------------------------------------------------

def test_chunks_follow_the_run_so_a_big_model_writes_a_small_file(tmp_path):
    from mbsim.cli.run import estimated_size
    from mbsim.model.loader import load_model

    n = 100  # 600 datasets of 21 samples: 4096-row chunks made that 27 MB; stacked now
    model = tmp_path / "chain.yaml"
    model.write_text("\n".join(
        ["mbsim: 1", "name: chain", "gravity: [0, -9.807]", "bodies:"]
        + [f"  b{i}: {{mass: 1}}" for i in range(n)] + ["joints:"]
        + [f"  j{i}: {{parent: {'ground' if i == 0 else f'b{i - 1}'}, child: b{i}, "
           f"length: 1}}" for i in range(n)]
        + ["initial:"] + [f"  j{i}: {{angle: 10 deg}}" for i in range(n)]) + "\n")
    out = tmp_path / "chain.h5"
    result, text = invoke("run", model, "-o", out, "--t-end", "0.2", "-q")
    assert result.exit_code == 0, text
    with h5py.File(out, "r") as f:
        assert f["time"].shape == (21,) and f["time"].chunks == (22,)
        assert f["bodies/point_mass/position"].chunks == (22, 100, 2)  # the run's rows
    size = out.stat().st_size
    assert size < 0.5e6
    assert size < estimated_size(load_model(str(model)).with_simulation(t_end=0.2))[0] < 3 * size


def test_max_size_is_enforced_while_sections_grow(tmp_path):
    # a spinning pendulum with 60 sections: few samples, many crossings
    sections = "".join(f"  s{k}: {{joint: j, angle: {k * 0.1:.1f}, direction: increasing}}\n"
                       for k in range(60))
    model = tmp_path / "spin.yaml"
    model.write_text("mbsim: 1\nname: spin\ngravity: [0, -9.807]\nbodies: {a: {mass: 1}}\n"
                     "joints: {j: {parent: ground, child: a, length: 1}}\n"
                     "initial: {j: {angle: 0, rate: 10}}\n"
                     "simulation: {t_end: 2000, dt: 0.01}\noutput: {every: 1000}\n"
                     "sections:\n" + sections)
    out = tmp_path / "spin.h5"
    result, text = invoke("run", model, "-o", out, "--max-size", "3MB", "-q")
    assert result.exit_code == 1 and "--max-size" in text and "Traceback" not in text, text
    assert out.stat().st_size < 3e6
    with h5py.File(out, "r") as f:
        assert f.attrs["status"] == "failed" and "max-size" in f.attrs["message"]
        assert 0 < f["time"][-1] < 2000
        assert f["summary"].attrs["t_reached"] == f["time"][-1]


# -- the reader validates what it hands out -------------------------------------------------

@pytest.fixture(scope="module")
def complete(tmp_path_factory):
    out = tmp_path_factory.mktemp("done") / "dp.h5"
    result, text = invoke("run", DP, "-o", out, "--t-end", "20", "-q")
    assert result.exit_code == 0, text
    return str(out)


READER_TAMPERS = [
    ("angle is a group", lambda f: (f.__delitem__("joints/elbow/angle"),
                                    f.create_group("joints/elbow/angle"))),
    ("position strings", lambda f: _replace(f, "bodies/lower/position", np.full(
        f["bodies/lower/position"].shape, "x", dtype="S3"))),
    ("position shape", lambda f: _replace(f, "bodies/lower/position",
                                          f["bodies/lower/position"][:, 0])),
    ("energy shape", lambda f: _replace(f, "energy/total", np.zeros((f["time"].shape[0], 3)))),
    ("time bool", lambda f: _replace(f, "time", np.ones(f["time"].shape, dtype=bool))),
    ("del rate", lambda f: f.__delitem__("joints/elbow/rate")),
    ("del bodies", lambda f: f.__delitem__("bodies")),
    ("bodies dataset", lambda f: _replace(f, "bodies", np.zeros(3))),
    ("@dt text", lambda f: f.attrs.__setitem__("dt", "fast")),
    ("@every text", lambda f: f.attrs.__setitem__("every", "often")),
    ("@format_version text", lambda f: f.attrs.__setitem__("format_version", "one")),
    ("@bodies unknown", lambda f: f.attrs.__setitem__("bodies", ["upper", "ghost"])),
]
SECTION_TAMPERS = [
    ("del section time", lambda f: f.__delitem__("sections/right-to-left/time")),
    ("section is a dataset", lambda f: _replace(f, "sections/right-to-left", np.zeros(3))),
    ("sections dataset", lambda f: _replace(f, "sections", np.zeros(3))),
    ("section @angle text", lambda f: f["sections/right-to-left"].attrs.__setitem__(
        "angle", "zero")),
    ("section @joint unknown", lambda f: f["sections/right-to-left"].attrs.__setitem__(
        "record", ["knee"])),
    ("section angle strings", lambda f: _replace(f, "sections/right-to-left/elbow/angle",
                                                 np.array([b"a", b"b"]))),
]
COMMANDS = {
    "info": lambda p, o: ["info", p],
    "phase": lambda p, o: ["phase", p, "--joint", "elbow", "-o", o + ".png"],
    "energy": lambda p, o: ["energy", p, "-o", o + ".png"],
    "plot": lambda p, o: ["plot", p, "joints.elbow.angle", "-o", o + ".png"],
    "poincare": lambda p, o: ["poincare", p, "-o", o + ".png"],
    "compare": lambda p, o: ["compare", p, p, "-o", o + ".png"],
    "animate": lambda p, o: ["animate", p, "-o", o + ".gif"],
}
CASES = [(c, n, t) for c in COMMANDS for n, t in READER_TAMPERS] + \
    [(c, n, t) for c in ("info", "poincare") for n, t in SECTION_TAMPERS]


@pytest.mark.parametrize("command, name, tamper", CASES,
                         ids=[f"{c}-{n}" for c, n, _ in CASES])
def test_post_processing_refuses_a_tampered_layout(complete, tmp_path, command, name, tamper):
    path = str(tmp_path / "t.h5")
    shutil.copy(complete, path)
    with h5py.File(path, "r+") as f:
        tamper(f)
    before = sha(path)
    result, text = invoke(*COMMANDS[command](path, str(tmp_path / "out")))
    assert result.exit_code == 1, text
    assert "t.h5" in text and "Traceback" not in text, text
    assert sha(path) == before
    assert not [p for p in os.listdir(tmp_path) if p.startswith("out")]
