"""The hostile corpus: command lines and files an adversarial user would try.

Each :class:`Case` is one command line run in a folder of its own. The folder holds a valid
mechanism file (``model.yaml``), a finished results file (``good.h5``), a precious file of
every kind a command writes (``keep.png``, ``keep.csv``, ``keep.gif``, ``keep.yaml``) and
whatever the case adds. A case states

* the exit code (or the few codes it may end with, where both are right: a usage error
  from click is 2, a refusal by mbsim 1),
* a regular expression the output must match: the message names the problem,
* which files the command may write. Every other file in the folder, and every file that
  was there, must be byte-identical afterwards (nothing lost), and no traceback may show.

The cases are generated from tables below (key kinds and hostile values, option types,
tamperings of results files), so that adding a key or an option adds its cases.
"""
from __future__ import annotations

import copy
import os
import re
import shutil
from dataclasses import dataclass, field
from typing import Callable, Optional, Sequence

import yaml

NAN, INF = float("nan"), float("inf")

BASE = {
    "mbsim": 1,
    "name": "hostile",
    "gravity": [0, -9.807],
    "bodies": {"upper": {"mass": 2}, "lower": {"mass": 1}},
    "joints": {"shoulder": {"parent": "ground", "at": [0, 0], "child": "upper", "length": 5},
               "elbow": {"parent": "upper", "child": "lower", "length": 2}},
    "initial": {"shoulder": {"angle": 0.5, "rate": 0}, "elbow": {"angle": 0.5, "rate": 0}},
    "simulation": {"t_start": 0, "t_end": 0.05, "dt": 0.01, "tolerance": 1.0e-10,
                   "max_iterations": 20},
    "output": {"every": 1},
    "sections": {"s": {"joint": "shoulder", "angle": 0, "direction": "decreasing",
                       "record": ["elbow"]}},
}
BASE_TEXT = yaml.safe_dump(BASE, sort_keys=False)

PRECIOUS = ("keep.png", "keep.csv", "keep.gif", "keep.yaml", "keep.h5")


@dataclass
class Case:
    """One hostile command line. ``argv`` may name files the setup puts in the folder."""

    id: str
    argv: Sequence[str]
    exit: tuple  # the exit codes that are right
    match: str  # regex the output must match
    files: dict = field(default_factory=dict)  # name -> text or bytes, written first
    setup: Optional[Callable] = None  # setup(folder), after files (links, FIFOs, tampering)
    writes: tuple = ()  # names the command may create or change
    new_files_ok: bool = False  # any *new* file may appear (a successful figure command)


def _set(doc, path, value):
    d = doc
    for k in path[:-1]:
        d = d[k]
    if value is _DELETE:
        del d[path[-1]]
    else:
        d[path[-1]] = value


_DELETE = object()


def _dotted(path) -> str:
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def mutated(path, value) -> str:
    doc = copy.deepcopy(BASE)
    _set(doc, path, value)
    return yaml.safe_dump(doc, sort_keys=False, allow_unicode=True)


# -- 1. every key of a mechanism file, with values of the wrong kind ------------------------
# Values wrong for every numeric key: not a number, not finite, not representable in float64.
NOT_A_NUMBER = [NAN, INF, -INF, "abc", "", [], {}, None, True, 10 ** 400, -(10 ** 400),
                "1e400", "nan", "inf", ".nan", "1 furlong", "2 kg kg", [1, 2], "١٢"]
POSITIVE_BAD = [-1, 0, -1e-300, 0.0]
INTEGER_BAD = [0, -1, 2.5, 2 ** 63, 10 ** 30, "3 kg", 1e300]
REAL_OK = [-1, 0, 1e-300, -0.75]

POSITIVE_KEYS = [("bodies", "upper", "mass"), ("bodies", "lower", "mass"),
                 ("joints", "shoulder", "length"), ("joints", "elbow", "length"),
                 ("simulation", "dt"), ("simulation", "tolerance")]
REAL_KEYS = [("initial", "shoulder", "angle"), ("initial", "shoulder", "rate"),
             ("initial", "elbow", "angle"), ("initial", "elbow", "rate"),
             ("sections", "s", "angle"), ("gravity", 0), ("gravity", 1),
             ("joints", "shoulder", "at", 0), ("joints", "shoulder", "at", 1)]
