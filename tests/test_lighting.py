"""Environment lighting of the subsurface layer, sparkle, and clean pixels (issue 12)."""

from __future__ import annotations

import math

import colour as cs
import numpy as np
import pytest
from gonio_fit.viewer.render import gamut, lights
from gonio_fit.viewer.render.environment import Environment, booth
from gonio_fit.viewer.render.lut import curve_lab

from gonio_fit import colorimetry as colour

BLUE_METALLIC = np.array([[45.0, 12.0, 45.0], [-4.0, -1.0, 50.0], [-38.0, -14.0, 60.0]])
SOLID_RED = np.array([[42.0, 42.0, 0.0], [55.0, 55.0, 0.0], [30.0, 30.0, 0.0]])
#: A colour-shift design whose face and flop lie outside sRGB (green face, purple flop).
SHIFT = np.array([[62.0, 30.0, 55.0], [-90.0, 85.0, 60.0], [50.0, -100.0, 70.0]])
BOOTH_WIDTH = 216  # a small booth (the same lights as the full one, at test speed)


def colour_at(cp):
    """Linear display RGB of the curve by colour-science (independent of the renderer)."""
    xy = cs.XYZ_to_xy(colour.white_xyz("D65", "10"))

    def f(theta):
        lab = curve_lab(theta, cp)
        xyz = cs.Lab_to_XYZ(lab, xy)
        return cs.XYZ_to_RGB(xyz, "sRGB", illuminant=xy, chromatic_adaptation_transform="Bradford")
    return f


def display_lab(rgb):
    return np.asarray(colour.linear_to_lab(rgb))


@pytest.fixture(scope="module")
def small_booth():
    return booth(BOOTH_WIDTH, use_cache=False)


@pytest.fixture
def scene(gl_context, gonio_cache, small_booth):
    from gonio_fit.viewer.render.scene import Scene

    s = Scene(width=48, height=48, ctx=gl_context)
    s.set_environment("small booth", Environment(small_booth, "small booth"))
    s.set_environment("black", Environment.constant(0.0, 32))
    s.set_environment("white", Environment.constant(1.0, 32))
    yield s
    s.release()


def _pairs():
    """(normal, view) pairs over the upper hemisphere, views 0-70° from the normal."""
    return lights.normal_view_pairs(10, seed=3)


def test_light_set_converges_to_the_monte_carlo_integral(small_booth):
    """The median-cut lights against a brute-force Monte Carlo integral of the booth on
    the CPU (colour-science colours): ΔE00 falls with the number of lights and is
    below 1 at the default count."""
    normals, views = _pairs()
    f = colour_at(BLUE_METALLIC)
    ref = lights.monte_carlo_subsurface(small_booth, f, normals, views, samples=40000)
    errors = {}
    for k in sorted({4, 32, lights.DEFAULT_ENV_LIGHTS, 128}):
        approx = lights.subsurface_from_lights(lights.median_cut(small_booth, k), f, normals, views)
        de = cs.delta_E(display_lab(approx), display_lab(ref), method="CIE 2000")
        errors[k] = float(np.mean(de))
    assert errors[128] < errors[32] < errors[4]
    assert errors[lights.DEFAULT_ENV_LIGHTS] <= errors[32]
    assert errors[lights.DEFAULT_ENV_LIGHTS] < 1.0


def test_light_set_keeps_the_power_and_a_constant_map_is_a_furnace():
    image = np.full((32, 64, 3), 1.0, np.float32)
    ls = lights.median_cut(image, 64)
    assert len(ls) == 64
    assert np.allclose(ls.rgb.sum(axis=0), 4.0, rtol=1e-3)  # 4 pi / pi
    up = np.maximum(ls.directions @ [0.0, 1.0, 0.0], 0.0)
    assert np.allclose((ls.rgb[:, 0] * up).sum(), 1.0, rtol=0.03)  # (1/pi) int cos = 1
    with pytest.raises(ValueError):
        lights.median_cut(image, 12)


