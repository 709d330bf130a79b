"""The ``gonio`` entry point: version, help for every command."""

from __future__ import annotations

import subprocess
import sys

import typer
from gonio_fit.cli.main import app
from typer.testing import CliRunner

import gonio_fit

runner = CliRunner()


def _all_commands(group, prefix=()):
    # typer ships its own copy of click, so walk the command tree by its ``commands``
    # mapping rather than by click's classes.
    for name, cmd in sorted(group.commands.items()):
        yield (*prefix, name), cmd
        if hasattr(cmd, "commands"):
            yield from _all_commands(cmd, (*prefix, name))


def test_version():
    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0
    assert gonio_fit.__version__ in result.stdout


def test_every_command_has_help():
    group = typer.main.get_command(app)
    commands = list(_all_commands(group))
    assert commands, "no subcommands registered"
    for path, cmd in commands:
        assert (cmd.help or cmd.short_help or "").strip(), f"gonio {' '.join(path)} has no help"
        result = runner.invoke(app, [*path, "--help"])
        assert result.exit_code == 0, (path, result.output)
        assert "Usage" in result.output


def test_console_script_runs():
    out = subprocess.run(
        [sys.executable, "-c", "from gonio_fit.cli.main import run; run()", "--version"],
        capture_output=True, text=True,
    )
    assert out.returncode == 0
    assert out.stdout.strip() == f"gonio-fit {gonio_fit.__version__}"
