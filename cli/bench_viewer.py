"""``gonio bench viewer``: how long the design window keeps a designer waiting.

Builds the real window offscreen (``QT_QPA_PLATFORM=offscreen``, the renderer's
standalone moderngl context: llvmpipe where there is no GPU) in this process and
drives it with real Qt events (mouse presses, moves and releases on the handles,
slider steps, clicks on variation tiles; the variations grid as the window's timer
events render it, a tile per event). Every event is timed from its dispatch
until the window is idle again (the event, the refit, the plot update and the
re-render it triggers): that is how long the UI thread is blocked, a *stall*.

Reported: opening (window built and the first frame shown) with the refit kernel
compiling in the background meanwhile, the first drag after opening (held, not
blocking, while the kernel compiles), then per case of normal use the median, 90th
percentile and worst stall (wall time, and the process's CPU time beside it: on a
shared machine the wall time includes waiting for a core); the worst stall overall
against the 100 ms budget.
"""

from __future__ import annotations

import os
import statistics
import time

import typer
from gonio_fit.cli._common import envelope, print_json

STALL_BUDGET_MS = 100.0


def _stats(xs: list[float]) -> dict[str, float]:
    xs = sorted(xs)
    p90 = xs[min(len(xs) - 1, int(round(0.9 * (len(xs) - 1))))]
    return {"median_ms": 1e3 * statistics.median(xs), "p90_ms": 1e3 * p90,
            "max_ms": 1e3 * xs[-1], "n": len(xs)}


