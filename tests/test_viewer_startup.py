"""A fresh install's first frame (issue 13): what it does not wait for."""

from __future__ import annotations

import numpy as np
from gonio_fit.viewer.render import environment


def test_held_cache_writes_land_when_released(tmp_path, monkeypatch):
    monkeypatch.setenv("GONIO_FIT_CACHE", str(tmp_path))
    environment.defer_writes(True)
    try:
        image = environment.booth(64)  # made, not yet written
        assert not list(tmp_path.glob("booth-64-*.exr"))
        level = environment.prefilter(image, 16.0)
        assert not list(tmp_path.glob("prefilter-*.exr"))
    finally:
        environment.defer_writes(False)
    (booth_file,) = tmp_path.glob("booth-64-*.exr")
    assert len(list(tmp_path.glob("prefilter-*.exr"))) == 1
    # what is read back later is what the first frame used
    np.testing.assert_array_equal(environment.booth(64), image)
    np.testing.assert_array_equal(environment.prefilter(image, 16.0), level)
    assert environment._HELD is None


QT_IMPORTS = r"""
import sys
import PySide6.QtCore
import shibokensupport.feature as feature
stock = feature._mod_uses_pyside
from gonio_fit.viewer.app import qt
pg = qt.pg
from PySide6 import QtCore, QtGui, QtWidgets
import gonio_fit.viewer.widgets as widgets, json, numpy
# pyqtgraph took only the names PySide6 had made; the rest come on first use, the same
made = len(QtWidgets.__dict__)
assert made < len(dir(QtWidgets)) / 2, (made, len(dir(QtWidgets)))
assert pg.QtWidgets.QGraphicsObject is QtWidgets.QGraphicsObject
assert pg.QtGui.QPainterPath is QtGui.QPainterPath and pg.QtCore.QRectF is QtCore.QRectF
from pyqtgraph.Qt.QtWidgets import QFileDialog
assert QFileDialog is QtWidgets.QFileDialog
assert "QFileDialog" in dir(QtWidgets) and len(dir(QtCore)) > len(QtCore.__dict__)
# the feature check answers as PySide6's own, from the file
assert feature._mod_uses_pyside is not stock
for m in (widgets, qt, json, numpy, sys, PySide6.QtCore):
    assert feature._mod_uses_pyside(m) == stock(m), m
print("ok")
"""


def test_qt_imports_skip_the_copies_and_answer_as_before():
    """``gonio_fit.viewer.app.qt``: pyqtgraph imported without making every Qt class,
    and PySide6's feature check answering the same from the module's file."""
    import os
    import subprocess
    import sys

    env = {**os.environ, "QT_QPA_PLATFORM": "offscreen"}
    r = subprocess.run([sys.executable, "-c", QT_IMPORTS], capture_output=True, text=True,
                       env=env, timeout=120)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr[-2000:]
