"""``gonio bench report``: the fit report's seconds per page, today's against the new one.

See :mod:`gonio_fit.bench.report` for what is measured. Targets (issue 13) are
reported, never enforced: <= 0.1 s per sample page.
"""

from __future__ import annotations

import sys
import time
from typing import Annotated

import typer
from gonio_fit.cli._common import envelope, print_json, stderr_is_terminal

SCHEMA = "gonio-fit.bench-report"
VERSION = 3


def register(bench_app: typer.Typer) -> None:
    @bench_app.command("report")
    def bench_report(
        quick: Annotated[bool, typer.Option("--quick", help="~56 samples, baseline on 4 "
                                            "pages, no cold runs, no main job.")] = False,
        batch: Annotated[int, typer.Option("--batch", help="Size of the large batch.")] = 200,
        json_out: Annotated[bool, typer.Option("--json", help="JSON on stdout.")] = False,
    ) -> None:
        """Seconds per report page: today's matplotlib report vs the SVG report, warm
        and cold, on the bundled curves and a ~200 batch; and the README main job with
        and without --report."""
        from gonio_fit.bench import report as engine

        t0 = time.perf_counter()

        def progress(message: str) -> None:
            if stderr_is_terminal():
                sys.stderr.write(f"gonio bench report [{time.perf_counter() - t0:6.1f} s]: "
                                 f"{message}\n")

        result = engine.run(batch=56 if quick else batch, baseline_pages=4 if quick else 14,
                            cold=not quick, main_job=not quick, progress=progress)
        if json_out:
            print_json(envelope(SCHEMA, VERSION, **result))
            return
        from rich.console import Console
        from rich.table import Table

        table = Table(title="gonio bench report: seconds per page (target ≤ "
                            f"{result['target_s_per_page']:g}), load "
                            f"{result['load_average']:.1f}")
        for col in ("job", "pages", "today", "new", "today CPU", "new CPU", "cold today",
                    "cold new", "× warm", "× cold"):
            table.add_column(col, justify="left" if col == "job" else "right")

        def f(x, digits=3):
            return "-" if x is None else f"{x:.{digits}f}"

        for r in result["jobs"]:
            table.add_row(r["job"], str(r["pages"]),
                          f"{r['today_s_per_page']:.3f} ({r['today_pages_timed']} p.)",
                          f(r["new_s_per_page"], 4), f(r["today_cpu_s_per_page"]),
                          f(r["new_cpu_s_per_page"], 4), f(r.get("today_cold_s_per_page")),
                          f(r.get("new_cold_s_per_page"), 4), f"{r['ratio_warm']:.0f}",
                          f(r.get("ratio_cold"), 0))
        console = Console(highlight=False)
        console.print(table)
        job = result.get("main_job")
        if job:
            console.print(
                "README main job (gonio fit --sample-data -o controls.json --report DIR): "
                f"{job['with_report_warm_s']:.2f} s warm ({job['with_report_first_s']:.2f} s "
                f"first); without --report {job['without_report_warm_s']:.2f} s "
                f"({job['without_report_first_s']:.2f} s first); the report "
                f"{job['report_s']:.2f} s")
