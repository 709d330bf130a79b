"""``gonio bench models``: speed against error of every colour-curve model.

Leave-one-angle-out and sweep error (CIEDE2000 median / p90 / mean) against fit
time per sample, side by side in one run, on the bundled panels and on any
export file given (see :mod:`gonio_fit.bench.models`). Reports; never fails.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Annotated

import typer
from gonio_fit.cli._common import envelope, fail, print_json, stderr_is_terminal

SCHEMA = "gonio-fit.bench-models"
VERSION = 1

HELP = """Speed against error of the colour-curve models (clamped, measured, linear, sexp).

Leave-one-angle-out (interior angles) and sweep error -- CIEDE2000 median / p90 /
mean at angles each fit did not see -- against fit time per sample, on the bundled
sample panels (true curve known: the sweep is against it) and on every FILE given
(instrument exports; a file with a dense sweep is fitted at 15/25/45/75/110° and
checked at the angles between). Groups: effect and solid colours, and all.
"proven": fits proven globally optimal, of the group's fits (sexp certifies its fit).
--plot FILE writes the chart (PNG). Exit codes: 0 done; 2 bad input or usage.
"""

_T0 = time.perf_counter()


def _progress(message: str) -> None:
    if stderr_is_terminal():
        sys.stderr.write(f"gonio bench models [{time.perf_counter() - _T0:6.1f} s]: "
                         f"{message}\n")


def _table(rows) -> str:
    head = (f"{'data':<22} {'protocol':<14} {'group':<7} {'model':<9} {'samples':>7} "
            f"{'points':>6} {'median':>7} {'p90':>7} {'mean':>7} {'fit µs/sample':>14} "
            f"{'proven':>8}")
    lines = [head, "-" * len(head)]
    for data, r in rows:
        lines.append(f"{data:<22.22} {r.protocol:<14} {r.group:<7} {r.model:<9} {r.samples:>7} "
                     f"{r.points:>6} {r.median:>7.3f} {r.p90:>7.3f} {r.mean:>7.3f} "
                     f"{r.fit_s_per_sample * 1e6:>14.1f} "
                     f"{'' if r.proven is None else f'{r.proven}/{r.fits}':>8}")
    return "\n".join(lines)


def _plot(rows, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt


    keys = sorted({(d, r.protocol) for d, r in rows if r.group == "all"})
    fig, axes = plt.subplots(1, len(keys), figsize=(4.2 * len(keys), 3.8), squeeze=False)
    for ax, (data, protocol) in zip(axes[0], keys, strict=True):
        for d, r in rows:
            if (d, r.protocol, r.group) != (data, protocol, "all"):
                continue
            x = r.fit_s_per_sample * 1e6
            ax.errorbar([x], [r.median], yerr=[[0.0], [r.p90 - r.median]], fmt="o", capsize=3,
                        label=r.model)
            ax.annotate(r.model, (x, r.median), textcoords="offset points", xytext=(5, 4),
                        fontsize=8)
        ax.set_xscale("log")
        ax.set_xlabel("fit time per sample (µs)")
        ax.set_ylabel("ΔE00 median (bar: to p90)")
        ax.set_title(f"{data}: {protocol}", fontsize=9)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    import io

    from gonio_fit.io.atomic import write_bytes

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    write_bytes(path, buf.getvalue())


def register(bench_app: typer.Typer) -> None:
    @bench_app.command("models", help=HELP)
    def bench_models(
        files: Annotated[list[Path] | None, typer.Argument(
            metavar="[FILE]...", help="Instrument exports to run on too.")] = None,
        bundled: Annotated[bool, typer.Option(
            "--bundled/--no-bundled", help="Run on the bundled sample panels.")] = True,
        plot: Annotated[Path | None, typer.Option("--plot", help="Write the chart here "
                                                  "(PNG).")] = None,
        json_out: Annotated[bool, typer.Option("--json", help="JSON on stdout.")] = False,
    ) -> None:
        from gonio_fit.bench import models
        from gonio_fit.io.errors import InputError
        from gonio_fit.pipeline import read_paths

        datasets = []
        if bundled:
            datasets.append(("bundled panels", models.bundled_cases()))
        for f in files or []:
            try:
                cases = models.cases_from_measurements(read_paths([f]))
            except InputError as exc:
                raise fail(str(exc)) from None
            if not cases:
                raise fail(f"{f}: no sample with three or more angles above 0°")
            datasets.append((f.name, cases))
        if not datasets:
            raise fail("nothing to run: give FILEs or leave out --no-bundled")
        rows = []
        for name, cases in datasets:
            _progress(f"{name}: {len(cases)} samples")
            for r in models.run({p: cases for p in models.PROTOCOLS}, progress=_progress):
                rows.append((name, r))
        if plot is not None:
            _plot(rows, plot)
        if json_out:
            print_json(envelope(SCHEMA, VERSION, rows=[{"data": d, **r.to_json()}
                                                        for d, r in rows]))
        else:
            sys.stdout.write(_table(rows) + "\n")
