"""The interactive goniochromatic design window (PySide6 + pyqtgraph).

Shimizu, Meyer & Wingard, *Interactive Goniochromatic Color Design*, section 5:
a 3-D view of the paint, the data-point editor (L*, a*, b* against angle and the
a*-b* plot over a colour wheel, 5.1), the hue/saturation/brightness handles (5.2),
the face/flop/travel arrow and handles (5.3), variations (5.4), the gloss slider
(5.5) and the palette (5.6). What each edit does to the curves lives in
:mod:`gonio_fit.viewer.design`; this module only wires widgets to those functions.

The 3-D scene is the renderer's standalone moderngl context (``Scene``), shown as an
image, so the whole window works offscreen (``QT_QPA_PLATFORM=offscreen``).

Drags preview the edit computed from the design at the start of the drag (so a
rotation is not compounded move by move) and commit one undo step on release.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pyqtgraph as pg
from gonio_fit.viewer import design as D
from gonio_fit.viewer.widgets import Handle, ImageButton, SceneView, colour_wheel, lab_to_srgb8
from PySide6 import QtCore, QtGui, QtWidgets

from gonio_fit.io.atomic import atomic_path

__all__ = ["ViewerWindow", "ensure_app"]

CHANNEL_TITLES = ("L*", "a*", "b*")
CHANNEL_COLOURS = ("#404040", "#c03030", "#b08000")
ANGLE_RANGE = (-6.0, 186.0)
CURVE_ANGLES = np.linspace(0.0, 180.0, 181)
LOCUS_ANGLES = np.linspace(0.0, 110.0, 56)
AB_EXTENT = 100.0
#: a*-b* plot half-widths: the smallest that holds the design (with a margin) is used.
AB_EXTENTS = (20.0, 40.0, 60.0, 80.0, 100.0, 150.0)
AB_LIMIT_VIEW = 255.0
MODES = ("data", "hsb", "fft")
MODE_TITLES = {
    "data": "Data points",
    "hsb": "Hue / saturation / brightness",
    "fft": "Face / flop / travel",
}
VARIATION_TITLES = {
    "face": "Face colour", "flop": "Flop colour", "travel_gloss": "Travel and gloss",
}
SHAPES = ("sphere", "panel", "car")
MAX_RENDER_SIDE = 560
FACE_COLOUR = "#ffd400"  # control points in yellow, as the paper's figure 1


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


def _light_dir(azimuth_deg: float, elevation_deg: float) -> tuple[float, float, float]:
    az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
    return (math.cos(el) * math.sin(az), math.sin(el), math.cos(el) * math.cos(az))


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
        render_size: tuple[int, int] = (420, 420),
        thumb_size: int = 112,
        path: str | Path | None = None,
    ) -> None:
        super().__init__()
        pg.setConfigOptions(antialias=True, background="w", foreground="k")
        if not designs:
            raise ValueError("the viewer needs at least one design")
        self._scene_factory = scene_factory or _default_scene_factory
        self._strip_fn = strip_fn or _strip
        self._settings_fn = settings_fn or _scene_settings
        self.samples: list[D.Design] = list(designs)
        self.history = D.History(self.samples[0])
        self.palette = D.Palette()
        for d in self.samples:
            self.palette = self.palette.add(d)
        self.path: Path | None = Path(path) if path is not None else None
        self._preview: D.Design | None = None
        self._drag_origin: D.Design | None = None
        self._drag_anchor: tuple[float, float] = (0.0, 0.0)
        self.mode = "data"
        self.render_size = render_size
        self.thumb_size = thumb_size
        self.view = {
            "shape": "sphere", "env": "booth", "yaw_deg": 0.0, "pitch_deg": 0.0,
            "distance": 3.0, "light_az": 30.0, "light_el": 40.0, "display": "srgb",
            "debug_gamut": False,
        }
        self.variation_category = "face"
        self.variation_step = 1.0
        self.variation_cells: dict[tuple[int, int], D.Variation] = {}
        self.timings: dict[str, float] = {}
        self.last_error = ""
        self._scene = None
        self._thumb_scene = None
        self._strip_cache: dict[tuple, np.ndarray] = {}

        self.setWindowTitle("gonio view")
        self._build_ui()
        self._build_actions()
        self._render_timer = QtCore.QTimer(self, singleShot=True, interval=0)
        self._render_timer.timeout.connect(self.render_scene)
        self._variations_timer = QtCore.QTimer(self, singleShot=True, interval=120)
        self._variations_timer.timeout.connect(self.render_variations)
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
        self._drag_origin = None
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
        for d in designs:
            self.palette = self.palette.add(d)
        self.path = Path(path) if path is not None else None
        self._fill_sample_combo()
        self.commit(designs[0])

    def _begin_drag(self, anchor: tuple[float, float] = (0.0, 0.0)) -> None:
        if self._drag_origin is None:
            self._drag_origin = self.history.present
            self._drag_anchor = anchor

    def _drag_to(self, edit: Callable[[D.Design], D.Design]) -> None:
        if self._drag_origin is None:
            self._begin_drag()
        try:
            self._preview = edit(self._drag_origin)
        except Exception as exc:  # an edit must never take the window down
            self._report_error(f"edit failed: {exc}")
            return
        self.refresh(preview=True)

    def _end_drag(self) -> None:
        new = self._preview
        self._drag_origin = None
        self._preview = None
        if new is not None:
            self.commit(new)
        else:
            self.refresh()

    # -- building the window -------------------------------------------------------

    def _build_ui(self) -> None:
        central = QtWidgets.QWidget()
        self.setCentralWidget(central)
        outer = QtWidgets.QVBoxLayout(central)
        split = QtWidgets.QSplitter(QtCore.Qt.Orientation.Horizontal)
        outer.addWidget(split, 1)

        # left: 3-D view and its controls
        left = QtWidgets.QWidget()
        lv = QtWidgets.QVBoxLayout(left)
        self.sample_combo = QtWidgets.QComboBox()
        self.sample_combo.setToolTip("The opened samples: pick one to make it the current design")
        self.sample_combo.activated.connect(self._sample_chosen)
        lv.addWidget(self.sample_combo)
        self.scene_view = SceneView()
        self.scene_view.orbited.connect(self._orbit)
        self.scene_view.lightMoved.connect(self._move_light)
        self.scene_view.zoomed.connect(self._zoom)
        self.scene_view.resized.connect(self._view_resized)
        lv.addWidget(self.scene_view, 1)
        form = QtWidgets.QFormLayout()
        self.shape_combo = QtWidgets.QComboBox()
        self.shape_combo.addItems(SHAPES)
        self.shape_combo.setToolTip("Object the paint is shown on")
        self.shape_combo.currentTextChanged.connect(lambda s: self.set_view(shape=s))
        form.addRow("Shape", self.shape_combo)
        self.env_combo = QtWidgets.QComboBox()
        self.env_combo.addItems(["booth"])
        self.env_combo.setToolTip("Lighting environment (a light booth, or an HDR image file)")
        self.env_combo.currentTextChanged.connect(self._env_chosen)
        form.addRow("Environment", self.env_combo)
        self.light_az = QtWidgets.QSlider(QtCore.Qt.Orientation.Horizontal)
        self.light_az.setRange(-180, 180)
        self.light_az.setValue(int(self.view["light_az"]))
        self.light_az.setToolTip("Light direction: azimuth (degrees); right-drag in the view")
        self.light_az.valueChanged.connect(lambda v: self.set_view(light_az=float(v)))
        form.addRow("Light azimuth", self.light_az)
        self.light_el = QtWidgets.QSlider(QtCore.Qt.Orientation.Horizontal)
        self.light_el.setRange(-10, 90)
        self.light_el.setValue(int(self.view["light_el"]))
        self.light_el.setToolTip("Light direction: elevation (degrees)")
        self.light_el.valueChanged.connect(lambda v: self.set_view(light_el=float(v)))
        form.addRow("Light elevation", self.light_el)
        gl = QtWidgets.QHBoxLayout()
        self.gloss_slider = QtWidgets.QSlider(QtCore.Qt.Orientation.Horizontal)
        self.gloss_slider.setRange(0, 100)
        self.gloss_slider.setToolTip(
            "Gloss: 60° gloss units (ASTM D523) read by the virtual glossmeter; sets the "
            "clear coat's Phong exponent and weight (paper 5.5). Above 89 GU the lobe is "
            "a mirror (clamped)."
        )
        self.gloss_slider.valueChanged.connect(self._gloss_changed)
        self.gloss_slider.sliderPressed.connect(lambda: self._begin_drag())
        self.gloss_slider.sliderReleased.connect(self._end_drag)
        self.gloss_label = QtWidgets.QLabel()
        self.gloss_label.setMinimumWidth(56)
        gl.addWidget(self.gloss_slider, 1)
        gl.addWidget(self.gloss_label)
        form.addRow("Gloss", gl)
        lv.addLayout(form)
        self.info_label = QtWidgets.QLabel()
        self.info_label.setTextFormat(QtCore.Qt.TextFormat.RichText)
        self.info_label.setToolTip("Control points (face, flop, travel θc) and fit status")
        lv.addWidget(self.info_label)
        self.flags_label = QtWidgets.QLabel()
        self.flags_label.setWordWrap(True)
        self.flags_label.setStyleSheet("color: #d04020;")
        self.flags_label.setToolTip("What was clamped or is degenerate in the current design")
        lv.addWidget(self.flags_label)
        split.addWidget(left)

        # right: editor and variations tabs
        self.tabs = QtWidgets.QTabWidget()
        split.addWidget(self.tabs)
        split.setStretchFactor(0, 2)
        split.setStretchFactor(1, 3)
        split.setSizes([500, 780])
        self.tabs.addTab(self._build_editor(), "Editor")
        self.tabs.addTab(self._build_variations(), "Variations")
        self.tabs.setTabToolTip(
            0, "Edit data points, hue/saturation/brightness or face/flop/travel")
        self.tabs.setTabToolTip(1, "Click a variation closer to what you want (paper 5.4)")
        self.tabs.currentChanged.connect(lambda _i: self._schedule_variations())

        # bottom: palette
        pal = QtWidgets.QHBoxLayout()
        add = QtWidgets.QPushButton("Add to palette")
        add.setToolTip("Keep the current design in the palette (Ctrl+D)")
        add.clicked.connect(self.add_to_palette)
        pal.addWidget(add)
        self.palette_area = QtWidgets.QScrollArea()
        self.palette_area.setWidgetResizable(True)
        self.palette_area.setFixedHeight(62)
        self.palette_area.setToolTip(
            "Palette: the designs made or opened in this session, as colour across angles "
            "(0° left to 110° right); border brightness shows gloss. Click one to recall it."
        )
        holder = QtWidgets.QWidget()
        self.palette_layout = QtWidgets.QHBoxLayout(holder)
        self.palette_layout.setContentsMargins(2, 2, 2, 2)
        self.palette_layout.addStretch(1)
        self.palette_area.setWidget(holder)
        pal.addWidget(self.palette_area, 1)
        outer.addLayout(pal)
        self.palette_buttons: list[ImageButton] = []
        self.statusBar()
        self._fill_sample_combo()
        self.resize(1280, 820)

    def _build_editor(self) -> QtWidgets.QWidget:
        w = QtWidgets.QWidget()
        v = QtWidgets.QVBoxLayout(w)
        modes = QtWidgets.QHBoxLayout()
        self.mode_buttons: dict[str, QtWidgets.QRadioButton] = {}
        group = QtWidgets.QButtonGroup(w)
        tips = {
            "data": "Drag data points up and down (or in the a*-b* plot); the clamped curve "
                    "is refitted on every move (paper 5.1)",
            "hsb": "Drag the round handle in the a*-b* plot to rotate (hue) and scale "
                   "(saturation) all points; drag the line in the L* plot for brightness "
                   "(paper 5.2)",
            "fft": "Drag the arrow: head = face colour, tail = flop colour, middle = both; "
                   "on the L*, a*, b* plots drag face up/down and the flop/travel handle "
                   "sideways for travel (paper 5.3)",
        }
        for m in MODES:
            b = QtWidgets.QRadioButton(MODE_TITLES[m])
            b.setToolTip(tips[m])
            b.toggled.connect(lambda on, m=m: on and self.set_mode(m))
            group.addButton(b)
            modes.addWidget(b)
            self.mode_buttons[m] = b
        modes.addStretch(1)
        v.addLayout(modes)
        grid = QtWidgets.QGridLayout()
        v.addLayout(grid, 1)
        self.channel_plots: list[pg.PlotWidget] = []
        self.curve_items: list[pg.PlotDataItem] = []
        self.point_handles: list[list[Handle]] = [[], [], []]
        self.face_handles: list[Handle] = []
        self.flop_handles: list[Handle] = []
        self.control_markers: list[pg.ScatterPlotItem] = []
        self.band_items: list[list[pg.GraphicsObject]] = [[], [], []]
        for k, title in enumerate(CHANNEL_TITLES):
            p = pg.PlotWidget()
            p.setMenuEnabled(False)
            p.setMouseEnabled(x=False, y=False)
            p.hideButtons()
            p.setLabel("left", title)
            p.setLabel("bottom", "aspecular angle", units="°")
            p.setXRange(*ANGLE_RANGE, padding=0)
            p.showGrid(x=True, y=True, alpha=0.2)
            p.setToolTip(f"{title} against aspecular angle: data points, fitted clamped curve")
            curve = p.plot(pen=pg.mkPen(CHANNEL_COLOURS[k], width=2))
            markers = pg.ScatterPlotItem(size=9, brush=pg.mkBrush(FACE_COLOUR), pen=None)
            p.addItem(markers)
            face = Handle("y", tip=f"Face {title}: drag up/down", symbol="s",
                          pen=pg.mkPen(FACE_COLOUR, width=2))
            face.dragStarted.connect(lambda: self._begin_drag())
            face.dragged.connect(lambda x, y, k=k: self._drag_to(
                lambda d: D.set_control(d, k, face=y)))
            face.dragFinished.connect(self._end_drag)
            flop = Handle("xy", tip=f"Flop {title} (up/down) and travel θc (sideways)",
                          symbol="d", pen=pg.mkPen(FACE_COLOUR, width=2))
            flop.dragStarted.connect(lambda: self._begin_drag())
            flop.dragged.connect(lambda x, y, k=k: self._drag_to(
                lambda d: D.set_control(d, k, flop=y, theta_c_deg=x)))
            flop.dragFinished.connect(self._end_drag)
            p.addItem(face)
            p.addItem(flop)
            grid.addWidget(p, k, 0)
            self.channel_plots.append(p)
            self.curve_items.append(curve)
            self.control_markers.append(markers)
            self.face_handles.append(face)
            self.flop_handles.append(flop)
        self.lightness_line = pg.InfiniteLine(
            angle=0, movable=True, pen=pg.mkPen("#40a0ff", width=2),
            hoverPen=pg.mkPen("#80c0ff", width=3),
        )
        self.lightness_line.setToolTip("Brightness: drag the mean-L* line up or down (paper 5.2)")
        self.lightness_line.sigDragged.connect(self._lightness_dragged)
        self.lightness_line.sigPositionChangeFinished.connect(lambda _l: self._end_drag())
        self.channel_plots[0].addItem(self.lightness_line)

        ab = pg.PlotWidget()
        ab.setMenuEnabled(False)
        ab.setMouseEnabled(x=False, y=False)
        ab.hideButtons()
        ab.setAspectLocked(True)
        ab.setLabel("left", "b*")
        ab.setLabel("bottom", "a*")
        ab.getPlotItem().vb.setRange(xRange=(-AB_EXTENT, AB_EXTENT),
                                     yRange=(-AB_EXTENT, AB_EXTENT), padding=0)
        ab.setToolTip("a*-b* plane at the mean L* of the design, with the locus of colours "
                      "across angles")
        self.wheel_item = pg.ImageItem()
        self.wheel_item.setZValue(-10)
        ab.addItem(self.wheel_item)
        self._wheel_key: tuple[float, float] | None = None
        ab.addLine(x=0, pen=pg.mkPen("#00000040"))
        ab.addLine(y=0, pen=pg.mkPen("#00000040"))
        self.locus_item = ab.plot(pen=pg.mkPen("k", width=2))
        self.arrow_line = ab.plot(pen=pg.mkPen("#202020", width=3))
        self.arrow_head = pg.ArrowItem(angle=0, headLen=18, tipAngle=30, brush="#202020",
                                       pen=None)
        ab.addItem(self.arrow_head)
        self.face_ab = Handle("xy", tip="Face colour (arrowhead): drag to set the colour seen "
                              "near specular", symbol="o", pen=pg.mkPen(FACE_COLOUR, width=3))
        self.flop_ab = Handle("xy", tip="Flop colour (arrow tail): drag to set the colour seen "
                              "far from specular", symbol="s", pen=pg.mkPen(FACE_COLOUR, width=3))
        self.arrow_mid = Handle("xy", tip="Drag the whole arrow (face and flop together)",
                                symbol="+", pen=pg.mkPen("#202020", width=3))
        self.face_ab.dragStarted.connect(lambda: self._begin_drag())
        self.face_ab.dragged.connect(lambda x, y: self._drag_to(
            lambda d: D.set_face_ab(d, *self._snap(x, y, d.control_points()[1:, 1]))))
        self.face_ab.dragFinished.connect(self._end_drag)
        self.flop_ab.dragStarted.connect(lambda: self._begin_drag())
        self.flop_ab.dragged.connect(lambda x, y: self._drag_to(
            lambda d: D.set_flop_ab(d, *self._snap(x, y, d.control_points()[1:, 0]))))
        self.flop_ab.dragFinished.connect(self._end_drag)
        self.arrow_mid.dragStarted.connect(self._arrow_drag_started)
        self.arrow_mid.dragged.connect(self._arrow_dragged)
        self.arrow_mid.dragFinished.connect(self._end_drag)
        self.hsb_line = ab.plot(pen=pg.mkPen("#40a0ff", width=2, style=QtCore.Qt.PenStyle.DashLine))
        self.hsb_handle = Handle("xy", tip="Hue/saturation: drag around the centre to rotate "
                                 "the hue, in or out to change saturation (all points as a group)",
                                 symbol="o", size=16, pen=pg.mkPen("#40a0ff", width=3))
        self.hsb_handle.dragStarted.connect(lambda: self._begin_drag())
        self.hsb_handle.dragged.connect(
            lambda x, y: self._drag_to(lambda d: D.move_hsb_handle(d, x, y)))
        self.hsb_handle.dragFinished.connect(self._end_drag)
        for item in (self.face_ab, self.flop_ab, self.arrow_mid, self.hsb_handle):
            ab.addItem(item)
        self.ab_plot = ab
        self.ab_handles: list[Handle] = []
        grid.addWidget(ab, 0, 1, 3, 1)
        grid.setColumnStretch(0, 3)
        grid.setColumnStretch(1, 4)
        return w

    def _build_variations(self) -> QtWidgets.QWidget:
        w = QtWidgets.QWidget()
        v = QtWidgets.QVBoxLayout(w)
        top = QtWidgets.QHBoxLayout()
        self.variation_combo = QtWidgets.QComboBox()
        for key, title in VARIATION_TITLES.items():
            self.variation_combo.addItem(title, key)
        self.variation_combo.setToolTip("Which aspect to vary: face colour, flop colour, or "
                                        "travel (across) and gloss (down)")
        self.variation_combo.currentIndexChanged.connect(self._variation_category_chosen)
        top.addWidget(self.variation_combo)
        top.addWidget(QtWidgets.QLabel("Step"))
        self.step_spin = QtWidgets.QDoubleSpinBox()
        self.step_spin.setRange(0.1, 5.0)
        self.step_spin.setSingleStep(0.25)
        self.step_spin.setValue(1.0)
        self.step_spin.setSuffix(" ×")
        self.step_spin.setToolTip(
            "Degree of variation: 1× is 5 CIELAB units of colour, 20 % of travel, 10 GU gloss")
        self.step_spin.valueChanged.connect(self._variation_step_chosen)
        top.addWidget(self.step_spin)
        top.addStretch(1)
        v.addLayout(top)
        self.variation_grid = QtWidgets.QGridLayout()
        self.variation_buttons: dict[tuple[int, int], ImageButton] = {}
        for r in range(3):
            for c in range(4):
                b = ImageButton()
                b.clicked.connect(lambda _=False, rc=(r, c): self.choose_variation(*rc))
                self.variation_grid.addWidget(b, r, c)
                self.variation_buttons[(r, c)] = b
        v.addLayout(self.variation_grid)
        self.variation_caption = QtWidgets.QLabel()
        self.variation_caption.setWordWrap(True)
        v.addWidget(self.variation_caption)
        v.addStretch(1)
        return w

    def _action(self, menu: QtWidgets.QMenu, text: str, slot, shortcut=None, tip: str = ""):
        act = QtGui.QAction(text, self)
        if shortcut is not None:
            if isinstance(shortcut, list | tuple):
                act.setShortcuts([QtGui.QKeySequence(s) for s in shortcut])
            else:
                act.setShortcut(QtGui.QKeySequence(shortcut))
        if tip:
            act.setToolTip(tip)
            act.setStatusTip(tip)
        act.triggered.connect(lambda _=False: slot())
        menu.addAction(act)
        return act

    def _build_actions(self) -> None:
        bar = self.menuBar()
        Key = QtGui.QKeySequence.StandardKey
        f = bar.addMenu("&File")
        self._action(f, "&Open…", self.open_dialog, Key.Open,
                     "Open a control-point document, a saved design or an instrument export")
        self._action(f, "&Save design", self.save, Key.Save, "Save the current design")
        self._action(f, "Save design &as…", self.save_as_dialog, Key.SaveAs,
                     "Save the current design as a control-point document (kind: designed)")
        self._action(f, "Export for &manufacture…", self.export_dialog, "Ctrl+M",
                     "Save the curve sampled at the instrument angles 15/25/45/75/110°")
        f.addSeparator()
        self._action(f, "Load palette…", self.load_palette_dialog, "Ctrl+Shift+O",
                     "Load palette designs from a document")
        self._action(f, "Save palette…", self.save_palette_dialog, "Ctrl+Shift+P",
                     "Save every palette design to one document")
        f.addSeparator()
        self._action(f, "Screenshot…", self.screenshot_dialog, "F12", "Save a PNG of the window")
        self._action(f, "Export &EXR…", self.exr_dialog, "Ctrl+E",
                     "Save the 3-D view as linear OpenEXR")
        f.addSeparator()
        self._action(f, "&Quit", self.close, Key.Quit)
        e = bar.addMenu("&Edit")
        self.undo_action = self._action(e, "&Undo", self.undo, Key.Undo, "Undo the last edit")
        self.redo_action = self._action(e, "&Redo", self.redo, [Key.Redo, "Ctrl+Y"],
                                        "Redo the undone edit")
        self._action(e, "Add to &palette", self.add_to_palette, "Ctrl+D",
                     "Keep the current design in the palette")
        m = bar.addMenu("&Mode")
        for i, mode in enumerate(MODES):
            self._action(m, MODE_TITLES[mode], lambda mode=mode: self.set_mode(mode), str(i + 1))
        self._action(m, "Variations", lambda: self.tabs.setCurrentIndex(1), "4",
                     "Show the variations grid")
        v = bar.addMenu("&View")
        for i, shape in enumerate(SHAPES):
            self._action(v, f"Shape: {shape}", lambda s=shape: self.shape_combo.setCurrentText(s),
                         f"Ctrl+{i + 1}")
        self._action(v, "Environment from file…", self.env_dialog, None,
                     "Light the scene with an HDR environment image")
        self._action(v, "Zoom in", lambda: self._zoom(0.9), Key.ZoomIn)
        self._action(v, "Zoom out", lambda: self._zoom(1 / 0.9), Key.ZoomOut)
        self._action(v, "Orbit left", lambda: self._orbit(-10, 0), "Left")
        self._action(v, "Orbit right", lambda: self._orbit(10, 0), "Right")
        self._action(v, "Orbit up", lambda: self._orbit(0, -10), "Up")
        self._action(v, "Orbit down", lambda: self._orbit(0, 10), "Down")
        self.gamut_action = self._action(
            v, "Show out-of-gamut pixels", lambda: self.set_view(
                debug_gamut=not self.view["debug_gamut"]), "G",
            "Mark pixels the display cannot show")
        self.gamut_action.setCheckable(True)
        self.p3_action = self._action(
            v, "Display P3", lambda: self.set_view(
                display="p3" if self.view["display"] == "srgb" else "srgb"), "P",
            "Render for a Display P3 screen instead of sRGB")
        self.p3_action.setCheckable(True)

    # -- refresh ------------------------------------------------------------------------

    def refresh(self, preview: bool = False) -> None:
        """Show ``self.design`` everywhere; cheap enough to call on every drag move."""
        d = self.design
        self._update_plots(d, preview)
        self._update_labels(d)
        if not preview:
            self.undo_action.setEnabled(self.history.can_undo)
            self.redo_action.setEnabled(self.history.can_redo)
            self._update_palette()
            self._schedule_variations()
        self._render_timer.start()
        self.designChanged.emit()

    def _ensure_point_handles(self, n: int) -> None:
        if len(self.ab_handles) == n:
            return
        for k, p in enumerate(self.channel_plots):
            for h in self.point_handles[k]:
                p.removeItem(h)
            self.point_handles[k] = []
            for i in range(n):
                h = Handle("y", tip=f"Data point: drag {CHANNEL_TITLES[k]} up or down", size=10,
                           symbol="o", pen=pg.mkPen("k", width=2), brush=pg.mkBrush("k"))
                h.dragStarted.connect(lambda: self._begin_drag())
                h.dragged.connect(lambda x, y, i=i, k=k: self._drag_to(
                    lambda d: D.move_point(d, i, k, y)))
                h.dragFinished.connect(self._end_drag)
                p.addItem(h)
                self.point_handles[k].append(h)
        for h in self.ab_handles:
            self.ab_plot.removeItem(h)
        self.ab_handles = []
        for i in range(n):
            h = Handle("xy", tip="Data point: drag in the a*-b* plane", size=10, symbol="o",
                       pen=pg.mkPen("k", width=2), brush=pg.mkBrush("w"))
            h.dragStarted.connect(lambda: self._begin_drag())
            h.dragged.connect(lambda x, y, i=i: self._drag_to(
                lambda d: D.move_point_ab(d, i, x, y)))
            h.dragFinished.connect(self._end_drag)
            self.ab_plot.addItem(h)
            self.ab_handles.append(h)
        self._apply_mode_visibility()

    def _update_plots(self, d: D.Design, preview: bool) -> None:
        lab = d.lab_array()
        cp = d.control_points()
        angles = np.asarray(d.angles_deg)
        curve = d.curve(CURVE_ANGLES)
        self._ensure_point_handles(len(angles))
        for k, p in enumerate(self.channel_plots):
            self.curve_items[k].setData(CURVE_ANGLES, curve[:, k])
            for i, h in enumerate(self.point_handles[k]):
                h.place(angles[i], lab[i, k])
            tc = max(cp[k, 2], 0.0)
            self.control_markers[k].setData([0.0, tc], [cp[k, 0], cp[k, 1]])
            self.face_handles[k].place(0.0, cp[k, 0])
            self.flop_handles[k].place(tc, cp[k, 1])
            if not preview:
                self._update_band(k, d)
                vals = np.concatenate([lab[:, k], cp[k, :2], curve[:, k]])
                lo, hi = float(vals.min()), float(vals.max())
                pad = max(4.0, 0.12 * (hi - lo))
                p.setYRange(lo - pad, hi + pad, padding=0)
        a0, b0, L0 = D.hsb_handle(d)
        if not self.lightness_line.moving:
            self.lightness_line.blockSignals(True)
            self.lightness_line.setValue(L0)
            self.lightness_line.blockSignals(False)
        self.hsb_handle.place(a0, b0)
        self.hsb_line.setData([0.0, a0], [0.0, b0])
        locus = d.curve(LOCUS_ANGLES)
        self.locus_item.setData(locus[:, 1], locus[:, 2])
        for i, h in enumerate(self.ab_handles):
            h.place(lab[i, 1], lab[i, 2])
        fa, fb, ta, tb = cp[1, 0], cp[2, 0], cp[1, 1], cp[2, 1]
        self.arrow_line.setData([ta, fa], [tb, fb])
        self.arrow_head.setPos(fa, fb)
        # ArrowItem's angle is where the tip points *from* (0 = pointing left).
        self.arrow_head.setStyle(angle=180.0 - math.degrees(math.atan2(fb - tb, fa - ta)))
        self.face_ab.place(fa, fb)
        self.flop_ab.place(ta, tb)
        self.arrow_mid.place(0.5 * (fa + ta), 0.5 * (fb + tb))
        if not preview:
            reach = float(np.max(np.abs(np.concatenate([lab[:, 1:].ravel(), cp[1:, :2].ravel(),
                                                         locus[:, 1:].ravel()]))))
            extent = next((e for e in AB_EXTENTS if reach * 1.25 <= e), AB_EXTENTS[-1])
            # one call: with the aspect locked, separate x and y calls shrink the other
            self.ab_plot.getPlotItem().vb.setRange(
                xRange=(-extent, extent), yRange=(-extent, extent), padding=0)
            # The locked aspect widens one axis beyond ``extent``: the wheel covers that too.
            reach_wheel = min(AB_LIMIT_VIEW, 1.7 * extent)
            key = (float(np.clip(round(L0), 0, 100)), reach_wheel)
            if key != self._wheel_key:
                self._wheel_key = key
                self.wheel_item.setImage(
                    colour_wheel(*key, size=160), autoLevels=False, levels=(0, 255),
                    rect=QtCore.QRectF(-reach_wheel, -reach_wheel, 2 * reach_wheel,
                                       2 * reach_wheel),
                )

    def _update_band(self, k: int, d: D.Design) -> None:
        p = self.channel_plots[k]
        for item in self.band_items[k]:
            p.removeItem(item)
        self.band_items[k] = []
        band = d.bands
        try:
            levels = np.asarray(band["levels"], dtype=float)
            angles = np.asarray(band["angles_deg"], dtype=float)
            q = np.asarray(band[D.CHANNELS[k]], dtype=float).reshape(len(angles), len(levels))
        except (TypeError, KeyError, ValueError, IndexError):
            return
        order = np.argsort(angles)
        angles, q = angles[order], q[order]
        for lo_level, hi_level, alpha in ((0.025, 0.975, 50), (0.16, 0.84, 90)):
            i, j = int(np.argmin(abs(levels - lo_level))), int(np.argmin(abs(levels - hi_level)))
            if i == j:
                continue
            lo = pg.PlotDataItem(angles, q[:, i])
            hi = pg.PlotDataItem(angles, q[:, j])
            colour = QtGui.QColor(CHANNEL_COLOURS[k])
            colour.setAlpha(alpha)
            fill = pg.FillBetweenItem(lo, hi, brush=pg.mkBrush(colour))
            fill.setToolTip(f"Posterior band {levels[i]:g}–{levels[j]:g} of the measured fit")
            fill.setZValue(-5)
            p.addItem(fill)
            self.band_items[k].append(fill)

    def _update_labels(self, d: D.Design) -> None:
        cp = d.control_points()
        rows = "".join(
            f"<tr><td><b>{t}</b></td><td>{cp[k, 0]:.2f}</td><td>{cp[k, 1]:.2f}</td>"
            f"<td>{cp[k, 2]:.1f}°</td><td>{d.status[k]}</td></tr>"
            for k, t in enumerate(CHANNEL_TITLES)
        )
        self.info_label.setText(
            f"<b>{d.name}</b> ({d.kind})<table cellspacing=4><tr><th></th><th>face</th>"
            f"<th>flop</th><th>θc</th><th>status</th></tr>{rows}</table>"
        )
        msgs = d.messages()
        from gonio_fit.gloss import GU_MAX

        if d.gloss_gu > GU_MAX:
            msgs.append(f"gloss above {GU_MAX:g} GU is shown as a mirror clear coat (clamped)")
        if self.last_error:
            msgs.append(self.last_error)
        self.flags_label.setText("\n".join(f"⚠ {m}" for m in msgs))
        self.gloss_slider.blockSignals(True)
        self.gloss_slider.setValue(int(round(d.gloss_gu)))
        self.gloss_slider.blockSignals(False)
        self.gloss_label.setText(f"{d.gloss_gu:.0f} GU")
        star = "" if d == self.samples[0] else " *"
        where = f" — {self.path.name}" if self.path else ""
        self.setWindowTitle(f"gonio view — {d.name}{star}{where}")
        names = [x.name for x in self.samples]
        if d.name in names and self.sample_combo.currentIndex() != names.index(d.name):
            self.sample_combo.blockSignals(True)
            self.sample_combo.setCurrentIndex(names.index(d.name))
            self.sample_combo.blockSignals(False)

    def _fill_sample_combo(self) -> None:
        self.sample_combo.blockSignals(True)
        self.sample_combo.clear()
        for s in self.samples:
            self.sample_combo.addItem(s.name)
        self.sample_combo.blockSignals(False)

    # -- rendering ---------------------------------------------------------------------

    def _settings(self, thumb: bool = False):
        v = self.view
        return self._settings_fn(
            shape=v["shape"], env=v["env"], light_dir=_light_dir(v["light_az"], v["light_el"]),
            yaw_deg=v["yaw_deg"], pitch_deg=v["pitch_deg"], distance=v["distance"],
            display=v["display"], debug_gamut=False if thumb else v["debug_gamut"],
        )

    def _report_error(self, message: str) -> None:
        self.last_error = message
        self.statusBar().showMessage(message, 10000)
        self._update_labels(self.design)

    def scene(self):
        if self._scene is None:
            self._scene = self._scene_factory(*self.render_size)
        return self._scene

    def _view_resized(self, width: int, height: int) -> None:
        """Render at the size the view has (capped: llvmpipe cost grows with pixels)."""
        side = int(max(128, min(width, height, MAX_RENDER_SIDE)))
        if (side, side) != tuple(self.render_size):
            self.render_size = (side, side)
            if self._scene is not None:
                try:
                    self._scene.resize(side, side)
                except Exception as exc:
                    self._report_error(f"resize failed: {exc}")
            self._render_timer.start()

    def render_scene(self) -> np.ndarray | None:
        """Render the current design into the 3-D view now (normally via a 0 ms timer)."""
        d = self.design
        try:
            t0 = time.perf_counter()
            s = self.scene()
            s.set_settings(self._settings())
            s.set_design(d.control_points(), d.gloss_gu, illuminant=d.illuminant,
                         observer=d.observer)
            img = s.render()
            self.timings["render_s"] = time.perf_counter() - t0
        except Exception as exc:  # a renderer failure must not close the window
            self._report_error(f"render failed: {exc}")
            return None
        if self.last_error:
            self.last_error = ""
            self._update_labels(d)
        self.scene_view.show_image(img)
        self.statusBar().showMessage(f"render {1e3 * self.timings['render_s']:.0f} ms", 3000)
        return img

    def render_now(self) -> np.ndarray | None:
        """Render synchronously (tests, screenshots, benchmarks)."""
        self._render_timer.stop()
        return self.render_scene()

    def render_hdr(self) -> np.ndarray:
        d = self.design
        s = self.scene()
        s.set_settings(self._settings())
        s.set_design(d.control_points(), d.gloss_gu, illuminant=d.illuminant, observer=d.observer)
        return s.render_hdr()

    def _schedule_variations(self) -> None:
        if self.tabs.currentIndex() == 1:
            self._variations_timer.start()

    def render_variations(self) -> None:
        """Render the variations grid of the current category (paper 5.4)."""
        self._variations_timer.stop()
        d = self.history.present
        steps = D.VariationSteps().scaled(self.variation_step)
        try:
            cells = D.variations(d, self.variation_category, steps)
        except Exception as exc:
            self._report_error(f"variations failed: {exc}")
            return
        self.variation_cells = {(v.row, v.col): v for v in cells}
        t0 = time.perf_counter()
        try:
            if self._thumb_scene is None:
                self._thumb_scene = self._scene_factory(self.thumb_size, self.thumb_size)
            s = self._thumb_scene
            s.set_settings(self._settings(thumb=True))
            for (r, c), b in self.variation_buttons.items():
                v = self.variation_cells.get((r, c))
                b.setVisible(v is not None)
                if v is None:
                    continue
                s.set_design(v.design.control_points(), v.design.gloss_gu,
                             illuminant=v.design.illuminant, observer=v.design.observer)
                img = s.render()
                b.set_image(img, QtGui.QColor(FACE_COLOUR) if v.is_current else None)
                b.setToolTip("Current design" if v.is_current else
                              f"{v.label}: click to make it current")
        except Exception as exc:
            self._report_error(f"variation render failed: {exc}")
            return
        self.timings["variations_s"] = time.perf_counter() - t0
        extra = ("L* column: lighter / current / darker. " if
                 self.variation_category != "travel_gloss" else "")
        self.variation_caption.setText(
            f"{VARIATION_TITLES[self.variation_category]}: the current design in the centre "
            f"(yellow border). {extra}Rendered in "
            f"{1e3 * self.timings['variations_s']:.0f} ms."
        )

    def choose_variation(self, row: int, col: int) -> None:
        v = self.variation_cells.get((row, col))
        if v is None or v.is_current:
            return
        self.commit(v.design)

    def _update_palette(self) -> None:
        entries = self.palette.entries
        while len(self.palette_buttons) > len(entries):
            b = self.palette_buttons.pop()
            self.palette_layout.removeWidget(b)
            b.deleteLater()
        while len(self.palette_buttons) < len(entries):
            b = ImageButton()
            i = len(self.palette_buttons)
            b.clicked.connect(lambda _=False, i=i: self.recall(i))
            self.palette_layout.insertWidget(i, b)
            self.palette_buttons.append(b)
        for b, d in zip(self.palette_buttons, entries, strict=True):
            key = (d.control, d.gloss_gu)
            img = self._strip_cache.get(key)
            if img is None:
                try:
                    img = self._strip_fn(d.control_points(), d.gloss_gu, 140, 40)
                except Exception as exc:
                    self._report_error(f"palette strip failed: {exc}")
                    img = np.zeros((40, 140, 3), np.uint8)
                    img[..., :] = lab_to_srgb8(d.curve([45.0])[0])
                self._strip_cache[key] = img
            if b.image is not img:
                b.set_image(img)
            b.setToolTip(f"{d.name} ({d.kind}, {d.gloss_gu:.0f} GU): click to recall")

    def recall(self, index: int) -> None:
        """Make palette entry ``index`` the current design."""
        if 0 <= index < len(self.palette):
            self.commit(self.palette.entries[index])

    def add_to_palette(self) -> None:
        self.palette = self.palette.add(self.history.present)
        self._update_palette()

    # -- edits from widgets ---------------------------------------------------------

    def set_mode(self, mode: str) -> None:
        self.mode = mode
        b = self.mode_buttons[mode]
        if not b.isChecked():
            b.setChecked(True)
        self.tabs.setCurrentIndex(0)
        self._apply_mode_visibility()

    def _apply_mode_visibility(self) -> None:
        data, hsb, fft = (self.mode == m for m in MODES)
        for hs in self.point_handles:
            for h in hs:
                h.setVisible(True)
                h.movable = data
        for h in self.ab_handles:
            h.setVisible(data or hsb)
            h.movable = data
        for h in (*self.face_handles, *self.flop_handles, self.face_ab, self.flop_ab,
                  self.arrow_mid):
            h.setVisible(fft)
        for m in self.control_markers:
            m.setVisible(not fft)
        for item in (self.arrow_line, self.arrow_head):
            item.setVisible(fft)
        self.hsb_handle.setVisible(hsb)
        self.hsb_line.setVisible(hsb)
        self.lightness_line.setVisible(hsb)

    def _snap(self, x: float, y: float, target: np.ndarray) -> tuple[float, float]:
        """Snap an arrow end dropped within ~1.5 % of the plot width onto the other end,
        so that face = flop (no travel in a*b*) can be made exactly with the mouse."""
        (x0, x1), _ = self.ab_plot.getPlotItem().vb.viewRange()
        if math.hypot(x - target[0], y - target[1]) < 0.015 * (x1 - x0):
            return float(target[0]), float(target[1])
        return x, y

    def _lightness_dragged(self, line) -> None:
        if self._drag_origin is None:
            self._begin_drag()
        L0 = D.hsb_handle(self._drag_origin)[2]
        delta = float(line.value()) - L0
        self._drag_to(lambda d: D.shift_lightness(d, delta))

    def _arrow_drag_started(self) -> None:
        cp = self.history.present.control_points()
        self._drag_origin = None
        self._begin_drag((0.5 * (cp[1, 0] + cp[1, 1]), 0.5 * (cp[2, 0] + cp[2, 1])))

    def _arrow_dragged(self, x: float, y: float) -> None:
        x0, y0 = self._drag_anchor
        self._drag_to(lambda d: D.move_arrow(d, x - x0, y - y0))

    def _gloss_changed(self, value: int) -> None:
        if self.gloss_slider.isSliderDown():
            self._drag_to(lambda d: D.set_gloss(d, float(value)))
        else:
            self.commit(D.set_gloss(self.history.present, float(value)))

    def _sample_chosen(self, index: int) -> None:
        if 0 <= index < len(self.samples):
            self.commit(self.samples[index])

    def _variation_category_chosen(self, index: int) -> None:
        self.variation_category = self.variation_combo.itemData(index)
        self._schedule_variations()

    def _variation_step_chosen(self, value: float) -> None:
        self.variation_step = float(value)
        self._schedule_variations()

    def set_view(self, **changes: Any) -> None:
        self.view.update(changes)
        self.gamut_action.setChecked(bool(self.view["debug_gamut"]))
        self.p3_action.setChecked(self.view["display"] == "p3")
        self._render_timer.start()
        self._schedule_variations()

    def _orbit(self, dyaw: float, dpitch: float) -> None:
        self.set_view(yaw_deg=(self.view["yaw_deg"] + dyaw) % 360.0,
                      pitch_deg=float(np.clip(self.view["pitch_deg"] + dpitch, -85, 85)))

    def _move_light(self, daz: float, del_: float) -> None:
        az = (self.view["light_az"] + daz + 180.0) % 360.0 - 180.0
        el = float(np.clip(self.view["light_el"] + del_, -10, 90))
        for s, v in ((self.light_az, az), (self.light_el, el)):
            s.blockSignals(True)
            s.setValue(int(round(v)))
            s.blockSignals(False)
        self.set_view(light_az=az, light_el=el)

    def _zoom(self, factor: float) -> None:
        self.set_view(distance=float(np.clip(self.view["distance"] * factor, 1.2, 12.0)))

    def _env_chosen(self, text: str) -> None:
        if text:
            self.set_view(env=text)

    # -- files ----------------------------------------------------------------------------

    def _ask(self, title: str, filt: str, save: bool) -> str:
        dialog = QtWidgets.QFileDialog
        fn = dialog.getSaveFileName if save else dialog.getOpenFileName
        path, _ = fn(self, title, "", filt)
        return path

    def _guard(self, what: str, fn: Callable[[], Any]) -> Any:
        try:
            return fn()
        except Exception as exc:
            QtWidgets.QMessageBox.warning(self, "gonio view", f"{what} failed:\n{exc}")
            self._report_error(f"{what} failed: {exc}")
            return None

    def open_path(self, path: str | Path) -> None:
        from gonio_fit.cli.view import load_designs_any

        designs = load_designs_any(Path(path))
        self.open_designs(designs, path)

    def open_dialog(self) -> None:
        p = self._ask("Open", "Documents and exports (*.json *.csv *.txt *.xlsx);;All files (*)",
                      False)
        if p:
            self._guard("open", lambda: self.open_path(p))

    def save(self) -> None:
        if self.path is None or self.path.suffix.lower() != ".json":
            self.save_as_dialog()
            return
        self._guard("save", lambda: self.save_to(self.path))

    def save_to(self, path: str | Path) -> None:
        D.save_designs(path, [self.history.present])
        self.path = Path(path)
        self.add_to_palette()
        self.statusBar().showMessage(f"saved {path}", 5000)

    def save_as_dialog(self) -> None:
        p = self._ask("Save design", "Control-point document (*.json)", True)
        if p:
            self._guard("save", lambda: self.save_to(p))

    def export_dialog(self) -> None:
        p = self._ask("Export for manufacture", "Control-point document (*.json)", True)
        if p:
            self._guard("export", lambda: D.save_designs(
                p, [D.export_for_manufacture(self.history.present)]))

    def save_palette_dialog(self) -> None:
        p = self._ask("Save palette", "Control-point document (*.json)", True)
        if p:
            self._guard("save palette", lambda: self.palette.save(p))

    def load_palette_dialog(self) -> None:
        p = self._ask("Load palette", "Control-point document (*.json)", False)
        if p:
            self._guard("load palette", lambda: self.load_palette(p))

    def load_palette(self, path: str | Path) -> None:
        for d in D.Palette.load(path).entries:
            self.palette = self.palette.add(d)
        self._update_palette()

    def screenshot(self, path: str | Path) -> QtGui.QPixmap:
        """Save a grab of the whole window (PNG), atomically."""
        pix = self.grab()
        with atomic_path(path) as tmp:
            if not pix.save(str(tmp)):
                raise OSError(f"cannot write image {path}")
        return pix

    def screenshot_dialog(self) -> None:
        p = self._ask("Screenshot", "PNG image (*.png)", True)
        if p:
            self._guard("screenshot", lambda: self.screenshot(p))

    def export_exr(self, path: str | Path) -> None:
        from gonio_fit.io.images import save_image

        save_image(path, self.render_hdr())

    def exr_dialog(self) -> None:
        p = self._ask("Export EXR", "OpenEXR (*.exr)", True)
        if p:
            self._guard("EXR export", lambda: self.export_exr(p))

    def env_dialog(self) -> None:
        p = self._ask("Environment", "HDR images (*.exr *.hdr);;All files (*)", False)
        if p:
            if self.env_combo.findText(p) < 0:
                self.env_combo.addItem(p)
            self.env_combo.setCurrentText(p)

    def closeEvent(self, ev: QtGui.QCloseEvent) -> None:  # noqa: N802
        for s in (self._scene, self._thumb_scene):
            if s is not None:
                try:
                    s.release()
                except Exception:
                    pass
        self._scene = self._thumb_scene = None
        super().closeEvent(ev)