INTEGER_KEYS = [("simulation", "max_iterations"), ("output", "every")]
VECTOR_KEYS = [("gravity",), ("joints", "shoulder", "at")]
VECTOR_BAD = [[1], [1, 2, 3], ["a", "b"], [NAN, 0], "0, 0", {"x": 0, "y": 0}, 5, None]
TIME_KEYS_BAD = {("simulation", "t_end"): NOT_A_NUMBER + [-1, 0, 1e-300, 1e308, 1e20],
                 ("simulation", "t_start"): NOT_A_NUMBER + [0.05, 1, 1e17, -1e308]}
STRING_KEYS_BAD = {
    ("mbsim",): [2, 0, "1", None, 1.5, "one"],
    ("name",): ["", "a/b", "x" * 300, None, 5, ["a"], "a b", "\x1b"],
    ("joints", "elbow", "parent"): ["nope", "lower", "elbow", "", None, 3, ["upper"]],
    ("joints", "elbow", "child"): ["nope", "upper", "ground", "", None, 3],
    ("joints", "shoulder", "parent"): ["nope", "lower", "", None],
    ("sections", "s", "joint"): ["nope", "", None, 3, ["shoulder"], "upper"],
    ("sections", "s", "direction"): ["down", "", None, 1, "Decreasing"],
    ("sections", "s", "record"): [["nope"], "elbow", [3], [None], {}, ["elbow", "elbow"]],
    ("bodies", "upper", "type"): ["rigid", "", None, 3],
    ("joints", "shoulder", "type"): ["slider", "", None, 3],
    ("space",): ["spatial", "3d", "", None],
    ("bodies",): [{}, [], None, "upper", {"upper": None}],
    ("joints",): [{}, [], None, "shoulder"],
    ("initial",): [[], "x", 3, {"nope": {"angle": 0}}, {"shoulder": None}],
    ("simulation",): [[], "x", 3],
    ("output",): [[], "x", 3, {"stride": 2}],
    ("sections",): [[], "x", 3, {"s": None}],
}
REQUIRED = [("mbsim",), ("name",), ("bodies",), ("joints",), ("bodies", "upper", "mass"),
            ("joints", "elbow", "parent"), ("joints", "elbow", "child"),
            ("joints", "elbow", "length"), ("sections", "s", "joint")]


def _where(path) -> str:
    """The message must place the problem: FILE:LINE:COL and the key (or its parent)."""
    parent = _dotted(path[:-1]) if len(path) > 1 else ""
    key = re.escape(_dotted(path))
    return rf"model\.yaml:\d+:\d+: ({key}|{re.escape(parent)}\S*)" if parent else \
        rf"model\.yaml:\d+(:\d+)?: "


def _model_cases(tag, path, value, bad: bool):
    """A mutated model through validate and run (and run writes nothing when it is bad)."""
    text = mutated(path, value)
    files = {"model.yaml": text}
    cid = f"{tag}:{_dotted(path)}={value!r}"[:120]
    if bad:
        yield Case(f"validate {cid}", ["validate", "model.yaml"], (1,), _where(path), files)
        yield Case(f"run {cid}", ["run", "model.yaml", "-o", "out.h5", "-q"], (1,),
                   _where(path), files)
    else:
        yield Case(f"validate {cid}", ["validate", "model.yaml"], (0,), r"ok", files)


def model_key_cases():
    for path in POSITIVE_KEYS:
        for v in NOT_A_NUMBER + POSITIVE_BAD:
            yield from _model_cases("positive", path, v, True)
    for path in REAL_KEYS:
        for v in NOT_A_NUMBER:
            yield from _model_cases("real", path, v, True)
        for v in REAL_OK:
            yield from _model_cases("real-ok", path, v, False)
    for path in INTEGER_KEYS:
        for v in NOT_A_NUMBER + INTEGER_BAD:
            if isinstance(v, str) and v.strip().lstrip("-").isdigit():
                continue
            yield from _model_cases("integer", path, v, True)
    for path in VECTOR_KEYS:
        for v in VECTOR_BAD:
            yield from _model_cases("vector", path, v, True)
    for path, values in TIME_KEYS_BAD.items():
        for v in values:
            yield from _model_cases("time", path, v, True)
    for path, values in STRING_KEYS_BAD.items():
        for v in values:
            yield from _model_cases("string", path, v, True)
    for path in REQUIRED:
        yield from _model_cases("missing", path, _DELETE, True)


