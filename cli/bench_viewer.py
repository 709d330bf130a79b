"""``gonio bench viewer``: how long the design window keeps a designer waiting.

Builds the real window offscreen (``QT_QPA_PLATFORM=offscreen``, the renderer's
standalone moderngl context: llvmpipe where there is no GPU) in this process and
drives it with real Qt events (mouse presses, moves and releases on the handles,
slider steps, combo choices, the variations grid as the window runs it). A mouse
move is followed by 16 ms of event processing (a 60 Hz mouse), each case by
processing until the window is idle (no frame, wheel or tile outstanding). A
*stall* is the longest the UI thread was busy at once: one event's dispatch, or
one pass of the event loop (the timers, the frames and tiles arriving, what they
trigger). Reported per case: median, 90th percentile and worst stall in wall time,
and the UI thread's own CPU time per event (``time.thread_time``: on a shared
machine wall time includes waiting for a core, thread CPU time does not), and how
long after its event the view showed the new frame. Every stall over the budget
(wall or thread CPU) is listed with the event and what the UI thread was doing in
it: a sampler thread reads the UI thread's Python stack every few milliseconds and
names the deepest gonio-fit function (and the library call under it; "Qt" when no
Python ran: painting, layout).

``--startup`` (default) also starts ``gonio view`` as a new process, three times:
with an empty cache folder (a fresh install), then twice more with that folder
(warm), and reports the time from the process start to the window shown, to the
first frame in it (a preview), and to the first full frame, with the window
process's CPU time to the first frame. ``--baseline DIR`` (another install of
gonio-fit, e.g. ``pip install --no-deps --target DIR`` of the main branch) times its
start-up beside this one's, interleaved, in the same run; ``--rounds N`` repeats.

``--render process`` (default) is the window as it ships: frames drawn in its render
process. ``--render here`` draws them on the UI thread (the window before the render
process); ``--render both`` runs the two in one process, side by side (process first:
it forks before this process has an OpenGL context). ``--cold`` points the cache at
a new empty folder first (a fresh install: no prefiltered environments, no values
computed by colour-science).
"""

from __future__ import annotations

import collections
import contextlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import typer
from gonio_fit.cli._common import envelope, print_json

STALL_BUDGET_MS = 100.0
FIRST_FRAME_BUDGET_S = 2.0
#: What a mouse at 60 Hz leaves between two moves.
MOVE_INTERVAL_S = 0.016
IDLE_TIMEOUT_S = 120.0
#: How often the sampler reads the UI thread's stack.
SAMPLE_S = 0.002
#: Stalls listed in the report (the worst first).
STALLS_LISTED = 12


def _stats(xs: list[float]) -> dict[str, float]:
    xs = sorted(xs)
    p90 = xs[min(len(xs) - 1, int(round(0.9 * (len(xs) - 1))))]
    return {"median_ms": 1e3 * statistics.median(xs), "p90_ms": 1e3 * p90,
            "max_ms": 1e3 * xs[-1], "n": len(xs)}


def _project_dirs() -> tuple[str, ...]:
    """Where gonio-fit's own modules live (the package maps cli/, viewer/ ... into it)."""
    import gonio_fit.cli
    import gonio_fit.viewer

    import gonio_fit

    return tuple(str(Path(m.__file__).parent) + os.sep
                 for m in (gonio_fit, gonio_fit.cli, gonio_fit.viewer))


def _label(frame) -> str:
    return f"{frame.f_globals.get('__name__', '?')}:{frame.f_code.co_qualname}"


