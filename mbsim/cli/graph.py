"""``mbsim graph``: print the HWP equations a mechanism file assembles into."""
from __future__ import annotations

import click


@click.command(short_help="Print the assembled HWP equations (the paper's Table 1).")
@click.argument("model_file", metavar="MODEL.yaml", type=click.Path(dir_okay=False))
def command(model_file):
    """Print the residual equations of one HWP time step of MODEL.yaml.

    \b
    Examples:
      mbsim graph models/double_pendulum.yaml
      mbsim graph models/triple_pendulum.yaml | less

    One block per equation (δx, δy, δp, δq per body; f, g per hinge), one line per term,
    with the column it belongs to (Body, Joint or Force, as the paper's Table 1 splits
    them) and the element that contributes it, so an author sees what the file became.
    """
    from mbsim.assembly.graph import build
    from mbsim.assembly.table import render
    from mbsim.errors import MbsimError
    from mbsim.model.loader import load_model

    try:
        model = load_model(model_file)
        graph = build(model)
    except MbsimError as exc:
        raise click.ClickException(exc.format()) from None
    click.echo(render(graph))