# -- 2. files that are not mechanism files ---------------------------------------------------
def _fifo(folder):
    os.mkfifo(os.path.join(folder, "pipe.yaml"))


def _dir(folder):
    os.mkdir(os.path.join(folder, "adir.yaml"))


def _symlink_model(folder):
    os.symlink("model.yaml", os.path.join(folder, "link.yaml"))


def _chain(n: int) -> str:
    lines = ["mbsim: 1", f"name: chain{n}", "gravity: [0, -9.807]", "bodies:"]
    lines += [f"  b{i}: {{mass: 1}}" for i in range(n)]
    lines += ["joints:"]
    lines += [f"  j{i}: {{parent: {'ground' if i == 0 else f'b{i - 1}'}, child: b{i}, "
              f"length: 0.1}}" for i in range(n)]
    lines += ["simulation: {t_end: 0.02, dt: 0.01}"]
    return "\n".join(lines) + "\n"


BOMB = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{c}: &{c} [*{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}]\n"
    for p, c in zip("abcdefgh", "bcdefghi"))

# (id, name, content or None, setup, expected exit, regex)
BAD_TEXTS = [
    ("empty", "x.yaml", "", None, 1, r"x\.yaml"),
    ("comment only", "x.yaml", "# nothing\n", None, 1, r"x\.yaml"),
    ("top-level list", "x.yaml", "[1, 2]\n", None, 1, r"x\.yaml:1"),
    ("top-level string", "x.yaml", "just words\n", None, 1, r"x\.yaml:1"),
    ("unclosed brace", "x.yaml", "mbsim: 1\nbodies: {a: 1\n", None, 1, r"x\.yaml:\d+:\d+"),
    ("unclosed list", "x.yaml", "a: [\n", None, 1, r"x\.yaml:\d+:\d+"),
    ("tab indent", "x.yaml", "mbsim: 1\nbodies:\n\tupper: {mass: 1}\n", None, 1,
     r"x\.yaml:3:\d+"),
    ("nested lists 600", "x.yaml", "a: " + "[" * 600 + "]" * 600 + "\n", None, 1,
     r"x\.yaml:1:\d+: .*(nest|deep)"),
    ("nested maps 600", "x.yaml", "a: " + "{b: " * 600 + "1" + "}" * 600 + "\n", None, 1,
     r"x\.yaml:1:\d+: .*(nest|deep)"),
    ("unclosed nesting 2000", "x.yaml", "[" * 2000, None, 1, r"x\.yaml:1:\d+"),
    ("alias bomb", "x.yaml", BOMB, None, 1, r"x\.yaml:\d+:\d+: .*alias"),
    ("python object", "x.yaml", "!!python/object/apply:os.system ['echo pwned']\n", None, 1,
     r"x\.yaml:1:\d+"),
    ("python name tag", "x.yaml", BASE_TEXT.replace("name: hostile",
                                                    "name: !!python/name:os.system"),
     None, 1, r"x\.yaml:\d+:\d+"),
    ("binary tag", "x.yaml", "mbsim: !!binary aGVsbG8=\n", None, 1, r"x\.yaml:1:\d+"),
    ("NUL byte", "x.yaml", BASE_TEXT.replace("hostile", "host\x00ile"), None, 1,
     r"x\.yaml:\d+:\d+"),
    ("ESC byte", "x.yaml", BASE_TEXT.replace("hostile", "host\x1bile"), None, 1,
     r"x\.yaml:\d+:\d+"),
    ("bell byte", "x.yaml", "mbsim: 1\x07\n", None, 1, r"x\.yaml:\d+:\d+"),
    ("latin-1 bytes", "x.yaml", BASE_TEXT.replace("hostile", "h\u00e9").encode("latin-1"),
     None, 1, r"x\.yaml.*(UTF-8|utf-8)"),
    ("UTF-16", "x.yaml", BASE_TEXT.encode("utf-16"), None, 1, r"x\.yaml"),
    ("random bytes", "x.yaml", bytes(range(256)) * 4, None, 1, r"x\.yaml"),
    ("duplicate key", "x.yaml", BASE_TEXT + "bodies: {a: {mass: 1}}\n", None, 1,
     r"x\.yaml:\d+:\d+: .*(duplicate|twice|again)"),
    ("long line", "x.yaml", "name: " + "a" * 2_000_000 + "\n", None, 1, r"x\.yaml"),
    ("two documents", "x.yaml", BASE_TEXT + "---\n" + BASE_TEXT, None, 1,
     r"x\.yaml:\d+(:\d+)?: .*document"),
    ("list key", "x.yaml", "? [a, b]\n: 1\n", None, 1, r"x\.yaml:1:\d+"),
    ("int key", "x.yaml", BASE_TEXT + "1: 2\n", None, 1, r"x\.yaml:\d+:\d+"),
    ("null key", "x.yaml", BASE_TEXT + "~: 2\n", None, 1, r"x\.yaml:\d+:\d+"),
    ("unknown top key", "x.yaml", BASE_TEXT + "gravty: [0, -9.8]\n", None, 1,
     r"x\.yaml:\d+:\d+: gravty: .*gravity"),
    ("format 99", "x.yaml", BASE_TEXT.replace("mbsim: 1", "mbsim: 99"), None, 1,
     r"x\.yaml:1:\d+: mbsim"),
    ("FIFO", "pipe.yaml", None, _fifo, 1, r"pipe\.yaml.*(regular|FIFO|pipe)"),
    # validate reads any path it is given; the other commands' click.Path refuses a folder
    ("directory", "adir.yaml", None, _dir, None, r"adir\.yaml"),
    ("missing", "nothere.yaml", None, None, 1, r"nothere\.yaml"),
    ("/dev/zero", "/dev/zero", None, None, 1, r"/dev/zero"),
    ("/dev/urandom", "/dev/urandom", None, None, 1, r"/dev/urandom"),
    ("/dev/null", "/dev/null", None, None, 1, r"/dev/null"),
]