def register(bench_app: typer.Typer) -> None:
    @bench_app.command("viewer")
    def bench_viewer(
        steps: int = typer.Option(30, "--steps", min=2, help="Mouse moves per drag case."),
        size: int = typer.Option(420, "--size", min=32, help="3-D view size in pixels (square)."),
        json_out: bool = typer.Option(False, "--json", help="Print a JSON envelope."),
    ) -> None:
        """Time the viewer's stalls under real events (offscreen), cold and warm."""
        os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
        import numpy as np
        from gonio_fit.viewer import design as D
        from gonio_fit.viewer.app import ViewerWindow, ensure_app
        from PySide6 import QtCore, QtGui, QtWidgets
        from PySide6.QtTest import QTest

        LEFT = QtCore.Qt.MouseButton.LeftButton
        NOMOD = QtCore.Qt.KeyboardModifier.NoModifier
        qapp = ensure_app()
        red = np.array([[70.0, 12.0, 60.0], [45.0, 28.0, 95.0], [24.0, 18.0, 110.0]])
        start = D.design_from_control("bench red", red, (15.0, 25.0, 45.0, 75.0, 110.0),
                                      gloss_gu=60.0)
        three = D.design_from_control("bench 3-angle", red, (15.0, 45.0, 110.0), gloss_gu=40.0)

        cpu: dict[str, list[float]] = {}
        current = {"case": "open"}

        def timed(fn) -> float:
            t0, c0 = time.perf_counter(), time.process_time()
            fn()
            qapp.processEvents()  # the render timer and whatever else the event queued
            cpu.setdefault(current["case"], []).append(time.process_time() - c0)
            return time.perf_counter() - t0

        t0 = time.perf_counter()
        win = ViewerWindow([start, three], render_size=(size, size))
        win.view_panel.scene_view.resized.disconnect(win.view_resized)  # keep the size
        win.show()
        qapp.processEvents()
        first = win.render_now()
        open_s = time.perf_counter() - t0
        if first is None:
            raise typer.Exit(1)

        def drag_events(plot, item, to, n):
            """(press, moves..., release) as callables sending real mouse events."""
            vb = plot.getPlotItem().vb
            a = plot.mapFromScene(vb.mapViewToScene(item.pos()))
            b = plot.mapFromScene(vb.mapViewToScene(QtCore.QPointF(*to)))
            vp = plot.viewport()
            out = [lambda: QTest.mousePress(vp, LEFT, NOMOD, a)]
            for t in np.linspace(0.0, 1.0, n + 1)[1:]:
                p = QtCore.QPointF(a) + (QtCore.QPointF(b) - QtCore.QPointF(a)) * float(t)
                ev = QtGui.QMouseEvent(QtCore.QEvent.Type.MouseMove, p, vp.mapToGlobal(p), LEFT,
                                       LEFT, NOMOD)
                out.append(lambda ev=ev: QtWidgets.QApplication.sendEvent(vp, ev))
            out.append(lambda: QTest.mouseRelease(vp, LEFT, NOMOD, b))
            return out

        ed = win.editor
        # First drag after opening: the kernel may still be compiling in the background.
        t_first = time.perf_counter()
        first_drag = [timed(e) for e in drag_events(
            ed.channel_plots[0], ed.point_handles[0][2], (45.0, 40.0), 5)]
        while win._pending_edit is not None or not win.warmup.wait(0.01):
            qapp.processEvents()
            time.sleep(0.005)
        qapp.processEvents()
        first_edit_applied_s = time.perf_counter() - t_first
        held = win.history.present != start

        cases: dict[str, list[float]] = {}

        def run(name: str, events) -> None:
            current["case"] = name
            cases.setdefault(name, []).extend(timed(e) for e in events)

        win.commit(start)
        qapp.processEvents()
        run("data point drag (refit)", drag_events(
            ed.channel_plots[0], ed.point_handles[0][2], (45.0, 60.0), steps))
        win.set_mode("hsb")
        a0, b0, _ = D.hsb_handle(win.history.present)
        run("hue handle drag (refit)", drag_events(
            ed.ab_plot, ed.hsb_handle, (a0 * 0.6 - b0 * 0.5, b0 * 0.8 + a0 * 0.4), steps))
        win.set_mode("face-flop")
        run("arrow drag (control points)", drag_events(
            ed.ab_plot, ed.face_ab, (ed.face_ab.pos().x() + 20, ed.face_ab.pos().y() - 15),
            steps))
        slider = win.view_panel.gloss_slider
        run("gloss slider (keyboard steps)", [
            (lambda: QTest.keyClick(slider, QtCore.Qt.Key.Key_PageDown))
            for _ in range(min(steps, 9))])
        combo = win.view_panel.sample_combo
        run("switch to a 3-angle sample", [lambda: combo.activated.emit(1)])
        win.set_mode("data")
        run("3-angle data point drag (refit)", drag_events(
            ed.channel_plots[0], ed.point_handles[0][1], (45.0, 50.0), steps))
        run("switch back", [lambda: combo.activated.emit(0)])
        win.set_standard(D.set_face_ab(start, 20.0, 30.0))
        win.set_view(split=True)
        run("drag with standard, split view", drag_events(
            ed.channel_plots[0], ed.point_handles[0][2], (45.0, 30.0), steps))
        ill = win.view_panel.illuminant_combo
        run("illuminant switch (A, F11, data)", [
            (lambda i=i: ill.setCurrentIndex(ill.findData(i))) for i in ("A", "F11", "D65")])
        win.set_view(split=False)
        win.tabs.setCurrentIndex(1)
        grid_ms = []
        for cat in D.VARIATION_CATEGORIES:
            # as the window does it: the variations, then a tile per event
            win.variation_category = cat
            win._variations_timer.stop()
            t0 = time.perf_counter()
            run("variations grid (variations)", [lambda: win.start_variations(step=False)])
            while win._variation_job is not None:
                run("variations grid (a tile per event)",
                    [lambda: win.variation_step(schedule=False)])
            grid_ms.append(1e3 * (time.perf_counter() - t0))
        tile = win.variations_panel.buttons[(0, 0)]  # never the current design
        run("click a variation tile", [lambda: QTest.mouseClick(tile, LEFT)])
        win.tabs.setCurrentIndex(0)
        win.close()

        rows = [{"case": k, **_stats(v),
                 "cpu_median_ms": 1e3 * statistics.median(cpu[k]),
                 "cpu_max_ms": 1e3 * max(cpu[k])} for k, v in cases.items()]
        worst = max(rows, key=lambda r: r["max_ms"])
        payload = {
            "size": size, "steps": steps,
            "open_to_first_frame_ms": 1e3 * open_s,
            "kernel_warmup_s": {str(k): v for k, v in sorted(win.warmup.seconds.items())},
            "first_drag_worst_event_ms": 1e3 * max(first_drag),
            "first_edit_applied_after_ms": 1e3 * first_edit_applied_s,
            "first_edit_held_and_applied": bool(held),
            "cases": rows,
            "variations_grid_ms": grid_ms,
            "variation_tile_px": win.variations_panel.tile_px("face"),
            "worst_stall_ms": max(worst["max_ms"], 1e3 * max(first_drag)),
            "worst_stall_case": worst["case"],
            "stall_budget_ms": STALL_BUDGET_MS,
        }
        if json_out:
            print_json(envelope("gonio-fit.bench-viewer", 2, **payload))
            return
        from rich.console import Console
        from rich.table import Table

        table = Table(title=f"viewer stalls under real events, {size}x{size} view (ms)")
        for col in ("case", "events", "median", "p90", "worst", "CPU median", "CPU worst"):
            table.add_column(col)
        for r in rows:
            table.add_row(r["case"], str(r["n"]), f"{r['median_ms']:.1f}", f"{r['p90_ms']:.1f}",
                          f"{r['max_ms']:.1f}", f"{r['cpu_median_ms']:.1f}",
                          f"{r['cpu_max_ms']:.1f}")
        Console().print(table)
        warm = ", ".join(f"{k} angles {v:.1f} s" for k, v in payload["kernel_warmup_s"].items())
        typer.echo(
            f"open -> first frame {payload['open_to_first_frame_ms']:.0f} ms; kernel warm-up "
            f"in the background: {warm}; first drag: worst event "
            f"{payload['first_drag_worst_event_ms']:.0f} ms, edit applied after "
            f"{payload['first_edit_applied_after_ms']:.0f} ms")
        typer.echo(f"worst stall {payload['worst_stall_ms']:.0f} ms ({payload['worst_stall_case']}"
                   f"; budget {STALL_BUDGET_MS:.0f} ms)")
