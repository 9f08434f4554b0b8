"""Running mbsim's commands in-process in tests: succeed, or fail cleanly (no traceback)."""
from __future__ import annotations

from click.testing import CliRunner

from mbsim.cli.main import cli


def invoke(*args):
    """Run mbsim; ``result.output`` holds stdout and stderr (click >= 8.2)."""
    return CliRunner().invoke(cli, [str(a) for a in args])


def ok(*args):
    """Run mbsim and assert it succeeded; its output."""
    result = invoke(*args)
    assert result.exit_code == 0, result.output + str(result.exception)
    return result.output


def fails(*args, words=()):
    """Run mbsim and assert it failed with a message (exit 1 or 2), not a traceback, that
    holds each of ``words``."""
    result = invoke(*args)
    assert result.exit_code != 0
    assert result.exit_code in (1, 2), result.output
    assert isinstance(result.exception, SystemExit), result.exception  # no traceback
    assert "Traceback" not in result.output
    for w in words:
        assert w in result.output, result.output
    return result
