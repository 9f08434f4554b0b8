"""``mbsim new``: write a commented starter mechanism file."""
from __future__ import annotations

import click

from mbsim.cli import options

# The longest chain whose starter file the loader still reads (its node limit, with an
# angle for every joint); tests/test_defects_i11.py checks that it validates.
MAX_LINKS = 1000


@click.command(short_help="Write a starter mechanism file.")
@click.argument("kind", type=click.Choice(["chain", "bars", "four-bar", "slider-crank"]),
                default="chain")
@click.option("--links", type=click.IntRange(1, MAX_LINKS), default=2, show_default=True,
              help=f"Number of bodies in the chain (at most {MAX_LINKS:,}: the largest "
                   "file the loader reads).")
@click.option("--mass", default="1 kg", show_default=True,
              help="Mass of every body: a number (kg) or a unit string, e.g. '500 g'.")
@click.option("--length", default="1 m", show_default=True,
              help="Length of every rod: a number (m) or a unit string, e.g. '50 cm'.")
@click.option("--angle", "angles", multiple=True, default=["30 deg"], show_default=True,
              help="Initial angle of joint j1, then j2, … in order: a number (rad) or e.g. "
                   "'30 deg'; repeat the option or give a comma list ('30 deg,-10 deg'). "
                   "Joints not given start at 0.")
@click.option("-o", "--output", "output", type=click.Path(dir_okay=False), default=None,
              help="File to write. Default: print to stdout.")
@options.force
def command(kind: str, links: int, mass: str, length: str, angles: tuple[str, ...],
            output: str | None, force: bool) -> None:
    """Write a commented starter mechanism file that validates and runs.

    \b
    Examples:
      mbsim new chain --links 2 -o my_pendulum.yaml
      mbsim new --links 3 --mass '500 g' --length '50 cm' --angle '90 deg' -o triple.yaml
      mbsim new --links 3 --angle '90 deg,45 deg,0' -o bent.yaml
      mbsim new > pendulum.yaml
      mbsim new bars --links 2 --length '40 cm' -o bars.yaml
      mbsim new four-bar -o linkage.yaml

    KIND is the kind of mechanism; 'chain' (the default) is a chain of point masses on
    rigid rods hanging from a ground pivot at [0, 0], with gravity, a 10 s run and a
    Poincare section on the first joint; 'bars' the same chain of uniform bars hinged end
    to end (format 2; --angle is each bar's swing from hanging, relative to the bar
    above); 'four-bar' and 'slider-crank' the closed-loop linkages of models/ (format 2;
    they take no --links, --mass, --length or --angle). Without -o the file goes to
    stdout. An existing file is never overwritten unless --force is given.
    """
    import math
    from pathlib import Path

    from mbsim.errors import MbsimError
    from mbsim.model import schema as sch
    from mbsim.model.loader import load_model
    from mbsim.model.starter import bars_text, chain_text, mechanism_text

    ctx = click.get_current_context()
    if kind in ("four-bar", "slider-crank"):
        flags = {"links": "--links", "mass": "--mass", "length": "--length",
                 "angles": "--angle"}
        given = [flag for p, flag in flags.items()
                 if ctx.get_parameter_source(p) == click.core.ParameterSource.COMMANDLINE]
        if given:
            raise click.BadParameter(f"a {kind} is written as models/ has it: edit the file "
                                     "for other sizes", param_hint=given[0])
    angle = [a.strip() for given in angles for a in given.split(",")]
    if len(angle) > links:
        raise click.BadParameter(f"{len(angle)} angles for {links} joint"
                                 f"{'s' if links != 1 else ''}: give at most one per joint",
                                 param_hint="--angle")
    checks = [(mass, "mass", "--mass"), (length, "length", "--length")]
    for value, kind_, hint in checks + [(a, "angle", "--angle") for a in angle]:
        try:
            si = sch.parse_quantity(_number_or_text(value), kind_)
        except ValueError as exc:
            raise click.BadParameter(str(exc), param_hint=hint)
        if not math.isfinite(si):
            raise click.BadParameter(f"{value} is not a finite number", param_hint=hint)
        if kind_ != "angle" and not si > 0:
            raise click.BadParameter(f"{value} must be > 0", param_hint=hint)
    options.check_outputs([(output, "-o")], force=force)
    name = Path(output).stem if output else ""
    if kind == "chain":
        text = chain_text(links, mass=mass, length=length, angle=angle, name=name)
    elif kind == "bars":
        swing = [math.degrees(sch.parse_quantity(_number_or_text(a), "angle")) for a in angle]
        text = bars_text(links, mass=mass, length=length, angle=swing, name=name)
    else:
        text = mechanism_text(kind, name=name)
    try:  # what is written must validate, whatever the options were
        load_model(output or "<stdout>", text=text)
    except MbsimError as exc:
        raise click.ClickException("the starter file would not validate with these "
                                   f"options:\n{exc.format()}\nchange --mass, --length or "
                                   "--angle") from None
    if output is None:
        click.echo(text, nl=False)
        return
    with options.replacing(output) as tmp:
        Path(tmp).write_text(text, encoding="utf-8")
    what = (f"{links} link{'s' if links != 1 else ''}" if kind in ("chain", "bars")
            else kind)
    click.echo(f"wrote {output} ({what}); check it with: mbsim validate {output}", err=True)


def _number_or_text(value: str) -> float | str:
    try:
        return float(value)
    except ValueError:
        return value