def test_shader_evaluates_the_light_set(scene):
    """A flat panel seen along its normal, lit by the environment alone: the pixel is
    the CPU sum over the scene's own light set (colour-science colours)."""
    from gonio_fit.viewer.render.scene import SceneSettings

    scene.set_design(BLUE_METALLIC, 0.0)
    scene.set_settings(SceneSettings(shape="flat", projection="orthographic", distance=2.0,
                                     env="small booth", env_lights=16, key_light=False,
                                     sparkle=False))
    pixel = scene.render_hdr()[24, 24]
    want = lights.subsurface_from_lights(scene.env_light_set(), colour_at(BLUE_METALLIC),
                                         [[0.0, 0.0, 1.0]], [[0.0, 0.0, 1.0]])[0]
    assert np.allclose(pixel, want, rtol=3e-3, atol=1e-5)


@pytest.mark.parametrize("cp", [SOLID_RED, BLUE_METALLIC], ids=["solid", "metallic"])
def test_body_lit_by_the_environment_alone_takes_the_paints_hue(scene, cp):
    from gonio_fit.viewer.render.scene import SceneSettings

    scene.set_design(cp, 0.0)
    scene.set_settings(SceneSettings(env="small booth", key_light=False, background=0.0))
    hdr = scene.render_hdr().reshape(-1, 3).astype(np.float64)
    m = gamut.rgb_to_xyz_matrix()
    y = hdr @ m[1]
    lit = y > 0.002
    assert lit.sum() > 0.3 * (hdr.max(axis=-1) > 0).sum()  # the booth lights the body
    # hue of the pixel's chromaticity: each pixel scaled to Y = 0.2 (CIELAB's hue is
    # not scale-free where X, Y or Z is on its linear segment near black)
    lab = display_lab(hdr[lit] * (0.2 / y[lit])[:, None])
    c, h = np.hypot(lab[:, 1], lab[:, 2]), np.degrees(np.arctan2(lab[:, 2], lab[:, 1])) % 360
    theta = np.linspace(0.0, 180.0, 181)
    curve_rgb = colour_at(cp)(theta)
    curve = display_lab(curve_rgb * (0.2 / (curve_rgb @ m[1]))[:, None])
    curve_h = np.degrees(np.arctan2(curve[:, 2], curve[:, 1])) % 360
    lo, hi = curve_h.min() - 3.0, curve_h.max() + 3.0
    chromatic = c > 5.0
    assert chromatic.mean() > 0.9
    assert np.all((h[chromatic] >= lo) & (h[chromatic] <= hi))


def test_no_key_light_removes_the_key_lights_share(scene):
    from gonio_fit.viewer.render.scene import SceneSettings

    scene.set_design(BLUE_METALLIC, 0.0)
    base = dict(env="black", background=0.0, sparkle=False)
    scene.set_settings(SceneSettings(**base))
    assert scene.render_hdr().max() > 0.1
    scene.set_settings(SceneSettings(**base, key_light=False))
    assert scene.render_hdr().max() == 0.0


def test_key_light_is_drawn_in_the_environment(scene):
    """Where the key light sits, the background shows it (a disk of its radius)."""
    from gonio_fit.viewer.render.scene import SceneSettings

    scene.set_settings(SceneSettings(env="black", shape="flat", light_dir=(0.0, 0.0, -1.0),
                                     light_radius_deg=4.0, distance=50.0, fov_deg=20.0))
    img = scene.render_hdr()
    assert img[24, 30].min() > 10.0  # beside the small panel, looking at the light
    assert img[2, 2].max() == 0.0
    scene.set_settings(SceneSettings(env="black", shape="flat", light_dir=(0.0, 0.0, -1.0),
                                     light_radius_deg=4.0, distance=50.0, fov_deg=20.0,
                                     key_light=False))
    assert scene.render_hdr()[24, 30].max() == 0.0


