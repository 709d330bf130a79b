"""The Qt design window (PySide6 + pyqtgraph): the controller and its panels.

The names load on first use, so that the render process (:mod:`.render_server`, no
Qt) can import its module without the window's."""

__all__ = ["ViewerWindow", "ensure_app"]


def __getattr__(name: str):
    if name in __all__:
        from gonio_fit.viewer.app import window

        return getattr(window, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
