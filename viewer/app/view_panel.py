"""The left column: the 3-D view and what it shows (shape, light, illuminant, gloss),
typed control-point values, and the warnings."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from gonio_fit.viewer import design as D
from gonio_fit.viewer.app.editor import CHANNEL_TITLES
from gonio_fit.viewer.widgets import SceneView
from PySide6 import QtCore, QtWidgets

if TYPE_CHECKING:
    from gonio_fit.viewer.app.window import ViewerWindow

__all__ = ["MODEL_TITLES", "SHAPES", "ViewPanel", "sharpness_to_slider", "slider_to_sharpness"]

SHAPES = ("sphere", "panel", "car")
DATA_ILLUMINANT = "data"
MODEL_TITLES = {"clamped": "clamped quadratic (paper)", "sexp": "stretched exponential"}


def slider_to_sharpness(value: int) -> float:
    """The sharpness slider (0..100) on a log scale over the stretched fit's p range."""
    lo, hi = D.SEXP_SHARPNESS_RANGE
    return float(lo * (hi / lo) ** (value / 100.0))


def sharpness_to_slider(p: float) -> int:
    lo, hi = D.SEXP_SHARPNESS_RANGE
    return int(round(100.0 * math.log(min(max(p, lo), hi) / lo) / math.log(hi / lo)))


def _spin(lo: float, hi: float, decimals: int, suffix: str = "") -> QtWidgets.QDoubleSpinBox:
    s = QtWidgets.QDoubleSpinBox()
    s.setRange(lo, hi)
    s.setDecimals(decimals)
    s.setSuffix(suffix)
    s.setKeyboardTracking(False)  # one edit per Enter / arrow step, not per keystroke
    s.setButtonSymbols(QtWidgets.QAbstractSpinBox.ButtonSymbols.NoButtons)
    return s


def _data_combo(items, tip: str, on_data, signal: str) -> QtWidgets.QComboBox:
    """A combo box of (title, data) items calling ``on_data(data)`` on ``signal``."""
    combo = QtWidgets.QComboBox()
    for title, data in items:
        combo.addItem(title, data)
    combo.setToolTip(tip)
    getattr(combo, signal).connect(lambda i: on_data(combo.itemData(i)))
    return combo


def _slider_and_spin(win, on_slide, on_typed, *, decimals: int, suffix: str, tip: str,
                     typed_tip: str, spin_range: tuple[float, float] = (0.0, 100.0)):
    """A 0..100 slider (a drag while pressed) beside a spin box for a typed value."""
    slider = QtWidgets.QSlider(QtCore.Qt.Orientation.Horizontal)
    slider.setRange(0, 100)
    slider.setToolTip(tip)
    slider.valueChanged.connect(on_slide)
    slider.sliderPressed.connect(lambda: win.begin_drag())
    slider.sliderReleased.connect(win.end_drag)
    spin = _spin(*spin_range, decimals, suffix)
    spin.setToolTip(typed_tip)
    spin.valueChanged.connect(on_typed)
    row = QtWidgets.QHBoxLayout()
    row.addWidget(slider, 1)
    row.addWidget(spin)
    return slider, spin, row