class StackSampler:
    """Reads one thread's Python stack every :data:`SAMPLE_S` on a thread of its own and
    counts where it was: ``"<deepest gonio-fit function> > <innermost function>"``, or
    ``"Qt"`` when no gonio-fit code was on the stack (the event loop in C++: painting,
    layout). Counts only between :meth:`begin` and :meth:`end`."""

    def __init__(self, ident: int | None = None) -> None:
        self.ident = threading.get_ident() if ident is None else ident
        self._mine = _project_dirs()
        self._skip = __file__
        self._counts: collections.Counter | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="gonio-bench-sampler",
                                        daemon=True)
        self._thread.start()

    def begin(self) -> None:
        self._counts = collections.Counter()

    def end(self) -> collections.Counter:
        counts, self._counts = self._counts, None
        return counts if counts is not None else collections.Counter()

    def close(self) -> None:
        self._stop.set()

    def where(self, frame) -> str:
        leaf, mine = frame, None
        while frame is not None:  # from the innermost frame out, to the bench's own
            name = frame.f_code.co_filename
            if name == self._skip:
                break
            if name.startswith(self._mine):
                mine = frame
                break
            frame = frame.f_back
        if mine is None:
            return "Qt" if leaf.f_code.co_filename == self._skip else f"Qt > {_label(leaf)}"
        return _label(mine) if mine is leaf else f"{_label(mine)} > {_label(leaf)}"

    def _run(self) -> None:
        while not self._stop.wait(SAMPLE_S):
            counts = self._counts
            if counts is None:
                continue
            frame = sys._current_frames().get(self.ident)
            if frame is not None:
                counts[self.where(frame)] += 1
            del frame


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
    over: list[dict] = []
    current = {"case": "open"}
    win = None
    sampler = StackSampler()

    def busy(fn, event: str = "event loop pass") -> None:
        """Run ``fn`` on the UI thread and book it as one stall of the current case (wall
        and the UI thread's CPU time); one over the budget is listed with what ran."""
        sampler.begin()
        t0, c0 = time.perf_counter(), time.thread_time()
        fn()
        wall, thread_cpu = time.perf_counter() - t0, time.thread_time() - c0
        counts = sampler.end()
        stalls.setdefault(current["case"], []).append(wall)
        cpu.setdefault(current["case"], []).append(thread_cpu)
        if 1e3 * max(wall, thread_cpu) > STALL_BUDGET_MS:
            total = max(1, sum(counts.values()))
            over.append({"case": current["case"], "event": event, "wall_ms": 1e3 * wall,
                         "thread_cpu_ms": 1e3 * thread_cpu,
                         "where": [[k, round(n / total, 2)] for k, n in counts.most_common(4)]})

    def idle() -> bool:
        r = win.renderer
        settling = getattr(win, "_settle_timer", None)
        colour = getattr(win, "_illuminant_timer", None)
        plots = getattr(win, "_plot_timer", None)
        return (not win._render_timer.isActive() and win._pending_edit is None
                and (plots is None or not plots.isActive())
                and (settling is None or not settling.isActive())
                and (colour is None or not colour.isActive())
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
        for event, e in events:
            t0 = time.perf_counter()
            busy(e, event)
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
    # Opening goes on while the editor's plots are made and paint, a piece per pass, after
    # the window's first paint.
    plots = getattr(win, "_plot_timer", None)
    while ((plots is not None and plots.isActive()) or getattr(win.editor, "held_plots", None)
           ) and time.perf_counter() - t0 < IDLE_TIMEOUT_S:
        busy(qapp.processEvents)
        time.sleep(0.001)
    for _ in range(3):
        busy(qapp.processEvents)
        time.sleep(0.001)

    def drag_events(plot, item, to, n):
        """(press, moves..., release) as callables sending real mouse events."""
        vb = plot.getPlotItem().vb
        a = plot.mapFromScene(vb.mapViewToScene(item.pos()))
        b = plot.mapFromScene(vb.mapViewToScene(QtCore.QPointF(*to)))
        vp = plot.viewport()
        out = [("mouse press", lambda: QTest.mousePress(vp, LEFT, NOMOD, a))]
        for t in np.linspace(0.0, 1.0, n + 1)[1:]:
            p = QtCore.QPointF(a) + (QtCore.QPointF(b) - QtCore.QPointF(a)) * float(t)
            ev = QtGui.QMouseEvent(QtCore.QEvent.Type.MouseMove, p, vp.mapToGlobal(p), LEFT,
                                   LEFT, NOMOD)
            out.append(("mouse move", lambda ev=ev: QtWidgets.QApplication.sendEvent(vp, ev)))
        out.append(("mouse release", lambda: QTest.mouseRelease(vp, LEFT, NOMOD, b)))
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
        ("PageDown key", lambda: QTest.keyClick(slider, QtCore.Qt.Key.Key_PageDown))
        for _ in range(min(steps, 9))])
    run("gloss slider drag", [("slider press", lambda: slider.setSliderDown(True))]
        + [("slider move", lambda v=v: slider.setValue(int(v)))
           for v in np.linspace(60, 20, steps)]
        + [("slider release", lambda: slider.setSliderDown(False))])
    view = win.view_panel.scene_view
    centre = QtCore.QPointF(view.width() / 2, view.height() / 2)
    orbit = [("mouse press", lambda: QTest.mousePress(view, LEFT, NOMOD, centre.toPoint()))]
    for i in range(1, steps + 1):
        p = centre + QtCore.QPointF(4.0 * i, 1.0 * i)
        ev = QtGui.QMouseEvent(QtCore.QEvent.Type.MouseMove, p, view.mapToGlobal(p), LEFT,
                               LEFT, NOMOD)
        orbit.append(("mouse move", lambda ev=ev: QtWidgets.QApplication.sendEvent(view, ev)))
    orbit.append(("mouse release", lambda: QTest.mouseRelease(view, LEFT, NOMOD, p.toPoint())))
    run("orbit drag in the view", orbit)
    combo = win.view_panel.sample_combo
    run("switch to a 3-angle sample", [("sample chosen", lambda: combo.activated.emit(1))])
    win.set_mode("data")
    run("3-angle data point drag (refit)", drag_events(
        ed.channel_plots[0], ed.point_handles[0][1], (45.0, 50.0), steps))
    run("switch back", [("sample chosen", lambda: combo.activated.emit(0))])
    current["case"] = "setup"
    busy(lambda: win.set_standard(D.set_face_ab(start, 20.0, 30.0)), "standard set")
    busy(lambda: win.set_view(split=True), "split view on")
    pump(None)
    run("drag with standard, split view", drag_events(
        ed.channel_plots[0], ed.point_handles[0][2], (45.0, 30.0), steps))
    ill = win.view_panel.illuminant_combo
    run("illuminant switch (A, F11, D65, data)", [
        (f"illuminant {i}", lambda i=i: ill.setCurrentIndex(ill.findData(i)))
        for i in ("A", "F11", "D65", "data")])
    current["case"] = "setup"
    busy(lambda: win.set_view(split=False), "split view off")
    pump(None)
    grid_ms = []
    run("open the variations tab", [("tab chosen", lambda: win.tabs.setCurrentIndex(1))])
    for cat in D.VARIATION_CATEGORIES:
        t0 = time.perf_counter()
        run("variations grid (as the window runs it)",
            [(f"category {cat}", lambda cat=cat: win.set_variation_category(cat))])
        grid_ms.append(1e3 * (time.perf_counter() - t0))
    tile = win.variations_panel.buttons[(0, 0)]  # never the current design
    run("click a variation tile", [("tile clicked", lambda: QTest.mouseClick(tile, LEFT))])
    win.tabs.setCurrentIndex(0)
    pump(None)
    warmup_s = {str(k): v for k, v in sorted(win.warmup.seconds.items())}
    tile_px = win.variations_panel.tile_px("face")
    win.close()
    qapp.processEvents()
    sampler.close()

    rows = []
    for k, v in stalls.items():
        if k in ("open", "setup"):
            continue
        row = {"case": k, **_stats(v),
               "thread_cpu_median_ms": 1e3 * statistics.median(cpu[k]),
               "thread_cpu_max_ms": 1e3 * max(cpu[k])}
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
        "open_worst_thread_cpu_ms": 1e3 * max(cpu["open"]),
        "kernel_warmup_s": warmup_s,
        "first_edit_applied_after_ms": 1e3 * first_edit_applied_s,
        "first_edit_held_and_applied": bool(held),
        "cases": rows,
        "variations_grid_ms": grid_ms,
        "variation_tile_px": tile_px,
        "worst_stall_ms": worst["max_ms"],
        "worst_stall_case": worst["case"],
        "worst_thread_cpu_ms": max(r["thread_cpu_max_ms"] for r in rows),
        "stall_budget_ms": STALL_BUDGET_MS,
        "over_budget": sorted(over, key=lambda o: -max(o["wall_ms"], o["thread_cpu_ms"])),
    }


