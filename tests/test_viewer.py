"""The design window, driven with no display (QT_QPA_PLATFORM=offscreen, pytest-qt)."""

from __future__ import annotations

import itertools
import os
import time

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
    w = ViewerWindow([start], render_size=(96, 96), thumb_size=40, background_render=False)
    w.warmup.wait()
    w.view_panel.scene_view.resized.disconnect(w.view_resized)  # keep the small test render size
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
    handle = win.editor.point_handles[0][2]  # L* at 45°
    drag(win.editor.channel_plots[0], handle, (45.0, start.lab_array()[2, 0] + 25.0))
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
    drag(win.editor.ab_plot, win.editor.hsb_handle, (r * np.cos(h), r * np.sin(h)))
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
    line = win.editor.lightness_line
    vb = win.editor.channel_plots[0].getPlotItem().vb
    line.setValue(L0 + 10.0)
    line.sigDragged.emit(line)
    line.sigPositionChangeFinished.emit(line)
    assert vb is not None
    np.testing.assert_allclose(win.history.present.lab_array()[:, 0], d.lab_array()[:, 0] + 10.0)


def test_arrow_sets_face_and_flop(win, start):
    win.set_mode("face-flop")
    drag(win.editor.ab_plot, win.editor.face_ab, (-20.0, 40.0))
    d = win.history.present
    np.testing.assert_allclose(d.control_points()[1:, 0], [-20.0, 40.0], atol=1.0)
    np.testing.assert_allclose(d.control_points()[1:, 1], RED[1:, 1])
    drag(win.editor.ab_plot, win.editor.flop_ab, (10.0, -10.0))
    d = win.history.present
    np.testing.assert_allclose(d.control_points()[1:, 1], [10.0, -10.0], atol=1.0)
    np.testing.assert_allclose(d.lab_array(), d.curve(ANGLES), atol=1e-9)  # data regenerated
    # whole arrow
    before = d.control_points()
    mid = win.editor.arrow_mid.pos()
    drag(win.editor.ab_plot, win.editor.arrow_mid, (mid.x() + 10.0, mid.y()))
    moved = win.history.present.control_points()
    np.testing.assert_allclose(moved[1, :2] - before[1, :2], [10.0, 10.0], atol=1.0)
    np.testing.assert_allclose(moved[2, :2], before[2, :2], atol=1.0)
    # travel: the flop/travel handle dragged sideways on the L* plot
    h = win.editor.flop_handles[0]
    drag(win.editor.channel_plots[0], h, (h.pos().x() + 20.0, h.pos().y()))
    assert win.history.present.control_points()[0, 2] == pytest.approx(RED[0, 2] + 20.0, abs=2.0)


def test_degenerate_drags_are_clamped_and_shown(win):
    win.set_mode("face-flop")
    drag(win.editor.channel_plots[0], win.editor.flop_handles[0], (-5.0, 30.0))  # travel past 0
    d = win.history.present
    assert d.control_points()[0, 2] == D.TRAVEL_MIN_DEG and "travel_clamped" in d.flags
    assert "travel θc clamped" in win.view_panel.flags_label.text()
    drag(win.editor.ab_plot, win.editor.face_ab, tuple(win.editor.flop_ab.pos()))  # face onto flop
    assert "face_equals_flop" in win.history.present.flags
    assert win.render_now() is not None


def test_variation_click_changes_design_and_undo_restores(win, start, qtbot):
    win.tabs.setCurrentIndex(1)
    win.render_variations()
    button = win.variations_panel.buttons[(1, 3)]  # face: redder
    assert button.image is not None and button.image.std() > 0
    assert "redder" in button.text() and "ΔE00 3.0" in button.text()
    qtbot.mouseClick(button, LEFT)
    d = win.history.present
    assert d != start
    assert d.control_points()[1, 0] > RED[1, 0] + 1.0
    np.testing.assert_allclose(D.design_delta_e00(d, start), 3.0, rtol=0.05)
    QTest.keySequence(win, QtGui.QKeySequence(QtGui.QKeySequence.StandardKey.Undo))
    assert win.history.present == start
    win.menus.undo_action.trigger()  # nothing left to undo: stays
    win.menus.redo_action.trigger()
    assert win.history.present == d
    win.tabs.setCurrentIndex(0)


