"""Qt pieces of the viewer window: draggable handles, the scene image, image buttons,
the colour wheel and the palette bar images.

Imports PySide6 and pyqtgraph; :mod:`gonio_fit.viewer.design` holds the logic.
"""

from __future__ import annotations

import functools

import numpy as np
from gonio_fit.viewer.app.qt import QtCore, QtGui, QtWidgets, pg

__all__ = [
    "Handle",
    "ImageButton",
    "SceneView",
    "colour_wheel",
    "lab_to_srgb8",
    "palette_bar_image",
    "qimage_from_array",
]


def qimage_from_array(img: np.ndarray) -> QtGui.QImage:
    """(H, W, 3) uint8, row 0 at the top -> a QImage that owns its pixels."""
    a = np.ascontiguousarray(img[..., :3], dtype=np.uint8)
    h, w, _ = a.shape
    return QtGui.QImage(a.data, w, h, 3 * w, QtGui.QImage.Format.Format_RGB888).copy()


def lab_to_srgb8(lab: np.ndarray, illuminant: str = "D65", observer: str = "10") -> np.ndarray:
    """CIELAB -> 8-bit sRGB for swatches and the colour wheel (clipped, no tone map)."""
    from gonio_fit.colorimetry import lab_to_display_linear, srgb_encode

    lin = lab_to_display_linear(np.asarray(lab, dtype=float), illuminant, observer, "srgb")
    return np.asarray(np.round(np.asarray(srgb_encode(lin)) * 255.0), dtype=np.uint8)


@functools.lru_cache(maxsize=16)
def colour_wheel(L: float, extent: float, size: int = 96, illuminant: str = "D65",
                 observer: str = "10") -> np.ndarray:
    """The a*-b* wheel (:func:`gonio_fit.viewer.design.gamut.wheel_rgb`), cached; drawn
    at the plot's pixel size, so its edge is smooth."""
    from gonio_fit.viewer.design.gamut import wheel_rgb

    return wheel_rgb(L, extent, size, illuminant, observer)


#: Palette bar frame: a dark outline (visible on any window background) round a
#: frame whose grey level is the gloss (paper 5.6: black 0 GU ... white 100 GU).
BAR_OUTLINE_PX = 1
BAR_FRAME_PX = 5


def palette_bar_image(strip_row: np.ndarray, height: int, gloss_gu: float) -> np.ndarray:
    """A palette bar: the colour strip (W, 3) repeated to ``height`` rows, framed all
    round by the gloss grey inside a dark outline (H, W + 2 f, 3) uint8."""
    f = BAR_OUTLINE_PX + BAR_FRAME_PX
    w = strip_row.shape[0]
    img = np.empty((height + 2 * f, w + 2 * f, 3), np.uint8)
    img[...] = 40
    grey = np.uint8(round(255.0 * min(max(float(gloss_gu), 0.0), 100.0) / 100.0))
    o = BAR_OUTLINE_PX
    img[o:-o, o:-o] = grey
    img[f:-f, f:-f] = strip_row[None, :, :]
    return img


class Handle(pg.TargetItem):
    """A draggable marker: ``axis`` "y" (vertical only), "x" or "xy".

    Emits ``dragStarted``, ``dragged(x, y)`` and ``dragFinished`` only for mouse
    drags, never for :meth:`place` (the window moves handles when the design
    changes without that being taken for an edit).
    """

    dragStarted = QtCore.Signal()
    dragged = QtCore.Signal(float, float)
    dragFinished = QtCore.Signal()

    def __init__(self, axis: str = "xy", tip: str = "", **kwargs) -> None:
        kwargs.setdefault("size", 11)
        super().__init__(movable=True, **kwargs)
        self.axis = axis
        if tip:
            self.setToolTip(tip)
        self._anchor = None

    def place(self, x: float, y: float) -> None:
        if not self.moving:
            self.setPos(float(x), float(y))

    def mouseDragEvent(self, ev) -> None:  # noqa: N802 (Qt naming)
        if not self.movable or ev.button() != QtCore.Qt.MouseButton.LeftButton:
            return
        ev.accept()
        if ev.isStart():
            self._anchor = (self.pos(), self.pos() - self.mapToView(ev.buttonDownPos()))
            self.moving = True
            self.dragStarted.emit()
        if not self.moving or self._anchor is None:
            return
        start, offset = self._anchor
        p = offset + self.mapToView(ev.pos())
        x = p.x() if "x" in self.axis else start.x()
        y = p.y() if "y" in self.axis else start.y()
        self.setPos(x, y)
        self.dragged.emit(float(x), float(y))
        if ev.isFinish():
            self.moving = False
            self._anchor = None
            self.dragFinished.emit()


