"""Options and helpers shared by the commands.

One spelling and one help text per flag, everywhere (rasterio's ``rio/options.py``); one
check of every output path (:func:`check_outputs`) and one way to write a file whole or
not at all (:func:`replacing`); one finite-float type for every number (:class:`FiniteFloat`).
"""
from __future__ import annotations

import contextlib
import functools
import math
import os
import stat

import click

IMAGE_EXTENSIONS = (".png", ".svg", ".pdf")
SIZE_NAMES = ("paper", "slide", "square")

NAME_MAX = 255  # bytes in one component of a path (Linux, macOS, Windows)
COUNT_MAX = 2 ** 31  # the largest integer option (a stored attribute is an int64)
RTOL_MIN = 2.22e-14  # scipy's integrators raise a smaller rtol to 100 x float64 epsilon
RTOL_MAX = 0.1  # a looser "reference" is no reference


class FiniteFloat(click.FloatRange):
    """A float option that refuses ``nan`` and ``inf`` (like the mechanism file does), then
    optionally a range, as :class:`click.FloatRange`; ``hint`` says what to give."""

    name = "number"

    def __init__(self, min=None, max=None, min_open=False, max_open=False, hint=""):
        super().__init__(min=min, max=max, min_open=min_open, max_open=max_open)
        self.hint = hint

    def convert(self, value, param, ctx):
        x = click.FLOAT.convert(value, param, ctx)
        if not math.isfinite(x):
            self.fail(f"{value!r} is not a finite number{self._what()}", param, ctx)
        try:
            return super().convert(x, param, ctx)
        except click.BadParameter as exc:
            if self.hint:
                exc.message = f"{exc.message.rstrip('.')}{self._what()}"
            raise

    def _describe_range(self) -> str:
        if self.min is None and self.max is None:
            return "finite"
        return super()._describe_range()

    def _what(self) -> str:
        return f": {self.hint}" if self.hint else ""


FINITE = FiniteFloat()
POSITIVE = FiniteFloat(min=0, min_open=True)
RTOL = FiniteFloat(min=RTOL_MIN, max=RTOL_MAX,
                   hint=f"give an rtol from {RTOL_MIN:g} (scipy's floor, 100 x float64 "
                        f"epsilon) to {RTOL_MAX:g}, e.g. 1e-12")


def count(min: int = 1, max: int = COUNT_MAX) -> click.IntRange:
    """A bounded integer option (a number beyond int64 gets a message, not a TypeError)."""
    return click.IntRange(min=min, max=max)


def float_list(kind: FiniteFloat = POSITIVE, example: str = "0.02,0.01,0.005"):
    """A callback parsing ``X[,X...]`` with ``kind`` for every item (None when not given)."""
    def parse(ctx, param, value):
        if value is None:
            return None
        out = []
        for item in value.split(","):
            item = item.strip()
            try:
                x = float(item)
            except ValueError:
                raise click.BadParameter(f"{item!r} is not a number: give comma-separated "
                                         f"numbers, e.g. {example}", ctx=ctx,
                                         param=param) from None
            if kind is POSITIVE and math.isfinite(x) and not x > 0:
                raise click.BadParameter(f"{item} must be a positive number", ctx=ctx,
                                         param=param)
            out.append(kind.convert(x if math.isfinite(x) else item, param, ctx))
        if len(set(out)) != len(out):
            raise click.BadParameter(f"{value!r} lists a value twice", ctx=ctx, param=param)
        return out
    return parse


force = click.option("--force", is_flag=True,
                     help="Overwrite output files that exist (never one of the command's "
                          "inputs). Default: refuse.")


def _describe_kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a pipe (FIFO)"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def _same(a: str, b: str) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.realpath(a) == os.path.realpath(b)


