"""Options and helpers shared by the post-processing commands.

One spelling and one help text per flag, everywhere (rasterio's ``rio/options.py``).
"""
from __future__ import annotations

import functools
import os

import click

IMAGE_EXTENSIONS = (".png", ".svg", ".pdf")
SIZE_NAMES = ("paper", "slide", "square")

results_files = click.argument("files", metavar="RESULTS.h5 [MORE.h5 ...]", nargs=-1,
                               required=True, type=click.Path(dir_okay=False))
results_file = click.argument("file", metavar="RESULTS.h5", type=click.Path(dir_okay=False))

size = click.option("--size", type=click.Choice(SIZE_NAMES), default="paper",
                    show_default=True,
                    help="Figure size: paper 900x675 px, slide 1000x562 px, square "
                         "825x825 px (PNG).")
degrees = click.option("--degrees/--radians", default=False,
                       help="Show angles in degrees or radians. Default: radians.")


def output(default: str):
    """``-o/--output`` for an image whose format follows its extension."""
    return click.option("-o", "--output", type=click.Path(dir_okay=False), default=None,
                        help=f"Image to write: PNG, SVG or PDF by its extension. "
                             f"Default: {default} in the current folder.")


def csv(columns: str):
    """``--csv PATH``: also write the plotted points as CSV, with the given columns."""
    return click.option("--csv", "csv_path", type=click.Path(dir_okay=False),
                        help=f"Also write the points as CSV, a header then one row per "
                             f"point: {columns}; a first column 'file' with several files. "
                             f"Default: none.")


def check_image_path(path: str, extensions=IMAGE_EXTENSIONS, hint: str = "-o") -> str:
    """The output path, checked: a known extension and a writable folder."""
    ext = os.path.splitext(path)[1].lower()
    if ext not in extensions:
        raise click.BadParameter(f"'{path}' must end in {', '.join(extensions)} (the "
                                 "format follows the extension)", param_hint=hint)
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder) or not os.access(folder, os.W_OK):
        raise click.BadParameter(f"cannot write in {folder} (no such folder or no "
                                 "permission)", param_hint=hint)
    return path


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


def open_all(paths) -> list:
    """Open every results file (all checked before any is used); warn about unfinished runs.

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
    if problems:
        for res in opened:
            res.close()
        raise MbsimError(problems)
    for res in opened:
        if res.warning:
            click.echo(f"warning: {res.warning}", err=True)
    return opened


def default_output(results, what: str, ext: str = ".png") -> str:
    """``<model name>-<what><ext>``."""
    return f"{results.name}-{what}{ext}"


t_from = click.option("--from", "t_from", type=float,
                      help="Start of the time window (s). Default: the start of the run.")
until = click.option("--until", type=float,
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