#: Run as ``python -c PROBE ARGS...``: ``gonio view ARGS`` as a user starts it, with the
#: window's class wrapped on import (nothing else changes) to print, as one JSON line,
#: the seconds from this interpreter's start to the window shown, to the first frame
#: given to it, to that frame painted on screen (the event-loop pass that paints it
#: done) and to the first full (not preview) frame, and the CPU time of this process
#: and of its render process to the first frame; then the process exits.
PROBE = """
import importlib.abc, importlib.util, json, os, sys, time

def since_start():
    with open('/proc/self/stat') as fh:
        ticks = int(fh.read().rsplit(')', 1)[1].split()[19])
    with open('/proc/uptime') as fh:
        up = float(fh.read().split()[0])
    return up - ticks / os.sysconf('SC_CLK_TCK')

T0 = time.perf_counter() - since_start()
marks = {}

def children_cpu():
    import multiprocessing
    total = 0.0
    for p in multiprocessing.active_children():
        try:
            with open(f'/proc/{p.pid}/stat') as fh:
                f = fh.read().rsplit(')', 1)[1].split()
            total += (int(f[11]) + int(f[12])) / os.sysconf('SC_CLK_TCK')
        except (OSError, ValueError, IndexError):
            pass
    return total

def patch(mod):
    W = mod.ViewerWindow
    show, shown = W.show, W._show_frame

    def exit_():
        sys.stdout.write(json.dumps(marks) + chr(10))
        sys.stdout.flush()
        os._exit(0)

    def on_screen():
        marks.setdefault('first_frame_on_screen_s', time.perf_counter() - T0)
        if 'full_frame_s' in marks:
            exit_()

    def show_(self):
        from PySide6 import QtCore

        class Painted(QtCore.QObject):
            def eventFilter(self_, obj, ev):
                if ev.type() == QtCore.QEvent.Type.Paint and 'first_frame_s' in marks:
                    QtCore.QTimer.singleShot(0, on_screen)  # once this paint is done
                return False

        self._probe_painted = Painted()
        self.view_panel.scene_view.installEventFilter(self._probe_painted)
        out = show(self)
        marks.setdefault('window_shown_s', time.perf_counter() - T0)
        return out

    def shown_(self, *args, **kw):
        out = shown(self, *args, **kw)
        if out is not None:
            t = time.perf_counter() - T0
            marks.setdefault('first_frame_s', t)
            marks.setdefault('first_frame_preview', bool(self.showing_preview))
            marks.setdefault('first_frame_cpu_s', time.process_time())
            marks.setdefault('first_frame_render_cpu_s', children_cpu())
            if not self.showing_preview:
                marks['full_frame_s'] = t
                if 'first_frame_on_screen_s' in marks:
                    exit_()
        return out

    W.show, W._show_frame = show_, shown_

class Hook(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name != 'gonio_fit.viewer.app.window':
            return None
        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(name)
        run = spec.loader.exec_module

        def exec_module(m):
            run(m)
            patch(m)

        spec.loader.exec_module = exec_module
        return spec

sys.meta_path.insert(0, Hook())
sys.argv = ['gonio', 'view', *sys.argv[1:]]
from gonio_fit.cli.main import run
run()
"""


