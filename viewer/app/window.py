"""The interactive goniochromatic design window (PySide6 + pyqtgraph): the controller.

Shimizu, Meyer & Wingard, *Interactive Goniochromatic Color Design*, section 5. The
window holds the state (undo history, palette, standard, view settings) and wires
the panels to :mod:`gonio_fit.viewer.design`, where every edit is computed:

- :mod:`.view_panel`: the 3-D view, its controls, typed values, warnings;
- :mod:`.editor`: the L*, a*, b* and a*-b* plots with their handles (5.1-5.3);
- :mod:`.variations_panel`: the variations grid (5.4);
- :mod:`.compare_panel`: the standard, split view and ΔE00 per angle;
- :mod:`.palette_panel`: the palette bars (5.6).

The 3-D scene is the renderer's standalone moderngl context (``Scene``), shown as an
image, so the whole window works offscreen (``QT_QPA_PLATFORM=offscreen``). The live
view, the wheel and the variation tiles are drawn in a child process
(:mod:`.render_client`, :mod:`.render_server`): a frame takes 0.3-1 s of llvmpipe and
moderngl holds the GIL meanwhile, so drawn here it would freeze the window. The
window sends the latest design and shows each frame when it comes; ``render_now``
draws here, synchronously (tests, screenshots). A split view is the renderer's own
(``SceneSettings.split``: the standard on the left half, the design on the right).

Drags preview the edit computed from the design at the start of the drag (so a
rotation is not compounded move by move) and commit one undo step on release. While a
drag, slider, orbit or zoom moves, the view asks for the renderer's preview frames
(``SceneSettings.preview``: a quarter of the shading, no CPU coat blend), then one full
frame on release (an orbit: :data:`SETTLE_MS` after its last step). The
refit kernel is compiled on a background thread while the window opens
(:class:`.warmup.FitWarmup`); a drag that arrives before it is ready is held (the
handle follows the mouse, the curve follows when the kernel is there) instead of
freezing the window.

Opening: with a render process the window is shown before the editor's plots exist;
they are made a piece per event-loop pass after its first paint (a 0.1-0.2 s share of
the first frame otherwise), then let paint one at a time, as they are again when the
standard's table appears or goes (:meth:`_paint_next_plot`): painted together, the
four plots are one stall of 0.1-0.2 s.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from gonio_fit.viewer import design as D
from gonio_fit.viewer.app.compare_panel import ComparePanel
from gonio_fit.viewer.app.editor import MODES, EditorPanel
from gonio_fit.viewer.app.menus import Menus
from gonio_fit.viewer.app.palette_panel import PalettePanel
from gonio_fit.viewer.app.qt import QtCore, QtGui, QtWidgets, pg
from gonio_fit.viewer.app.render_client import RenderClient
from gonio_fit.viewer.app.render_server import draw_frame, draw_grid, scene_design
from gonio_fit.viewer.app.startup import (
    DEFAULT_RENDER_SIZE,
    PendingFrame,
    initial_view,
    settings_kw,
    shape_view,
    start_renderer,
)
from gonio_fit.viewer.app.variations_panel import VariationsPanel
from gonio_fit.viewer.app.view_panel import DATA_ILLUMINANT, ViewPanel, slider_to_sharpness
from gonio_fit.viewer.app.warmup import FitWarmup

from gonio_fit.io.atomic import atomic_path

__all__ = ["ViewerWindow", "ensure_app"]

MAX_RENDER_SIDE = 560
#: An orbit, zoom or light move counts as one interaction until this long after its
#: last step: its frames are previews (``SceneSettings.preview``), then one full frame.
SETTLE_MS = 200
WARMUP_POLL_MS = 30
WARMUP_DELAY_MS = 3000


def ensure_app() -> QtWidgets.QApplication:
    app = QtWidgets.QApplication.instance()
    if app is None:
        app = QtWidgets.QApplication(["gonio view"])
    pg.setConfigOptions(antialias=True, background="w", foreground="k")
    return app  # type: ignore[return-value]


def _default_scene_factory(width: int, height: int):
    from gonio_fit.viewer.render.scene import Scene

    return Scene(width=width, height=height)


def _strip(control: np.ndarray, gloss_gu: float, width: int, height: int) -> np.ndarray:
    from gonio_fit.viewer.render.scene import strip_image

    return strip_image(control, gloss_gu, width, height)


def _scene_settings(**kw):
    from gonio_fit.viewer.render.scene import SceneSettings

    return SceneSettings(**kw)


class ViewerWindow(QtWidgets.QMainWindow):
    """The design window. ``designs`` are the opened samples; the first is current."""

    designChanged = QtCore.Signal()

    def __init__(
        self,
        designs: Sequence[D.Design],
        *,
        scene_factory: Callable[[int, int], Any] | None = None,
        strip_fn: Callable[..., np.ndarray] | None = None,
        settings_fn: Callable[..., Any] | None = None,
        render_size: tuple[int, int] = DEFAULT_RENDER_SIZE,
        thumb_size: int | None = None,
        path: str | Path | None = None,
        background_render: bool = True,
        shape: str = "sphere",
        renderer: tuple[RenderClient, PendingFrame] | None = None,
    ) -> None:
        """``renderer``: a render process already started, asked for the first frame
        (:func:`.startup.start_renderer`, which ``gonio view`` calls before it imports
        the widgets); else one is started here (``background_render``)."""
        super().__init__()
        pg.setConfigOptions(antialias=True, background="w", foreground="k")
        if not designs:
            raise ValueError("the viewer needs at least one design")
        self._scene_factory = scene_factory or _default_scene_factory
        self.strip_fn = strip_fn or _strip
        self._settings_fn = settings_fn or _scene_settings
        self.samples: list[D.Design] = list(designs)
        self.last_error = ""
        self.history = D.History(self.samples[0])
        self.palette = D.Palette()
        for d in self.samples:
            self.palette = self.palette.add(d)
        self.path: Path | None = Path(path) if path is not None else None
        self.standard: D.Design | None = None
        self.extra_standards: list[D.Design] = []
        self.illuminant = DATA_ILLUMINANT
        self._preview: D.Design | None = None
        self.drag_origin: D.Design | None = None
        self.drag_anchor: tuple[float, float] = (0.0, 0.0)
        self._pending_edit: Callable[[D.Design], D.Design] | None = None
        self._commit_pending = False
        self.mode = "data"
        self.render_size = render_size
        #: Fixed variation tile size (tests); None: the size that fills the tab.
        self.thumb_size = thumb_size
        self.view = initial_view(shape)
        self.variation_category = "face"
        self.variation_steps = D.VariationSteps()
        self.variation_cells: dict[tuple[int, int], D.Variation] = {}
        self.timings: dict[str, float] = {}
        self._scene = None
        self._thumb_scene = None
        self._seen_cache: dict[tuple, tuple[D.Design, D.Design]] = {}
        #: View frames shown (either path); the bench and tests wait on it.
        self.frames_shown = 0
        #: Whether the frame shown is a preview (an interaction's, a full one follows).
        self.showing_preview = False
        #: The render process (None: every frame is drawn here, synchronously). Started
        #: before the warm-up thread, so that a forked child copies no running thread.
        self.renderer: RenderClient | None = None
        pending = None
        if renderer is not None:
            self.renderer, pending = renderer
        elif background_render and scene_factory is None:
            try:
                # The first frame (a preview) is asked for now: the child draws it while
                # this process builds the window; the full frame follows.
                self.renderer, pending = start_renderer(self.design, shape, render_size)
            except Exception as exc:  # drawn here instead: slower, never broken
                self.last_error = f"render process failed to start: {exc}"
        observers = sorted({d.observer for d in self.samples})
        sources = sorted({d.illuminant for d in self.samples})
        self.warmup = FitWarmup([len(d.angles_deg) for d in self.samples]
                                + [len(D.MANUFACTURE_ANGLES_DEG)],
                                then=lambda: D.prepare_illuminants(observers, sources),
                                start=self.renderer is None)
        if pending is not None:
            early = pending.take(lambda img, seconds, error: self._show_frame(
                img, seconds, error, None, pending.preview))
            if early is not None:
                QtCore.QTimer.singleShot(0, lambda: self._show_frame(*early, None,
                                                                     pending.preview))

        self.setWindowTitle("gonio view")
        self._build_ui()
        self.menus = Menus(self)
        #: Lets the editor's plots paint, one at a time (:meth:`showEvent`).
        self._awaited_paint: QtWidgets.QWidget | None = None
        self._plot_timer = QtCore.QTimer(self, interval=1)
        self._plot_timer.timeout.connect(self._paint_next_plot)
        self._render_timer = QtCore.QTimer(self, singleShot=True, interval=0)
        self._render_timer.timeout.connect(self.render_scene)
        self._settle_timer = QtCore.QTimer(self, singleShot=True, interval=SETTLE_MS)
        self._settle_timer.timeout.connect(self._settled)
        self._variations_timer = QtCore.QTimer(self, singleShot=True, interval=120)
        self._variations_timer.timeout.connect(self.start_variations)
        #: The grid being rendered a tile per event (see :meth:`start_variations`).
        self._variation_job = None
        self._variation_step_timer = QtCore.QTimer(self, singleShot=True, interval=0)
        self._variation_step_timer.timeout.connect(self.variation_step)
        self._model_job = None
        self._model_timer = QtCore.QTimer(self, interval=WARMUP_POLL_MS)
        self._model_timer.timeout.connect(self._model_done)
        self._warmup_timer = QtCore.QTimer(self, interval=WARMUP_POLL_MS)
        self._warmup_timer.timeout.connect(self._apply_pending)
        self._illuminant_timer = QtCore.QTimer(self, interval=WARMUP_POLL_MS)
        self._illuminant_timer.timeout.connect(self._illuminant_prepared)
        # With a render process, the kernel warm-up waits for the first full frame (both
        # want the cores; the frame is what a designer sees first), at most this long.
        QtCore.QTimer.singleShot(WARMUP_DELAY_MS, self.warmup.start)
        #: The first full frame is asked for when the window is shown (:meth:`showEvent`).
        self._full_frame_on_show = pending is not None
        self.set_mode("data")
        self.refresh()

    # -- state ----------------------------------------------------------------------

    @property
    def design(self) -> D.Design:
        """What the window shows: the drag preview, else the current design."""
        return self._preview if self._preview is not None else self.history.present

    def commit(self, new: D.Design) -> None:
        """Make ``new`` current (one undo step)."""
        self._preview = None
        self.drag_origin = None
        self.history = self.history.commit(new)
        self.refresh()

    def undo(self) -> None:
        self._preview = None
        self.history = self.history.undo()
        self.refresh()

    def redo(self) -> None:
        self._preview = None
        self.history = self.history.redo()
        self.refresh()

    def open_designs(self, designs: Sequence[D.Design], path: str | Path | None = None) -> None:
        if not designs:
            return
        self.samples = list(designs)
        self.warmup.add(len(d.angles_deg) for d in designs)
        for d in designs:
            self.palette = self.palette.add(d)
        self.path = Path(path) if path is not None else None
        self._fill_sample_combo()
        self.commit(designs[0])

    def begin_drag(self, anchor: tuple[float, float] = (0.0, 0.0)) -> None:
        if self.drag_origin is None:
            self.drag_origin = self.history.present
            self.drag_anchor = anchor

    def drag_to(self, edit: Callable[[D.Design], D.Design]) -> None:
        if self.drag_origin is None:
            self.begin_drag()
        if not self.warmup.ready(len(self.drag_origin.angles_deg)):
            # The refit kernel is still compiling: hold the latest edit, never block.
            self._pending_edit = edit
            self._warmup_timer.start()
            self.statusBar().showMessage("preparing the fitter (first use)…", 2000)
            return
        try:
            self._preview = edit(self.drag_origin)
        except Exception as exc:  # an edit must never take the window down
            self.report_error(f"edit failed: {exc}")
            return
        self.refresh(preview=True)

    def end_drag(self) -> None:
        if self._pending_edit is not None:
            self._commit_pending = True
            return
        new = self._preview
        self.drag_origin = None
        self._preview = None
        if new is not None:
            self.commit(new)
        else:
            self.refresh()

    def _apply_pending(self) -> None:
        edit = self._pending_edit
        if edit is None or self.drag_origin is None:
            self._warmup_timer.stop()
            self._pending_edit = None
            return
        if not self.warmup.ready(len(self.drag_origin.angles_deg)):
            return
        self._warmup_timer.stop()
        self._pending_edit = None
        self.drag_to(edit)
        if self._commit_pending:
            self._commit_pending = False
            self.end_drag()

    # -- building the window -------------------------------------------------------

    def _build_ui(self) -> None:
        central = QtWidgets.QWidget()
        self.setCentralWidget(central)
        outer = QtWidgets.QVBoxLayout(central)
        split = QtWidgets.QSplitter(QtCore.Qt.Orientation.Horizontal)
        outer.addWidget(split, 1)
        self.view_panel = ViewPanel(self)
        split.addWidget(self.view_panel)
        right = QtWidgets.QWidget()
        rv = QtWidgets.QVBoxLayout(right)
        rv.setContentsMargins(0, 0, 0, 0)
        self.tabs = QtWidgets.QTabWidget()
        # With a render process (the live window) the plots are made after the first frame.
        self.editor = EditorPanel(self, staged=self.renderer is not None)
        self.variations_panel = VariationsPanel(self)
        self.variations_panel.resized.connect(self._schedule_variations)
        self.tabs.addTab(self.editor, "Editor")
        self.tabs.addTab(self.variations_panel, "Variations")
        self.tabs.setTabToolTip(
            0, "Edit data points, hue/saturation/brightness or face/flop/travel θc")
        self.tabs.setTabToolTip(1, "Click a variation closer to what you want (paper 5.4)")
        self.tabs.currentChanged.connect(lambda _i: self._schedule_variations())
        rv.addWidget(self.tabs, 1)
        self.compare_panel = ComparePanel(self)
        rv.addWidget(self.compare_panel)
        split.addWidget(right)
        split.setStretchFactor(0, 2)
        split.setStretchFactor(1, 3)
        split.setSizes([500, 780])
        self.palette_panel = PalettePanel(self)
        outer.addWidget(self.palette_panel)
        self.statusBar()
        self._fill_sample_combo()
        self.resize(1280, 900)

    # -- refresh ------------------------------------------------------------------------

    def comparison(self):
        """(Comparison or None, message): the current design against the standard, both
        seen under the chosen illuminant."""
        if self.standard is None:
            return None, ""
        try:
            trial = self.seen(self.design)[0]
            std = self.seen(self.standard)[0]
            return D.compare_to_standard(trial, std), ""
        except ValueError as exc:
            return None, str(exc)

    def refresh(self, preview: bool = False) -> None:
        """Show ``self.design`` everywhere; cheap enough to call on every drag move."""
        d = self.design
        self.editor.show_design(d, preview, self.standard)
        self._update_labels(d)
        t0 = time.perf_counter()
        comparison, error = self.comparison()
        if (comparison is not None) == self.compare_panel.table.isHidden() and self.isVisible():
            # The table under the plots appears or goes: they are laid out anew, then
            # painted one at a time.
            self._hold_plots()
        self.compare_panel.show_comparison(comparison, error)
        self.timings["compare_s"] = time.perf_counter() - t0
        if not preview:
            self.editor.readout.setText(" ")
            self.menus.undo_action.setEnabled(self.history.can_undo)
            self.menus.redo_action.setEnabled(self.history.can_redo)
            self.palette_panel.update_entries(self.palette, self.history.present)
            self._schedule_variations()
        self._render_timer.start()
        self.designChanged.emit()

    def _update_labels(self, d: D.Design) -> None:
        self.view_panel.show_values(d)
        msgs = d.messages()
        from gonio_fit.gloss import GU_MAX

        if d.gloss_gu > GU_MAX:
            msgs.append(f"gloss above {GU_MAX:g} GU is shown as a mirror clear coat (clamped)")
        if self.last_error:
            msgs.append(self.last_error)
        self.view_panel.flags_label.setText("\n".join(f"⚠ {m}" for m in msgs))
        star = "" if any(d is s for s in self.samples) else " *"
        where = f" — {self.path.name}" if self.path else ""
        self.setWindowTitle(f"gonio view — {d.name}{star}{where}")
        combo = self.view_panel.sample_combo
        index = next((i for i, s in enumerate(self.samples) if s is d), -1)
        if index >= 0 and combo.currentIndex() != index:
            combo.blockSignals(True)
            combo.setCurrentIndex(index)
            combo.blockSignals(False)

    def _fill_sample_combo(self) -> None:
        combo = self.view_panel.sample_combo
        combo.blockSignals(True)
        combo.clear()
        for name in D.display_names(self.samples):
            combo.addItem(name)
        combo.blockSignals(False)
        self._fill_standards()

    def _fill_standards(self) -> None:
        seen: list[D.Design] = []
        for d in [*self.extra_standards, *self.samples, *self.palette.entries]:
            if not any(d is s for s in seen):
                seen.append(d)
        if self.standard is not None and not any(self.standard is s for s in seen):
            seen.insert(0, self.standard)
        self.compare_panel.fill(seen, self.standard)

    # -- rendering ---------------------------------------------------------------------

    def seen(self, d: D.Design) -> tuple[D.Design, D.Design]:
        """(report, render) designs of ``d`` under the chosen illuminant."""
        ill = d.illuminant if self.illuminant == DATA_ILLUMINANT else self.illuminant
        if ill.upper() == d.illuminant.upper():
            return d, d
        key = (d, ill)
        hit = self._seen_cache.get(key)
        if hit is None:
            if not (self.warmup.ready(len(d.angles_deg)) and self.warmup.prepared.is_set()):
                # The colour values are still being prepared off this thread: the data's
                # light meanwhile, the chosen one when they are there.
                self.warmup.start()
                self._illuminant_timer.start()
                return d, d
            hit = D.under_illuminant(d, ill)
            if len(self._seen_cache) > 64:
                self._seen_cache.clear()
            self._seen_cache[key] = hit
        return hit

    def _illuminant_prepared(self) -> None:
        if self.warmup.prepared.is_set():
            self._illuminant_timer.stop()
            self.refresh()

    def _settings_kw(self, thumb: bool = False) -> dict[str, Any]:
        return settings_kw(self.view, split=self.standard is not None, thumb=thumb)

    def _settings(self, thumb: bool = False):
        return self._settings_fn(**self._settings_kw(thumb))

    def report_error(self, message: str) -> None:
        self.last_error = message
        self.statusBar().showMessage(message, 10000)
        self._update_labels(self.design)

    def scene(self):
        """The view's renderer here (synchronous frames), at the view's size."""
        w, h = self.render_size
        if self._scene is None:
            self._scene = self._scene_factory(w, h)
        elif (self._scene.width, self._scene.height) != (w, h):
            self._scene.resize(w, h)
        return self._scene

    def view_resized(self, width: int, height: int) -> None:
        """Render at the size the view has (capped: llvmpipe cost grows with pixels)."""
        side = int(max(128, min(width, height, MAX_RENDER_SIDE)))
        if (side, side) != tuple(self.render_size):
            self.render_size = (side, side)
            if self._scene is not None:
                try:
                    self._scene.resize(side, side)
                except Exception as exc:
                    self.report_error(f"resize failed: {exc}")
            self._render_timer.start()

    def _draw(self, s, d: D.Design, thumb: bool = False) -> np.ndarray:
        """``d`` alone drawn in scene ``s`` here, synchronously."""
        return draw_frame(s, (s.width, s.height), self._settings(thumb),
                          scene_design(self.seen(d)[1]), None)

    def _frame(self, preview: bool):
        """(size, settings, design, standard, captions) of the view's next frame;
        ``preview``: the renderer's interaction frame (``SceneSettings.preview``: shaded
        at half resolution over the full-resolution background, the coat from two
        ladder levels), at the view's size."""
        kw = {**self._settings_kw(), "preview": bool(preview)}
        d = self.design
        standard = captions = None
        if kw["split"]:
            standard = scene_design(self.seen(self.standard)[1])
            captions = (f"standard: {self.standard.name}", f"design: {d.name}")
        return tuple(self.render_size), kw, scene_design(self.seen(d)[1]), standard, captions

    def render_scene(self, sync: bool = False) -> np.ndarray | None:
        """Draw the current design into the 3-D view (normally via a 0 ms timer): sent
        to the render process, shown when it comes back; ``sync`` (or without the
        process) drawn here and returned. In split view the renderer draws the standard
        on its left half."""
        preview = self.interacting
        try:
            size, kw, design, standard, captions = self._frame(preview)
        except Exception as exc:  # e.g. an illuminant the colour path refuses
            self.report_error(f"render failed: {exc}")
            return None
        client = self.renderer
        if not sync and client is not None and client.alive:
            client.view(RenderClient.frame_args("view", size, kw, design, standard),
                        lambda img, seconds, error: self._show_frame(img, seconds, error,
                                                                     captions, preview))
            return None
        try:
            t0 = time.perf_counter()
            s = self.scene()
            img = draw_frame(s, size, self._settings_fn(**kw), design, standard)
            seconds = time.perf_counter() - t0
        except Exception as exc:  # a renderer failure must not close the window
            self.report_error(f"render failed: {exc}")
            return None
        return self._show_frame(img, seconds, "", captions, preview)

    def _show_frame(self, img: np.ndarray | None, seconds: float, error: str,
                    captions: tuple[str, str] | None,
                    preview: bool = False) -> np.ndarray | None:
        if img is None:
            self.report_error(f"render failed: {error}")
            return None
        self.timings["render_s"] = seconds
        if self.last_error:
            self.last_error = ""
            self._update_labels(self.design)
        self.view_panel.scene_view.show_image(img, captions, shown_size=self.render_size)
        self.frames_shown += 1
        self.showing_preview = preview
        if not preview:  # the full frame follows a first preview: let it have the cores
            self.warmup.start()
        kind = "preview" if preview else "render"
        self.statusBar().showMessage(f"{kind} {1e3 * seconds:.0f} ms", 3000)
        return img

    def render_now(self) -> np.ndarray | None:
        """Render synchronously, here (tests, screenshots, benchmarks)."""
        self._render_timer.stop()
        return self.render_scene(sync=True)

    def render_hdr(self) -> np.ndarray:
        r = self.seen(self.design)[1]
        s = self.scene()
        s.set_settings(self._settings_fn(**{**self._settings_kw(), "split": False}))
        s.set_design(**scene_design(r))
        return s.render_hdr()

    def _schedule_variations(self) -> None:
        if self.tabs.currentIndex() == 1:
            self._variations_timer.start()

    def render_variations(self) -> None:
        """Render the variations grid of the current category now, here (paper 5.4):
        tests, screenshots. The same one-pass grid (``Scene.render_tiles``) that the
        render process draws for the window (:meth:`start_variations`)."""
        self.start_variations(step=False)
        job = self._variation_job
        if job is None or not job["todo"]:
            return
        t0 = time.perf_counter()
        try:
            side = job["side"]
            order = list(job["todo"])
            images = draw_grid(self._thumb(side), (side, side), self._settings(True),
                               self._tile_designs(order))
        except Exception as exc:
            self.report_error(f"variation render failed: {exc}")
            self._variation_job = None
            return
        job["todo"] = []
        job["images"] = {rc: img.copy() for rc, img in zip(order, images, strict=True)}
        job["elapsed"] += time.perf_counter() - t0
        self._finish_variations(job)

    def start_variations(self, step: bool = True) -> None:
        """Begin the grid of the current category: the variations now, then one tile
        per 0-ms timer event (:meth:`variation_step`), so that no event blocks the
        window for the whole grid (13 renders)."""
        self._variations_timer.stop()
        self._variation_step_timer.stop()
        d = self.history.present
        t0 = time.perf_counter()
        try:
            cells = D.variations(d, self.variation_category, self.variation_steps)
        except Exception as exc:
            self.report_error(f"variations failed: {exc}")
            self._variation_job = None
            return
        self.variation_cells = {(v.row, v.col): v for v in cells}
        side = self.thumb_size or self.variations_panel.tile_px(self.variation_category)
        job = {"todo": list(self.variation_cells), "images": {}, "side": side,
               "category": self.variation_category, "elapsed": time.perf_counter() - t0}
        self._variation_job = job
        client = self.renderer
        if step and client is not None and client.alive:
            # one request, every tile drawn in one framebuffer (Scene.render_tiles)
            order = list(job["todo"])
            try:
                args = RenderClient.grid_args((side, side), self._settings_kw(thumb=True),
                                              self._tile_designs(order))
            except Exception as exc:
                self.report_error(f"variations failed: {exc}")
                self._variation_job = None
                return
            job["todo"] = []
            client.grid(args, lambda images, seconds, error:
                        self._grid_arrived(job, order, images, seconds, error))
        elif step:
            self._variation_step_timer.start()

    def _tile_designs(self, order: list) -> list[dict]:
        """The scene designs of the Variations cells ``order``, as the tiles draw them."""
        return [scene_design(self.seen(self.variation_cells[rc].design)[1]) for rc in order]

    def _thumb(self, side: int):
        """The in-process scene of Variations tiles, ``side`` square."""
        if self._thumb_scene is None:
            self._thumb_scene = self._scene_factory(side, side)
        elif self._thumb_scene.width != side:
            self._thumb_scene.resize(side, side)
        return self._thumb_scene

    def _grid_arrived(self, job: dict, order: list, images, seconds: float,
                      error: str) -> None:
        if job is not self._variation_job:
            return  # a grid since replaced
        if images is None:
            self.report_error(f"variation render failed: {error}")
            self._variation_job = None
            return
        job["images"] = dict(zip(order, images, strict=True))
        job["elapsed"] += seconds
        self._finish_variations(job)

    def _finish_variations(self, job: dict) -> None:
        self._variation_job = None
        self.timings["variations_s"] = job["elapsed"]
        self.variations_panel.show_cells(self.variation_cells, job["images"], job["category"],
                                         job["elapsed"])

    def variation_step(self, schedule: bool = True) -> bool:
        """Render one tile of the grid begun by :meth:`start_variations`; show the grid
        when the last is done. Returns whether tiles are left."""
        job = self._variation_job
        if job is None:
            return False
        t0 = time.perf_counter()
        try:
            rc = job["todo"].pop(0)
            job["images"][rc] = self._draw(self._thumb(job["side"]),
                                           self.variation_cells[rc].design, thumb=True).copy()
        except Exception as exc:
            self.report_error(f"variation render failed: {exc}")
            self._variation_job = None
            return False
        job["elapsed"] += time.perf_counter() - t0
        if job["todo"]:
            if schedule:
                self._variation_step_timer.start()
            return True
        self._finish_variations(job)
        return False

    def choose_variation(self, row: int, col: int) -> None:
        v = self.variation_cells.get((row, col))
        if v is None or v.is_current:
            return
        self.commit(v.design)

    def set_variation_category(self, category: str) -> None:
        self.variation_category = category
        self._schedule_variations()

    def set_variation_steps(self, steps: D.VariationSteps) -> None:
        self.variation_steps = steps
        self._schedule_variations()

    # -- palette --------------------------------------------------------------------------

    def recall(self, index: int) -> None:
        """Make palette entry ``index`` the current design."""
        if 0 <= index < len(self.palette):
            self.commit(self.palette.entries[index])

    def add_to_palette(self) -> None:
        self.palette = self.palette.add(self.history.present)
        self._palette_changed()

    def remove_palette_entry(self, index: int) -> None:
        self.palette = self.palette.remove(index)
        self._palette_changed()

    def rename_palette_entry(self, index: int, name: str) -> None:
        old = self.palette.entries[index] if 0 <= index < len(self.palette) else None
        self.palette = self.palette.rename(index, name)
        if old is not None and old == self.history.present:
            self.history = self.history.commit(self.palette.entries[index])
        self._palette_changed()

    def move_palette_entry(self, index: int, to: int) -> None:
        self.palette = self.palette.move(index, to)
        self._palette_changed()

    def _palette_changed(self) -> None:
        self.palette_panel.update_entries(self.palette, self.history.present)
        self._fill_standards()

    # -- standard and illuminant ------------------------------------------------------

    def set_standard(self, standard: D.Design | None) -> None:
        self.standard = standard
        self._fill_standards()
        self.refresh()

    def set_illuminant(self, illuminant: str) -> None:
        self.illuminant = illuminant or DATA_ILLUMINANT
        self.refresh()

    # -- edits from widgets ---------------------------------------------------------

    def set_mode(self, mode: str) -> None:
        if mode not in MODES:
            raise ValueError(f"unknown mode {mode!r} (one of {', '.join(MODES)})")
        self.mode = mode
        self.editor.apply_mode(mode)
        self.tabs.setCurrentIndex(0)

    def gloss_changed(self, value: int) -> None:
        if self.view_panel.gloss_slider.isSliderDown():
            self.drag_to(lambda d: D.set_gloss(d, float(value)))
        else:
            self.commit(D.set_gloss(self.history.present, float(value)))

    def fade_changed(self, value: int) -> None:
        """The residual layer's fade slider (percent)."""
        if self.view_panel.fade_slider.isSliderDown():
            self.drag_to(lambda d: D.set_fade(d, value / 100.0))
        else:
            self.commit(D.set_fade(self.history.present, value / 100.0))

    def sharpness_changed(self, value: int) -> None:
        """The stretched model's sharpness slider (a log scale over p's range)."""
        p = slider_to_sharpness(value)
        if self.view_panel.sharpness_slider.isSliderDown():
            self.drag_to(lambda d: D.set_sharpness(d, p))
        else:
            self.commit(D.set_sharpness(self.history.present, p))

    def sharpness_typed(self, value: float) -> None:
        self.commit(D.set_sharpness(self.history.present, float(value)))

    def model_chosen(self, model: str) -> None:
        """Switch the current design's model. Fitting the stretched exponential takes
        tenths of a second: it runs on a worker thread and the window commits the result
        when it is there (if the design has not changed meanwhile)."""
        present = self.history.present
        if model == present.model:
            return
        if self._model_job is not None:
            return  # one switch at a time; the combo shows the model once it is done
        import concurrent.futures

        pool = concurrent.futures.ThreadPoolExecutor(max_workers=1)
        self._model_job = (present, pool.submit(D.set_model, present, model))
        pool.shutdown(wait=False)
        self.statusBar().showMessage(f"fitting the {model} model…", 2000)
        self._model_timer.start()

    def _model_done(self) -> None:
        if self._model_job is None:
            self._model_timer.stop()
            return
        origin, future = self._model_job
        if not future.done():
            return
        self._model_timer.stop()
        self._model_job = None
        try:
            new = future.result()
        except Exception as exc:  # e.g. fewer than 3 angles above 0°
            self.report_error(f"model switch failed: {exc}")
            self.view_panel.show_values(self.design)
            return
        if self.history.present is origin:
            self.commit(new)
        else:
            self.view_panel.show_values(self.design)

    def fade_typed(self, value: float) -> None:
        self.commit(D.set_fade(self.history.present, value / 100.0))

    def gloss_typed(self, value: float) -> None:
        self.commit(D.set_gloss(self.history.present, float(value)))

    def control_typed(self, channel: int, column: int, value: float) -> None:
        """A typed face (0), flop (1) or travel θc (2) value of one channel."""
        key = ("face", "flop", "theta_c_deg")[column]
        self.commit(D.set_control(self.history.present, channel, **{key: float(value)}))

    def choose_sample(self, index: int) -> None:
        if 0 <= index < len(self.samples):
            self.commit(self.samples[index])

    def set_view(self, interactive: bool = False, **changes: Any) -> None:
        """Change what the view shows. ``interactive`` (an orbit, zoom or light move
        step): previews until :data:`SETTLE_MS` after the last step, then a full frame.
        A new shape is seen from its own default camera (:func:`.startup.shape_view`)."""
        shape = changes.get("shape")
        if shape is not None and shape != self.view["shape"]:
            changes = {**shape_view(shape), **changes}
        self.view.update(changes)
        self.menus.gamut_action.setChecked(bool(self.view["debug_gamut"]))
        self.menus.p3_action.setChecked(self.view["display"] == "p3")
        if interactive:
            self._settle_timer.start()
        self._render_timer.start()
        if not interactive:
            self._schedule_variations()

    def _settled(self) -> None:
        """The orbit, zoom or light move stopped: the full frame, and the tiles."""
        self._render_timer.start()
        self._schedule_variations()

    @property
    def interacting(self) -> bool:
        """A drag, slider or orbit in progress: its frames are previews."""
        return self._preview is not None or self._settle_timer.isActive()

    def orbit(self, dyaw: float, dpitch: float) -> None:
        self.set_view(True, yaw_deg=(self.view["yaw_deg"] + dyaw) % 360.0,
                      pitch_deg=float(np.clip(self.view["pitch_deg"] + dpitch, -85, 85)))

    def move_light(self, daz: float, del_: float) -> None:
        az = (self.view["light_az"] + daz + 180.0) % 360.0 - 180.0
        el = float(np.clip(self.view["light_el"] + del_, -10, 90))
        for s, v in ((self.view_panel.light_az, az), (self.view_panel.light_el, el)):
            s.blockSignals(True)
            s.setValue(int(round(v)))
            s.blockSignals(False)
        self.set_view(True, light_az=az, light_el=el)

    def zoom(self, factor: float) -> None:
        self.set_view(True, distance=float(np.clip(self.view["distance"] * factor, 1.2, 12.0)))

    # -- files ----------------------------------------------------------------------------

    def open_path(self, path: str | Path) -> None:
        self.open_designs(D.load_designs_any(Path(path)), path)


    def open_standard(self, path: str | Path) -> None:
        """A second document or export; its first sample becomes the standard."""
        designs = D.load_designs_any(Path(path))
        self.extra_standards = [*designs, *self.extra_standards]
        self.warmup.add(len(d.angles_deg) for d in designs)
        self.set_standard(designs[0])

    def save_to(self, path: str | Path) -> None:
        D.save_designs(path, [self.history.present])
        self.path = Path(path)
        self.add_to_palette()
        self.statusBar().showMessage(f"saved {path}", 5000)

    def load_palette(self, path: str | Path) -> None:
        for d in D.Palette.load(path).entries:
            self.palette = self.palette.add(d)
        self._palette_changed()

    def screenshot(self, path: str | Path) -> QtGui.QPixmap:
        """Save a grab of the whole window (PNG), atomically."""
        self.editor.build()
        while self.editor.paint_held_plot() is not None:
            pass
        pix = self.grab()
        with atomic_path(path) as tmp:
            if not pix.save(str(tmp), "PNG"):
                raise OSError(f"cannot write image {path}")
        return pix

    def export_exr(self, path: str | Path) -> None:
        from gonio_fit.io.images import save_image

        save_image(path, self.render_hdr())

    def _await_paint(self, widget: QtWidgets.QWidget) -> None:
        self._awaited_paint = widget
        widget.installEventFilter(self)

    def eventFilter(self, obj: QtCore.QObject, ev: QtCore.QEvent) -> bool:  # noqa: N802
        if obj is self._awaited_paint and ev.type() == QtCore.QEvent.Type.Paint:
            obj.removeEventFilter(self)
            self._awaited_paint = None
        return False

    def _hold_plots(self) -> None:
        if self._awaited_paint is not None:
            self._awaited_paint.removeEventFilter(self)
            self._awaited_paint = None
        self.editor.hold_plots()
        self._plot_timer.start()

    def _paint_next_plot(self) -> None:
        """A tick of :attr:`_plot_timer`: the next piece of the plots made
        (:meth:`.EditorPanel.build_step`), else the next held plot let paint once what
        was let paint before it has (first the window, by its view), so that each
        paints in an event-loop pass of its own."""
        awaited = self._awaited_paint
        if awaited is not None:
            if awaited.isVisible():
                return
            # Hidden (the Variations tab in front): it paints when shown, not now.
            awaited.removeEventFilter(self)
            self._awaited_paint = None
        if self.editor.build_step():
            return
        plot = self.editor.paint_held_plot()
        if plot is None:
            self._plot_timer.stop()
        else:
            self._await_paint(plot.viewport())

    def showEvent(self, ev: QtGui.QShowEvent) -> None:  # noqa: N802
        super().showEvent(ev)
        if ((self.editor.held_plots or not self.editor.built)
                and not self._plot_timer.isActive()):
            self._await_paint(self.view_panel.scene_view)
            self._plot_timer.start()
        if self._full_frame_on_show:
            self._full_frame_on_show = False
            if self._render_timer.isActive() and self.renderer is not None:
                # The view has its size now: its full frame is asked for at once, so that
                # it leaves as soon as the early preview is back, ahead of the wheel.
                self._render_timer.stop()
                self.render_scene()

    def closeEvent(self, ev: QtGui.QCloseEvent) -> None:  # noqa: N802
        for s in (self._scene, self._thumb_scene):
            if s is not None:
                try:
                    s.release()
                except Exception:
                    pass
        self._scene = self._thumb_scene = None
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None
        super().closeEvent(ev)
