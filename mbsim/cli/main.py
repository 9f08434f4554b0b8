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
      mbsim poincare dp.h5 --degrees -o map.png
      mbsim study models/double_pendulum.yaml --dt 0.02,0.01,0.005 --plot study.png
      mbsim run --resume dp.h5
    """


for _module, _name in COMMANDS:
    cli.add_command(importlib.import_module(f"mbsim.cli.{_module}").command, name=_name)
