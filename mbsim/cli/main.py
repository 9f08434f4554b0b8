"""Root command group. One module per command; heavy imports happen inside commands."""
from __future__ import annotations

import os
import signal
import sys

SIGNAL_EXIT = {signal.SIGINT: 130, signal.SIGTERM: 143}  # 128 + the signal's number


def _exit_at_once(signum, _frame):  # pragma: no cover - exercised in a subprocess
    """While the CLI starts (imports, parsing) nothing is open or half-written: say so, go."""
    os.write(2, f"\nmbsim: interrupted by {signal.Signals(signum).name} while starting; "
                f"nothing was written\n".encode())
    os._exit(SIGNAL_EXIT[signum])


def _install(handlers) -> dict:
    """Install ``{signal: handler}``; the previous handlers (none outside the main thread).

    A signal ignored by whoever started us (a shell's ``cmd &`` ignores SIGINT) stays
    ignored."""
    previous = {}
    try:
        for s, h in handlers.items():
            if signal.getsignal(s) != signal.SIG_IGN:
                previous[s] = signal.signal(s, h)
    except ValueError:  # not the main thread: signals are not ours to handle
        pass
    return previous


class Terminated(BaseException):
    """SIGTERM, raised like KeyboardInterrupt so files being written are cleaned up."""


def _raise_terminated(signum, _frame):
    raise Terminated()


# before anything slow is imported: a Ctrl-C during start-up is an exit 130, not a traceback
# (the console script imports this module, then calls cli(), which sets them again)
_STARTUP = _install({signal.SIGINT: _exit_at_once, signal.SIGTERM: _exit_at_once})

import importlib  # noqa: E402

import click  # noqa: E402

from mbsim import __version__  # noqa: E402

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
    ("sweep", "sweep"),
    ("map", "map"),
)


class Group(click.Group):
    """The root group: Ctrl-C and SIGTERM end any command with one line and exit 130 / 143.

    click's own handling turns KeyboardInterrupt into "Aborted!" and exit 1. Here the
    command runs with KeyboardInterrupt (SIGINT) and :class:`Terminated` (SIGTERM) raised,
    so ``finally`` blocks and temporary files are cleaned up, then the process exits with
    128 + the signal's number. (``mbsim run`` handles both itself during the simulation.)
    """

    def get_command(self, ctx, cmd_name):
        """A command's module is imported when the command is asked for (``mbsim run``
        imports none of the other twelve): click's lazy-loading pattern."""
        if cmd_name not in self.commands and cmd_name in _MODULES:
            module = importlib.import_module(f"mbsim.cli.{_MODULES[cmd_name]}")
            self.add_command(module.command, name=cmd_name)
        return super().get_command(ctx, cmd_name)

    def list_commands(self, ctx):
        return sorted(_MODULES)

    def main(self, *args, **kwargs):
        previous = _install({signal.SIGINT: _exit_at_once, signal.SIGTERM: _exit_at_once})
        try:
            return super().main(*args, **kwargs)
        finally:
            _install(previous)

    def invoke(self, ctx):
        previous = _install({signal.SIGINT: signal.default_int_handler,
                             signal.SIGTERM: _raise_terminated})
        try:
            return super().invoke(ctx)
        except KeyboardInterrupt:
            signum = signal.SIGINT
        except Terminated:
            signum = signal.SIGTERM
        finally:
            _install(previous)
        click.echo(f"\nmbsim: interrupted by {signal.Signals(signum).name}; no output was "
                   "left half-written", err=True)
        sys.exit(SIGNAL_EXIT[signum])


@click.group(cls=Group, context_settings={"help_option_names": ["-h", "--help"]})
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


_MODULES = {name: module for module, name in COMMANDS}


def commands() -> dict:
    """Every command by name, all loaded (for tests and tools that walk them)."""
    ctx = click.Context(cli)
    return {name: cli.get_command(ctx, name) for name in cli.list_commands(ctx)}


_install(_STARTUP)  # importing this module leaves the signals as they were; cli() sets them
