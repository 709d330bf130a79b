"""The variations tab (paper 5.4): the current design once in the centre, labelled tiles
(the change and its ΔE00 to the current) that fill the tab, a step set in ΔE00."""

from __future__ import annotations

from typing import TYPE_CHECKING

from gonio_fit.viewer import design as D
from gonio_fit.viewer.widgets import ImageButton
from PySide6 import QtCore, QtGui, QtWidgets

if TYPE_CHECKING:
    from gonio_fit.viewer.app.window import ViewerWindow

__all__ = ["VARIATION_TITLES", "VariationsPanel"]

VARIATION_TITLES = {
    "face": "Face colour", "flop": "Flop colour", "travel_gloss": "Travel θc and gloss",
}
#: Tiles are rendered at their on-screen size up to this (llvmpipe cost grows with pixels).
MAX_TILE_PX = 220
MIN_TILE_PX = 48
CAPTION_PX = 40
CURRENT_BORDER = "#ffd400"


class VariationsPanel(QtWidgets.QWidget):
    resized = QtCore.Signal()

    def __init__(self, win: ViewerWindow) -> None:
        super().__init__()
        self.win = win
        v = QtWidgets.QVBoxLayout(self)
        top = QtWidgets.QHBoxLayout()
        self.category_combo = QtWidgets.QComboBox()
        for key, title in VARIATION_TITLES.items():
            self.category_combo.addItem(title, key)
        self.category_combo.setToolTip("Which aspect to vary: face colour, flop colour, or "
                                       "travel θc (across) and gloss (down)")
        self.category_combo.currentIndexChanged.connect(
            lambda i: win.set_variation_category(self.category_combo.itemData(i)))
        top.addWidget(self.category_combo)
        top.addWidget(QtWidgets.QLabel("Step"))
        self.step_spin = QtWidgets.QDoubleSpinBox()
        self.step_spin.setRange(0.2, 20.0)
        self.step_spin.setSingleStep(0.5)
        self.step_spin.setValue(D.VariationSteps().delta_e00)
        self.step_spin.setSuffix(" ΔE00")
        self.step_spin.setToolTip("How far each variation is from the current design, in "
                                  "CIEDE2000 (largest over 15–110°)")
        self.step_spin.valueChanged.connect(lambda _v: win.set_variation_steps(self.steps()))
        top.addWidget(self.step_spin)
        self.gloss_step_spin = QtWidgets.QDoubleSpinBox()
        self.gloss_step_spin.setRange(1.0, 50.0)
        self.gloss_step_spin.setValue(D.VariationSteps().gloss_gu)
        self.gloss_step_spin.setSuffix(" GU")
        self.gloss_step_spin.setToolTip("Gloss step of the travel-and-gloss grid")
        self.gloss_step_spin.valueChanged.connect(
            lambda _v: win.set_variation_steps(self.steps()))
        top.addWidget(self.gloss_step_spin)
        top.addStretch(1)
        v.addLayout(top)
        self.grid = QtWidgets.QGridLayout()
        self.grid.setSpacing(4)
        v.addLayout(self.grid, 1)
        self.buttons: dict[tuple[int, int], ImageButton] = {}
        for r in range(3):
            for c in range(5):
                b = ImageButton()
                b.setToolButtonStyle(QtCore.Qt.ToolButtonStyle.ToolButtonTextUnderIcon)
                b.clicked.connect(lambda _=False, rc=(r, c): win.choose_variation(*rc))
                b.setSizePolicy(QtWidgets.QSizePolicy.Policy.Ignored,
                                QtWidgets.QSizePolicy.Policy.Ignored)
                self.grid.addWidget(b, r, c)
                self.buttons[(r, c)] = b
        self.caption = QtWidgets.QLabel()
        self.caption.setWordWrap(True)
        v.addWidget(self.caption)

    def steps(self) -> D.VariationSteps:
        return D.VariationSteps(self.step_spin.value(), self.gloss_step_spin.value())

    def tile_px(self, category: str) -> int:
        """The tile image size that fills the tab for ``category``'s grid."""
        rows, cols = D.grid_shape(category)
        w = self.width() - 24
        h = self.height() - 80
        side = min(w / cols - 8, h / rows - CAPTION_PX - 8)
        return int(max(MIN_TILE_PX, min(MAX_TILE_PX, side)))

    def show_cells(self, cells: dict, images: dict, category: str, elapsed_s: float) -> None:
        rows, cols = D.grid_shape(category)
        for c in range(5):
            self.grid.setColumnStretch(c, 1 if c < cols else 0)
        for (r, c), b in self.buttons.items():
            v = cells.get((r, c))
            b.setVisible(v is not None)
            if v is None:
                continue
            b.set_image(images[(r, c)], QtGui.QColor(CURRENT_BORDER) if v.is_current else None)
            b.setText(v.caption())
            b.setToolTip("Current design" if v.is_current else
                         f"{v.caption()}: click to make it current")
        self.caption.setText(
            f"{VARIATION_TITLES[category]}: the current design in the centre (yellow frame); "
            f"each tile one change, {self.step_spin.value():g} ΔE00 from it. Rendered in "
            f"{1e3 * elapsed_s:.0f} ms.")

    def resizeEvent(self, ev: QtGui.QResizeEvent) -> None:  # noqa: N802
        super().resizeEvent(ev)
        self.resized.emit()