def test_multisampling_smooths_silhouettes(gl_context, gonio_cache):
    from gonio_fit.viewer.render.scene import Scene, SceneSettings

    white = np.array([[100.0, 100.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    edges = {}
    for samples in (4, 1):
        s = Scene(64, 64, ctx=gl_context, samples=samples)
        try:
            s.set_environment("white", Environment.constant(1.0, 32))
            s.set_design(white, 0.0)
            s.set_settings(SceneSettings(env="white", background=0.0, key_light=False))
            v = s.render_hdr()[..., 1]
            edges[samples] = int(np.sum((v > 0.05) & (v < 0.6)))
            if samples == 4:
                assert s.samples == 4
        finally:
            s.release()
    assert edges[4] > 60 and edges[1] < 10  # partly covered pixels along the outline


def test_dithering_keeps_the_mean_of_a_flat_colour(scene):
    """A flat dark colour: 8-bit pixels vary by a level (dither), and their mean is the
    exact display value, where plain rounding would be off by the rounding error."""
    from gonio_fit.viewer.render.scene import SceneSettings

    dark = np.array([[7.3, 7.3, 0.0], [1.1, 1.1, 0.0], [-2.2, -2.2, 0.0]])
    scene.set_design(dark, 0.0)
    scene.set_settings(SceneSettings(shape="flat", projection="orthographic", distance=1.0,
                                     env="white", env_lights=4, key_light=False, sparkle=False))
    exact = np.asarray(colour.srgb_encode(colour.tone_map(scene.render_hdr()[24, 24]))) * 255
    img = scene.render()[8:40, 8:40].reshape(-1, 3).astype(float)
    assert np.all(img.std(axis=0) > 0.2)
    assert np.all(np.abs(img - exact).max(axis=0) <= 1.5)
    assert np.all(np.abs(img.mean(axis=0) - exact) < 0.12)
    assert np.array_equal(scene.render(), scene.render())  # fixed per pixel


def test_gamut_mapping_keeps_hue_on_the_colour_shift_panel(scene):
    """No pixel of the gamut-mapped colour-shift panel changes its hue by more than
    4° (chromatic pixels, C* > 15, below the tone map's knee), and the shader's mapping
    is colorimetry.gamut_map per pixel (gamut.map_pixels)."""
    from gonio_fit.viewer.render.scene import SceneSettings

    scene.resize(96, 64)
    scene.set_design(SHIFT, 0.0)
    scene.set_settings(SceneSettings(shape="panel", env="small booth", background=0.0,
                                     sparkle=False, light_dir=(0.1, 0.2, 1.0), exposure=0.6))
    hdr2 = scene.render_hdr().astype(np.float64)
    body = hdr2.max(axis=-1) > 0
    # inside the outline (multisampled edge pixels average linear and encoded values)
    body[1:-1, 1:-1] &= body[:-2, 1:-1] & body[2:, 1:-1] & body[1:-1, :-2] & body[1:-1, 2:]
    body[[0, -1]] = False
    body[:, [0, -1]] = False
    hdr = 0.6 * hdr2[body]  # the exposure
    img = scene.render()[body].astype(np.float64)
    outside = gamut.mapped_pixels(hdr)
    assert outside.mean() > 0.2  # much of the panel
    mapped = gamut.map_pixels(hdr)
    shown = np.asarray(colour.srgb_encode(colour.tone_map(mapped))) * 255
    assert np.abs(img - shown).max() <= 2.5  # shader = colorimetry.gamut_map (plus dither)
    lab_in, lab_out = display_lab(hdr), display_lab(colour.srgb_decode(img / 255.0))
    chroma = np.hypot(lab_out[:, 1], lab_out[:, 2])
    check = outside & (chroma > 15.0) & (mapped.max(axis=1) < 0.8)
    assert check.sum() > 100
    dh = (np.degrees(np.arctan2(lab_out[:, 2], lab_out[:, 1])
                     - np.arctan2(lab_in[:, 2], lab_in[:, 1])) + 180.0) % 360.0 - 180.0
    assert np.abs(dh[check]).max() < 4.0
    assert np.abs(lab_out[check, 0] - lab_in[check, 0]).max() < 1.5  # lightness kept


def test_pixel_gamut_map_is_colorimetry_gamut_map():
    """Per pixel, the map is colorimetry.gamut_map in the data's Lab: the same colour for
    in-range pixels, and for highlights the map of x / max(x) scaled back (hue kept)."""
    rgb = np.array([[0.9, -0.2, 0.1], [-0.1, 0.4, 0.8], [0.3, 0.4, 0.5], [2.0, 2.0, 2.0],
                    [3.0, 1.2, -0.4], [0.0, 0.0, 0.0]])
    out = gamut.map_pixels(rgb, "D65", "10")
    assert list(gamut.mapped_pixels(rgb, "D65", "10")) == [True, True, False, False, True, False]
    lab = colour.linear_to_lab(rgb[:2], "D65", "10")
    want = colour.lab_to_display_linear(colour.gamut_map(lab, "D65", "10"), "D65", "10")
    assert np.allclose(out[:2], want, atol=1e-9)
    assert np.array_equal(out[2:4], rgb[2:4]) and np.array_equal(out[5], rgb[5])
    hi = out[4]
    # still a highlight; no component below the tolerance (scaled back by max(x) = 3)
    assert hi.min() >= -3e-3 - 1e-9 and hi.max() > 1.0
    a, b = display_lab(rgb[4] / 3.0), display_lab(hi / 3.0)
    assert abs(np.arctan2(a[2], a[1]) - np.arctan2(b[2], b[1])) < 1e-3


def test_flakes_sparkle_metallics_only_and_stay_put(scene):
    from gonio_fit.viewer.render.flakes import flakes_for
    from gonio_fit.viewer.render.scene import SceneSettings

    assert flakes_for(SOLID_RED).on is False
    assert flakes_for(BLUE_METALLIC).on is True
    measured = flakes_for(SOLID_RED, {"45as15": {"sparkle_area": 30.0, "sparkle_intensity": 8.0}})
    assert measured.on and math.isclose(measured.density, 0.5)
    scene.resize(128, 128)
    frames = {}
    for name, cp in (("solid", SOLID_RED), ("metallic", BLUE_METALLIC)):
        scene.set_design(cp, 60.0)
        for sparkle in (True, False):
            scene.set_settings(SceneSettings(env="small booth", sparkle=sparkle, yaw_deg=10.0))
            frames[name, sparkle] = scene.render_hdr()
    assert np.array_equal(frames["solid", True], frames["solid", False])
    glints = frames["metallic", True] - frames["metallic", False]
    assert glints.min() >= 0 and np.sum(glints.max(axis=-1) > 0.05) > 20
    # no change at rest, and the same flakes after the camera moved away and back
    scene.set_settings(SceneSettings(env="small booth", yaw_deg=40.0))
    moved = scene.render_hdr()
    scene.set_settings(SceneSettings(env="small booth", yaw_deg=10.0))
    assert np.array_equal(scene.render_hdr(), frames["metallic", True])
    assert not np.array_equal(moved, frames["metallic", True])


def test_split_view_shows_the_standard_on_the_left(scene):
    from gonio_fit.viewer.render.scene import SceneSettings

    scene.set_design(BLUE_METALLIC, 30.0)
    scene.set_standard(SOLID_RED, 30.0)
    scene.set_settings(SceneSettings(shape="flat", projection="orthographic", distance=1.0,
                                     env="small booth", split=True, sparkle=False))
    img = scene.render_hdr()
    left, right = img[:, :20].reshape(-1, 3).mean(0), img[:, 28:].reshape(-1, 3).mean(0)
    assert left[0] > left[2] and right[2] > right[0]  # red standard, blue design
    scene.set_settings(SceneSettings(shape="flat", projection="orthographic", distance=1.0,
                                     env="small booth", sparkle=False))
    whole = scene.render_hdr()
    assert np.allclose(whole[:, 28:], img[:, 28:])


def test_octahedral_map_round_trips_directions():
    from gonio_fit.viewer.render import envmap

    d = np.random.default_rng(1).normal(size=(500, 3))
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    uv = envmap.oct_encode(d)
    assert uv.min() >= 0.0 and uv.max() <= 1.0
    assert np.allclose(envmap.oct_decode(uv), d, atol=1e-12)
    frame = envmap.map_frame([0.3, 0.5, 0.8])
    assert np.allclose(frame.T @ frame, np.eye(3), atol=1e-12)
    assert np.allclose(frame[:, 2], np.array([0.3, 0.5, 0.8]) / np.linalg.norm([0.3, 0.5, 0.8]))


def test_map_formula_is_the_light_sum_at_the_centre_view_and_close_off_it(small_booth):
    """G(R_V) N (envmap) is the per-light sum exactly where the view is the map's centre
    view, and off it only the horizon test of lights near the pixel's horizon differs:
    views 10° from the centre view (the edge of the sphere in the default view) stay
    within a small ΔE00 of the sum."""
    from gonio_fit.viewer.render import envmap

    ls = lights.median_cut(small_booth, 32)
    f = colour_at(BLUE_METALLIC)
    normals, views = _pairs()
    exact = lights.subsurface_from_lights(ls, f, normals, views)
    assert np.allclose(envmap.subsurface_from_map_formula(ls, f, normals, views, views), exact,
                       rtol=1e-12, atol=1e-15)
    axis = np.cross(views, [0.0, 1.0, 0.0])
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    a = math.radians(10.0)
    tilted = views * math.cos(a) + np.cross(axis, views) * math.sin(a)
    approx = envmap.subsurface_from_map_formula(ls, f, normals, views, tilted)
    de = cs.delta_E(display_lab(approx), display_lab(exact), method="CIE 2000")
    assert np.mean(de) < 0.5 and np.max(de) < 2.0


def test_environment_map_frame_matches_the_per_pixel_light_loop(scene):
    """The sphere lit by the booth alone: the frame through the baked map against the
    same frame summing the lights per pixel (ΔE00 over the object)."""
    from gonio_fit.viewer.render.scene import SceneSettings

    scene.resize(128, 128)
    scene.set_design(BLUE_METALLIC, 0.0)
    base = dict(env="small booth", key_light=False, background=0.0, sparkle=False)
    scene.set_settings(SceneSettings(**base, env_map_size=0))
    loop = scene.render_hdr()
    scene.set_settings(SceneSettings(**base))
    mapped = scene.render_hdr()
    body = loop.max(axis=-1) > 1e-4
    assert body.mean() > 0.3
    de = cs.delta_E(display_lab(mapped[body]), display_lab(loop[body]), method="CIE 2000")
    assert np.mean(de) < 0.3 and np.percentile(de, 99) < 2.0


def test_environment_map_baked_once_per_design_environment_and_camera(scene):
    from gonio_fit.viewer.render.scene import SceneSettings

    settings = SceneSettings(env="small booth")
    scene.set_settings(settings)
    scene.set_design(BLUE_METALLIC, 60.0)
    scene.render()
    assert scene.env_map_builds == 1
    scene.set_design(BLUE_METALLIC, 30.0)  # the gloss: the coat only
    scene.render()
    scene.render_hdr()
    assert scene.env_map_builds == 1
    scene.set_settings(SceneSettings(env="small booth", preview=True))  # a map of half the side
    scene.render()
    scene.set_design(BLUE_METALLIC, 40.0)
    scene.render()
    assert scene.env_map_builds == 2
    scene.set_settings(SceneSettings(env="small booth"))
    scene.set_design(BLUE_METALLIC + 1.0, 30.0)
    scene.render()
    scene.set_settings(SceneSettings(env="small booth", yaw_deg=20.0))
    scene.render()
    scene.set_settings(SceneSettings(env="small booth", yaw_deg=20.0, env_lights=16))
    scene.render()
    assert scene.env_map_builds == 5
    scene.set_settings(SceneSettings(env="small booth", yaw_deg=20.0, env_map_size=0))
    scene.render()
    assert scene.env_map_builds == 5
