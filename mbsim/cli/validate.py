"""``mbsim validate``: check mechanism files (and sweep files) without running them."""
from __future__ import annotations

import os

import click


@click.command(short_help="Check mechanism files.")
@click.argument("files", nargs=-1, required=True, type=click.Path(dir_okay=True))
def command(files: tuple[str, ...]) -> None:
    """Check mechanism files: YAML, schema, names, tree, initial state, time settings.

    \b
    Examples:
      mbsim validate models/double_pendulum.yaml
      mbsim validate models/*.yaml

    Prints 'FILE: ok (N bodies, M joints[, L loops closed by joints …], S sections)' for each
    valid file and, on stderr, one line 'FILE:LINE:COL: key.path: what is wrong (what to
    do)' per problem for each invalid one; every problem of a file is reported at once.
    Warnings (valid but probably not meant, e.g. a dt too long for the fastest motion of the
    mechanism) go to stderr too, prefixed 'warning:', and do not change the exit code. A
    sweep file (its first key `mbsim-sweep`) is checked with its base model. Exits 0 when
    all files are valid, 1 otherwise.
    """
    from mbsim.errors import MbsimError
    from mbsim.model.loader import load_model
    from mbsim.model.timescale import dt_warnings
    from mbsim.model.semantics2 import describe_assembly
    from mbsim.model.semantics2 import describe_drives
    from mbsim.model.tree import loop_closures

    from mbsim.model.sweep import is_sweep_text, load_sweep
    from mbsim.model.yamlsource import read_text

    failed = False
    for file in files:
        try:
            text = read_text(file) if os.path.isfile(file) else None
            if text is not None and is_sweep_text(text):  # a sweep file (mbsim sweep)
                sw = load_sweep(file, text=text)
                click.echo(f"{file}: ok (sweep of {sw.model_file}: {sw.n_members:,} members, "
                           f"{sw.mode}, {_count(sw.records, 'record', 'records')})")
                continue
            model = load_model(file, text=text)
        except MbsimError as exc:
            failed = True
            click.echo(exc.format(), err=True)
            continue
        for warning in (*model.warnings, *dt_warnings(model)):
            click.echo(warning.format(), err=True)
        closing = loop_closures(model)
        loops = (f", {_count(closing, 'loop', 'loops')} closed by joint"
                 f"{'s' if len(closing) > 1 else ''} {', '.join(closing)}" if closing else "")
        click.echo(f"{file}: ok ({_count(model.bodies, 'body', 'bodies')}, "
                   f"{_count(model.joints, 'joint', 'joints')}{loops}, "
                   f"{_count(model.sections, 'section', 'sections')}"
                   + (f", {_count(model.drives, 'drive', 'drives')}" if model.drives else "")
                   + (f", {_count(model.forces, 'force', 'forces')}" if model.forces else "")
                   + ")")
        for line in describe_drives(model):
            click.echo(f"  drive {line}")
        for line in describe_assembly(model):
            click.echo(f"  closing the loop: {line}")
    if failed:
        raise SystemExit(1)


def _count(items: tuple, one: str, many: str) -> str:
    return f"{len(items)} {one if len(items) == 1 else many}"
