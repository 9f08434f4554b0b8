"""Root command group. One module per command; heavy imports happen inside commands."""
from __future__ import annotations

import importlib

import click

from mbsim import __version__

# (module under mbsim.cli, command name). A module defines ``command``, a click.Command.
COMMANDS = (
    ("validate", "validate"),
    ("schema", "schema"),
    ("new", "new"),
    ("run", "run"),
    ("graph", "graph"),
    ("info", "info"),
    ("poincare", "poincare"),
    ("phase", "phase"),
    ("energy", "energy"),
    ("compare", "compare"),
    ("plot", "plot"),
    ("animate", "animate"),
    ("study", "study"),
)


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="mbsim")
def cli() -> None:
    """mbsim: multibody simulation by Hamilton's weak principle.

    \b
    Examples:
      mbsim new chain --links 2 -o my_pendulum.yaml
      mbsim validate models/*.yaml
      mbsim run models/double_pendulum.yaml -o dp.h5
      mbsim graph models/double_pendulum.yaml
    """


for _module, _name in COMMANDS:
    try:
        _mod = importlib.import_module(f"mbsim.cli.{_module}")
    except ModuleNotFoundError as exc:  # a command not written yet must not break the others
        if exc.name != f"mbsim.cli.{_module}":
            raise
        continue
    cli.add_command(_mod.command, name=_name)
