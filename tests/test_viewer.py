"""The design window, driven with no display (QT_QPA_PLATFORM=offscreen, pytest-qt)."""

from __future__ import annotations

import itertools
import os

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from gonio_fit.viewer import design as D  # noqa: E402
from gonio_fit.viewer.app import ViewerWindow  # noqa: E402
from PySide6 import QtCore, QtGui, QtWidgets  # noqa: E402
from PySide6.QtTest import QTest  # noqa: E402

from gonio_fit import fit_one  # noqa: E402

ANGLES = (15.0, 25.0, 45.0, 75.0, 110.0)
RED = np.array([[70.0, 12.0, 60.0], [45.0, 28.0, 95.0], [24.0, 18.0, 110.0]])
LEFT = QtCore.Qt.MouseButton.LeftButton
NOMOD = QtCore.Qt.KeyboardModifier.NoModifier


@pytest.fixture(scope="module")
def start() -> D.Design:
    return D.design_from_control("test red", RED, ANGLES, gloss_gu=60.0)


@pytest.fixture(scope="module")
def window(qapp, start):
    w = ViewerWindow([start], render_size=(96, 96), thumb_size=40)
    w.scene_view.resized.disconnect(w._view_resized)  # keep the small test render size
    w.show()
    qapp.processEvents()
    yield w
    w.close()


@pytest.fixture()
def win(window, start, qapp):
    """The shared window, reset to the start design in data-point mode."""
    window.history = D.History(start)
    window.set_mode("data")
    window.refresh()
    qapp.processEvents()
    return window


def drag(plot: QtWidgets.QGraphicsView, item, to_view: tuple[float, float]) -> None:
    """Press on ``item``, move the mouse in steps to ``to_view`` (data coords), release."""
    vb = plot.getPlotItem().vb
    start = plot.mapFromScene(vb.mapViewToScene(item.pos()))
    end = plot.mapFromScene(vb.mapViewToScene(QtCore.QPointF(*to_view)))
    vp = plot.viewport()
    QTest.mousePress(vp, LEFT, NOMOD, start)
    for t in np.linspace(0.0, 1.0, 6)[1:]:
        p = QtCore.QPointF(start) + (QtCore.QPointF(end) - QtCore.QPointF(start)) * float(t)
        ev = QtGui.QMouseEvent(QtCore.QEvent.Type.MouseMove, p, vp.mapToGlobal(p), LEFT, LEFT,
                               NOMOD)
        QtWidgets.QApplication.sendEvent(vp, ev)
    QTest.mouseRelease(vp, LEFT, NOMOD, end)


