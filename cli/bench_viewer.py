"""``gonio bench viewer``: how long the design window keeps a designer waiting.

Builds the real window offscreen (``QT_QPA_PLATFORM=offscreen``, the renderer's
standalone moderngl context: llvmpipe where there is no GPU) in this process and
drives it with real Qt events (mouse presses, moves and releases on the handles,
slider steps, combo choices, the variations grid as the window runs it). A mouse
move is followed by 16 ms of event processing (a 60 Hz mouse), each case by
processing until the window is idle (no frame, wheel or tile outstanding). A
*stall* is the longest the UI thread was busy at once: one event's dispatch, or
one pass of the event loop (the timers, the frames and tiles arriving, what they
trigger). Reported per case: median, 90th percentile and worst stall (wall time,
and the process's CPU time beside it: on a shared machine wall time includes
waiting for a core), and how long after its event the view showed the new frame.

``--render process`` (default) is the window as it ships: frames drawn in its render
process. ``--render here`` draws them on the UI thread (the window before the render
process); ``--render both`` runs the two in one process, side by side (process first:
it forks before this process has an OpenGL context). ``--cold`` points the cache at
a new empty folder first (a fresh install: no compiled kernels, no prefiltered
environments).
"""

from __future__ import annotations

import os
import statistics
import tempfile
import time

import typer
from gonio_fit.cli._common import envelope, print_json

STALL_BUDGET_MS = 100.0
#: What a mouse at 60 Hz leaves between two moves.
MOVE_INTERVAL_S = 0.016
IDLE_TIMEOUT_S = 120.0


def _stats(xs: list[float]) -> dict[str, float]:
    xs = sorted(xs)
    p90 = xs[min(len(xs) - 1, int(round(0.9 * (len(xs) - 1))))]
    return {"median_ms": 1e3 * statistics.median(xs), "p90_ms": 1e3 * p90,
            "max_ms": 1e3 * xs[-1], "n": len(xs)}


def _drive(render: str, steps: int, size: int) -> dict:
    """Open the window (``render`` "process" or "here"), run every case, close it."""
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

    stalls: dict[str, list[float]] = {}
    cpu: dict[str, list[float]] = {}
    latency: dict[str, list[float]] = {}
    current = {"case": "open"}
    win = None

    def busy(fn) -> None:
        """Run ``fn`` on the UI thread and book it as one stall of the current case."""
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        stalls.setdefault(current["case"], []).append(time.perf_counter() - t0)
        cpu.setdefault(current["case"], []).append(time.process_time() - c0)

    def idle() -> bool:
        r = win.renderer
        settling = getattr(win, "_settle_timer", None)
        return (not win._render_timer.isActive() and win._pending_edit is None
                and (settling is None or not settling.isActive())
                and (r is None or not r.alive or r.idle) and win._variation_job is None
                and not win._variations_timer.isActive())

    def pump(seconds: float | None) -> None:
        """Process events for ``seconds`` (None: until the window is idle)."""
        end = time.perf_counter() + (seconds if seconds is not None else IDLE_TIMEOUT_S)
        while time.perf_counter() < end:
            busy(qapp.processEvents)
            if seconds is None and idle():
                return
            time.sleep(0.001)

    def run(name: str, events) -> None:
        current["case"] = name
        r = win.renderer
        seen = len(r.view_latency_s) if r is not None else 0
        frames, t_frames = win.frames_shown, []
        for e in events:
            t0 = time.perf_counter()
            busy(e)
            pump(MOVE_INTERVAL_S)
            if r is None and win.frames_shown > frames:
                t_frames.append(time.perf_counter() - t0)
            frames = win.frames_shown
        pump(None)
        if r is not None:
            t_frames = r.view_latency_s[seen:]
        if t_frames:
            latency.setdefault(name, []).extend(t_frames)

    t0 = time.perf_counter()
    win = ViewerWindow([start, three], render_size=(size, size),
                       background_render=render == "process")
    win.view_panel.scene_view.resized.disconnect(win.view_resized)  # keep the size
    win.show()
    while win.frames_shown == 0 and time.perf_counter() - t0 < IDLE_TIMEOUT_S:
        busy(qapp.processEvents)
        time.sleep(0.001)
    open_s = time.perf_counter() - t0
    if win.frames_shown == 0:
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
    run("first drag after opening", drag_events(
        ed.channel_plots[0], ed.point_handles[0][2], (45.0, 40.0), 5))
    while not win.warmup.wait(0.01):
        busy(qapp.processEvents)
    pump(None)
    first_edit_applied_s = time.perf_counter() - t_first
    held = win.history.present != start

    win.commit(start)
    pump(None)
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
    run("gloss slider drag", [lambda: slider.setSliderDown(True)]
        + [(lambda v=v: slider.setValue(int(v))) for v in np.linspace(60, 20, steps)]
        + [lambda: slider.setSliderDown(False)])
    view = win.view_panel.scene_view
    centre = QtCore.QPointF(view.width() / 2, view.height() / 2)
    orbit = [lambda: QTest.mousePress(view, LEFT, NOMOD, centre.toPoint())]
    for i in range(1, steps + 1):
        p = centre + QtCore.QPointF(4.0 * i, 1.0 * i)
        ev = QtGui.QMouseEvent(QtCore.QEvent.Type.MouseMove, p, view.mapToGlobal(p), LEFT,
                               LEFT, NOMOD)
        orbit.append(lambda ev=ev: QtWidgets.QApplication.sendEvent(view, ev))
    orbit.append(lambda: QTest.mouseRelease(view, LEFT, NOMOD, p.toPoint()))
    run("orbit drag in the view", orbit)
    combo = win.view_panel.sample_combo
    run("switch to a 3-angle sample", [lambda: combo.activated.emit(1)])
    win.set_mode("data")
    run("3-angle data point drag (refit)", drag_events(
        ed.channel_plots[0], ed.point_handles[0][1], (45.0, 50.0), steps))
    run("switch back", [lambda: combo.activated.emit(0)])
    current["case"] = "setup"
    busy(lambda: win.set_standard(D.set_face_ab(start, 20.0, 30.0)))
    busy(lambda: win.set_view(split=True))
    pump(None)
    run("drag with standard, split view", drag_events(
        ed.channel_plots[0], ed.point_handles[0][2], (45.0, 30.0), steps))
    ill = win.view_panel.illuminant_combo
    run("illuminant switch (A, F11, D65, data)", [
        (lambda i=i: ill.setCurrentIndex(ill.findData(i))) for i in ("A", "F11", "D65", "data")])
    current["case"] = "setup"
    busy(lambda: win.set_view(split=False))
    pump(None)
    grid_ms = []
    run("open the variations tab", [lambda: win.tabs.setCurrentIndex(1)])
    for cat in D.VARIATION_CATEGORIES:
        t0 = time.perf_counter()
        run("variations grid (as the window runs it)",
            [lambda cat=cat: win.set_variation_category(cat)])
        grid_ms.append(1e3 * (time.perf_counter() - t0))
    tile = win.variations_panel.buttons[(0, 0)]  # never the current design
    run("click a variation tile", [lambda: QTest.mouseClick(tile, LEFT)])
    win.tabs.setCurrentIndex(0)
    pump(None)
    warmup_s = {str(k): v for k, v in sorted(win.warmup.seconds.items())}
    tile_px = win.variations_panel.tile_px("face")
    win.close()
    qapp.processEvents()

    rows = []
    for k, v in stalls.items():
        if k in ("open", "setup"):
            continue
        row = {"case": k, **_stats(v), "cpu_median_ms": 1e3 * statistics.median(cpu[k]),
               "cpu_max_ms": 1e3 * max(cpu[k])}
        if k in latency:
            lat = _stats(latency[k])
            row.update(frame_latency_median_ms=lat["median_ms"],
                       frame_latency_max_ms=lat["max_ms"],
                       last_frame_latency_ms=1e3 * latency[k][-1])
        rows.append(row)
    worst = max(rows, key=lambda r: r["max_ms"])
    return {
        "render": render, "size": size, "steps": steps,
        "open_to_first_frame_ms": 1e3 * open_s,
        "open_worst_stall_ms": 1e3 * max(stalls["open"]),
        "kernel_warmup_s": warmup_s,
        "first_edit_applied_after_ms": 1e3 * first_edit_applied_s,
        "first_edit_held_and_applied": bool(held),
        "cases": rows,
        "variations_grid_ms": grid_ms,
        "variation_tile_px": tile_px,
        "worst_stall_ms": worst["max_ms"],
        "worst_stall_case": worst["case"],
        "stall_budget_ms": STALL_BUDGET_MS,
    }


