"""The window's frames drawn in its render process (issue 13, item 5): the UI thread
sends and shows, never draws; what it shows is what the synchronous path draws."""

from __future__ import annotations

import os
import time

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import numpy as np  # noqa: E402
from gonio_fit.viewer import design as D  # noqa: E402
from gonio_fit.viewer.app import ViewerWindow  # noqa: E402

ANGLES = (15.0, 25.0, 45.0, 75.0, 110.0)
RED = np.array([[70.0, 12.0, 60.0], [45.0, 28.0, 95.0], [24.0, 18.0, 110.0]])


def wait_for(qapp, cond, timeout: float = 120.0) -> None:
    end = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > end:
            raise AssertionError("timed out waiting for the render process")
        qapp.processEvents()
        time.sleep(0.002)
    qapp.processEvents()


def test_frames_come_from_the_render_process(qapp):
    start = D.design_from_control("test red", RED, ANGLES, gloss_gu=60.0)
    w = ViewerWindow([start], render_size=(48, 48), thumb_size=16)
    w.show()
    client = w.renderer
    proc = client._proc
    assert client.alive and proc.is_alive()
    wait_for(qapp, lambda: w.frames_shown >= 1 and client.idle)
    w.warmup.wait()
    np.testing.assert_array_equal(w.view_panel.scene_view.image, w.render_now())

    # an edit is sent, not drawn here; the frame that comes back is the one drawn here
    w.commit(D.set_gloss(start, 10.0))
    assert w.render_scene() is None
    wait_for(qapp, lambda: client.idle)
    np.testing.assert_array_equal(w.view_panel.scene_view.image, w.render_now())

    # a drag that outruns the renderer: the frame in flight, then only the newest
    before = w.frames_shown
    for g in (20.0, 30.0, 40.0, 50.0, 70.0):
        w.history = w.history.commit(D.set_gloss(start, g))
        w.render_scene()
    wait_for(qapp, lambda: client.idle)
    assert w.frames_shown - before == 2
    np.testing.assert_array_equal(w.view_panel.scene_view.image, w.render_now())

    # the split view is the renderer's own, the same in the process
    w.set_standard(D.set_face_ab(start, 20.0, 30.0))
    w.set_view(split=True)
    wait_for(qapp, lambda: not w._render_timer.isActive() and client.idle)
    np.testing.assert_array_equal(w.view_panel.scene_view.image, w.render_now())
    assert w.view_panel.scene_view.captions[0].startswith("standard")

    # the variations grid: its tiles drawn there, shown together
    w.tabs.setCurrentIndex(1)
    w.start_variations()
    wait_for(qapp, lambda: w._variation_job is None and client.idle)
    assert len(w.variations_panel.buttons) == len(w.variation_cells) and not w.last_error
    # the full-resolution wheel came back and is shown
    assert w.editor._wheel_key in w.editor._wheels

    # the process dies: the window notices and draws here from then on
    proc.kill()
    wait_for(qapp, lambda: not client.alive)
    n = w.frames_shown
    w.commit(D.set_gloss(start, 5.0))
    assert w.render_scene() is not None and w.frames_shown == n + 1
    w.close()
    assert not proc.is_alive()


def test_closing_the_window_ends_its_render_process(qapp):
    w = ViewerWindow([D.design_from_control("x", RED, ANGLES)], render_size=(32, 32))
    proc = w.renderer._proc
    assert proc.is_alive()
    w.close()
    assert not proc.is_alive() and w.renderer is None


def test_the_render_process_module_imports_no_qt():
    import subprocess
    import sys

    code = ("import sys, gonio_fit.viewer.app.render_server; "
            "print(sorted(m for m in ('PySide6', 'pyqtgraph') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "[]"


def test_the_render_process_makes_each_environments_ladder_once():
    import threading

    from gonio_fit.viewer.app import render_server

    made = []

    class Env:
        def make_ladder(self):
            made.append(threading.current_thread().name)

    class Scene:
        def __init__(self, env):
            self.settings = type("S", (), {"env": env})()

        def environment(self):
            return Env()

    laddered: set[str] = set()
    scenes = {"view": Scene("booth"), "tile": Scene("booth")}
    for _ in range(3):  # after every frame: once per environment
        render_server._ladder_in_background(scenes, laddered)
    scenes["view"] = Scene("sky.hdr")
    render_server._ladder_in_background(scenes, laddered)
    for t in threading.enumerate():
        if t.name.startswith("gonio-ladder-"):
            t.join(5)
    assert sorted(made) == ["gonio-ladder-booth", "gonio-ladder-sky.hdr"]


def test_a_grid_request_is_answered_with_one_image_per_design(gl_context):
    """The render process's "grid" request (RenderClient.grid_args): every design drawn
    in one pass, the images those of Scene.render_tiles in the tiles' scene."""
    from gonio_fit.viewer.app import render_server
    from gonio_fit.viewer.app.render_client import RenderClient
    from gonio_fit.viewer.render.scene import SceneSettings

    designs = [render_server.scene_design(D.design_from_control(f"d{i}", RED + i, ANGLES,
                                                                gloss_gu=40.0))
               for i in range(3)]
    kw = {"shape": "sphere"}
    scenes: dict = {}
    try:
        images = render_server._answer("grid", RenderClient.grid_args((24, 24), kw, designs),
                                       scenes, {})
        assert list(scenes) == ["tile"] and len(images) == 3
        scene = scenes["tile"]
        scene.set_settings(SceneSettings(**kw))
        again = scene.render_tiles(designs)
        for a, b in zip(images, again, strict=True):
            np.testing.assert_array_equal(a, b)
    finally:
        for s in scenes.values():
            s.release()


def test_a_launched_process_prepares_draws_and_writes_its_cache_files_on_closing(tmp_path,
                                                                                 monkeypatch):
    """``launch`` with ``prepare`` (the scene, environment and lights made before the first
    request); the first frame's cache files, held back until the window is idle, are
    written when the window closes the connection before that."""
    import pickle

    from gonio_fit.viewer.app import render_server
    from gonio_fit.viewer.app.startup import _first_settings

    monkeypatch.setenv("GONIO_FIT_CACHE", str(tmp_path))
    kw = _first_settings("sphere")
    proc, conn, _ = render_server.launch(prepare=("view", (32, 32), kw))
    design = render_server.scene_design(D.design_from_control("x", RED, ANGLES))
    conn.send(("frame", 7, ("view", (32, 32), kw, pickle.dumps(design), None)))
    tag, img, _, error = conn.recv()
    assert tag == 7 and not error and img.shape == (32, 32, 3)
    conn.send(None)  # at once: the process was never idle
    proc.join(60)
    assert proc.exitcode == 0
    assert list(tmp_path.glob("booth-*.exr")) and len(list(tmp_path.glob("prefilter-*.exr"))) == 2