def _start_once(cache: str, args: list[str], python: str | None = None,
                site: str | None = None) -> dict:
    """One ``gonio view`` process (:data:`PROBE`) with ``cache`` as its cache folder (and
    ``python``, another interpreter, or ``site``, a folder put first on its path: another
    install of gonio-fit, side by side)."""
    env = {**os.environ, "GONIO_FIT_CACHE": cache, "QT_QPA_PLATFORM": "offscreen"}
    if site is not None:
        env["PYTHONPATH"] = os.pathsep.join([site, *filter(None, [env.get("PYTHONPATH")])])
    r = subprocess.run([python or sys.executable, "-c", PROBE, *args], env=env,
                       capture_output=True, text=True, timeout=IDLE_TIMEOUT_S)
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith("{")]
    if not lines:
        tail = (r.stderr or r.stdout).strip().splitlines()[-1:] or [f"exit {r.returncode}"]
        return {"error": tail[0]}
    return json.loads(lines[-1])


def _startup(args: list[str], warm_runs: int = 2, baseline: str | None = None,
             rounds: int = 1) -> dict:
    """``gonio view`` from a fresh cache folder, then ``warm_runs`` times more on it;
    with ``baseline`` (a folder holding another install of gonio-fit, e.g. ``pip install
    --target DIR`` of the main branch) the same for it, interleaved: a round is the
    baseline cold, this one cold, then the warm starts of each in turn."""
    out = {"args": args, "cold": [], "warm": [], "baseline": baseline,
           "baseline_cold": [], "baseline_warm": []}
    sides = [("baseline_", baseline), ("", None)] if baseline else [("", None)]
    for _ in range(rounds):
        with contextlib.ExitStack() as stack:
            caches = {p: stack.enter_context(tempfile.TemporaryDirectory(
                prefix="gonio-bench-view-start-")) for p, _ in sides}
            for p, site in sides:
                out[f"{p}cold"].append(_start_once(caches[p], args, site=site))
            for _ in range(warm_runs):
                for p, site in sides:
                    out[f"{p}warm"].append(_start_once(caches[p], args, site=site))
    return out


