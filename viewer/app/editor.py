"""The editor tab: L*, a*, b* against angle and the a*-b* plot over the colour wheel.

Paper section 5.1 (data points), 5.2 (hue/saturation/brightness handles) and 5.3
(the face/flop arrow and the face and flop/travel θc handles). The panel shows a
design and turns mouse drags into edits of :mod:`gonio_fit.viewer.design`, which the
window (the controller: previews, undo) applies.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from gonio_fit.viewer import design as D
from gonio_fit.viewer.app.qt import QtCore, QtGui, QtWidgets, pg
from gonio_fit.viewer.widgets import Handle, colour_wheel

if TYPE_CHECKING:
    from gonio_fit.viewer.app.window import ViewerWindow

__all__ = ["CHANNEL_TITLES", "MODES", "MODE_TITLES", "EditorPanel"]

CHANNEL_TITLES = ("L*", "a*", "b*")
CHANNEL_COLOURS = ("#404040", "#c03030", "#b08000")
ANGLE_RANGE = (-6.0, 186.0)
CURVE_ANGLES = np.linspace(0.0, 180.0, 181)
LOCUS_ANGLES = np.linspace(0.0, 110.0, 56)
#: a*-b* plot half-widths: the smallest that holds the design (with a margin) is used.
AB_EXTENTS = (20.0, 40.0, 60.0, 80.0, 100.0, 150.0)
AB_LIMIT_VIEW = 255.0
#: The widest tick label of any plot (L* to 100, a*, b* and the a*-b* axes to ±150).
WIDEST_TICK = "-150"
#: The wheel is drawn at the plot's pixel size, up to this many texels a side.
WHEEL_MAX_TEXELS = 512
#: While a drag moves L*, the wheel is redrawn when L* has moved this much, at this
#: fraction of the texels (a full wheel costs 30-60 ms on llvmpipe's machine).
WHEEL_DRAG_STEP_L = 4.0
WHEEL_DRAG_TEXELS = 0.25
#: Wheels kept (each at most 512² RGBA, 1 MiB).
WHEEL_CACHE = 24
MODES = ("data", "hsb", "face-flop")
MODE_TITLES = {
    "data": "Data points",
    "hsb": "Hue / saturation / brightness",
    "face-flop": "Face / flop / travel θc",
}
MODE_TIPS = {
    "data": "Drag data points up and down (or in the a*-b* plot); the clamped curve "
            "is refitted on every move (paper 5.1)",
    "hsb": "Drag the round handle in the a*-b* plot to rotate (hue) and scale "
           "(saturation) all points; drag the line in the L* plot for brightness "
           "(paper 5.2)",
    "face-flop": "Drag the arrow: head = face colour, tail = flop colour, middle = both; "
                 "on the L*, a*, b* plots drag face up/down and the flop/travel θc handle "
                 "sideways for travel (paper 5.3)",
}
FACE_COLOUR = "#ffd400"  # control points in yellow, as the paper's figure 1


def _plot_item():
    """A plot's item made in pieces (a ``yield`` after each; the first plot's pieces are
    the dearest: PySide6 makes the classes and enums they use), then returned."""
    vb = pg.ViewBox(enableMenu=False)  # the menus never made: a tenth of a second a plot
    yield
    axes = {side: pg.AxisItem(side) for side in ("left", "bottom")}
    yield
    return pg.PlotItem(viewBox=vb, axisItems=axes, enableMenu=False)


def _plot(item: pg.PlotItem, title_left: str, title_bottom: str,
          units: str | None = None) -> pg.PlotWidget:
    p = pg.PlotWidget(plotItem=item)
    p.setMouseEnabled(x=False, y=False)
    p.hideButtons()
    # Tick text gets a fixed space (the widest label the plots can show): sized to the
    # labels it draws, an axis first painted resizes its plot and paints it again, and
    # a drag that changes the labels' width lays the plot out anew.
    text_w = math.ceil(QtGui.QFontMetricsF(QtWidgets.QApplication.font())
                       .horizontalAdvance(WIDEST_TICK))
    p.getAxis("left").setStyle(autoExpandTextSpace=False, tickTextWidth=text_w)
    p.getAxis("bottom").setStyle(autoExpandTextSpace=False)
    for side in ("left", "bottom"):
        # No range here needs an SI prefix (k, M); looking for one sets the label's HTML
        # again on every range change.
        p.getAxis(side).enableAutoSIPrefix(False)
    p.setLabel("left", title_left)
    p.setLabel("bottom", title_bottom, units=units)
    return p


class EditorPanel(QtWidgets.QWidget):
    """The data-point editor, HSB handles and face/flop/travel θc picker."""

    def __init__(self, win: ViewerWindow, staged: bool = False) -> None:
        """``staged``: the plots are made later, a piece per :meth:`build_step` (the
        window's first frame does not wait for them: 0.1-0.2 s of pyqtgraph)."""
        super().__init__()
        self.win = win
        self.mode = "data"
        #: What the wheel's lightness follows: ("point", i), ("face",), ("flop",) or
        #: ("mean",) -- the point being edited (issue 12, item 4).
        self.wheel_source: tuple = ("mean",)
        self._wheel_key: tuple | None = None
        #: Recent wheels by key: a drag back and forth redraws none twice.
        self._wheels: dict[tuple, np.ndarray] = {}
        #: What each plot item shows now: a drag moves one channel, and an item given
        #: the same data again would repaint its plot for nothing.
        self._shown: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        v = QtWidgets.QVBoxLayout(self)
        modes = QtWidgets.QHBoxLayout()
        self.mode_buttons: dict[str, QtWidgets.QRadioButton] = {}
        group = QtWidgets.QButtonGroup(self)
        for m in MODES:
            b = QtWidgets.QRadioButton(MODE_TITLES[m])
            b.setToolTip(MODE_TIPS[m])
            b.toggled.connect(lambda on, m=m: on and win.set_mode(m))
            group.addButton(b)
            modes.addWidget(b)
            self.mode_buttons[m] = b
        modes.addStretch(1)
        v.addLayout(modes)
        self.readout = QtWidgets.QLabel(" ")
        self.readout.setToolTip("The value being dragged, and the curve it gives")
        self.readout.setStyleSheet("font-family: monospace;")
        # Its text changes on every drag move: it must never resize the plots (their
        # axes would be laid out and drawn again each time).
        self.readout.setSizePolicy(QtWidgets.QSizePolicy.Policy.Ignored,
                                   QtWidgets.QSizePolicy.Policy.Fixed)
        v.addWidget(self.readout)
        grid = QtWidgets.QGridLayout()
        v.addLayout(grid, 1)
        grid.setColumnStretch(0, 3)
        grid.setColumnStretch(1, 4)
        #: The plots made so far (L*, a*, b*, then a*-b*).
        self.plots: list[pg.PlotWidget] = []
        #: Plots that do not paint yet (:meth:`paint_held_plot`): each, when made.
        self.held_plots: list[pg.PlotWidget] = []
        self.built = False
        #: What :meth:`show_design` was last asked to show before the plots were made.
        self._pending_show: tuple | None = None
        self._init_channel_plots()
        self._making = self._make(grid)
        if not staged:
            self.build()

    def _make(self, grid: QtWidgets.QGridLayout):
        """The plots made a piece at a time (a ``yield`` after each: 10-60 ms; the first
        plot item is the dearest, PySide6 making the classes and enums it uses)."""
        for k, title in enumerate(CHANNEL_TITLES):
            item = yield from _plot_item()
            yield
            p = _plot(item, title, "aspecular angle", "°")
            self._add_plot(p)
            yield
            self._build_channel_plot(grid, k, p)
            yield
        item = yield from _plot_item()
        yield
        ab = _plot(item, "b*", "a*")
        self._add_plot(ab)
        yield
        self._build_ab_plot(grid, ab)
        yield
        if self._pending_show is not None:
            self._ensure_point_handles(len(self._pending_show[0].angles_deg))
            yield
        self._built()

    def build_step(self) -> bool:
        """Make the next piece of the plots; whether there was one."""
        return next(self._making, False) is None  # each piece yields None

    def build(self) -> None:
        """Make what is left of the plots now."""
        while self.build_step():
            pass

    def _built(self) -> None:
        self.built = True
        if self._pending_show is not None:
            shown, self._pending_show = self._pending_show, None
            self.show_design(*shown)
        else:
            self.apply_mode(self.mode)

    # -- building ---------------------------------------------------------------------

    def _add_plot(self, p: pg.PlotWidget) -> None:
        p.setUpdatesEnabled(False)  # until the window lets it paint
        self.plots.append(p)
        self.held_plots.append(p)

    def _init_channel_plots(self) -> None:
        self.channel_plots: list[pg.PlotWidget] = []
        self.curve_items: list[pg.PlotDataItem] = []
        #: The data-point handles shown (the first n of the pool, n the design's angles).
        self.point_handles: list[list[Handle]] = [[], [], []]
        #: Every data-point handle made so far: a new number of angles shows or hides
        #: handles instead of making them (60 ms a sample switch otherwise).
        self._point_pool: list[list[Handle]] = [[], [], []]
        self._ab_pool: list[Handle] = []
        self.face_handles: list[Handle] = []
        self.flop_handles: list[Handle] = []
        self.control_markers: list[pg.ScatterPlotItem] = []
        self.band_items: list[list[pg.GraphicsObject]] = [[], [], []]
        self.standard_curves: list[pg.PlotDataItem] = []

    def _build_channel_plot(self, grid: QtWidgets.QGridLayout, k: int, p: pg.PlotWidget) -> None:
        win = self.win
        title = CHANNEL_TITLES[k]
        p.setXRange(*ANGLE_RANGE, padding=0)
        p.showGrid(x=True, y=True, alpha=0.2)
        p.setToolTip(f"{title} against aspecular angle: data points, fitted clamped curve "
                     "(dashed: the standard)")
        std = p.plot(pen=pg.mkPen("#7090d0", width=2, style=QtCore.Qt.PenStyle.DashLine))
        curve = p.plot(pen=pg.mkPen(CHANNEL_COLOURS[k], width=2))
        markers = pg.ScatterPlotItem(size=9, brush=pg.mkBrush(FACE_COLOUR), pen=None)
        p.addItem(markers)
        face = Handle("y", tip=f"Face {title}: drag up/down", symbol="s",
                      pen=pg.mkPen(FACE_COLOUR, width=2))
        face.dragStarted.connect(lambda k=k: self._started(("face",)))
        face.dragged.connect(lambda x, y, k=k: win.drag_to(
            lambda d: D.set_control(d, k, face=y)))
        face.dragFinished.connect(win.end_drag)
        flop = Handle("xy", tip=f"Flop {title} (up/down) and travel θc (sideways)",
                      symbol="d", pen=pg.mkPen(FACE_COLOUR, width=2))
        flop.dragStarted.connect(lambda: self._started(("flop",)))
        flop.dragged.connect(lambda x, y, k=k: win.drag_to(
            lambda d: D.set_control(d, k, flop=y, theta_c_deg=x)))
        flop.dragFinished.connect(win.end_drag)
        p.addItem(face)
        p.addItem(flop)
        grid.addWidget(p, k, 0)
        self.channel_plots.append(p)
        self.curve_items.append(curve)
        self.standard_curves.append(std)
        self.control_markers.append(markers)
        self.face_handles.append(face)
        self.flop_handles.append(flop)
        if k > 0:
            return
        self.lightness_line = pg.InfiniteLine(
            angle=0, movable=True, pen=pg.mkPen("#40a0ff", width=2),
            hoverPen=pg.mkPen("#80c0ff", width=3),
        )
        self.lightness_line.setToolTip("Brightness: drag the mean-L* line up or down (paper 5.2)")
        self.lightness_line.sigDragged.connect(self._lightness_dragged)
        self.lightness_line.sigPositionChangeFinished.connect(lambda _l: win.end_drag())
        p.addItem(self.lightness_line)

    def _build_ab_plot(self, grid: QtWidgets.QGridLayout, ab: pg.PlotWidget) -> None:
        win = self.win
        ab.setAspectLocked(True)
        ab.getPlotItem().vb.setRange(xRange=(-100, 100), yRange=(-100, 100), padding=0)
        ab.setToolTip("a*-b* plane at the L* of the point being edited (the wheel dims the "
                      "colours the display cannot show), with the locus of colours across "
                      "angles (dashed: the standard)")
        self.wheel_item = pg.ImageItem()
        self.wheel_item.setZValue(-10)
        ab.addItem(self.wheel_item)
        ab.addLine(x=0, pen=pg.mkPen("#00000040"))
        ab.addLine(y=0, pen=pg.mkPen("#00000040"))
        self.standard_locus = ab.plot(pen=pg.mkPen("#3060c0", width=2,
                                                   style=QtCore.Qt.PenStyle.DashLine))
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
        self.face_ab.dragStarted.connect(lambda: self._started(("face",)))
        self.face_ab.dragged.connect(lambda x, y: win.drag_to(
            lambda d: D.set_face_ab(d, *self._snap(x, y, d.handles()[1:, 1]))))
        self.face_ab.dragFinished.connect(win.end_drag)
        self.flop_ab.dragStarted.connect(lambda: self._started(("flop",)))
        self.flop_ab.dragged.connect(lambda x, y: win.drag_to(
            lambda d: D.set_flop_ab(d, *self._snap(x, y, d.handles()[1:, 0]))))
        self.flop_ab.dragFinished.connect(win.end_drag)
        self.arrow_mid.dragStarted.connect(self._arrow_drag_started)
        self.arrow_mid.dragged.connect(self._arrow_dragged)
        self.arrow_mid.dragFinished.connect(win.end_drag)
        self.hsb_line = ab.plot(pen=pg.mkPen("#40a0ff", width=2, style=QtCore.Qt.PenStyle.DashLine))
        self.hsb_handle = Handle("xy", tip="Hue/saturation: drag around the centre to rotate "
                                 "the hue, in or out to change saturation (all points as a group)",
                                 symbol="o", size=16, pen=pg.mkPen("#40a0ff", width=3))
        self.hsb_handle.dragStarted.connect(lambda: self._started(("mean",)))
        self.hsb_handle.dragged.connect(
            lambda x, y: win.drag_to(lambda d: D.move_hsb_handle(d, x, y)))
        self.hsb_handle.dragFinished.connect(win.end_drag)
        for item in (self.face_ab, self.flop_ab, self.arrow_mid, self.hsb_handle):
            ab.addItem(item)
        self.ab_plot = ab
        self.ab_handles: list[Handle] = []
        grid.addWidget(ab, 0, 1, 3, 1)

    def hold_plots(self) -> None:
        """Every plot held back from painting (:meth:`paint_held_plot`): before the
        panel is laid out anew (a standard chosen or dropped shows or hides the table
        under it), which would otherwise repaint all four in one pass."""
        self.held_plots = list(self.plots)
        for p in self.held_plots:
            p.setUpdatesEnabled(False)

    def paint_held_plot(self) -> pg.PlotWidget | None:
        """Let the next plot held back paint (returned; None: none was held). The window
        lets them paint one at a time once it is on screen: a plot's first paint takes
        25-40 ms (its axes, ticks and handles laid out), all four at once are one stall
        over the 100 ms budget."""
        if not self.held_plots:
            return None
        plot = self.held_plots.pop(0)
        plot.setUpdatesEnabled(True)
        return plot

    def _started(self, source: tuple) -> None:
        self.wheel_source = source
        self.win.begin_drag()

    def _ensure_point_handles(self, n: int) -> None:
        if len(self.ab_handles) == n:
            return
        win = self.win
        for k, p in enumerate(self.channel_plots):
            pool = self._point_pool[k]
            for i in range(len(pool), n):
                h = Handle("y", tip=f"Data point: drag {CHANNEL_TITLES[k]} up or down", size=10,
                           symbol="o", pen=pg.mkPen("k", width=2), brush=pg.mkBrush("k"))
                h.dragStarted.connect(lambda i=i: self._started(("point", i)))
                h.dragged.connect(lambda x, y, i=i, k=k: win.drag_to(
                    lambda d: D.move_point(d, i, k, y)))
                h.dragFinished.connect(win.end_drag)
                p.addItem(h)
                pool.append(h)
            self.point_handles[k] = pool[:n]
            for h in pool[n:]:
                h.setVisible(False)
        for i in range(len(self._ab_pool), n):
            h = Handle("xy", tip="Data point: drag in the a*-b* plane", size=10, symbol="o",
                       pen=pg.mkPen("k", width=2), brush=pg.mkBrush("w"))
            h.dragStarted.connect(lambda i=i: self._started(("point", i)))
            h.dragged.connect(lambda x, y, i=i: win.drag_to(
                lambda d: D.move_point_ab(d, i, x, y)))
            h.dragFinished.connect(win.end_drag)
            self.ab_plot.addItem(h)
            self._ab_pool.append(h)
        self.ab_handles = self._ab_pool[:n]
        for h in self._ab_pool[n:]:
            h.setVisible(False)
        self.apply_mode(self.mode)

    # -- mode ---------------------------------------------------------------------------

    def apply_mode(self, mode: str) -> None:
        self.mode = mode
        b = self.mode_buttons[mode]
        if not b.isChecked():
            b.blockSignals(True)
            b.setChecked(True)
            b.blockSignals(False)
        if not self.built:
            return  # applied when they are (:meth:`_built`)
        data, hsb, face_flop = (mode == m for m in MODES)
        for hs in self.point_handles:
            for h in hs:
                h.setVisible(True)
                h.movable = data
        for h in self.ab_handles:
            h.setVisible(data or hsb)
            h.movable = data
        for h in (*self.face_handles, *self.flop_handles, self.face_ab, self.flop_ab,
                  self.arrow_mid):
            h.setVisible(face_flop)
        for m in self.control_markers:
            m.setVisible(not face_flop)
        for item in (self.arrow_line, self.arrow_head):
            item.setVisible(face_flop)
        self.hsb_handle.setVisible(hsb)
        self.hsb_line.setVisible(hsb)
        self.lightness_line.setVisible(hsb)

    # -- drags ----------------------------------------------------------------------------

    def _snap(self, x: float, y: float, target: np.ndarray) -> tuple[float, float]:
        """Snap an arrow end dropped within ~1.5 % of the plot width onto the other end,
        so that face = flop (no travel in a*b*) can be made exactly with the mouse."""
        (x0, x1), _ = self.ab_plot.getPlotItem().vb.viewRange()
        if math.hypot(x - target[0], y - target[1]) < 0.015 * (x1 - x0):
            return float(target[0]), float(target[1])
        return x, y

    def _lightness_dragged(self, line) -> None:
        win = self.win
        if win.drag_origin is None:
            self._started(("mean",))
        L0 = D.hsb_handle(win.drag_origin)[2]
        delta = float(line.value()) - L0
        win.drag_to(lambda d: D.shift_lightness(d, delta))

    def _arrow_drag_started(self) -> None:
        cp = self.win.history.present.handles()
        self.wheel_source = ("face",)
        self.win.begin_drag((0.5 * (cp[1, 0] + cp[1, 1]), 0.5 * (cp[2, 0] + cp[2, 1])))

    def _arrow_dragged(self, x: float, y: float) -> None:
        x0, y0 = self.win.drag_anchor
        self.win.drag_to(lambda d: D.move_arrow(d, x - x0, y - y0))

    # -- showing a design -------------------------------------------------------------

    def wheel_lightness(self, d: D.Design) -> float:
        """L* of the point being edited (the mean L* when no point is)."""
        src = self.wheel_source
        if src[0] == "point" and src[1] < len(d.lab):
            return float(d.lab[src[1]][0])
        if src[0] == "face":
            return float(d.handles()[0, 0])
        if src[0] == "flop":
            return float(d.handles()[0, 1])
        return D.hsb_handle(d)[2]

    def show_readout(self, d: D.Design) -> None:
        """Numbers while dragging: the edited value and the control points it gives."""
        src = self.wheel_source
        cp = d.handles()
        if src[0] == "point" and src[1] < len(d.lab):
            i = src[1]
            L, a, b = d.lab[i]
            head = f"{d.angles_deg[i]:g}°: L* {L:6.2f}  a* {a:6.2f}  b* {b:6.2f}   →  "
        else:
            head = ""
        if d.stretched is None:
            body = "  ".join(f"{t} {cp[k, 0]:.1f}/{cp[k, 1]:.1f}/{cp[k, 2]:.0f}°"
                             for k, t in enumerate(CHANNEL_TITLES))
            self.readout.setText(f"{head}face/flop/θc  {body}")
            return
        body = "  ".join(f"{t} {cp[k, 0]:.1f}/{cp[k, 1]:.1f}" for k, t in enumerate(CHANNEL_TITLES))
        st = d.stretched
        self.readout.setText(f"{head}face(15°)/flop  {body}  τ {st.tau_deg:.0f}°  "
                             f"p {st.sharpness:.2f}")

    def _set_data(self, item, x, y) -> None:
        """``item.setData(x, y)`` unless it shows exactly that already."""
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        old = self._shown.get(id(item))
        if old is not None and np.array_equal(old[0], x) and np.array_equal(old[1], y):
            return
        self._shown[id(item)] = (x, y)
        item.setData(x, y)

    def show_design(self, d: D.Design, preview: bool, standard: D.Design | None) -> None:
        if not self.built:
            self._pending_show = (d, False, standard)  # shown once they are
            return
        lab = d.lab_array()
        cp = d.handles()  # the model's face, flop, travel (θc, or the stretched τ)
        face_at = d.face_angle_deg
        angles = np.asarray(d.angles_deg)
        curve = d.curve(CURVE_ANGLES)
        std_curve = standard.curve(CURVE_ANGLES) if standard is not None else None
        self._ensure_point_handles(len(angles))
        for k, p in enumerate(self.channel_plots):
            self._set_data(self.curve_items[k], CURVE_ANGLES, curve[:, k])
            if std_curve is None:
                self._set_data(self.standard_curves[k], [], [])
            else:
                self._set_data(self.standard_curves[k], CURVE_ANGLES, std_curve[:, k])
            for i, h in enumerate(self.point_handles[k]):
                h.place(angles[i], lab[i, k])
            tc = max(cp[k, 2], 0.0)
            self._set_data(self.control_markers[k], [face_at, tc], [cp[k, 0], cp[k, 1]])
            self.face_handles[k].place(face_at, cp[k, 0])
            self.flop_handles[k].place(tc, cp[k, 1])
            if not preview:
                self._update_band(k, d)
                vals = np.concatenate([lab[:, k], cp[k, :2], curve[:, k]])
                if std_curve is not None:
                    vals = np.concatenate([vals, std_curve[:, k]])
                lo, hi = float(vals.min()), float(vals.max())
                pad = max(4.0, 0.12 * (hi - lo))
                p.setYRange(lo - pad, hi + pad, padding=0)
        a0, b0, L0 = D.hsb_handle(d)
        if not self.lightness_line.moving:
            self.lightness_line.blockSignals(True)
            self.lightness_line.setValue(L0)
            self.lightness_line.blockSignals(False)
        self.hsb_handle.place(a0, b0)
        self._set_data(self.hsb_line, [0.0, a0], [0.0, b0])
        locus = d.curve(LOCUS_ANGLES)
        self._set_data(self.locus_item, locus[:, 1], locus[:, 2])
        if standard is None:
            self._set_data(self.standard_locus, [], [])
        else:
            s = standard.curve(LOCUS_ANGLES)
            self._set_data(self.standard_locus, s[:, 1], s[:, 2])
        for i, h in enumerate(self.ab_handles):
            h.place(lab[i, 1], lab[i, 2])
        fa, fb, ta, tb = cp[1, 0], cp[2, 0], cp[1, 1], cp[2, 1]
        self._set_data(self.arrow_line, [ta, fa], [tb, fb])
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
            self._settle_views()
        else:
            self.show_readout(d)
        self._update_wheel(d, preview)

    def _settle_views(self) -> None:
        """Each plot's new range applied now, not when it paints: pyqtgraph applies it
        at the start of a paint (``ViewBox.prepareForPaint``), and the handles then
        remake their shapes, which asks Qt for a second paint of the plot at once."""
        for p in (*self.channel_plots, self.ab_plot):
            vb = p.getPlotItem().vb
            vb.updateMatrix()
            for item in vb.addedItems:
                if isinstance(item, pg.TargetItem) and item.isVisible():
                    item.boundingRect()

    def _update_wheel(self, d: D.Design, preview: bool = False) -> None:
        """Redraw the wheel when its lightness or extent changed. While dragging it follows
        the point's L* in steps of :data:`WHEEL_DRAG_STEP_L` at a quarter of the texels;
        on release it is redrawn smooth at the plot's resolution and the exact L* (to
        0.5). Recent wheels are kept (:data:`WHEEL_CACHE`). With a render process the
        wheels are drawn there and shown when they come."""
        (x0, x1), _ = self.ab_plot.getPlotItem().vb.viewRange()
        extent = 0.5 * (x1 - x0)
        # The locked aspect widens one axis beyond ``extent``: the wheel covers that too.
        reach = min(AB_LIMIT_VIEW, 1.7 * extent)
        px = max(self.ab_plot.width(), self.ab_plot.height())
        size = int(np.clip(px * reach / max(extent, 1e-9), 64, WHEEL_MAX_TEXELS))
        quantum = WHEEL_DRAG_STEP_L if preview else 0.5
        if preview:
            size = max(64, int(size * WHEEL_DRAG_TEXELS))
        L = float(np.clip(round(self.wheel_lightness(d) / quantum) * quantum, 0.0, 100.0))
        key = (L, round(reach, 3), size, d.illuminant, d.observer)
        if key == self._wheel_key:
            return
        self._wheel_key = key
        img = self._wheels.get(key)
        client = self.win.renderer
        if img is None and client is not None and client.alive:
            # Drawn in the render process (30-500 ms of numpy here); the wheel shown
            # stays until the new one comes.
            client.wheel(key, lambda img, _s, _e, key=key: self._wheel_arrived(key, img))
            return
        if img is None:
            img = self._keep_wheel(key, colour_wheel(*key))
        self._show_wheel(img, L, reach)

    def _keep_wheel(self, key: tuple, img: np.ndarray) -> np.ndarray:
        if len(self._wheels) >= WHEEL_CACHE:
            self._wheels.pop(next(iter(self._wheels)))
        self._wheels[key] = img
        return img

    def _wheel_arrived(self, key: tuple, img: np.ndarray | None) -> None:
        if img is None:
            return  # the coarse wheel stays; the next redraw asks again
        self._keep_wheel(key, img)
        if key == self._wheel_key:
            self._show_wheel(img, key[0], key[1])

    def _show_wheel(self, img: np.ndarray, L: float, reach: float) -> None:
        self.wheel_item.setImage(
            img, autoLevels=False,
            levels=(0, 255), rect=QtCore.QRectF(-reach, -reach, 2 * reach, 2 * reach),
        )
        self.ab_plot.getPlotItem().setTitle(f"a*–b* at L* {L:g}", size="9pt")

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