GOOD_TEXTS = [
    ("CRLF", "x.yaml", BASE_TEXT.replace("\n", "\r\n"), None),
    ("BOM", "x.yaml", "\ufeff" + BASE_TEXT, None),
    ("symlinked model", "link.yaml", None, _symlink_model),
    ("chain of 2000 links", "x.yaml", _chain(2000), None),
    ("small anchors", "x.yaml", BASE_TEXT.replace("{mass: 2}", "&m {mass: 2}").replace(
        "{mass: 1}", "*m"), None),
]


def file_cases():
    for cid, name, content, setup, code, rx in BAD_TEXTS:
        files = {} if content is None else {name: content}
        for argv in (["validate", name], ["run", name, "-o", "out.h5", "-q"], ["graph", name],
                     ["study", name, "--dt", "0.01", "-q"]):
            codes = ((1,) if argv[0] == "validate" else (2,)) if code is None else (code,)
            yield Case(f"text {cid}: {argv[0]}", argv, codes, rx, files, setup)
    for cid, name, content, setup in GOOD_TEXTS:
        files = {} if content is None else {name: content}
        yield Case(f"text ok {cid}: validate", ["validate", name], (0,), r"ok", files, setup)
    yield Case("text ok symlinked model: run", ["run", "link.yaml", "-o", "out.h5", "-q"],
               (0,), r"^$", {}, _symlink_model, writes=("out.h5",))


# -- 3. command-line values ------------------------------------------------------------------
ALWAYS_BAD_FLOATS = ["nan", "inf", "-inf", "abc", "", "1e400", "0x10", "1,5"]


def _option_cases(prefix, option, values, code, rx=None, writes=(), new_ok=False):
    for v in values:
        argv = [a.replace("{V}", v) for a in prefix] if "{V}" in " ".join(prefix) \
            else list(prefix) + [option, v]
        yield Case(f"option {argv[0]} {option} {v!r}", argv, code,
                   rx or re.escape(option), writes=writes, new_files_ok=new_ok)


