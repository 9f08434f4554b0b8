"""Hostile input: random YAML, mutated models and random bytes never crash or hang mbsim.

Every case must end in a clean exit (0, 1 or 2 from click) without a traceback, within the
hypothesis deadline of one second.
"""
from __future__ import annotations

import os
import random
import string

import pytest
import yaml
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mbsim.cli.main import cli

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MODELS = sorted(os.path.join(ROOT, "models", n) for n in os.listdir(os.path.join(ROOT, "models"))
                if n.endswith(".yaml"))
TEXTS = [open(p, encoding="utf-8").read() for p in MODELS]
FUZZ = settings(max_examples=60, deadline=1000,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])


@pytest.fixture(scope="module", autouse=True)
def _warm_kernels(tmp_path_factory):
    """Load the compiled kernels once, so the per-case deadline measures the case."""
    out = tmp_path_factory.mktemp("warm") / "w.h5"
    assert _invoke("run", MODELS[0], "-o", str(out), "--t-end", "0.05", "-q").exit_code == 0


def _clean(result) -> None:
    """Exit 0/1/2 with no exception escaping and no traceback printed."""
    assert result.exit_code in (0, 1, 2), (result.exit_code, result.output)
    if result.exception is not None:
        assert isinstance(result.exception, SystemExit), repr(result.exception)
    assert "Traceback" not in result.output


def _invoke(*args):
    return CliRunner().invoke(cli, list(args), catch_exceptions=True)


# -- random YAML documents -------------------------------------------------------------------
KEYS = st.sampled_from(["mbsim", "name", "bodies", "joints", "initial", "simulation", "mass",
                        "length", "parent", "child", "at", "angle", "rate", "t_end", "dt",
                        "sections", "joint", "record", "gravity", "ground", "upper", "x"])
SCALARS = st.one_of(st.none(), st.booleans(), st.integers(-10 ** 6, 10 ** 6),
                    st.floats(allow_nan=True, allow_infinity=True),
                    st.text(max_size=12), st.sampled_from(["30 deg", "1e-300 m", "-1 kg",
                                                           "ground", "nan", "1e400"]))
DOCS = st.recursive(SCALARS, lambda kids: st.one_of(st.lists(kids, max_size=4),
                                                    st.dictionaries(KEYS, kids, max_size=5)),
                    max_leaves=25)


@FUZZ
@given(doc=DOCS)
def test_random_yaml_documents(tmp_path_factory, doc):
    path = tmp_path_factory.mktemp("fz") / "doc.yaml"
    path.write_text(yaml.safe_dump(doc, allow_unicode=True), encoding="utf-8")
    _clean(_invoke("validate", str(path)))


# -- mutations of the models -------------------------------------------------------------
def _mutate(text: str, rng: random.Random) -> str:
    lines = text.split("\n")
    for _ in range(rng.randint(1, 4)):
        op = rng.randrange(6)
        i = rng.randrange(len(lines))
        if op == 0:
            del lines[i]
        elif op == 1:
            lines.insert(i, lines[rng.randrange(len(lines))])
        elif op == 2 and lines[i]:
            j = rng.randrange(len(lines[i]))
            lines[i] = lines[i][:j] + rng.choice(string.printable) + lines[i][j + 1:]
        elif op == 3:
            lines[i] = lines[i].replace(rng.choice("0123456789"), rng.choice(
                ["-1", "0", "1e308", ".nan", "'x'", "[1, 2]", "{}", "1e-320"]))
        elif op == 4:
            lines[i] = "\t" + lines[i]
        else:
            lines[i] = lines[i].replace(": ", ": &a ", 1) + " *a"
    return "\n".join(lines)


@FUZZ
@given(which=st.integers(0, len(TEXTS) - 1), seed=st.integers(0, 2 ** 32 - 1))
def test_mutated_models_validate_or_fail_cleanly(tmp_path_factory, which, seed):
    text = _mutate(TEXTS[which], random.Random(seed))
    path = tmp_path_factory.mktemp("fz") / "mutant.yaml"
    path.write_text(text, encoding="utf-8")
    result = _invoke("validate", str(path))
    _clean(result)
    if result.exit_code == 0:  # a valid mutant must also run (briefly) without a traceback
        out = path.with_suffix(".h5")
        _clean(_invoke("run", str(path), "-o", str(out), "--t-end", "0.05", "--dt", "0.01",
                       "-q", "--force"))


# -- random bytes as a results file -----------------------------------------------------------
RESULT_COMMANDS = [["info"], ["poincare"], ["phase", "--joint", "elbow"], ["energy"],
                   ["plot", "{f}", "joints.elbow.angle"], ["compare", "{f}", "{f}"],
                   ["animate", "{f}", "-o", "{out}"]]


@FUZZ
@given(data=st.binary(max_size=4096), cmd=st.sampled_from(RESULT_COMMANDS),
       hdf5_header=st.booleans())
def test_random_bytes_as_a_results_file(tmp_path_factory, data, cmd, hdf5_header):
    d = tmp_path_factory.mktemp("fz")
    f = d / "junk.h5"
    # half the cases start with HDF5's signature, so the HDF5 library itself is exercised
    f.write_bytes((b"\x89HDF\r\n\x1a\n" if hdf5_header else b"") + data)
    args = [a.format(f=f, out=d / "a.gif") for a in cmd]
    if "{f}" not in " ".join(cmd):
        args.insert(1, str(f))
    result = _invoke(*args)
    _clean(result)
    assert result.exit_code != 0


@FUZZ
@given(cut=st.floats(0.05, 0.95))
def test_truncated_results_files(tmp_path_factory, cut):
    d = tmp_path_factory.mktemp("fz")
    full = d / "full.h5"
    assert _invoke("run", MODELS[0], "-o", str(full), "--t-end", "2", "-q").exit_code == 0
    data = full.read_bytes()
    part = d / "part.h5"
    part.write_bytes(data[: int(cut * len(data))])
    for cmd in (["info", str(part)], ["energy", str(part), "-o", str(d / "e.png")]):
        _clean(_invoke(*cmd))
