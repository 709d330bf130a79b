"""The Qt design window (PySide6 + pyqtgraph): the controller and its panels."""

from gonio_fit.viewer.app.window import ViewerWindow, ensure_app

__all__ = ["ViewerWindow", "ensure_app"]