def test_gloss_slider_changes_highlight(win):
    win.view_panel.gloss_slider.setValue(5)
    assert win.history.present.gloss_gu == 5.0
    dull = win.render_now().astype(float)
    win.view_panel.gloss_slider.setValue(85)
    assert win.history.present.gloss_gu == 85.0
    glossy = win.render_now().astype(float)
    diff = np.abs(glossy - dull).sum(-1)
    assert diff.max() > 60  # the highlight itself changes
    assert win.view_panel.gloss_spin.value() == 85.0


def test_interactions_show_previews_then_one_full_frame(win, qtbot):
    slider = win.view_panel.gloss_slider
    slider.setSliderDown(True)  # a drag of the slider (emits sliderPressed)
    slider.setValue(30)
    preview = win.render_now()
    assert win.showing_preview and win._scene.settings.preview
    assert "preview" in win.statusBar().currentMessage()
    assert preview.shape == (96, 96, 3)  # the renderer's preview, at the view's size
    slider.setSliderDown(False)
    assert win.history.present.gloss_gu == 30.0
    full = win.render_now()
    assert not win.showing_preview and not win._scene.settings.preview
    assert "preview" not in win.statusBar().currentMessage()
    assert full.shape == preview.shape and np.any(full != preview)
    win.orbit(10.0, 0.0)  # an orbit step: previews until it settles
    win.render_now()
    assert win.showing_preview
    qtbot.waitUntil(lambda: not win.interacting, timeout=5000)
    win.render_now()
    assert not win.showing_preview


def test_each_shape_starts_from_its_default_camera(win):
    from gonio_fit.viewer.render.camera import DEFAULT_DISTANCES, DEFAULT_VIEWS

    assert win.view["distance"] == 3.0 and "sphere" not in DEFAULT_DISTANCES
    win.set_view(shape="car")
    assert (win.view["yaw_deg"], win.view["pitch_deg"]) == DEFAULT_VIEWS["car"]
    assert win.view["distance"] == DEFAULT_DISTANCES["car"]
    win.orbit(5.0, 0.0)
    win.set_view(shape="sphere")
    assert (win.view["yaw_deg"], win.view["pitch_deg"], win.view["distance"]) == (0, 0, 3)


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


def test_palette_bars_named_framed_and_editable(win, start):
    from gonio_fit.viewer.widgets import BAR_FRAME_PX, BAR_OUTLINE_PX

    win.palette = D.Palette((start,))
    win.commit(D.set_gloss(start, 20.0))
    win.add_to_palette()
    bars = win.palette_panel.buttons
    assert len(bars) == 2 and "test red" in bars[0].text()
    img = bars[1].image  # 20 GU
    o, f = BAR_OUTLINE_PX, BAR_OUTLINE_PX + BAR_FRAME_PX
    grey = round(255 * 20 / 100)
    for edge in (img[o:f, f:-f], img[-f:-o, f:-f], img[f:-f, o:f], img[f:-f, -f:-o]):
        assert np.all(edge == grey)  # the gloss frame on all four sides
    assert np.all(img[0] == 40) and np.all(img[:, 0] == 40)  # dark outline all round
    assert np.all(bars[0].image[o:f, f:-f] == round(255 * 60 / 100))
    win.rename_palette_entry(1, "dull red")
    assert "dull red" in bars[1].text() and win.history.present.name == "dull red"
    win.move_palette_entry(1, 0)
    assert "dull red" in win.palette_panel.buttons[0].text()
    win.remove_palette_entry(0)
    assert len(win.palette_panel.buttons) == 1 and "test red" in win.palette_panel.buttons[0].text()


def test_samples_with_one_name_are_told_apart(qapp, start):
    import dataclasses

    at15 = dataclasses.replace(D.set_gloss(start, 30.0), name=start.name, illumination_deg=15.0,
                               kind="measured")
    w = ViewerWindow([start, at15], render_size=(64, 64), thumb_size=32,
                     background_render=False)
    try:
        combo = w.view_panel.sample_combo
        assert [combo.itemText(i) for i in range(2)] == [
            "test red · 45° ill.", "test red · 15° ill."]
        combo.activated.emit(1)
        assert w.history.present is at15 and combo.currentIndex() == 1  # no jump back
        assert "15° ill." in w.palette_panel.buttons[1].text()
    finally:
        w.close()


def test_arrow_keys_orbit_only_with_the_view_focused(win):
    yaw = win.view["yaw_deg"]
    slider = win.view_panel.light_az
    slider.setFocus()
    QTest.keyClick(slider, QtCore.Qt.Key.Key_Left)
    assert win.view["yaw_deg"] == yaw
    view = win.view_panel.scene_view
    view.setFocus()
    QTest.keyClick(view, QtCore.Qt.Key.Key_Left)
    assert win.view["yaw_deg"] == pytest.approx((yaw - 10.0) % 360.0)