class SceneView(QtWidgets.QLabel):
    """Shows the rendered scene; left-drag orbits, right-drag moves the light, wheel zooms,
    arrow keys orbit (only while the view has the keyboard focus: click it first)."""

    orbited = QtCore.Signal(float, float)  # d yaw, d pitch (degrees)
    lightMoved = QtCore.Signal(float, float)  # d azimuth, d elevation (degrees)
    zoomed = QtCore.Signal(float)  # distance factor
    resized = QtCore.Signal(int, int)

    def __init__(self, parent=None) -> None:
        super().__init__(parent)
        self.setAlignment(QtCore.Qt.AlignmentFlag.AlignCenter)
        self.setMinimumSize(240, 240)
        # Ignored: the pixmap must not drive the layout (it is re-rendered at our size).
        self.setSizePolicy(
            QtWidgets.QSizePolicy.Policy.Ignored, QtWidgets.QSizePolicy.Policy.Ignored
        )
        self.setStyleSheet("background: #202020;")
        self.setFocusPolicy(QtCore.Qt.FocusPolicy.StrongFocus)
        self.setToolTip(
            "3-D view of the design. Left-drag: orbit; right-drag: move the light; "
            "wheel: zoom; arrow keys orbit once the view has focus (click it)."
        )
        self.captions: tuple[str, str] | None = None
        self._last: QtCore.QPointF | None = None
        self._button = QtCore.Qt.MouseButton.NoButton
        self.image: np.ndarray | None = None

    def show_image(self, img: np.ndarray, captions: tuple[str, str] | None = None,
                   shown_size: tuple[int, int] | None = None) -> None:
        """Show ``img``; ``captions`` (left, right) label the halves of a split view. A
        frame smaller than ``shown_size`` (a drag's preview) is scaled up to it."""
        self.image = img
        self.captions = captions
        pix = QtGui.QPixmap.fromImage(qimage_from_array(img))
        if shown_size is not None and pix.width() < shown_size[0]:
            pix = pix.scaled(QtCore.QSize(*shown_size), QtCore.Qt.AspectRatioMode.KeepAspectRatio,
                             QtCore.Qt.TransformationMode.FastTransformation)
        if pix.width() > self.width() or pix.height() > self.height():
            pix = pix.scaled(self.size(), QtCore.Qt.AspectRatioMode.KeepAspectRatio,
                             QtCore.Qt.TransformationMode.SmoothTransformation)
        if captions is not None:
            painter = QtGui.QPainter(pix)
            painter.setPen(QtGui.QPen(QtGui.QColor("#f0f0f0"), 2))
            painter.drawLine(pix.width() // 2, 0, pix.width() // 2, pix.height())
            painter.setFont(QtGui.QFont(painter.font().family(), 9))
            for k, text in enumerate(captions):
                rect = QtCore.QRect(k * pix.width() // 2 + 4, 2, pix.width() // 2 - 8, 18)
                painter.fillRect(painter.boundingRect(rect, 0, text).adjusted(-2, 0, 2, 0),
                                 QtGui.QColor(0, 0, 0, 150))
                painter.drawText(rect, 0, text)
            painter.end()
        self.setPixmap(pix)

    def keyPressEvent(self, ev: QtGui.QKeyEvent) -> None:  # noqa: N802
        Key = QtCore.Qt.Key
        step = {Key.Key_Left: (-10.0, 0.0), Key.Key_Right: (10.0, 0.0),
                Key.Key_Up: (0.0, -10.0), Key.Key_Down: (0.0, 10.0)}.get(ev.key())
        if step is None:
            super().keyPressEvent(ev)
            return
        ev.accept()
        self.orbited.emit(*step)

    def mousePressEvent(self, ev: QtGui.QMouseEvent) -> None:  # noqa: N802
        self.setFocus(QtCore.Qt.FocusReason.MouseFocusReason)
        self._last = ev.position()
        self._button = ev.button()

    def mouseMoveEvent(self, ev: QtGui.QMouseEvent) -> None:  # noqa: N802
        if self._last is None:
            return
        d = ev.position() - self._last
        self._last = ev.position()
        if self._button == QtCore.Qt.MouseButton.RightButton:
            self.lightMoved.emit(0.5 * d.x(), -0.5 * d.y())
        else:
            self.orbited.emit(0.5 * d.x(), 0.5 * d.y())

    def mouseReleaseEvent(self, ev: QtGui.QMouseEvent) -> None:  # noqa: N802
        self._last = None

    def wheelEvent(self, ev: QtGui.QWheelEvent) -> None:  # noqa: N802
        steps = ev.angleDelta().y() / 120.0
        self.zoomed.emit(0.9**steps)

    def resizeEvent(self, ev: QtGui.QResizeEvent) -> None:  # noqa: N802
        super().resizeEvent(ev)
        self.resized.emit(ev.size().width(), ev.size().height())


class ImageButton(QtWidgets.QToolButton):
    """A flat button showing an image (variation thumbnails, palette bars)."""

    def __init__(self, tip: str = "", parent=None) -> None:
        super().__init__(parent)
        self.setToolTip(tip)
        self.setAutoRaise(True)
        self.image: np.ndarray | None = None

    def set_image(self, img: np.ndarray, border: QtGui.QColor | None = None) -> None:
        self.image = img
        pix = QtGui.QPixmap.fromImage(qimage_from_array(img))
        if border is not None:
            painter = QtGui.QPainter(pix)
            pen = QtGui.QPen(border)
            pen.setWidth(3)
            painter.setPen(pen)
            painter.drawRect(1, 1, pix.width() - 3, pix.height() - 3)
            painter.end()
        self.setIcon(QtGui.QIcon(pix))
        self.setIconSize(pix.size())
