"""``gonio bench viewer``: the drag -> refit -> re-render round trip of the design window.

Builds the real window offscreen (``QT_QPA_PLATFORM=offscreen``, the renderer's
standalone moderngl context: llvmpipe where there is no GPU) and times, per
simulated drag step on a data point: the exact refit (``design.move_point``), the
window update (plots, handles, labels) and the re-render of the 3-D view; then a
face/flop arrow drag (control-point edit, no fit), one variations grid and one
palette bar. Medians and 90th percentiles over the steps, in one run.
"""

from __future__ import annotations

import os
import statistics
import time

import typer
from gonio_fit.cli._common import envelope, print_json


def _stats(xs: list[float]) -> dict[str, float]:
    xs = sorted(xs)
    p90 = xs[min(len(xs) - 1, int(round(0.9 * (len(xs) - 1))))]
    return {"median_ms": 1e3 * statistics.median(xs), "p90_ms": 1e3 * p90, "n": len(xs)}


def register(bench_app: typer.Typer) -> None:
    @bench_app.command("viewer")
    def bench_viewer(
        steps: int = typer.Option(30, "--steps", min=2, help="Drag steps timed per case."),
        size: int = typer.Option(420, "--size", min=32, help="3-D view size in pixels (square)."),
        json_out: bool = typer.Option(False, "--json", help="Print a JSON envelope."),
    ) -> None:
        """Time drag -> refit -> re-render of the viewer (offscreen)."""
        os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
        import numpy as np
        from gonio_fit.viewer import design as D
        from gonio_fit.viewer.app import ViewerWindow, ensure_app

        qapp = ensure_app()
        start = D.design_from_control(
            "bench red", np.array([[70.0, 12.0, 60.0], [45.0, 28.0, 95.0], [24.0, 18.0, 110.0]]),
            (15.0, 25.0, 45.0, 75.0, 110.0), gloss_gu=60.0,
        )
        win = ViewerWindow([start], render_size=(size, size))
        win.scene_view.resized.disconnect(win._view_resized)  # keep the benchmarked size
        win.show()
        qapp.processEvents()
        win.render_now()  # warm: context, shaders, fit compile, gloss lobe
        D.move_point(start, 2, 0, 40.0)

        def round_trip(edit) -> tuple[float, float, float]:
            t0 = time.perf_counter()
            new = edit()
            t1 = time.perf_counter()
            win._preview = new
            win.refresh(preview=True)
            t2 = time.perf_counter()
            win.render_now()
            win.scene().finish()
            t3 = time.perf_counter()
            return t1 - t0, t2 - t1, t3 - t2

        rows = []
        values = np.linspace(24.0, 60.0, steps)
        for name, make in (
            ("data point drag (refit)", lambda v: lambda: D.move_point(start, 2, 0, float(v))),
            ("arrow drag (control points)",
             lambda v: lambda: D.set_face_ab(start, 28.0 + (v - 24.0) / 2, 95.0 - v / 3)),
            ("hue handle drag (refit)",
             lambda v: lambda: D.move_hsb_handle(start, 20.0 + v / 4, 60.0 + v / 3)),
        ):
            edit_t, ui_t, render_t, total = [], [], [], []
            for v in values:
                e, u, r = round_trip(make(v))
                edit_t.append(e)
                ui_t.append(u)
                render_t.append(r)
                total.append(e + u + r)
            rows.append({"case": name, "edit": _stats(edit_t), "window_update": _stats(ui_t),
                         "render": _stats(render_t), "round_trip": _stats(total)})
        win._preview = None
        win.tabs.setCurrentIndex(1)
        var_t = []
        for cat in D.VARIATION_CATEGORIES:
            win.variation_category = cat
            t0 = time.perf_counter()
            win.render_variations()
            var_t.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        win._strip_fn(start.control_points(), start.gloss_gu, 140, 40)
        strip_s = time.perf_counter() - t0
        win.close()
        payload = {
            "size": size, "steps": steps, "cases": rows,
            "variations_grid_ms": [1e3 * t for t in var_t],
            "variation_thumb_px": win.thumb_size, "palette_strip_ms": 1e3 * strip_s,
        }
        if json_out:
            print_json(envelope("gonio-fit.bench-viewer", 1, **payload))
            return
        from rich.console import Console
        from rich.table import Table

        table = Table(title=f"viewer round trip, {size}x{size} view, {steps} steps "
                      "(median / p90 ms)")
        for col in ("case", "edit", "window update", "render", "round trip", "frames/s"):
            table.add_column(col)
        for r in rows:
            fmt = lambda s: f"{s['median_ms']:.1f} / {s['p90_ms']:.1f}"  # noqa: E731
            table.add_row(r["case"], fmt(r["edit"]), fmt(r["window_update"]), fmt(r["render"]),
                          fmt(r["round_trip"]), f"{1e3 / r['round_trip']['median_ms']:.1f}")
        Console().print(table)
        grids = ", ".join(
            f"{c} {t:.0f} ms"
            for c, t in zip(D.VARIATION_CATEGORIES, payload["variations_grid_ms"], strict=True)
        )
        typer.echo(f"variations grid ({grids}; {win.thumb_size}px thumbnails); "
                   f"palette strip {payload['palette_strip_ms']:.0f} ms")