def test_typed_values_readout_and_wheel_follow_the_edit(win, start):
    from gonio_fit.viewer.widgets import colour_wheel

    spin = win.view_panel.value_spins[0][2]  # travel θc of L*
    spin.setValue(72.5)
    assert win.history.present.control_points()[0, 2] == 72.5
    win.view_panel.gloss_spin.setValue(33.0)
    assert win.history.present.gloss_gu == 33.0
    # a data-point drag: readout while dragging, the wheel at that point's L*
    handle = win.editor.point_handles[0][4]
    seen = []
    win.designChanged.connect(lambda: seen.append(win.editor.readout.text()))
    drag(win.editor.channel_plots[0], handle, (110.0, 35.0))
    win.designChanged.disconnect()
    assert any(t.startswith("110°: L*") for t in seen)
    L = win.history.present.lab[4][0]
    assert win.editor.wheel_lightness(win.history.present) == L
    key = win.editor._wheel_key
    assert key[0] == round(L * 2) / 2 and key[2] > 160  # smooth: at the plot's size
    wheel = colour_wheel(50.0, 100.0, 64)
    c = -100 + (np.arange(64) + 0.5) * 200 / 64
    a, b = np.meshgrid(c, c, indexing="ij")
    inside = D.in_display_gamut(np.stack([np.full_like(a, 50.0), a, b], -1), "D65", "10")
    from gonio_fit.colorimetry import lab_to_display_linear, srgb_encode

    lin = lab_to_display_linear(np.stack([np.full_like(a, 50.0), a, b], -1), "D65", "10")
    exact = np.round(np.asarray(srgb_encode(np.clip(lin, 0, 1))) * 255).astype(int)
    same = np.all(wheel.astype(int) == exact, axis=-1)
    assert inside.any() and (~inside).any()
    np.testing.assert_array_equal(same, inside)  # full colour exactly where inside


def test_standard_split_view_and_illuminant(win, start):
    std = D.set_face_ab(start, 20.0, 30.0)
    win.set_standard(std)
    table = win.compare_panel.table
    assert table.rowCount() == 5
    before = table.item(0, 1).text()
    # live while dragging: the table follows the preview
    vb = win.editor.channel_plots[0]
    handle = win.editor.point_handles[0][0]
    rows = []
    win.designChanged.connect(lambda: rows.append(table.item(0, 1).text()))
    drag(vb, handle, (15.0, start.lab_array()[0, 0] + 20.0))
    win.designChanged.disconnect()
    assert len(set(rows)) > 2 and rows[-1] != before
    c = D.compare_to_standard(win.history.present, std)
    assert table.item(0, 1).text() == f"{c.delta_e00[0]:.2f}"
    win.set_view(split=True)
    img = win.render_now()
    half = img.shape[1] // 2
    # the renderer's own split: the standard on the left half, the design on the right
    std_alone = win._draw(win.scene(), std).copy()
    design_alone = win._draw(win.scene(), win.design)
    np.testing.assert_array_equal(img[:, :half], std_alone[:, :half])
    np.testing.assert_array_equal(img[:, half:], design_alone[:, half:])
    assert win.view_panel.scene_view.captions[0].startswith("standard")
    assert win.view_panel.scene_view.captions[1].startswith("design")
    win.set_view(split=False)
    d65 = centre(win.render_now()).astype(float)
    combo = win.view_panel.illuminant_combo
    combo.setCurrentIndex(combo.findData("A"))
    under_a = centre(win.render_now()).astype(float)
    assert (under_a[0] - under_a[2]) > (d65[0] - d65[2]) + 5  # warmer light
    c_a = D.compare_to_standard(*(D.under_illuminant(x, "A")[0]
                                  for x in (win.history.present, std)))
    assert table.item(0, 1).text() == f"{c_a.delta_e00[0]:.2f}"
    combo.setCurrentIndex(0)
    win.set_standard(None)
    assert table.rowCount() == 0