RUN = ["run", "model.yaml", "-o", "out.h5", "-q"]
STUDY = ["study", "model.yaml", "-q", "--repeats", "1"]


def option_cases():
    for opt in ("--t-end", "--dt", "--tolerance"):
        yield from _option_cases(RUN, opt, ALWAYS_BAD_FLOATS + ["-1", "0"], (2,))
    yield from _option_cases(RUN + ["--method", "reference"], "--rtol",
                             ALWAYS_BAD_FLOATS + ["-1", "0", "1e-300", "1", "10"], (2,))
    yield from _option_cases(RUN, "--every", ["0", "-1", "2.5", "nan", str(2 ** 63),
                                              str(10 ** 30), "abc"], (2,))
    yield from _option_cases(RUN, "--max-size", ["0", "-1", "abc", "nan", "inf", "5 furlongs",
                                                 "1e400GB"], (2,))
    yield from _option_cases(RUN, "--method", ["ode", "", "HWP"], (2,))
    yield from _option_cases(RUN, "--integrator", ["rk4", ""], (2,))
    # step counts beyond any run: refused before any work (usage or mbsim refusal)
    for opt, v in (("--t-end", "1e308"), ("--dt", "1e-300"), ("--dt", "5e-324"),
                   ("--t-end", "1e17")):
        yield from _option_cases(RUN, opt, [v], (2,), r"steps")
    for opt in ("--dt", "--tolerance", "--rtol"):
        # "1,5" is a list of two values here, not a decimal comma
        bad = [v for v in ALWAYS_BAD_FLOATS if v != "1,5"]
        yield from _option_cases(STUDY, opt, bad + ["-1", "0", "0.01,nan",
                                                                  "0.01,,0.02", "0.01,-1"],
                                 (2,))
    yield from _option_cases(STUDY, "--t-end", ALWAYS_BAD_FLOATS + ["-1", "0"], (2,))
    yield from _option_cases(STUDY, "--t-end", ["1e308"], (2,), r"steps")
    yield from _option_cases(STUDY, "--dt", ["1e-300"], (2,), r"steps")
    yield from _option_cases(STUDY, "--repeats", ["0", "-1", str(2 ** 70), "abc"], (2,))
    yield from _option_cases(STUDY, "--method", ["ode", "hwp,ode", ""], (2,))
    for cmd in (["phase", "good.h5"], ["energy", "good.h5"], ["compare", "good.h5", "good.h5"],
                ["plot", "good.h5", "joints.elbow.angle"], ["poincare", "good.h5"],
                ["animate", "good.h5", "-o", "a.gif"]):
        for opt in ("--from", "--until"):
            if cmd[0] == "poincare":
                continue
            yield from _option_cases(cmd, opt, ALWAYS_BAD_FLOATS, (2,))
    yield from _option_cases(["phase", "good.h5"], "--from", ["10", "1e300"], (2,),
                             r"window|--from")
    yield from _option_cases(["compare", "good.h5", "good.h5", "-o", "c.png"], "--window",
                             ALWAYS_BAD_FLOATS + ["0", "-1", "1e-300"], (2,))
    yield from _option_cases(["poincare", "good.h5"], "--when",
                             ["shoulder=nan", "shoulder=inf", "shoulder=-inf",
                              "shoulder=", "=0", "shoulder=0:sideways", "shoulder=abc",
                              "shoulder=1e400"], (2,), r"--when")
    yield from _option_cases(["poincare", "good.h5"], "--when", ["nope=0"], (1,),
                             r"no joint or body 'nope'")
    yield from _option_cases(["poincare", "good.h5"], "--section", ["nope", ""], (1,),
                             r"nope|section")
    yield from _option_cases(["phase", "good.h5"], "--joint", ["nope", "", "upper"], (1,),
                             r"joint")
    yield from _option_cases(["plot", "good.h5", "{V}"], "dataset",
                             ["nope", "bodies.nope.position", "bodies", "",
                              "joints.elbow.angle.x", "time.x", "..", "/etc/passwd"], (1,),
                             r"dataset|no |not ")
    anim = ["animate", "good.h5", "-o", "a.gif"]
    yield from _option_cases(anim, "--speed", ALWAYS_BAD_FLOATS + ["0", "-1"], (2,))
    yield from _option_cases(anim, "--trace", ALWAYS_BAD_FLOATS + ["-1"], (2,))
    for opt in ("--fps", "--max-frames", "--dpi"):
        yield from _option_cases(anim, opt, ["0", "-1", str(2 ** 70), "abc", "nan"], (2,))
    new = ["new", "chain", "-o", "new.yaml"]
    yield from _option_cases(new, "--links", ["0", "-1", str(2 ** 70), "abc", "2.5"], (2,))
    for opt in ("--mass", "--length"):
        yield from _option_cases(new, opt, ALWAYS_BAD_FLOATS + ["-1", "0", "1e309",
                                                                "5 furlongs"], (2,))
    # "1,5" is a list of an angle per joint here (the chain has 2 joints by default)
    yield from _option_cases(new, "--angle", [v for v in ALWAYS_BAD_FLOATS if v != "1,5"]
                             + ["1e309", "5 kg", "0.1,nan", "0.1,,0.2", "1,2,3", "0.1,"],
                             (2,))


