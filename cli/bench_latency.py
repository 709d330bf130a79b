"""``gonio bench latency``: every entry point, whole process, cold and warm, beside the
plain script a lab would write (engine: :mod:`gonio_fit.bench.latency`)."""

from __future__ import annotations

import os
import sys
from typing import Annotated

import typer
from gonio_fit.cli._common import envelope, print_json, stderr_is_terminal

LATENCY_HELP = """Time every gonio entry point as a person waits for it.

Each entry runs in a new process: cold (a fresh, empty cache directory: the first run
after install) and warm (the cache filled; best of --repeat runs), next to the same
job done by a plain script (scipy least_squares per curve, matplotlib savefig per
sample) reading the same files. Ratios are plain-script time over gonio time (above
1: gonio is faster), measured side by side in this run. --quick: small inputs and one
warm run (for tests; the seconds are not the targets').
"""


def register(bench_app: typer.Typer) -> None:
    @bench_app.command("latency", help=LATENCY_HELP)
    def latency_command(
        big: Annotated[int, typer.Option("--big", help="Samples in big.csv (x 5 angles).")]
        = 10_000,
        batch: Annotated[int, typer.Option("--batch", help="Real-size xlsx exports of "
                                           "2 samples each, fitted with --report.")] = 200,
        repeat: Annotated[int, typer.Option("--repeat", help="Warm runs (best counts).")] = 2,
        quick: Annotated[bool, typer.Option("--quick", help="big 200, batch 2, repeat 1.")]
        = False,
        only: Annotated[str | None, typer.Option(
            "--only", help="Only entries whose name contains this text.")] = None,
        json_out: Annotated[bool, typer.Option("--json", help="JSON on stdout.")] = False,
    ) -> None:
        from gonio_fit.bench import latency

        if quick:
            big, batch, repeat = 200, 2, 1

        def progress(name: str) -> None:
            if stderr_is_terminal():
                sys.stderr.write(f"  {name}\n")

        def on_row(row) -> None:  # what a long run has measured so far, if it is stopped
            if stderr_is_terminal() or os.environ.get("GONIO_FIT_BENCH_LOG"):
                sys.stderr.write(latency.table_text([row]).splitlines()[-1] + "\n")
                sys.stderr.flush()

        rows = latency.measure(big=big, batch=batch, repeat=max(1, repeat), progress=progress,
                               on_row=on_row,
                               only=None if only is None else (lambda e: only in e.name))
        if json_out:
            import platform

            print_json(envelope(latency.SCHEMA, latency.VERSION, quick=quick, big=big,
                                batch=batch, repeat=repeat, python=platform.python_version(),
                                cpus=os.cpu_count(),
                                rows=[r.to_json() for r in rows]))
        else:
            typer.echo(latency.table_text(rows))