def test_drag_before_the_kernel_is_ready_is_held_not_blocking(win, start, monkeypatch):
    ready = {"v": False}
    monkeypatch.setattr(win.warmup, "ready", lambda n: ready["v"])
    handle = win.editor.point_handles[0][2]
    drag(win.editor.channel_plots[0], handle, (45.0, start.lab_array()[2, 0] + 20.0))
    assert win.history.present == start and win._pending_edit is not None
    ready["v"] = True
    win._apply_pending()
    d = win.history.present
    assert d.lab_array()[2, 0] > start.lab_array()[2, 0] + 10.0 and win._pending_edit is None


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
    bad = CliRunner().invoke(app, ["view", str(doc), "--illuminant", "F99", "--screenshot",
                                   str(out)])
    assert bad.exit_code == 2 and "--illuminant" in bad.output


def test_view_bad_input_through_the_real_process(tmp_path):
    import subprocess
    import sys

    missing = tmp_path / "missing.json"
    r = subprocess.run([sys.executable, "-m", "gonio_fit.cli", "view", str(missing),
                        "--screenshot", str(tmp_path / "x.png")], capture_output=True, text=True)
    assert r.returncode == 2 and "missing.json" in r.stderr + r.stdout
    assert "Traceback" not in r.stderr and not (tmp_path / "x.png").exists()


def test_bench_viewer_smoke(qapp):
    from gonio_fit.cli.main import app
    from typer.testing import CliRunner

    result = CliRunner().invoke(app, ["bench", "viewer", "--steps", "2", "--size", "48",
                                      "--render", "here", "--no-startup", "--json"])
    assert result.exit_code == 0, result.output
    assert '"gonio-fit.bench-viewer"' in result.output and '"thread_cpu_max_ms"' in result.output


def test_bench_viewer_names_what_the_ui_thread_was_doing():
    from gonio_fit.cli.bench_viewer import StackSampler

    sampler = StackSampler()
    design = D.design_from_control("x", RED, ANGLES)
    sampler.begin()
    for _ in range(100_000):  # until sampled at least once: a count, not a time
        D.variations(design, "face")
        if any(k.startswith("gonio_fit.") for k in list(sampler._counts)):
            break
    counts = sampler.end()
    sampler.close()
    assert any(k.startswith("gonio_fit.") for k in counts), counts


def test_bench_viewer_times_gonio_view_from_its_process_start(design_document):
    from gonio_fit.cli.bench_viewer import _start_once

    r = _start_once(os.environ["GONIO_FIT_CACHE"], [str(design_document)])
    assert "error" not in r, r
    assert r["first_frame_preview"] is True
    assert 0 < r["window_shown_s"] <= r["first_frame_s"] <= r["full_frame_s"]


def test_measured_sample_keeps_its_readings_and_fades(win, qapp, tmp_path):
    """Issue 14 item 2 in the window: plots and the renderer's colour table follow
    model + fade·layer; the fade slider goes to the bare model; save and load keep it."""
    from gonio_fit.viewer.render.scene import lut_rgb

    from gonio_fit.io import document

    truth = D.design_from_control("x", RED, ANGLES).lab_array()
    readings = truth + np.array([[0.0, 0, 0], [1.5, -2.0, 1.0], [3.0, 2.5, -2.0],
                                 [-2.0, 1.0, 1.5], [0.5, 0.0, -1.0]])
    s = document.sample_from_fit(name="measured", angles_deg=ANGLES, lab=readings,
                                 fit_result=fit_one(np.asarray(ANGLES), readings.T),
                                 kind="measured")
    d = D.design_from_sample(s)
    win.history = D.History(d)
    win.refresh()
    qapp.processEvents()
    panel = win.view_panel
    assert panel.fade_row.isEnabled() and panel.fade_slider.value() == 100
    for k in range(3):
        x, y = win.editor.curve_items[k].getData()
        at = np.searchsorted(x, ANGLES)
        np.testing.assert_allclose(y[at], readings[:, k], atol=1e-9)
    win.render_now()
    scene = win.scene()
    table = scene._lut(scene.design)[0]
    settings = scene.settings
    expect = lut_rgb(d.control_points(), settings.lut_size, d.illuminant, d.observer,
                     settings.display, scene._lut_radius(), curve=d.curve)
    np.testing.assert_array_equal(table, expect)
    bare_table = lut_rgb(d.control_points(), settings.lut_size, d.illuminant, d.observer,
                         settings.display, scene._lut_radius())
    assert np.abs(table - bare_table).max() > 1e-3
    panel.fade_slider.setValue(0)  # as a click on the slider's groove would
    qapp.processEvents()
    assert win.design.residual.fade == 0.0
    x, y = win.editor.curve_items[0].getData()
    np.testing.assert_allclose(y, d.model_curve(x)[:, 0], atol=1e-12)
    win.render_now()
    np.testing.assert_array_equal(win.scene()._lut(win.scene().design)[0], bare_table)
    panel.fade_spin.setValue(60.0)
    assert win.design.residual.fade == pytest.approx(0.6)
    path = tmp_path / "kept.json"
    D.save_designs(path, [win.design])
    back = D.load_designs(path)[0]
    assert back.residual.fade == pytest.approx(0.6)
    np.testing.assert_allclose(back.curve(ANGLES), win.design.curve(ANGLES), atol=1e-12)
    win.history = D.History(D.design_from_control("plain", RED, ANGLES))
    win.refresh()
    assert not panel.fade_row.isEnabled()


