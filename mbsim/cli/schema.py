"""``mbsim schema``: print the mechanism file schema (JSON Schema 2020-12)."""
from __future__ import annotations

import click


@click.command(short_help="Print the mechanism file schema.")
def command() -> None:
    """Print the JSON Schema (2020-12) of mechanism files, format 1.

    \b
    Examples:
      mbsim schema > mechanism.schema.json
      mbsim schema | python -m json.tool | less

    The schema is the single source of truth of the format: every key with its type,
    default, unit, range and description. Editors use it for completion and checks: put
    '# yaml-language-server: $schema=PATH/mechanism.schema.json' at the top of a file.
    The reference docs/format.md is generated from it.
    """
    from mbsim.model.schema import schema_text

    click.echo(schema_text(), nl=False)