def check_outputs(outputs, inputs=(), force: bool = False) -> None:
    """Refuse, before any work, output paths that would lose or corrupt a file.

    Parameters
    ----------
    outputs
        ``(path, hint)`` per file the command writes (``path`` None: not written); ``hint``
        names the option (``-o``, ``--csv``, ...).
    inputs
        Files the command reads: never overwritten, even with ``force``.
    force
        Overwrite existing regular files that are not inputs.

    Raises
    ------
    click.ClickException
        (exit 1) A name longer than a file name may be; a folder that does not exist or cannot be
        written; an existing path that is not a regular file (a folder, /dev/null, a pipe);
        an input of the command (also through a symlink or hard link); an existing file
        without ``force``; two outputs that are one file.
    """
    given = [(os.fspath(p), h) for p, h in outputs if p is not None]
    for path, hint in given:
        name = os.path.basename(path)
        if not name:
            raise click.ClickException(f"{hint} {path}: names a folder; give a file name")
        n = len(os.fsencode(name))
        if n > NAME_MAX:
            raise click.ClickException(
                f"{hint} '{name[:40]}…': the file name is {n} bytes long, more than the "
                f"{NAME_MAX} a file name may have; give a shorter one with {hint}")
        folder = os.path.dirname(os.path.abspath(path))
        if not os.path.isdir(folder) or not os.access(folder, os.W_OK):
            raise click.ClickException(f"{path}: cannot write in {folder} (no such folder "
                                       f"or no permission); choose another {hint}")
        try:
            mode = os.stat(path).st_mode
        except OSError:
            continue  # nothing there (or a dangling symlink, which is replaced)
        if not stat.S_ISREG(mode):
            raise click.ClickException(f"{path} is {_describe_kind(mode)}, not a regular "
                                       f"file: give {hint} a file name to write")
        for source in inputs:
            if source is not None and _same(path, os.fspath(source)):
                raise click.ClickException(
                    f"{path} is an input of this command ({source}), so it is never "
                    f"overwritten (not even with --force): choose another {hint}")
        if not force:
            raise click.ClickException(f"{path} exists: choose another {hint} or pass "
                                       "--force to overwrite it")
    for i, (a, ha) in enumerate(given):
        for b, hb in given[i + 1:]:
            if _same(a, b):
                raise click.ClickException(f"{ha} {a} and {hb} {b} are the same file: give "
                                           "each output its own name")


@contextlib.contextmanager
def replacing(path: str, hint: str = "-o"):
    """Write ``path`` whole or not at all: yield a temporary name in the same folder (same
    extension) and move it into place only when the block completes; on any failure the
    temporary file is removed and ``path`` is left as it was.

    Raises
    ------
    click.ClickException
        When writing fails (e.g. the disk is full), naming the file and the reason.
    """
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    stem, ext = os.path.splitext(os.path.basename(path))
    try:
        mode = stat.S_IMODE(os.stat(path).st_mode)
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        mode = 0o666 & ~umask
    import tempfile

    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{stem[:60]}.", suffix=f".part{ext}", dir=folder)
        os.close(fd)
    except OSError as exc:
        raise click.ClickException(_write_failed(path, hint, exc)) from None
    try:
        yield tmp
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except OSError as exc:
        _remove(tmp)
        raise click.ClickException(_write_failed(path, hint, exc)) from None
    except BaseException:
        _remove(tmp)
        raise


def _remove(path: str) -> None:
    try:
        os.remove(path)
    except OSError:
        pass


def _write_failed(path: str, hint: str, exc: OSError) -> str:
    import errno

    reason = exc.strerror or str(exc)
    todo = ("free some space or write to another disk" if exc.errno in (errno.ENOSPC,
                                                                         errno.EDQUOT)
            else f"check the folder, or choose another {hint}")
    kept = "is unchanged" if os.path.exists(path) else "was not written"
    return f"cannot write {path}: {reason} ({todo}); {path} {kept}"


results_files = click.argument("files", metavar="RESULTS.h5 [MORE.h5 ...]", nargs=-1,
                               required=True, type=click.Path(dir_okay=False))
results_file = click.argument("file", metavar="RESULTS.h5", type=click.Path(dir_okay=False))

size = click.option("--size", type=click.Choice(SIZE_NAMES), default="paper",
                    show_default=True,
                    help="Figure size: paper 900x675 px, slide 1000x562 px, square "
                         "825x825 px (PNG).")
degrees = click.option("--degrees/--radians", default=False,
                       help="Show angles in degrees or radians. Default: radians.")


def output(default: str, what: str = "Image to write: PNG, SVG or PDF"):
    """``-o/--output`` for a file whose format follows its extension (``what``: its kinds)."""
    return click.option("-o", "--output", type=click.Path(dir_okay=False), default=None,
                        help=f"{what} by its extension. "
                             f"Default: {default} in the current folder.")


def csv(columns: str):
    """``--csv PATH``: also write the plotted points as CSV, with the given columns."""
    return click.option("--csv", "csv_path", type=click.Path(dir_okay=False),
                        help=f"Also write the points as CSV, a header then one row per "
                             f"point: {columns}; a first column 'file' with several files. "
                             f"Default: none.")


def check_image_path(path: str, extensions=IMAGE_EXTENSIONS, hint: str = "-o") -> str:
    """The output path, checked for a known extension (then :func:`check_outputs`)."""
    ext = os.path.splitext(path)[1].lower()
    if ext not in extensions:
        raise click.BadParameter(f"'{path}' must end in {', '.join(extensions)} (the "
                                 "format follows the extension)", param_hint=hint)
    return path


