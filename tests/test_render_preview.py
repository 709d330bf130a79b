"""Preview frames (SceneSettings.preview): what a drag or a slider shows, against the full frame."""

from __future__ import annotations

import dataclasses

import colour as cs
import numpy as np
import pytest

from gonio_fit import colorimetry as colour

DESIGN = np.array([[62.0, 38.0, 34.0], [-28.0, -14.0, 30.0], [-6.0, 4.0, 40.0]])


@pytest.fixture
def scene(gl_context, gonio_cache):
    from gonio_fit.viewer.render.environment import Environment
    from gonio_fit.viewer.render.scene import Scene

    s = Scene(width=96, height=96, ctx=gl_context)
    s.set_environment("small booth", Environment(_small_booth(), "small booth"))
    yield s
    s.release()


def _small_booth():
    from gonio_fit.viewer.render.environment import booth

    return booth(144)


def _lab(img):
    return np.asarray(colour.linear_to_lab(colour.srgb_decode(img.astype(float) / 255.0)))


def _interior(mask, steps=3):
    """The mask shrunk by ``steps`` pixels (away from the silhouette)."""
    m = mask.copy()
    for _ in range(steps):
        m[1:-1, 1:-1] &= m[:-2, 1:-1] & m[2:, 1:-1] & m[1:-1, :-2] & m[1:-1, 2:]
        m[[0, -1]] = False
        m[:, [0, -1]] = False
    return m


def test_preview_shows_the_full_frames_colours_softer(scene):
    from gonio_fit.viewer.render.scene import SceneSettings

    scene.set_design(DESIGN, 60.0)
    full_settings = SceneSettings(env="small booth", sparkle=False)
    scene.set_settings(full_settings)
    full = scene.render()
    scene.set_settings(dataclasses.replace(full_settings, background=0.0))
    mask = scene.render_hdr().max(axis=-1) > 0.0  # the object's pixels
    scene.set_settings(dataclasses.replace(full_settings, preview=True))
    preview = scene.render()
    assert preview.shape == full.shape
    inner = _interior(mask)
    assert inner.sum() > 0.3 * mask.sum()
    de = cs.delta_E(_lab(preview[inner]), _lab(full[inner]), method="CIE 2000")
    # the same lights, coat and colour path at half the resolution: small differences
    # where the picture has detail (the strips' reflections), none on average
    assert np.median(de) < 1.0 and np.percentile(de, 90) < 4.0
    # the background is the full-resolution one, untouched away from the object
    away = _interior(~mask)
    assert np.array_equal(preview[away], full[away])


def test_preview_blends_no_coat_map_on_the_cpu_and_draws_a_coarse_mesh(scene):
    from gonio_fit.viewer.render.scene import COARSE_MESHES, SceneSettings

    scene.resize(500, 500)  # full frames of this size draw the fine mesh, previews not
    settings = SceneSettings(env="small booth", preview=True)
    scene.set_settings(settings)
    for gu in (61.0, 62.0, 63.0):
        scene.set_design(DESIGN, gu)
        scene.render()
    assert scene.env_blends == 0
    assert "sphere" in COARSE_MESHES
    used = {key[:2] for key in scene._vaos}
    assert used == {("sphere", True)}
    scene.set_settings(dataclasses.replace(settings, preview=False))
    scene.render()
    assert scene.env_blends == 1
    assert ("sphere", False) in {key[:2] for key in scene._vaos}


def test_deferred_preview_is_the_forward_preview(scene, monkeypatch):
    """A deferred preview (geometry pass, then one shading pass per covered pixel) has
    the forward preview's pixels, bit for bit, on the same mesh: closed and open
    meshes, the car's materials, sparkle, a split view with a standard, displayed and
    HDR frames. (A deferred preview of the car draws a coarser mesh of its own.)"""
    from gonio_fit.viewer.render import scene as scene_module
    from gonio_fit.viewer.render.scene import SceneSettings

    scene.set_settings(SceneSettings(env="small booth", preview=True, shape="car"))
    scene.render()
    assert {key[:2] for key in scene._vaos} == {("car", scene_module._PREVIEW_LEVEL)}
    monkeypatch.setattr(scene_module, "PREVIEW_MESHES", {})

    scene.set_design(DESIGN, 60.0)
    scene.set_standard(DESIGN + [[6.0, 0.0, 0.0], [0.0] * 3, [0.0] * 3], 20.0)
    cases = [SceneSettings(env="small booth", preview=True, shape="car", yaw_deg=40.0,
                           pitch_deg=25.0, distance=2.7),
             SceneSettings(env="small booth", preview=True, shape="panel", yaw_deg=160.0),
             SceneSettings(env="small booth", preview=True, split=True, env_map_size=0),
             SceneSettings(env="small booth", preview=True, evaluation="exact")]
    for settings in cases:
        frames = []
        for deferred in (False, True):
            scene.set_settings(dataclasses.replace(settings, deferred=deferred))
            frames.append((scene.render(), scene.render_hdr()))
        (shown, hdr), (shown_deferred, hdr_deferred) = frames
        assert hdr.max() > 0.05
        assert np.array_equal(shown, shown_deferred), settings
        assert np.array_equal(hdr, hdr_deferred), settings
    assert len(scene._shading_targets) == 2  # the deferred path drew (both outputs)


def test_preview_upsamples_only_the_objects_box(scene, monkeypatch):
    """The preview's upsampling pass draws only the box the object's projected mesh can
    reach over a copy of the background: the same pixels as the pass over the whole
    frame, on the booth and on black, the box smaller than the frame for a far object."""
    from gonio_fit.viewer.render.scene import Scene, SceneSettings

    scene.resize(100, 90)
    scene.set_design(DESIGN, 60.0)
    cases = [SceneSettings(env="small booth", preview=True, shape="car", yaw_deg=40.0,
                           pitch_deg=25.0, distance=2.7),
             SceneSettings(env="small booth", preview=True, distance=7.0, background=0.0)]
    for settings in cases:
        scene.set_settings(settings)
        boxed = scene.render(), scene.render_hdr()
        box = scene._object_box(scene._frame_state(True, scene.design))
        assert box is not None and box[2] * box[3] < 0.8 * 100 * 90
        with monkeypatch.context() as m:
            m.setattr(Scene, "_object_box", lambda self, state: None)
            whole = scene.render(), scene.render_hdr()
        assert np.array_equal(boxed[0], whole[0]) and np.array_equal(boxed[1], whole[1])
        assert boxed[1].max() > 0.05


def test_preview_hdr_matches_the_displayed_preview(scene):
    from gonio_fit.viewer.render.scene import SceneSettings

    scene.set_design(DESIGN, 40.0)
    scene.set_settings(SceneSettings(env="small booth", preview=True, sparkle=False))
    shown = scene.render().astype(float)
    hdr = scene.render_hdr()
    again = np.asarray(colour.srgb_encode(colour.tone_map(hdr))) * 255.0
    # the encoded preview is the HDR preview's display encoding, up to gamut mapping
    # and dithering (a level) on the pixels that need none
    assert np.median(np.abs(shown - again)) <= 1.0
