"""``gonio bench``: speed-against-error benchmarks (they report; they never fail tests).

Each ``gonio_fit.cli.bench_<name>`` module defines ``register(bench_app)`` and adds
``gonio bench <name>``.
"""

from __future__ import annotations

import importlib
import pkgutil

import typer

bench_app = typer.Typer(
    help="Benchmarks: speed against error, measured side by side in one run.",
    no_args_is_help=True,
)


def register(app: typer.Typer) -> None:
    from gonio_fit import cli

    for info in sorted(pkgutil.iter_modules(cli.__path__), key=lambda m: m.name):
        if info.name.startswith("bench_"):
            importlib.import_module(f"gonio_fit.cli.{info.name}").register(bench_app)
    app.add_typer(bench_app, name="bench")