class ViewPanel(QtWidgets.QWidget):
    """3-D view, its controls, the typed values and the design's warnings."""

    def __init__(self, win: ViewerWindow) -> None:
        super().__init__()
        self.win = win
        lv = QtWidgets.QVBoxLayout(self)
        self.sample_combo = QtWidgets.QComboBox()
        self.sample_combo.setToolTip("The opened samples: pick one to make it the current design")
        self.sample_combo.activated.connect(win.choose_sample)
        lv.addWidget(self.sample_combo)
        self.scene_view = SceneView()
        self.scene_view.orbited.connect(win.orbit)
        self.scene_view.lightMoved.connect(win.move_light)
        self.scene_view.zoomed.connect(win.zoom)
        self.scene_view.resized.connect(win.view_resized)
        lv.addWidget(self.scene_view, 1)
        form = QtWidgets.QFormLayout()
        row = QtWidgets.QHBoxLayout()
        self.shape_combo = QtWidgets.QComboBox()
        self.shape_combo.addItems(SHAPES)
        self.shape_combo.setToolTip("Object the paint is shown on")
        self.shape_combo.setCurrentText(win.view["shape"])
        self.shape_combo.currentTextChanged.connect(lambda s: win.set_view(shape=s))
        row.addWidget(self.shape_combo)
        self.env_combo = QtWidgets.QComboBox()
        self.env_combo.addItems(["booth"])
        self.env_combo.setToolTip("Lighting environment (a light booth, or an HDR image file)")
        self.env_combo.currentTextChanged.connect(lambda t: t and win.set_view(env=t))
        row.addWidget(self.env_combo, 1)
        self.illuminant_combo = _data_combo(
            [("data's illuminant", DATA_ILLUMINANT),
             *((f"under {name}", name) for name in D.VIEW_ILLUMINANTS)],
            "The light the paint is seen and reported in, with the data's observer: the "
            "view re-renders and ΔE to the standard is re-reported (corresponding colours "
            "by Bradford adaptation; the document holds no spectra)",
            win.set_illuminant, "currentIndexChanged")
        row.addWidget(self.illuminant_combo)
        form.addRow("Shape, light", row)
        light = QtWidgets.QHBoxLayout()
        self.light_az = QtWidgets.QSlider(QtCore.Qt.Orientation.Horizontal)
        self.light_az.setRange(-180, 180)
        self.light_az.setValue(int(win.view["light_az"]))
        self.light_az.setToolTip("Key light azimuth (degrees); right-drag in the view")
        self.light_az.valueChanged.connect(
            lambda v: win.set_view(self.light_az.isSliderDown(), light_az=float(v)))
        self.light_el = QtWidgets.QSlider(QtCore.Qt.Orientation.Horizontal)
        self.light_el.setRange(-10, 90)
        self.light_el.setValue(int(win.view["light_el"]))
        self.light_el.setToolTip("Key light elevation (degrees)")
        self.light_el.valueChanged.connect(
            lambda v: win.set_view(self.light_el.isSliderDown(), light_el=float(v)))
        light.addWidget(self.light_az)
        light.addWidget(self.light_el)
        form.addRow("Light az / el", light)
        self.gloss_slider, self.gloss_spin, gl = _slider_and_spin(
            win, win.gloss_changed, win.gloss_typed, decimals=1, suffix=" GU",
            tip="Gloss: 60° gloss units (ASTM D523) read by the virtual glossmeter; sets the "
            "clear coat's Phong exponent and weight (paper 5.5). Above 89 GU the lobe is "
            "a mirror (clamped).", typed_tip="Gloss, typed (60° gloss units)")
        form.addRow("Gloss", gl)
        self.fade_slider, self.fade_spin, fl = _slider_and_spin(
            win, win.fade_changed, win.fade_typed, decimals=0, suffix=" %",
            tip="Measurement kept: how much of the readings' departure from the clamped curve "
            "rides on it (100 %: the curve passes through the readings; 0 %: the bare "
            "paper's model). The exported control points are the paper's either way.",
            typed_tip="Measurement kept, typed (percent)")
        self.fade_row = QtWidgets.QWidget()
        self.fade_row.setLayout(fl)
        fl.setContentsMargins(0, 0, 0, 0)
        form.addRow("Measurement", self.fade_row)
        model_row = QtWidgets.QHBoxLayout()
        self.model_combo = _data_combo(
            [(title, name) for name, title in MODEL_TITLES.items()],
            "The curve the handles edit: the paper's clamped quadratic (face at 0°, flop, "
            "travel θc per channel; the default, what formulation software reads) or the "
            "stretched exponential (face at 15°, flop per channel, travel τ and sharpness p "
            "shared; issue 14). The exported control points are the paper's either way.",
            win.model_chosen, "activated")
        model_row.addWidget(self.model_combo)
        self.sharpness_slider, self.sharpness_spin, sl = _slider_and_spin(
            win, win.sharpness_changed, win.sharpness_typed, decimals=2, suffix="",
            tip="Sharpness p of the stretched exponential: how abruptly the colour falls from "
            "face to flop around τ", typed_tip="Sharpness p, typed",
            spin_range=D.SEXP_SHARPNESS_RANGE)
        model_row.addLayout(sl, 1)
        self.sharpness_row = model_row
        form.addRow("Model, sharpness", model_row)
        lv.addLayout(form)
        lv.addWidget(self._build_values())
        self.flags_label = QtWidgets.QLabel()
        self.flags_label.setWordWrap(True)
        self.flags_label.setStyleSheet("color: #d04020;")
        self.flags_label.setToolTip("What was clamped or is degenerate in the current design")
        # A warning that comes or goes during a drag must not resize the 3-D view (a
        # new render size is a new full frame): room for three lines, always.
        self.flags_label.setAlignment(QtCore.Qt.AlignmentFlag.AlignTop)
        self.flags_label.setFixedHeight(3 * self.flags_label.fontMetrics().lineSpacing() + 4)
        lv.addWidget(self.flags_label)

    def _build_values(self) -> QtWidgets.QWidget:
        """Face, flop and travel θc per channel as typed values (and the fit status)."""
        box = QtWidgets.QGroupBox("Control points (type a value, Enter)")
        g = QtWidgets.QGridLayout(box)
        g.setContentsMargins(6, 4, 6, 4)
        g.setVerticalSpacing(2)
        for j, t in enumerate(("face", "flop", "travel θc", "status")):
            g.addWidget(QtWidgets.QLabel(f"<b>{t}</b>"), 0, j + 1)
        self.value_spins: list[list[QtWidgets.QDoubleSpinBox]] = []
        self.status_labels: list[QtWidgets.QLabel] = []
        for k, title in enumerate(CHANNEL_TITLES):
            g.addWidget(QtWidgets.QLabel(f"<b>{title}</b>"), k + 1, 0)
            lo, hi = (0.0, D.L_MAX) if k == 0 else (-D.AB_LIMIT, D.AB_LIMIT)
            row = []
            for j in range(3):
                s = (_spin(lo, hi, 2) if j < 2 else
                     _spin(D.TRAVEL_MIN_DEG, D.TRAVEL_MAX_DEG, 1, "°"))
                s.setToolTip(f"{('face', 'flop', 'travel θc')[j]} {title}")
                s.valueChanged.connect(lambda v, k=k, j=j: self.win.control_typed(k, j, v))
                g.addWidget(s, k + 1, j + 1)
                row.append(s)
            self.value_spins.append(row)
            st = QtWidgets.QLabel()
            g.addWidget(st, k + 1, 4)
            self.status_labels.append(st)
        return box

    def show_values(self, d: D.Design) -> None:
        cp = d.handles()
        for k in range(3):
            for j in range(3):
                s = self.value_spins[k][j]
                if s.hasFocus() and s.lineEdit().isModified():
                    continue  # the user is typing here
                s.blockSignals(True)
                s.setValue(float(cp[k, j]))
                s.blockSignals(False)
            self.status_labels[k].setText(d.status[k])
        fade = 0.0 if d.residual is None else 100.0 * d.residual.fade
        p = d.stretched.sharpness if d.stretched is not None else 1.0
        for w, v in ((self.gloss_slider, int(round(d.gloss_gu))), (self.gloss_spin, d.gloss_gu),
                     (self.fade_slider, int(round(fade))), (self.fade_spin, fade),
                     (self.sharpness_slider, sharpness_to_slider(p)),
                     (self.sharpness_spin, p)):
            if w.value() == v:
                continue
            w.blockSignals(True)
            w.setValue(v)
            w.blockSignals(False)
        index = self.model_combo.findData(d.model)
        if self.model_combo.currentIndex() != index:
            self.model_combo.blockSignals(True)
            self.model_combo.setCurrentIndex(index)
            self.model_combo.blockSignals(False)
        self.fade_row.setEnabled(d.residual is not None)
        for w in (self.sharpness_slider, self.sharpness_spin):
            w.setEnabled(d.stretched is not None)