def register(bench_app: typer.Typer) -> None:
    @bench_app.command("viewer")
    def bench_viewer(
        steps: int = typer.Option(30, "--steps", min=2, help="Mouse moves per drag case."),
        size: int = typer.Option(420, "--size", min=32, help="3-D view size in pixels (square)."),
        render: str = typer.Option(
            "process", "--render", help="process (as shipped), here (on the UI thread) "
            "or both, side by side in one run."),
        cold: bool = typer.Option(False, "--cold", help="Start from an empty cache folder."),
        json_out: bool = typer.Option(False, "--json", help="Print a JSON envelope."),
    ) -> None:
        """Time the viewer's stalls under real events (offscreen)."""
        if render not in ("process", "here", "both"):
            raise typer.BadParameter("--render must be process, here or both")
        os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
        if cold:
            os.environ["GONIO_FIT_CACHE"] = tempfile.mkdtemp(prefix="gonio-bench-viewer-")
        modes = ("process", "here") if render == "both" else (render,)
        runs = [_drive(m, steps, size) for m in modes]
        if json_out:
            print_json(envelope("gonio-fit.bench-viewer", 3, cold=cold, runs=runs))
            return
        from rich.console import Console
        from rich.table import Table

        table = Table(title=f"viewer stalls under real events, {size}x{size} view (ms)")
        table.add_column("case")
        for r in runs:
            for col in ("worst", "median", "CPU worst", "frame after"):
                table.add_column(f"{r['render']}: {col}")
        for i, row in enumerate(runs[0]["cases"]):
            cells = [row["case"]]
            for r in runs:
                c = r["cases"][i]
                lat = c.get("frame_latency_max_ms")
                cells += [f"{c['max_ms']:.0f}", f"{c['median_ms']:.0f}", f"{c['cpu_max_ms']:.0f}",
                          "–" if lat is None else f"{lat:.0f}"]
            table.add_row(*cells)
        Console().print(table)
        for r in runs:
            warm = ", ".join(f"{k} angles {v:.1f} s" for k, v in r["kernel_warmup_s"].items())
            typer.echo(
                f"[{r['render']}] open -> first frame {r['open_to_first_frame_ms']:.0f} ms "
                f"(worst stall meanwhile {r['open_worst_stall_ms']:.0f} ms); kernel warm-up in "
                f"the background: {warm}; first edit applied after "
                f"{r['first_edit_applied_after_ms']:.0f} ms; worst stall "
                f"{r['worst_stall_ms']:.0f} ms ({r['worst_stall_case']}; budget "
                f"{STALL_BUDGET_MS:.0f} ms)")
