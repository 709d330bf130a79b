"""The standard to compare against: which one, split view, and the per-angle ΔE table."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from gonio_fit.viewer import design as D
from PySide6 import QtGui, QtWidgets

if TYPE_CHECKING:
    from gonio_fit.viewer.app.window import ViewerWindow

__all__ = ["ComparePanel"]

COLUMNS = ("angle", "ΔE00", "ΔL*", "ΔC*", "ΔH*", "tol.", "")


class ComparePanel(QtWidgets.QGroupBox):
    """Pick a standard (an opened sample, a palette entry or a file); the table shows the
    QC module's per-angle differences of the current design against it, live."""

    def __init__(self, win: ViewerWindow) -> None:
        super().__init__("Standard")
        self.win = win
        v = QtWidgets.QVBoxLayout(self)
        v.setContentsMargins(6, 4, 6, 4)
        row = QtWidgets.QHBoxLayout()
        self.standard_combo = QtWidgets.QComboBox()
        self.standard_combo.setToolTip(
            "The standard the design is compared against: an opened sample, a palette "
            "entry, or a document or instrument export (Open standard…)")
        self.standard_combo.activated.connect(self._chosen)
        row.addWidget(self.standard_combo, 1)
        self.open_button = QtWidgets.QPushButton("Open…")
        self.open_button.setToolTip("Open a second document or export as the standard")
        self.open_button.clicked.connect(lambda: win.menus.open_standard_dialog())
        row.addWidget(self.open_button)
        self.split_check = QtWidgets.QCheckBox("Split view")
        self.split_check.setToolTip(
            "Show the design (left) and the standard (right) on the same object")
        self.split_check.toggled.connect(lambda on: win.set_view(split=bool(on)))
        row.addWidget(self.split_check)
        v.addLayout(row)
        self.table = QtWidgets.QTableWidget(0, len(COLUMNS))
        self.table.setHorizontalHeaderLabels(COLUMNS)
        self.table.verticalHeader().setVisible(False)
        self.table.verticalHeader().setDefaultSectionSize(20)
        self.table.setEditTriggers(QtWidgets.QAbstractItemView.EditTrigger.NoEditTriggers)
        self.table.setSelectionMode(QtWidgets.QAbstractItemView.SelectionMode.NoSelection)
        self.table.horizontalHeader().setSectionResizeMode(
            QtWidgets.QHeaderView.ResizeMode.Stretch)
        self.table.setToolTip(
            "Design minus standard at the standard's angles: CIEDE2000 and the CIELAB "
            "lightness, chroma and hue differences (gonio_fit.qc.compare), with the "
            "default tolerance")
        self.table.setMaximumHeight(24 + 20 * 6)
        self.table.setVisible(False)
        v.addWidget(self.table)
        self.summary = QtWidgets.QLabel("No standard.")
        self.summary.setWordWrap(True)
        v.addWidget(self.summary)
        self.candidates: list[D.Design] = []

    def fill(self, candidates: list[D.Design], current: D.Design | None) -> None:
        """The standards offered: ``candidates`` (opened samples, then palette entries)."""
        self.candidates = list(candidates)
        self.standard_combo.blockSignals(True)
        self.standard_combo.clear()
        self.standard_combo.addItem("(no standard)")
        for name in D.display_names(self.candidates):
            self.standard_combo.addItem(name)
        index = next((i + 1 for i, d in enumerate(self.candidates) if d is current), 0)
        self.standard_combo.setCurrentIndex(index)
        self.standard_combo.blockSignals(False)

    def _chosen(self, index: int) -> None:
        self.win.set_standard(self.candidates[index - 1] if index > 0 else None)

    def show_comparison(self, comparison, error: str = "") -> None:
        self.table.setVisible(comparison is not None)
        if comparison is None:
            self.table.setRowCount(0)
            self.summary.setText(error or "No standard: pick one to see ΔE00 per angle.")
            return
        c = comparison
        self.table.setRowCount(len(c.angles_deg))
        for i in range(len(c.angles_deg)):
            cells = (f"{c.angles_deg[i]:g}°", f"{c.delta_e00[i]:.2f}", f"{c.dL[i]:+.2f}",
                     f"{c.dC[i]:+.2f}", f"{c.dH[i]:+.2f}", f"{c.tolerance[i]:.1f}",
                     "pass" if c.passed[i] else "FAIL")
            for j, text in enumerate(cells):
                item = self.table.item(i, j)
                if item is None:
                    item = QtWidgets.QTableWidgetItem()
                    self.table.setItem(i, j, item)
                item.setText(text)
                if j == len(cells) - 1:
                    item.setForeground(QtGui.QColor("#208020" if c.passed[i] else "#c02020"))
        worst = int(np.argmax(c.delta_e00))
        self.summary.setText(
            f"vs {c.standard}: {'all pass' if c.all_pass else 'fails'}; largest ΔE00 "
            f"{c.delta_e00[worst]:.2f} at {c.angles_deg[worst]:g}°. {error}")