def _print_startup(st: dict) -> None:
    def fmt(r: dict) -> str:
        if "error" in r:
            return f"failed: {r['error']}"
        first = "preview" if r.get("first_frame_preview") else "full"
        on_screen = r.get("first_frame_on_screen_s")
        painted = "" if on_screen is None else f", on screen {on_screen:.2f} s"
        return (f"window shown {r['window_shown_s']:.2f} s, first frame ({first}) "
                f"{r['first_frame_s']:.2f} s{painted} (CPU: window process "
                f"{r['first_frame_cpu_s']:.2f} s, render process "
                f"{r.get('first_frame_render_cpu_s', float('nan')):.2f} s), full frame "
                f"{r['full_frame_s']:.2f} s")

    typer.echo(f"gonio view {' '.join(st['args'])} from the process start (target first "
               f"frame {FIRST_FRAME_BUDGET_S:g} s):")
    sides = [("baseline_", f"baseline {st['baseline']}: "), ("", "")] if st["baseline"] \
        else [("", "")]
    for p, label in sides:
        for r in st[f"{p}cold"]:
            typer.echo(f"  {label}cold (empty cache folder): {fmt(r)}")
        for r in st[f"{p}warm"]:
            typer.echo(f"  {label}warm: {fmt(r)}")


def register(bench_app: typer.Typer) -> None:
    @bench_app.command("viewer")
    def bench_viewer(
        steps: int = typer.Option(30, "--steps", min=2, help="Mouse moves per drag case."),
        size: int = typer.Option(420, "--size", min=32, help="3-D view size in pixels (square)."),
        render: str = typer.Option(
            "process", "--render", help="process (as shipped), here (on the UI thread) "
            "or both, side by side in one run."),
        cold: bool = typer.Option(False, "--cold", help="Start from an empty cache folder."),
        startup: bool = typer.Option(
            True, "--startup/--no-startup", help="Also time `gonio view` from a new "
            "process to its first frame: cold (empty cache folder), then warm."),
        events: bool = typer.Option(
            True, "--events/--no-events", help="Drive the window with events (the stalls)."),
        baseline: Path | None = typer.Option(  # noqa: B008
            None, "--baseline", help="A folder with another install of gonio-fit (pip "
            "install --target DIR): its start-up timed beside this one's, interleaved."),
        rounds: int = typer.Option(1, "--rounds", min=1, help="Start-up rounds (each: "
                                   "cold, then two warm starts)."),
        json_out: bool = typer.Option(False, "--json", help="Print a JSON envelope."),
    ) -> None:
        """Time the viewer's stalls under real events (offscreen), and its start-up."""
        if render not in ("process", "here", "both"):
            raise typer.BadParameter("--render must be process, here or both")
        os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
        # First, before this process has a window or a cache folder of its own.
        start = _startup([], baseline=str(baseline) if baseline else None,
                         rounds=rounds) if startup else None
        if cold:
            os.environ["GONIO_FIT_CACHE"] = tempfile.mkdtemp(prefix="gonio-bench-viewer-")
        modes = ("process", "here") if render == "both" else (render,)
        runs = [_drive(m, steps, size) for m in modes] if events else []
        if json_out:
            print_json(envelope("gonio-fit.bench-viewer", 5, cold=cold, runs=runs,
                                startup=start))
            return
        if start is not None:
            _print_startup(start)
        if runs:
            _print_runs(runs, size)