# -- 4. outputs: nothing existing is overwritten, an input is never an output ------------------
def _link(src, dst, hard=False):
    def setup(folder):
        (os.link if hard else os.symlink)(os.path.join(folder, src) if hard else src,
                                          os.path.join(folder, dst))
    return setup


# (command prefix, output option, extension, the command's inputs)
WRITERS = [
    (["run", "model.yaml", "-q"], "-o", ".h5", ["model.yaml"]),
    (["new", "chain"], "-o", ".yaml", []),
    (["poincare", "good.h5"], "-o", ".png", ["good.h5"]),
    (["poincare", "good.h5", "-o", "p.png"], "--csv", ".csv", ["good.h5"]),
    (["phase", "good.h5"], "-o", ".png", ["good.h5"]),
    (["phase", "good.h5", "-o", "p.png"], "--csv", ".csv", ["good.h5"]),
    (["energy", "good.h5"], "-o", ".png", ["good.h5"]),
    (["compare", "good.h5", "other.h5"], "-o", ".png", ["good.h5", "other.h5"]),
    (["plot", "good.h5", "joints.elbow.angle"], "-o", ".png", ["good.h5"]),
    (["animate", "good.h5"], "-o", ".gif", ["good.h5"]),
    (["study", "model.yaml", "-q", "--repeats", "1"], "-o", ".csv", ["model.yaml"]),
    (["study", "model.yaml", "-q", "--repeats", "1"], "--plot", ".png", ["model.yaml"]),
]
EXISTS = r"exists.*--force|--force.*exists"
IS_INPUT = r"(input|same file|is one of|read from)"
NOT_WRITABLE = r"(regular file|cannot write|not a file|device|directory|too long|no such)"


