"""Run the hostile corpus (:mod:`tests.hostile_corpus`): every case exits as stated, says
what is wrong, prints no traceback and leaves every file it was not asked to write as it was.
"""
from __future__ import annotations

import hashlib
import os
import re
import shutil
import signal

import pytest
from click.testing import CliRunner

from mbsim.cli.main import cli

from hostile_corpus import BASE_TEXT, PRECIOUS, all_cases

CASES = all_cases()
CASE_SECONDS = int(os.environ.get("MBSIM_CASE_SECONDS", "60"))  # longer: hung (a FIFO read)


def test_the_corpus_is_large():
    assert len(CASES) >= 800, len(CASES)


@pytest.fixture(scope="module")
def stock(tmp_path_factory):
    """The files every case starts with: a model, two finished results, precious files."""
    folder = tmp_path_factory.mktemp("stock")
    (folder / "model.yaml").write_text(BASE_TEXT, encoding="utf-8")
    old = os.getcwd()
    os.chdir(folder)
    try:
        for name in ("good.h5", "other.h5"):
            r = CliRunner().invoke(cli, ["run", "model.yaml", "-o", name, "-q"])
            assert r.exit_code == 0, r.output
    finally:
        os.chdir(old)
    for name in PRECIOUS:
        (folder / name).write_bytes(b"precious " + name.encode())
    return folder


def _snapshot(folder) -> dict:
    """Path -> sha256 (or what the path is) of everything below ``folder``."""
    out = {}
    for root, dirs, files in os.walk(folder):
        for name in dirs + files:
            p = os.path.join(root, name)
            rel = os.path.relpath(p, folder)
            if os.path.islink(p):
                out[rel] = "link:" + os.readlink(p)
            elif os.path.isdir(p):
                out[rel] = "dir"
            elif os.path.isfile(p):
                with open(p, "rb") as fh:
                    out[rel] = hashlib.sha256(fh.read()).hexdigest()
            else:
                out[rel] = "special"
    return out


class _Hung(BaseException):  # not an Exception: code that catches those must not swallow it
    pass


def _alarm(signum, frame):
    raise _Hung(f"the case ran longer than {CASE_SECONDS} s")


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_hostile(case, stock, tmp_path):
    folder = tmp_path / "work"
    shutil.copytree(stock, folder, symlinks=True)
    for name, content in case.files.items():
        mode = "wb" if isinstance(content, bytes) else "w"
        with open(folder / name, mode, **({} if mode == "wb" else {"encoding": "utf-8",
                                                                   "newline": ""})) as fh:
            fh.write(content)
    if case.setup is not None:
        case.setup(str(folder))
    before = _snapshot(folder)
    old = os.getcwd()
    os.chdir(folder)
    previous = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(CASE_SECONDS)
    try:
        result = CliRunner().invoke(cli, list(case.argv), catch_exceptions=True)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
        os.chdir(old)
    output = result.output
    assert "Traceback" not in output, output
    if result.exception is not None:
        assert isinstance(result.exception, SystemExit), (
            f"{type(result.exception).__name__}: {result.exception}\n{output}")
    assert result.exit_code in case.exit, (result.exit_code, output)
    assert re.search(case.match, output, re.S | re.M), (case.match, output)
    after = _snapshot(folder)
    for path, digest in before.items():
        if path in case.writes:
            continue
        assert after.get(path) == digest, f"{path} changed or vanished\n{output}"
    new = set(after) - set(before) - set(case.writes)
    if not case.new_files_ok:
        assert not new, f"files appeared: {sorted(new)}\n{output}"
