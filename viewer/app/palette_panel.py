"""The palette (paper 5.6): named colour-shift bars with the gloss as a frame all round.

Click a bar to recall it; its context menu renames, removes, moves it, or makes it the
standard.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from gonio_fit.viewer import design as D
from gonio_fit.viewer.widgets import ImageButton, lab_to_srgb8, palette_bar_image
from PySide6 import QtCore, QtWidgets

if TYPE_CHECKING:
    from gonio_fit.viewer.app.window import ViewerWindow

__all__ = ["PalettePanel"]

BAR_WIDTH, BAR_HEIGHT = 132, 30


class PalettePanel(QtWidgets.QWidget):
    def __init__(self, win: ViewerWindow) -> None:
        super().__init__()
        self.win = win
        pal = QtWidgets.QHBoxLayout(self)
        pal.setContentsMargins(0, 0, 0, 0)
        add = QtWidgets.QPushButton("Add to palette")
        add.setToolTip("Keep the current design in the palette (Ctrl+D)")
        add.clicked.connect(win.add_to_palette)
        pal.addWidget(add)
        self.area = QtWidgets.QScrollArea()
        self.area.setWidgetResizable(True)
        self.area.setFixedHeight(BAR_HEIGHT + 12 + 40)
        self.area.setToolTip(
            "Palette: colour across angles (0° left to 110° right); the frame's brightness "
            "is the gloss (black 0 GU, white 100 GU). Click to recall; right-click to "
            "rename, remove, move or compare against it.")
        holder = QtWidgets.QWidget()
        self.layout_ = QtWidgets.QHBoxLayout(holder)
        self.layout_.setContentsMargins(2, 2, 2, 2)
        self.layout_.addStretch(1)
        self.area.setWidget(holder)
        pal.addWidget(self.area, 1)
        self.buttons: list[ImageButton] = []
        self._strip_cache: dict[tuple, np.ndarray] = {}

    def _bar(self, d: D.Design) -> np.ndarray:
        key = (d.control, d.gloss_gu, d.illuminant, d.observer)
        img = self._strip_cache.get(key)
        if img is None:
            try:
                # 9 rows: the strip without its own top/bottom frame; ours goes all round
                row = self.win.strip_fn(d.control_points(), d.gloss_gu, BAR_WIDTH, 9)[0]
            except Exception as exc:
                self.win.report_error(f"palette strip failed: {exc}")
                row = np.repeat(lab_to_srgb8(d.curve([45.0])[0])[None], BAR_WIDTH, axis=0)
            img = palette_bar_image(row, BAR_HEIGHT, d.gloss_gu)
            self._strip_cache[key] = img
        return img

    def update_entries(self, palette: D.Palette, current: D.Design) -> None:
        entries = palette.entries
        while len(self.buttons) > len(entries):
            b = self.buttons.pop()
            self.layout_.removeWidget(b)
            b.deleteLater()
        while len(self.buttons) < len(entries):
            i = len(self.buttons)
            b = ImageButton()
            b.setToolButtonStyle(QtCore.Qt.ToolButtonStyle.ToolButtonTextUnderIcon)
            b.setContextMenuPolicy(QtCore.Qt.ContextMenuPolicy.CustomContextMenu)
            b.clicked.connect(lambda _=False, i=i: self.win.recall(i))
            b.customContextMenuRequested.connect(lambda pos, i=i: self._menu(i, pos))
            self.layout_.insertWidget(i, b)
            self.buttons.append(b)
        for b, d, name in zip(self.buttons, entries, palette.names(), strict=True):
            img = self._bar(d)
            if b.image is not img:
                b.set_image(img)
            short = name if len(name) <= 22 else name[:21] + "…"
            b.setText(("● " if d == current else "") + short)
            b.setToolTip(f"{name} ({d.kind}, {d.gloss_gu:.0f} GU): click to recall, "
                         "right-click for more")

    def _menu(self, index: int, pos: QtCore.QPoint) -> None:
        win = self.win
        menu = QtWidgets.QMenu(self)
        menu.addAction("Recall", lambda: win.recall(index))
        menu.addAction("Use as standard", lambda: win.set_standard(win.palette.entries[index]))
        menu.addAction("Rename…", lambda: win.menus.rename_palette_dialog(index))
        menu.addAction("Move left", lambda: win.move_palette_entry(index, index - 1))
        menu.addAction("Move right", lambda: win.move_palette_entry(index, index + 1))
        menu.addSeparator()
        menu.addAction("Remove", lambda: win.remove_palette_entry(index))
        menu.popup(self.buttons[index].mapToGlobal(pos))