def _print_runs(runs: list[dict], size: int) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"viewer stalls under real events, {size}x{size} view (ms; CPU: "
                        "the UI thread's own)")
    table.add_column("case")
    for r in runs:
        for col in ("worst", "median", "CPU worst", "CPU median", "frame after"):
            table.add_column(f"{r['render']}: {col}")
    for i, row in enumerate(runs[0]["cases"]):
        cells = [row["case"]]
        for r in runs:
            c = r["cases"][i]
            lat = c.get("frame_latency_max_ms")
            cells += [f"{c['max_ms']:.0f}", f"{c['median_ms']:.0f}",
                      f"{c['thread_cpu_max_ms']:.0f}", f"{c['thread_cpu_median_ms']:.0f}",
                      "–" if lat is None else f"{lat:.0f}"]
        table.add_row(*cells)
    Console().print(table)
    for r in runs:
        warm = ", ".join(f"{k} angles {v:.1f} s" for k, v in r["kernel_warmup_s"].items())
        typer.echo(
            f"[{r['render']}] open -> first frame {r['open_to_first_frame_ms']:.0f} ms "
            f"(worst stall meanwhile {r['open_worst_stall_ms']:.0f} ms, UI thread CPU "
            f"{r['open_worst_thread_cpu_ms']:.0f} ms); kernel warm-up in the background: "
            f"{warm}; first edit applied after {r['first_edit_applied_after_ms']:.0f} ms; "
            f"worst stall {r['worst_stall_ms']:.0f} ms ({r['worst_stall_case']}), worst UI "
            f"thread CPU in one event {r['worst_thread_cpu_ms']:.0f} ms (budget "
            f"{STALL_BUDGET_MS:.0f} ms)")
        for o in r["over_budget"][:STALLS_LISTED]:
            where = "; ".join(f"{k} {100 * f:.0f} %" for k, f in o["where"]) or "(no sample)"
            typer.echo(f"  {o['wall_ms']:.0f} ms wall / {o['thread_cpu_ms']:.0f} ms CPU: "
                       f"{o['case']}, {o['event']}: {where}")
