"""The window's menus and file dialogs: every action a menu item or shortcut triggers."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from gonio_fit.viewer import design as D
from gonio_fit.viewer.app.editor import MODE_TITLES, MODES
from gonio_fit.viewer.app.view_panel import SHAPES
from PySide6 import QtGui, QtWidgets

if TYPE_CHECKING:
    from gonio_fit.viewer.app.window import ViewerWindow

__all__ = ["Menus"]


class Menus:
    """The menu bar of ``win`` and the dialogs behind it."""

    def __init__(self, win: ViewerWindow) -> None:
        self.win = win
        self._build()

    def _action(self, menu: QtWidgets.QMenu, text: str, slot, shortcut=None, tip: str = ""):
        act = QtGui.QAction(text, self.win)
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

    def _build(self) -> None:
        bar = self.win.menuBar()
        Key = QtGui.QKeySequence.StandardKey
        f = bar.addMenu("&File")
        self._action(f, "&Open…", self.open_dialog, Key.Open,
                     "Open a control-point document, a saved design or an instrument export")
        self._action(f, "Open s&tandard…", self.open_standard_dialog, "Ctrl+T",
                     "Open a second document or export to compare against")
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
        self._action(f, "&Quit", self.win.close, Key.Quit)
        e = bar.addMenu("&Edit")
        self.undo_action = self._action(e, "&Undo", self.win.undo, Key.Undo, "Undo the last edit")
        self.redo_action = self._action(e, "&Redo", self.win.redo, [Key.Redo, "Ctrl+Y"],
                                        "Redo the undone edit")
        self._action(e, "Add to &palette", self.win.add_to_palette, "Ctrl+D",
                     "Keep the current design in the palette")
        self._action(e, "Use as s&tandard", lambda: self.win.set_standard(self.win.history.present),
                     "Ctrl+Shift+T", "Compare later edits against the current design")
        m = bar.addMenu("&Mode")
        for i, mode in enumerate(MODES):
            self._action(m, MODE_TITLES[mode], lambda mode=mode: self.win.set_mode(mode),
                         str(i + 1))
        self._action(m, "Variations", lambda: self.win.tabs.setCurrentIndex(1), "4",
                     "Show the variations grid")
        v = bar.addMenu("&View")
        for i, shape in enumerate(SHAPES):
            self._action(v, f"Shape: {shape}",
                         lambda s=shape: self.win.view_panel.shape_combo.setCurrentText(s),
                         f"Ctrl+{i + 1}")
        self._action(v, "Environment from file…", self.env_dialog, None,
                     "Light the scene with an HDR environment image")
        self._action(v, "Zoom in", lambda: self.win.zoom(0.9), Key.ZoomIn)
        self._action(v, "Zoom out", lambda: self.win.zoom(1 / 0.9), Key.ZoomOut)
        # Orbiting by keyboard: the arrow keys while the 3-D view has focus (SceneView).
        self.gamut_action = self._action(
            v, "Show out-of-gamut pixels", lambda: self.win.set_view(
                debug_gamut=not self.win.view["debug_gamut"]), "G",
            "Mark pixels the display cannot show")
        self.gamut_action.setCheckable(True)
        self.p3_action = self._action(
            v, "Display P3", lambda: self.win.set_view(
                display="p3" if self.win.view["display"] == "srgb" else "srgb"), "P",
            "Render for a Display P3 screen instead of sRGB")
        self.p3_action.setCheckable(True)


    def _ask(self, title: str, filt: str, save: bool) -> str:
        dialog = QtWidgets.QFileDialog
        fn = dialog.getSaveFileName if save else dialog.getOpenFileName
        path, _ = fn(self.win, title, "", filt)
        return path

    def _guard(self, what: str, fn: Callable[[], Any]) -> Any:
        try:
            return fn()
        except Exception as exc:
            QtWidgets.QMessageBox.warning(self.win, "gonio view", f"{what} failed:\n{exc}")
            self.win.report_error(f"{what} failed: {exc}")
            return None

    _FILES = "Documents and exports (*.json *.csv *.txt *.xlsx);;All files (*)"

    def open_dialog(self) -> None:
        p = self._ask("Open", self._FILES, False)
        if p:
            self._guard("open", lambda: self.win.open_path(p))

    def open_standard_dialog(self) -> None:
        p = self._ask("Open standard", self._FILES, False)
        if p:
            self._guard("open standard", lambda: self.win.open_standard(p))

    def save(self) -> None:
        if self.win.path is None or self.win.path.suffix.lower() != ".json":
            self.save_as_dialog()
            return
        self._guard("save", lambda: self.win.save_to(self.win.path))

    def save_as_dialog(self) -> None:
        p = self._ask("Save design", "Control-point document (*.json)", True)
        if p:
            self._guard("save", lambda: self.win.save_to(p))

    def export_dialog(self) -> None:
        p = self._ask("Export for manufacture", "Control-point document (*.json)", True)
        if p:
            self._guard("export", lambda: D.save_designs(
                p, [D.export_for_manufacture(self.win.history.present)]))

    def save_palette_dialog(self) -> None:
        p = self._ask("Save palette", "Control-point document (*.json)", True)
        if p:
            self._guard("save palette", lambda: self.win.palette.save(p))

    def load_palette_dialog(self) -> None:
        p = self._ask("Load palette", "Control-point document (*.json)", False)
        if p:
            self._guard("load palette", lambda: self.win.load_palette(p))

    def screenshot_dialog(self) -> None:
        p = self._ask("Screenshot", "PNG image (*.png)", True)
        if p:
            self._guard("screenshot", lambda: self.win.screenshot(p))

    def exr_dialog(self) -> None:
        p = self._ask("Export EXR", "OpenEXR (*.exr)", True)
        if p:
            self._guard("EXR export", lambda: self.win.export_exr(p))

    def env_dialog(self) -> None:
        p = self._ask("Environment", "HDR images (*.exr *.hdr);;All files (*)", False)
        if p:
            combo = self.win.view_panel.env_combo
            if combo.findText(p) < 0:
                combo.addItem(p)
            combo.setCurrentText(p)

    def rename_palette_dialog(self, index: int) -> None:
        if not 0 <= index < len(self.win.palette):
            return
        name, ok = QtWidgets.QInputDialog.getText(
            self.win, "Rename", "Name:", text=self.win.palette.entries[index].name)
        if ok:
            self.win.rename_palette_entry(index, name)
