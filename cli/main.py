"""Entry point of ``gonio``: finds the subcommand modules and wires them."""

from __future__ import annotations

import importlib
import pkgutil

import typer
from gonio_fit.cli._common import ExitCode, fail

import gonio_fit
from gonio_fit.io.errors import InputError

app = typer.Typer(
    name="gonio",
    help="Fit, check and render goniochromatic (metallic, pearlescent, colour-shifting) paints.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode="markdown",
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"gonio-fit {gonio_fit.__version__}")
        raise typer.Exit(0)


@app.callback()
def _root(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print the version and exit."
    ),
) -> None:
    """Fit, check and render goniochromatic (metallic, pearlescent, colour-shifting) paints."""


def _register_subcommands() -> None:
    from gonio_fit import cli

    for info in sorted(pkgutil.iter_modules(cli.__path__), key=lambda m: m.name):
        if info.name.startswith("_") or info.name.startswith("bench_") or info.name == "main":
            continue
        module = importlib.import_module(f"gonio_fit.cli.{info.name}")
        module.register(app)


_register_subcommands()


def run() -> None:
    """Console-script entry: bad input is one line on stderr and exit code 2."""
    try:
        app()
    except InputError as exc:
        raise SystemExit(int(fail(str(exc)).exit_code)) from None
    except KeyboardInterrupt:
        raise SystemExit(int(ExitCode.INTERRUPTED)) from None