def output_cases():
    for prefix, opt, ext, inputs in WRITERS:
        tag = f"output {prefix[0]} {opt}"
        keep = "keep" + ext
        # an image's name must end in its format first (a usage error, 2); then the
        # refusals of mbsim (1)
        image = ext in (".png", ".gif")
        yield Case(f"{tag} exists", prefix + [opt, keep], (1,), EXISTS)
        for inp in inputs:
            yield Case(f"{tag} is its input {inp}", prefix + [opt, inp, "--force"],
                       (2,) if image else (1,), "must end in" if image else IS_INPUT)
            yield Case(f"{tag} symlink to input {inp}", prefix + [opt, "link" + ext, "--force"],
                       (1,), IS_INPUT, setup=_link(inp, "link" + ext))
            yield Case(f"{tag} hard link to input {inp}",
                       prefix + [opt, "hard" + ext, "--force"], (1,), IS_INPUT,
                       setup=_link(inp, "hard" + ext, hard=True))
        for target in ("/dev/full", "/dev/null"):
            yield Case(f"{tag} {target}", prefix + [opt, target, "--force"],
                       (2,) if image else (1,), "must end in" if image else NOT_WRITABLE)
        yield Case(f"{tag} name too long", prefix + [opt, "x" * 300 + ext], (1,),
                   r"too long|255")
        yield Case(f"{tag} no such folder", prefix + [opt, "nowhere/x" + ext], (1,),
                   NOT_WRITABLE)
        yield Case(f"{tag} a folder", prefix + [opt, "adir" + ext, "--force"], (2,),
                   NOT_WRITABLE + "|directory|folder", setup=lambda d, e=ext: os.mkdir(
                       os.path.join(d, "adir" + e)))
    yield Case("output poincare -o and --csv the same file",
               ["poincare", "good.h5", "-o", "same.png", "--csv", "same.png"], (1,),
               r"same")
    yield Case("output run -o model with --force", ["run", "model.yaml", "-o", "model.yaml",
                                                    "--force", "-q"], (1,), IS_INPUT)
    yield Case("output run -o a .yaml file", ["run", "model.yaml", "-o", "keep.yaml",
                                              "--force", "-q"], (2,), r"ends in \.yaml.*\.h5")
    yield Case("output run default name too long",
               ["run", "long.yaml", "-q"], (1,), r"long\.yaml:\d+:\d+: name: .*more than 100",
               files={"long.yaml": mutated(("name",), "n" * 250)})


# -- 5. results files that are not what they claim -------------------------------------------
def _tamper(fn):
    """A setup that changes good.h5 in place with h5py."""
    def setup(folder):
        import h5py

        with h5py.File(os.path.join(folder, "good.h5"), "r+") as f:
            fn(f)
    return setup


def _truncate(fraction):
    def setup(folder):
        p = os.path.join(folder, "good.h5")
        size = os.path.getsize(p)
        with open(p, "r+b") as fh:
            fh.truncate(int(size * fraction))
    return setup


def _replace_with(content: bytes):
    def setup(folder):
        with open(os.path.join(folder, "good.h5"), "wb") as fh:
            fh.write(content)
    return setup


def _zero_samples(f):
    def visit(name, obj):
        import h5py
        if isinstance(obj, h5py.Dataset) and obj.maxshape and obj.maxshape[0] is None:
            obj.resize(0, axis=0)
    f.visititems(visit)


def _one_sample(f):
    def visit(name, obj):
        import h5py
        if isinstance(obj, h5py.Dataset) and obj.maxshape and obj.maxshape[0] is None \
                and not name.startswith("sections"):
            obj.resize(1, axis=0)
    f.visititems(visit)


def _group_for(path):
    def fn(f):
        del f[path]
        f.create_group(path)
    return fn


def _strings_for(path):
    def fn(f):
        n = f[path].shape[0]
        del f[path]
        f.create_dataset(path, data=["x"] * n)
    return fn


def _reshape(path):
    def fn(f):
        n = f[path].shape[0]
        del f[path]
        f.create_dataset(path, data=[[0.0, 1.0, 2.0]] * n)
    return fn


def _delete(path):
    def fn(f):
        del f[path]
    return fn


def _attr(name, value):
    def fn(f):
        if value is _DELETE:
            del f.attrs[name]
        else:
            f.attrs[name] = value
    return fn