NOT_CSV = (".h5", ".hdf5", ".yaml", ".yml", ".json") + IMAGE_EXTENSIONS + (".gif", ".mp4")
NOT_RESULTS = (".yaml", ".yml", ".json", ".csv", ".txt", ".py") + IMAGE_EXTENSIONS + \
    (".gif", ".mp4")


def _not_another_format(path: str, others, hint: str, writes: str, good: str) -> str:
    """Refuse an output name with the extension of another format (a results file, a
    mechanism file, an image): that name is almost surely a slip."""
    ext = os.path.splitext(path)[1].lower()
    if ext in others:
        raise click.BadParameter(f"'{path}' ends in {ext}, but {hint} writes {writes}: give "
                                 f"a name ending in {good}", param_hint=hint)
    return path


def check_csv_path(path: str, hint: str = "--csv") -> str:
    """A CSV output's name, checked (see :func:`_not_another_format`)."""
    return _not_another_format(path, NOT_CSV, hint, "CSV", ".csv")


def check_results_path(path: str, hint: str = "-o") -> str:
    """A results file's name, checked (see :func:`_not_another_format`)."""
    return _not_another_format(path, NOT_RESULTS, hint, "an HDF5 results file", ".h5")


def reports_errors(func):
    """Print an :class:`mbsim.errors.MbsimError`'s rows on stderr and exit 1."""
    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        from mbsim.errors import MbsimError

        try:
            return func(*args, **kwargs)
        except MbsimError as exc:
            click.echo(exc.format(), err=True)
            raise SystemExit(1) from None
    return wrapper


def open_all(paths, samples: int = 0) -> list:
    """Open every results file (all checked before any is used); warn about unfinished runs.

    With ``samples``, refuse a file holding fewer (a run killed before its first flush
    holds none; a figure against time needs two).

    Raises
    ------
    MbsimError
        With one row per file that cannot be read.
    """
    from mbsim.errors import MbsimError
    from mbsim.results.reader import open_results

    opened, problems = [], []
    for path in paths:
        try:
            opened.append(open_results(path))
        except MbsimError as exc:
            problems += exc.problems
            continue
        res = opened[-1]
        if res.n < samples:
            problems.append(too_few_samples(res, samples))
    if problems:
        for res in opened:
            res.close()
        raise MbsimError(problems)
    for res in opened:
        if res.warning:
            click.echo(f"warning: {res.warning}", err=True)
    return opened


def too_few_samples(res, samples: int = 2):
    """The :class:`~mbsim.errors.Problem` of a results file with fewer than ``samples``."""
    from mbsim.errors import Problem

    resume = f"mbsim run --resume {res.path}"
    if res.n == 0:
        return Problem("holds no samples yet: the run stopped before its first flush",
                       f"run the model again, or continue it with {resume}", file=res.path)
    return Problem(f"holds only {res.n} sample{'s' if res.n > 1 else ''} "
                   f"(t = {res.time[-1]:g} s): this needs at least {samples}",
                   f"continue the run with {resume}, or run the model longer", file=res.path)


def value_range(values) -> str:
    """``min … max`` ignoring NaN (a λ or μ is NaN where it was not computed)."""
    import numpy as np

    finite = np.asarray(values, dtype=float)
    finite = finite[np.isfinite(finite)]
    if not finite.size:
        return "no finite values"
    return f"{finite.min():.6g} … {finite.max():.6g}"


def default_output(results, what: str, ext: str = ".png") -> str:
    """``<model name>-<what><ext>``."""
    return f"{results.name}-{what}{ext}"


t_from = click.option("--from", "t_from", type=FINITE,
                      help="Start of the time window (s). Default: the start of the run.")
until = click.option("--until", type=FINITE,
                     help="End of the time window (s). Default: the end of the run.")


def window(res, t_from, until):
    """A boolean mask of a results file's samples in [t_from, until]."""
    t = res.time
    keep = t >= (t[0] if t_from is None else t_from)
    if until is not None:
        keep &= t <= until
    if not keep.any():
        raise click.BadParameter(f"no samples of {res.path} in the window (the file has "
                                 f"t = {t[0]:g} … {t[-1]:g} s)", param_hint="--from/--until")
    return keep


def coordinate_kind(res, name: str, kind: str = "") -> str:
    """The kind ("joint" or "body") of ``name``, checked to have an angle (see
    ``Results.coordinate_keys``, nothing read) and to be of ``kind`` when an option says
    which ("" either).

    Raises
    ------
    MbsimError
        Naming the joints and bodies there are, or the option that takes ``name``.
    """
    from mbsim.errors import MbsimError, Problem

    found = res.coordinate_keys(name)[0]
    if kind and found != kind:
        raise MbsimError(Problem(f"'{name}' is a {found}, not a {kind}",
                                 f"give it as --{found} {name}", file=res.path))
    return found