def centre(img: np.ndarray) -> np.ndarray:
    h, w, _ = img.shape
    return img[h // 2 - 1 : h // 2 + 2, w // 2 - 1 : w // 2 + 2].reshape(-1, 3).mean(0)


def test_drag_data_point_changes_fit_and_centre_pixel(win, start):
    before = win.render_now()
    handle = win.point_handles[0][2]  # L* at 45°
    drag(win.channel_plots[0], handle, (45.0, start.lab_array()[2, 0] + 25.0))
    d = win.history.present
    assert d.lab_array()[2, 0] > start.lab_array()[2, 0] + 15.0
    np.testing.assert_array_equal(d.lab_array()[[0, 1, 3, 4]], start.lab_array()[[0, 1, 3, 4]])
    expected = fit_one(np.array(ANGLES), d.lab_array().T)
    np.testing.assert_allclose(d.control_points()[:, 0], expected.face)
    assert abs(d.control_points()[0, 0] - start.control_points()[0, 0]) > 1.0
    assert win.history.can_undo  # one undo step for the whole drag
    assert win.history.undo().present == start
    after = win.render_now()
    assert np.abs(centre(after) - centre(before)).max() >= 3


def test_hsb_rotation_drag_keeps_spacing(win, start):
    win.set_mode("hsb")
    a0, b0, _ = D.hsb_handle(start)
    h = np.arctan2(b0, a0) + np.radians(60.0)
    r = np.hypot(a0, b0)
    drag(win.ab_plot, win.hsb_handle, (r * np.cos(h), r * np.sin(h)))
    d = win.history.present
    pair = lambda x: np.array([np.linalg.norm(p - q) for p, q in  # noqa: E731
                               itertools.combinations(x, 2)])
    ab0, ab1 = start.lab_array()[:, 1:], d.lab_array()[:, 1:]
    turned = np.degrees(np.arctan2(*D.hsb_handle(d)[1::-1]) - np.arctan2(b0, a0))
    assert 50.0 < turned < 70.0
    scale = np.hypot(*D.hsb_handle(d)[:2]) / r
    np.testing.assert_allclose(pair(ab1), scale * pair(ab0), rtol=1e-9)
    np.testing.assert_allclose(d.lab_array()[:, 0], start.lab_array()[:, 0])
    # brightness: the mean-L* line
    L0 = D.hsb_handle(d)[2]
    line = win.lightness_line
    vb = win.channel_plots[0].getPlotItem().vb
    line.setValue(L0 + 10.0)
    line.sigDragged.emit(line)
    line.sigPositionChangeFinished.emit(line)
    assert vb is not None
    np.testing.assert_allclose(win.history.present.lab_array()[:, 0], d.lab_array()[:, 0] + 10.0)


def test_arrow_sets_face_and_flop(win, start):
    win.set_mode("fft")
    drag(win.ab_plot, win.face_ab, (-20.0, 40.0))
    d = win.history.present
    np.testing.assert_allclose(d.control_points()[1:, 0], [-20.0, 40.0], atol=1.0)
    np.testing.assert_allclose(d.control_points()[1:, 1], RED[1:, 1])
    drag(win.ab_plot, win.flop_ab, (10.0, -10.0))
    d = win.history.present
    np.testing.assert_allclose(d.control_points()[1:, 1], [10.0, -10.0], atol=1.0)
    np.testing.assert_allclose(d.lab_array(), d.curve(ANGLES), atol=1e-9)  # data regenerated
    # whole arrow
    before = d.control_points()
    mid = win.arrow_mid.pos()
    drag(win.ab_plot, win.arrow_mid, (mid.x() + 10.0, mid.y()))
    moved = win.history.present.control_points()
    np.testing.assert_allclose(moved[1, :2] - before[1, :2], [10.0, 10.0], atol=1.0)
    np.testing.assert_allclose(moved[2, :2], before[2, :2], atol=1.0)
    # travel: the flop/travel handle dragged sideways on the L* plot
    h = win.flop_handles[0]
    drag(win.channel_plots[0], h, (h.pos().x() + 20.0, h.pos().y()))
    assert win.history.present.control_points()[0, 2] == pytest.approx(RED[0, 2] + 20.0, abs=2.0)


def test_degenerate_drags_are_clamped_and_shown(win):
    win.set_mode("fft")
    drag(win.channel_plots[0], win.flop_handles[0], (-5.0, 30.0))  # travel past 0
    d = win.history.present
    assert d.control_points()[0, 2] == D.TRAVEL_MIN_DEG and "travel_clamped" in d.flags
    assert "travel clamped" in win.flags_label.text()
    drag(win.ab_plot, win.face_ab, tuple(win.flop_ab.pos()))  # face onto flop
    assert "face_equals_flop" in win.history.present.flags
    assert win.render_now() is not None


def test_variation_click_changes_design_and_undo_restores(win, start, qtbot):
    win.tabs.setCurrentIndex(1)
    win.render_variations()
    button = win.variation_buttons[(1, 2)]  # face: redder
    assert button.image is not None and button.image.std() > 0
    qtbot.mouseClick(button, LEFT)
    d = win.history.present
    assert d != start
    np.testing.assert_allclose(d.control_points()[1, 0], RED[1, 0] + 5.0)
    QTest.keySequence(win, QtGui.QKeySequence(QtGui.QKeySequence.StandardKey.Undo))
    assert win.history.present == start
    win.undo_action.trigger()  # nothing left to undo: stays
    win.redo_action.trigger()
    assert win.history.present == d
    win.tabs.setCurrentIndex(0)


def test_gloss_slider_changes_highlight(win):
    win.gloss_slider.setValue(5)
    assert win.history.present.gloss_gu == 5.0
    dull = win.render_now().astype(float)
    win.gloss_slider.setValue(85)
    assert win.history.present.gloss_gu == 85.0
    glossy = win.render_now().astype(float)
    diff = np.abs(glossy - dull).sum(-1)
    assert diff.max() > 60  # the highlight itself changes
    assert win.gloss_label.text() == "85 GU"


def test_palette_recall_save_and_exr(win, start, tmp_path):
    win.commit(D.set_gloss(start, 20.0))
    win.add_to_palette()
    assert len(win.palette) >= 2
    win.recall(0)
    assert win.history.present == win.palette.entries[0]
    win.save_to(tmp_path / "d.json")
    assert D.load_designs(tmp_path / "d.json")[0].control == win.history.present.control
    win.palette.save(tmp_path / "p.json")
    assert len(D.Palette.load(tmp_path / "p.json")) == len(win.palette)
    import OpenImageIO as oiio

    win.export_exr(tmp_path / "v.exr")
    buf = oiio.ImageBuf(str(tmp_path / "v.exr"))
    assert (buf.spec().width, buf.spec().nchannels) == (96, 3)
    assert np.asarray(buf.get_pixels(oiio.FLOAT)).max() > 0


def test_screenshot_cli(tmp_path, qapp):
    from gonio_fit.cli.main import app
    from typer.testing import CliRunner

    doc = tmp_path / "design.json"
    D.save_designs(doc, [D.design_from_control("shot", RED, ANGLES, gloss_gu=70.0)])
    out = tmp_path / "shot.png"
    result = CliRunner().invoke(app, ["view", str(doc), "--screenshot", str(out)])
    assert result.exit_code == 0, result.output
    img = QtGui.QImage(str(out))
    assert img.width() > 600 and img.height() > 400
    small = img.scaled(160, 100).convertToFormat(QtGui.QImage.Format.Format_RGB888)
    arr = np.frombuffer(small.constBits(), np.uint8).reshape(100, small.bytesPerLine())[:, :480]
    assert len(np.unique(arr.reshape(-1, 3), axis=0)) > 100
    bad = CliRunner().invoke(app, ["view", str(tmp_path / "missing.json"), "--screenshot",
                                   str(out)])
    assert bad.exit_code == 2


def test_bench_viewer_smoke(qapp):
    from gonio_fit.cli.main import app
    from typer.testing import CliRunner

    result = CliRunner().invoke(app, ["bench", "viewer", "--steps", "2", "--size", "48",
                                      "--json"])
    assert result.exit_code == 0, result.output
    assert '"gonio-fit.bench-viewer"' in result.output