def test_stretched_model_handles_in_the_window(win, qapp, start):
    """Issue 14 item 3: the model switch (fitted off the UI thread), the face handle at
    15°, a face drag and the sharpness spin edit the stretched model."""
    import time

    panel = win.view_panel
    combo = panel.model_combo
    assert win.design.model == "clamped" and not panel.sharpness_spin.isEnabled()
    combo.setCurrentIndex(combo.findData("sexp"))
    combo.activated.emit(combo.findData("sexp"))
    end = time.monotonic() + 120
    while win._model_job is not None and time.monotonic() < end:
        qapp.processEvents()
        time.sleep(0.005)
    d = win.design
    assert d.model == "sexp" and panel.sharpness_spin.isEnabled()
    assert win.history.can_undo
    face = win.editor.face_handles[0]
    assert face.pos().x() == pytest.approx(15.0)
    assert panel.value_spins[0][0].value() == pytest.approx(d.stretched.face[0], abs=0.01)
    win.set_mode("face-flop")
    drag(win.editor.channel_plots[0], face, (15.0, d.stretched.face[0] - 10.0))
    moved = win.history.present
    assert moved.model == "sexp" and moved.stretched.face[0] < d.stretched.face[0] - 5.0
    assert moved.stretched.tau_deg == d.stretched.tau_deg
    panel.sharpness_spin.setValue(0.4)
    assert win.history.present.stretched.sharpness == pytest.approx(0.4)
    x, y = win.editor.curve_items[0].getData()
    np.testing.assert_allclose(y, win.history.present.curve(x)[:, 0], atol=1e-12)
    combo.activated.emit(combo.findData("clamped"))
    while win._model_job is not None:
        qapp.processEvents()
    assert win.history.present.model == "clamped"


def test_a_first_frame_asked_for_early_is_kept_until_the_window_takes_it():
    from gonio_fit.viewer.app.startup import PendingFrame

    pending = PendingFrame(preview=True)
    pending("early", 0.1, "")
    shown = []
    assert pending.take(lambda *answer: shown.append(answer)) == ("early", 0.1, "")
    pending("later", 0.2, "")
    assert shown == [("later", 0.2, "")] and pending.answer is None


def test_first_frame_asked_before_the_window_is_a_preview_then_the_full_frame(qapp, start,
                                                                             qtbot):
    """``gonio view`` starts the render process before it builds the window; the window
    shows that preview first, then its own full frame (issue 13, item 5). The process
    was launched before the design was known and made the scene, environment and
    lights meanwhile (``launch_renderer``); the client adopts it."""
    from gonio_fit.viewer.app.startup import launch_renderer, start_renderer

    launched = launch_renderer("car", (48, 48))
    assert launched is not None and launched[0].is_alive()
    client, pending = start_renderer(start, "car", size=(48, 48), launched=launched)
    assert client._proc is launched[0]
    asked = client._in_flight[4]  # (role, size, settings, design, standard) on its way
    w = ViewerWindow([start], render_size=(48, 48), shape="car", renderer=(client, pending))
    w.view_panel.scene_view.resized.disconnect(w.view_resized)
    assert w.renderer is client and w.view_panel.shape_combo.currentText() == "car"
    assert asked[:3] == ("view", (48, 48), {**w._settings_kw(), "preview": True})
    previews = []
    show = w._show_frame

    def recorded(img, seconds, error, captions, preview=False):
        previews.append(preview)
        return show(img, seconds, error, captions, preview)

    w._show_frame = recorded
    w.show()
    qtbot.waitUntil(lambda: False in previews and client.idle, timeout=120_000)
    assert previews[0] is True and not w.showing_preview and not w.last_error
    np.testing.assert_array_equal(w.view_panel.scene_view.image, w.render_now())
    w.close()