TAMPERS = [
    ("empty file", _replace_with(b""), r"good\.h5"),
    ("random bytes", _replace_with(bytes(range(256)) * 64), r"good\.h5"),
    ("a YAML file", _replace_with(BASE_TEXT.encode()), r"good\.h5"),
    ("truncated to half", _truncate(0.5), r"good\.h5"),
    ("truncated to 1 KB", _truncate(0.01), r"good\.h5"),
    ("format attr", _tamper(_attr("format", "netcdf")), r"good\.h5.*mbsim"),
    ("format attr deleted", _tamper(_attr("format", _DELETE)), r"good\.h5.*mbsim"),
    ("format_version 99", _tamper(_attr("format_version", 99)), r"good\.h5.*version"),
    ("time deleted", _tamper(_delete("time")), r"good\.h5.*time"),
    ("time as group", _tamper(_group_for("time")), r"good\.h5.*time"),
    ("bodies deleted", _tamper(_delete("bodies")), r"good\.h5.*bodies"),
    ("position as group", _tamper(_group_for("bodies/lower/position")),
     r"good\.h5.*bodies/lower/position"),
    ("position as strings", _tamper(_strings_for("bodies/lower/position")),
     r"good\.h5.*bodies/lower/position"),
    ("position wrong shape", _tamper(_reshape("bodies/lower/position")),
     r"good\.h5.*bodies/lower/position"),
    ("angle as strings", _tamper(_strings_for("joints/elbow/angle")),
     r"good\.h5.*joints/elbow/angle"),
    ("joints deleted", _tamper(_delete("joints")), r"good\.h5.*joints"),
    ("energy deleted", _tamper(_delete("energy")), r"good\.h5.*energy"),
    ("section time deleted", _tamper(_delete("sections/s/time")),
     r"good\.h5.*sections/s"),
    ("joints attr deleted", _tamper(_attr("joints", _DELETE)), r"good\.h5.*joints"),
    ("bodies attr wrong", _tamper(_attr("bodies", ["nobody"])), r"good\.h5.*(nobody|bodies)"),
]

POST = [
    ("info", ["info", "good.h5"]),
    ("phase", ["phase", "good.h5", "-o", "p.png"]),
    ("energy", ["energy", "good.h5", "-o", "e.png"]),
    ("plot", ["plot", "good.h5", "joints.elbow.angle", "bodies.lower.position", "-o", "q.png"]),
    ("poincare", ["poincare", "good.h5", "-o", "m.png"]),
    ("compare", ["compare", "good.h5", "other.h5"]),
    ("animate", ["animate", "good.h5", "-o", "a.gif"]),
    ("resume", ["run", "--resume", "good.h5", "--t-end", "0.1", "-q"]),
]


def results_cases():
    for tid, setup, rx in TAMPERS:
        for pid, argv in POST:
            if tid == "section time deleted" and pid not in ("info", "poincare", "resume"):
                # the other commands read no sections: they work, and say nothing false
                yield Case(f"results {tid}: {pid}", argv, (0,), r"wrote|RMS",
                           setup=setup, new_files_ok=True)
                continue
            # resume checks the root attributes against the checkpoint's digest first
            yield Case(f"results {tid}: {pid}", argv, (1,),
                       rx + r"|good\.h5: .*altered" if pid == "resume" else rx, setup=setup)
    # a kill -9 before the first flush leaves a file with no samples
    for pid, argv in POST:
        if pid == "info":
            yield Case(f"results no samples: {pid}", argv, (0,), r"(no samples|0 samples)",
                       setup=_tamper(_zero_samples))
        elif pid == "resume":
            yield Case(f"results no samples: {pid}", argv, (1,), r"checkpoint|samples",
                       setup=_tamper(_zero_samples))
        else:
            yield Case(f"results no samples: {pid}", argv, (1,), r"no samples",
                       setup=_tamper(_zero_samples))
    for pid, argv in POST:
        if pid == "resume":
            continue
        # info describes it, poincare draws its 0 crossings; a plot against time needs two
        ok = pid in ("info", "poincare")
        yield Case(f"results one sample: {pid}", argv, (0,) if ok else (1,),
                   r"good\.h5: " + ("" if ok else "holds only 1 sample"),
                   setup=_tamper(_one_sample), new_files_ok=ok)
    for pid, argv in POST:
        yield Case(f"results missing file: {pid}", [a if a != "good.h5" else "gone.h5"
                                                    for a in argv], (1,), r"gone\.h5")
        yield Case(f"results a folder: {pid}", [a if a != "good.h5" else "dir.h5"
                                               for a in argv], (2,), r"dir\.h5",
                   setup=lambda d: os.mkdir(os.path.join(d, "dir.h5")))


def all_cases() -> list[Case]:
    cases = []
    for gen in (model_key_cases, file_cases, option_cases, output_cases, results_cases):
        cases.extend(gen())
    seen = {}
    for c in cases:  # ids must be unique for pytest
        n = seen.get(c.id, 0)
        seen[c.id] = n + 1
        if n:
            c.id = f"{c.id} #{n + 1}"
    return cases