def test_an_illuminant_switch_waits_for_the_warm_ups_colour_values(win, qtbot, monkeypatch):
    """Until the warm-up has the whites and matrices (colour-science on an empty value
    cache: seconds), the view keeps the data's light; then it shows the chosen one."""
    import threading

    not_yet = threading.Event()
    monkeypatch.setattr(win.warmup, "prepared", not_yet)
    d = win.history.present
    win.set_illuminant("A")
    assert win.seen(d) == (d, d) and win._illuminant_timer.isActive()
    not_yet.set()
    qtbot.waitUntil(lambda: not win._illuminant_timer.isActive(), timeout=10_000)
    report, render = win.seen(d)
    assert report.illuminant == "A" and render.illuminant == "D65" and render != d
    win.set_illuminant("data")


def test_the_plots_paint_one_per_event_loop_pass_after_the_windows_first(qapp, start,
                                                                           tmp_path):
    """Opening paints the window without the editor's plots, then one plot per pass (all
    four in one pass are one stall over the budget); a screenshot has them all."""
    w = ViewerWindow([start], render_size=(48, 48), background_render=False)
    plots = [*w.editor.channel_plots, w.editor.ab_plot]
    painted: list[set[int]] = []

    class Painted(QtCore.QObject):
        def eventFilter(self, obj, ev):  # noqa: N802
            if ev.type() == QtCore.QEvent.Type.Paint and obj in viewports:
                painted[-1].add(viewports.index(obj))
            return False

    viewports = [p.viewport() for p in plots]
    spy = Painted()
    for vp in viewports:
        vp.installEventFilter(spy)
    w.show()
    for _ in range(40):
        painted.append(set())
        qapp.processEvents()
        time.sleep(0.002)
        if len(set().union(*painted)) == len(plots):
            break
    first = [next(i for i, s in enumerate(painted) if k in s) for k in range(len(plots))]
    assert painted[0] == set(), "the window's first pass paints no plot"
    assert first == sorted(set(first)), first  # one new plot per pass, in order
    # A standard shows the table under the plots: laid out anew, painted one at a time
    # (also when chosen while the plots of the opening are still being let paint).
    for when in ("settled", "opening"):
        if when == "opening":
            w.editor.hold_plots()
            w._paint_next_plot()
        w.set_standard(None if w.standard is not None else start)
        assert len(w.editor.held_plots) == len(plots)
        painted.clear()
        for _ in range(40):
            painted.append(set())
            qapp.processEvents()
            time.sleep(0.002)
            if not w.editor.held_plots and not w._plot_timer.isActive():
                break
        first = [next(i for i, s in enumerate(painted) if k in s) for k in range(len(plots))]
        assert first == sorted(set(first)), (when, first)
    w.editor.held_plots = plots[2:]
    for p in w.editor.held_plots:
        p.setUpdatesEnabled(False)
    w.screenshot(tmp_path / "w.png")
    assert not w.editor.held_plots and all(p.updatesEnabled() for p in plots)
    w.close()


def test_a_staged_editor_makes_its_plots_a_piece_at_a_time_then_shows_what_it_was_given(
        win, start):
    """The live window's editor (``staged``: the first frame does not wait for its plots)
    keeps what it is asked to show and in which mode until its plots are made, piece by
    piece; then it shows them as an editor made at once does."""
    from gonio_fit.viewer.app.editor import CURVE_ANGLES, EditorPanel

    ed = EditorPanel(win, staged=True)
    assert not ed.built and ed.plots == []
    other = D.set_face_ab(start, -15.0, 25.0)
    ed.show_design(other, False, start)
    ed.apply_mode("hsb")
    pieces = 0
    while ed.build_step():
        pieces += 1
    assert ed.built and pieces >= 8 and len(ed.plots) == 4
    assert ed.held_plots == ed.plots and not any(p.updatesEnabled() for p in ed.plots)
    assert ed.mode_buttons["hsb"].isChecked() and ed.hsb_handle.isVisible()
    assert len(ed.point_handles[0]) == len(other.angles_deg) == len(ed.ab_handles)
    now = EditorPanel(win)
    now.show_design(other, False, start)
    for a, b in zip(ed.plots, now.plots, strict=True):
        assert a.getPlotItem().vb.viewRange() == b.getPlotItem().vb.viewRange()
    np.testing.assert_array_equal(ed.curve_items[0].getData()[1], other.curve(CURVE_ANGLES)[:, 0])
    np.testing.assert_array_equal(ed.standard_curves[2].getData()[1],
                                  start.curve(CURVE_ANGLES)[:, 2])
    for panel in (ed, now):
        panel.deleteLater()
