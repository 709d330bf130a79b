"""The GL render path against CPU references (issue 6, section 6)."""

from __future__ import annotations

import math

import colour as cs
import numpy as np
import pytest
from gonio_fit.viewer.render.environment import Environment

from gonio_fit import colorimetry as colour
from gonio_fit import gloss, model

DESIGN = np.array([[60.0, 10.0, 60.0], [-5.0, -2.0, 50.0], [-40.0, -10.0, 70.0]])
BRIGHT_FACE = np.array([[120.0, 20.0, 40.0], [2.0, 1.0, 40.0], [-30.0, -8.0, 60.0]])


@pytest.fixture
def scene(gl_context, gonio_cache):
    from gonio_fit.viewer.render.scene import Scene

    s = Scene(width=48, height=48, ctx=gl_context)
    for value in (0.0, 0.5, 1.0):
        s.set_environment(f"constant {value}", Environment.constant(value, width=32))
    yield s
    s.release()


def panel_settings(angle_deg: float, **kw):
    from gonio_fit.viewer.render.scene import SceneSettings

    a = math.radians(angle_deg)
    base = dict(shape="flat", projection="orthographic", distance=2.0, ambient=0.0,
                light_radius_deg=0.0, light_dir=(math.sin(a), 0.0, math.cos(a)),
                env="constant 0.5", env_lights=0, sparkle=False)
    base.update(kw)
    return SceneSettings(**base)


def cpu_lab_to_rgb(lab, illuminant="D65", observer="10", space="sRGB"):
    """colour-science's conversion: Lab (data white) -> XYZ -> Bradford -> linear RGB."""
    xy = cs.XYZ_to_xy(colour.white_xyz(illuminant, observer))
    xyz = cs.Lab_to_XYZ(np.asarray(lab, dtype=float), xy)
    return cs.XYZ_to_RGB(xyz, space, illuminant=xy, chromatic_adaptation_transform="Bradford")


def cpu_pixel(cp, gu, angle_deg, env_value):
    """The model's radiance at a flat panel pixel with aspecular angle = light angle."""
    lab = np.array([float(model.evaluate(angle_deg, *cp[c])) for c in range(3)])
    lobe = gloss.lobe_from_gu(gu)
    cos_a = math.cos(math.radians(angle_deg))
    sub = cpu_lab_to_rgb(lab) * cos_a
    lobe_value = (lobe.exponent + 1) / (2 * math.pi) * cos_a**lobe.exponent
    spec = lobe.weight * float(gloss.fresnel(1.0)) * (lobe_value + env_value)
    return sub + spec


def encode8(linear):
    return np.round(np.asarray(colour.srgb_encode(colour.tone_map(linear))) * 255.0)


def test_numpy_curve_equals_model_evaluate():
    from gonio_fit.viewer.render.scene import curve_lab

    theta = np.linspace(0.0, 180.0, 361)
    for cp in (DESIGN, BRIGHT_FACE, np.array([[50.0, 40.0, 0.0], [1.0, 2.0, -5.0], [3, 3, 1e-12]])):
        want = np.stack([np.asarray(model.evaluate(theta, *cp[c])) for c in range(3)], -1)
        assert np.allclose(curve_lab(theta, cp), want, rtol=1e-12, atol=1e-12)


def test_every_shader_compiles(gl_context):
    from gonio_fit.viewer.render import context as gl
    from gonio_fit.viewer.render.scene import EVALUATIONS

    used = set()
    for defines in EVALUATIONS.values():
        gl.program(gl_context, "scene_vert.glsl", "scene_frag.glsl", defines)
        used |= {"scene_vert.glsl", "scene_frag.glsl", "common.glsl"}
    for defines in ({"ENCODE": 1}, {"ENCODE": 1, "NO_COAT": 1}, {"NO_COAT": 1},
                    {"ENV_PAIR": 1}, {"LUT_SIZE": 16}, {"ENV_LIGHTS": 4, "FLAKES": 1},
                    {"ENV_LIGHTS": 8, "ENCODE": 1, "FLAKES": 1},
                    {"ENV_MAP": 1, "ENCODE": 1, "FLAKES": 1}):
        gl.program(gl_context, "scene_vert.glsl", "scene_frag.glsl",
                   {**EVALUATIONS["lut"], **defines})
    gl.program(gl_context, "scene_vert.glsl", "scene_frag.glsl",
               {"ENV_PAIR": 1, "EXACT": 1, "ENCODE": 1})
    used.add("display.glsl")
    gl.program(gl_context, "scene_vert.glsl", "gbuffer_frag.glsl")
    used.add("gbuffer_frag.glsl")
    for defines in ({"DEFERRED": 1, "ENV_MAP": 1, "ENCODE": 1, "FLAKES": 1},
                    {"DEFERRED": 1, "EXACT": 1, "ENV_LIGHTS": 4}):
        gl.program(gl_context, "fullscreen_vert.glsl", "scene_frag.glsl",
                   {**EVALUATIONS["lut"], **defines} if "EXACT" not in defines else defines)
    for frag in ("composite_frag.glsl", "upsample_frag.glsl", "prefilter_frag.glsl"):
        gl.program(gl_context, "fullscreen_vert.glsl", frag)
        used.add(frag)
    for defines in ({"LUT_SIZE": 256, "ENV_LIGHTS": 32}, {"ENV_LIGHTS": 4}):
        gl.program(gl_context, "fullscreen_vert.glsl", "envmap_frag.glsl", defines)
    used.add("envmap_frag.glsl")
    for frag in ("background_frag.glsl",):
        for defines in ({}, {"ENCODE": 1}):
            gl.program(gl_context, "fullscreen_vert.glsl", frag, defines)
        used |= {"fullscreen_vert.glsl", frag}
    from gonio_fit.viewer.render.tiles import sphere_tile_program

    for defines in ({**EVALUATIONS["lut"], "ENV_MAP": 1, "ENCODE": 1, "FLAKES": 1,
                     "ENV_PAIR": 1}, {"EXACT": 1, "NO_COAT": 1}):
        sphere_tile_program(gl_context, defines)  # scene_frag.glsl + sphere_tile_frag.glsl
    gl.program(gl_context, "tile_disk_vert.glsl", "tile_disk_frag.glsl")
    used |= {"sphere_tile_frag.glsl", "tile_disk_vert.glsl", "tile_disk_frag.glsl"}
    assert set(gl.shader_names()) == used  # no shader file left untested


def test_program_cache_returns_same_program(gl_context):
    from gonio_fit.viewer.render import context as gl

    a = gl.program(gl_context, "scene_vert.glsl", "scene_frag.glsl", {"EXACT": 1})
    b = gl.program(gl_context, "scene_vert.glsl", "scene_frag.glsl", {"EXACT": 1})
    c = gl.program(gl_context, "scene_vert.glsl", "scene_frag.glsl", {"LUT_SIZE": 256})
    assert a is b and a is not c


def test_strip_pixels_equal_colour_science():
    from gonio_fit.viewer.render.scene import STRIP_BORDER_FRACTION, strip_image

    w, h, top = 120, 30, 110.0
    img = strip_image(DESIGN, 70.0, w, h, strip_max_deg=top)
    border = int(STRIP_BORDER_FRACTION * h)
    assert img.shape == (h, w, 3) and img.dtype == np.uint8
    assert 1 <= border <= 0.1 * h
    theta = top * (np.arange(w) + 0.5) / w
    lab = np.stack([np.asarray(model.evaluate(theta, *DESIGN[c])) for c in range(3)], -1)
    ref = cs.cctf_encoding(np.clip(cpu_lab_to_rgb(lab), 0, 1), function="sRGB") * 255.0
    interior = img[border : h - border].astype(float)
    assert np.all(np.abs(interior - ref[None]) <= 1.0)
    assert np.all(img[:border] == round(255 * 0.70)) and np.all(img[h - border :] == 178)


@pytest.mark.parametrize("evaluation", ["lut", "exact"])
@pytest.mark.parametrize("angle", [8.0, 25.0, 47.0])
def test_known_aspecular_pixel_matches_cpu_reference(scene, evaluation, angle):
    gu = 5.0  # a broad lobe, so the light's first-surface term is visible too
    scene.set_design(DESIGN, gu)
    scene.set_settings(panel_settings(angle, evaluation=evaluation))
    ref = cpu_pixel(DESIGN, gu, angle, 0.5)
    hdr = scene.render_hdr()[12:36, 12:36]
    assert np.allclose(hdr, ref, rtol=1e-3, atol=1e-6)
    img = scene.render()[12:36, 12:36].astype(float)
    assert np.all(np.abs(img - encode8(ref)) <= 1.0)


def test_gloss_zero_leaves_only_subsurface(scene):
    scene.set_design(DESIGN, 0.0)
    assert scene.lobe.weight == 0.0
    images = []
    for env in ("constant 0.0", "constant 1.0"):
        scene.set_settings(panel_settings(30.0, env=env, evaluation="exact"))
        images.append(scene.render_hdr())
    lab = [float(model.evaluate(30.0, *DESIGN[c])) for c in range(3)]
    sub = cpu_lab_to_rgb(lab) * math.cos(math.radians(30.0))
    assert np.allclose(images[0], sub, rtol=1e-3)
    assert np.array_equal(images[0], images[1])


@pytest.mark.parametrize("gu", [20.0, 60.0, 88.0])
def test_white_furnace_gloss_adds_at_most_fresnel_weight(scene, gu):
    from gonio_fit.viewer.render.scene import SceneSettings

    # No key light: only the environment (uniform radiance 1) reaches the coat.
    furnace = dict(env="constant 1.0", light_intensity=0.0, ambient=0.0, background=0.0)
    lobe = gloss.lobe_from_gu(gu)
    for shape, kw in (("flat", dict(projection="orthographic", distance=2.0)),
                      ("sphere", dict())):
        scene.set_design(DESIGN, 0.0)
        scene.set_settings(SceneSettings(shape=shape, **furnace, **kw))
        bare = scene.render_hdr()
        scene.set_design(DESIGN, gu)
        added = scene.render_hdr() - bare
        assert np.all(added <= lobe.weight * 1.0 + 1e-5)  # F <= 1 even at grazing
        assert np.all(added >= -1e-6)
        if shape == "flat":
            assert np.allclose(added, lobe.weight * gloss.fresnel(1.0), rtol=1e-3)
        else:
            centre = added[24, 24]  # N . V = 1 at the sphere's centre
            assert np.allclose(centre, lobe.weight * gloss.fresnel(1.0), rtol=0.02)


def test_metallic_face_above_100_is_not_clipped_in_hdr(scene):
    scene.set_design(BRIGHT_FACE, 0.0)
    scene.set_settings(panel_settings(2.0, evaluation="lut"))
    hdr = scene.render_hdr()
    lab = [float(model.evaluate(2.0, *BRIGHT_FACE[c])) for c in range(3)]
    ref = cpu_lab_to_rgb(lab) * math.cos(math.radians(2.0))
    assert ref.max() > 1.2
    assert np.allclose(hdr[24, 24], ref, rtol=1e-3)
    img = scene.render()[24, 24].astype(float)
    assert np.all(np.abs(img - encode8(ref)) <= 1.0)  # the tone map's shoulder, no wrap
    assert img.min() > 240


def test_lut_rebuilt_only_on_design_change(scene):
    from gonio_fit.viewer.render.scene import SceneSettings

    scene.set_design(DESIGN, 30.0)
    scene.set_settings(SceneSettings(env="constant 0.5"))
    scene.render()
    builds = scene.lut_builds
    for kw in (dict(yaw_deg=30.0), dict(light_dir=(0.0, 1.0, 0.2)), dict(shape="panel"),
               dict(debug_gamut=True), dict(distance=4.0)):
        scene.set_settings(SceneSettings(env="constant 0.5", **kw))
        scene.render()
    scene.set_design(DESIGN, 70.0)  # gloss only: the LUT stays
    scene.render()
    assert scene.lut_builds == builds
    scene.set_design(DESIGN + np.array([[1.0, 0, 0], [0, 0, 0], [0, 0, 0]]), 70.0)
    scene.render()
    assert scene.lut_builds == builds + 1
    scene.set_settings(SceneSettings(env="constant 0.5", display="p3"))
    scene.render()
    assert scene.lut_builds == builds + 2


def test_prefiltered_levels_only_for_gloss_in_use(scene):
    from gonio_fit.viewer.render.environment import MIRROR_LEVEL, ladder
    from gonio_fit.viewer.render.scene import SceneSettings

    env = Environment(np.random.default_rng(1).uniform(0, 2, (16, 32, 3)).astype(np.float32))
    scene.set_environment("noise", env)
    scene.set_design(DESIGN, 40.0)
    scene.set_settings(SceneSettings(env="noise"))
    scene.render()
    k_lo, k_hi, _ = ladder(scene.lobe.exponent)
    assert set(env._levels) == {k_lo, k_hi, MIRROR_LEVEL}
    assert k_hi <= MIRROR_LEVEL


def test_image_orientation_row_zero_is_top(scene):
    from gonio_fit.viewer.render.scene import SceneSettings

    scene.set_design(DESIGN, 0.0)
    scene.set_settings(SceneSettings(light_dir=(0.0, 1.0, 0.3), env="constant 0.0",
                                     ambient=0.0, light_radius_deg=0.0))
    img = scene.render_hdr().sum(axis=-1)
    assert img[8:20].mean() > 4 * img[30:42].mean()


def test_debug_gamut_marks_the_gamut_mapped_pixels(scene):
    from gonio_fit.viewer.render.scene import SceneSettings

    outside = np.array([[50.0, 50.0, 0.0], [-120.0, -120.0, 0.0], [60.0, 60.0, 0.0]])
    assert np.asarray(colour.lab_to_display_linear([50.0, -120.0, 60.0])).min() < 0
    base = dict(shape="flat", projection="orthographic", distance=2.0, env="constant 0.5")
    scene.set_design(outside, 30.0)
    scene.set_settings(SceneSettings(**base))
    plain = scene.render()
    scene.set_settings(SceneSettings(**base, debug_gamut=True))
    img = scene.render()
    magenta = (img[..., 0] > 200) & (img[..., 1] < 30) & (img[..., 2] > 200)
    assert magenta.mean() > 0.3  # stripes over the mapped pixels
    assert np.array_equal(img[~magenta], plain[~magenta])  # the image between the stripes
    scene.set_design(DESIGN, 30.0)  # in gamut: the overlay changes nothing
    overlay = scene.render()
    scene.set_settings(SceneSettings(**base))
    assert np.array_equal(overlay, scene.render())


def test_p3_display_differs_from_srgb_as_colour_science(scene):
    scene.set_design(DESIGN, 0.0)
    scene.set_settings(panel_settings(20.0, display="p3", evaluation="exact"))
    lab = [float(model.evaluate(20.0, *DESIGN[c])) for c in range(3)]
    ref = cpu_lab_to_rgb(lab, space="Display P3") * math.cos(math.radians(20.0))
    assert np.allclose(scene.render_hdr()[24, 24], ref, rtol=1e-3)


def test_per_vertex_evaluation_runs_and_is_close_on_a_fine_mesh(scene):
    from gonio_fit.viewer.render.scene import SceneSettings

    scene.set_design(DESIGN, 0.0)
    images = {}
    for evaluation in ("exact", "per_vertex"):
        scene.set_settings(SceneSettings(shape="panel", env="constant 0.0", ambient=0.0,
                                         light_radius_deg=0.0, evaluation=evaluation))
        images[evaluation] = scene.render_hdr()
    diff = np.abs(images["exact"] - images["per_vertex"])
    assert diff.max() < 0.05 and diff.max() > 0  # a different path, close but not equal


def test_resize_and_car_render(scene):
    from gonio_fit.viewer.render.scene import SceneSettings

    scene.resize(40, 24)
    scene.set_design(DESIGN, 85.0)
    scene.set_settings(SceneSettings(shape="car", env="constant 0.5", yaw_deg=30.0))
    img = scene.render()
    assert img.shape == (24, 40, 3) and img.dtype == np.uint8
    assert img.std() > 1.0  # the body is visible against the background


def cpu_disk_average(cp, angle_deg, radius_deg, n_r=60, n_phi=120):
    """Flat panel, orthographic view along the normal: the subsurface term of a uniform
    disk light of that angular radius centred angle_deg from the normal, by brute
    force (each disk point: the model at its aspecular angle times its N . L)."""
    x, w = np.polynomial.legendre.leggauss(n_r)
    rho = math.radians(radius_deg)
    cos_r = 0.5 * (1 + math.cos(rho)) + 0.5 * (1 - math.cos(rho)) * x
    sin_r = np.sqrt(1 - cos_r**2)
    phi = (np.arange(n_phi) + 0.5) * 2 * math.pi / n_phi
    a = math.radians(angle_deg)
    cos_t = (math.cos(a) * cos_r[:, None] + math.sin(a) * sin_r[:, None] * np.cos(phi)[None])
    theta = np.degrees(np.arccos(np.clip(cos_t, -1, 1)))  # R = N = V here: theta = angle to N
    lab = np.stack([np.asarray(model.evaluate(theta, *cp[c])) for c in range(3)], -1)
    rgb = cpu_lab_to_rgb(lab.reshape(-1, 3)).reshape(theta.shape + (3,))
    weights = (0.5 * w)[:, None] / n_phi * np.maximum(cos_t, 0.0)
    return np.einsum("rp,rpc->c", weights, rgb)


@pytest.mark.parametrize("angle", [1.0, 20.0, 45.0])
def test_area_light_pixel_matches_cpu_disk_average(scene, angle):
    radius = 3.0
    scene.set_design(DESIGN, 0.0)
    ref = cpu_disk_average(DESIGN, angle, radius)
    for evaluation, rtol in (("lut", 1.5e-3), ("exact", 3e-3)):
        scene.set_settings(panel_settings(angle, light_radius_deg=radius, env="constant 0.0",
                                          evaluation=evaluation))
        hdr = scene.render_hdr()[12:36, 12:36]
        assert np.allclose(hdr, ref, rtol=rtol, atol=1e-5), evaluation
    point = cpu_lab_to_rgb([float(model.evaluate(angle, *DESIGN[c])) for c in range(3)])
    assert not np.allclose(ref, point * math.cos(math.radians(angle)), rtol=3e-3) or angle > 10


def test_area_light_widens_the_highlight_lobe(scene):
    from gonio_fit.viewer.render.scene import effective_exponent

    gu, radius, angle = 40.0, 2.0, 3.0
    scene.set_design(DESIGN, gu)
    scene.set_settings(panel_settings(angle, light_radius_deg=radius, env="constant 0.5"))
    lobe = scene.lobe
    n = effective_exponent(lobe.exponent, radius)
    assert n < lobe.exponent
    spec = lobe.weight * float(gloss.fresnel(1.0)) * (
        (n + 1) / (2 * math.pi) * math.cos(math.radians(angle)) ** n + 0.5)
    sub = cpu_disk_average(DESIGN, angle, radius)
    assert np.allclose(scene.render_hdr()[24, 24], sub + spec, rtol=1.5e-3)


def test_disk_average_matrix_is_an_average():
    from gonio_fit.viewer.render.scene import disk_average_matrix, lut_rgb

    m = disk_average_matrix(64, 2.0)
    assert m.shape == (64, 4 * 63 + 1) and np.all(m >= 0)
    assert np.allclose(m.sum(axis=1), 1.0)
    # A vanishing disk gives back the curve itself.
    assert np.allclose(lut_rgb(DESIGN, 64, light_radius_deg=1e-6), lut_rgb(DESIGN, 64),
                       rtol=1e-5, atol=1e-6)
    # A linear function of cos(theta) averages to cos(theta) (1 + cos rho) / 2 exactly.
    from gonio_fit.viewer.render.lut import lut_theta

    fine = np.cos(np.radians(lut_theta(m.shape[1])))
    want = np.cos(np.radians(lut_theta(64))) * 0.5 * (1 + math.cos(math.radians(2)))
    assert np.allclose(m @ fine, want, atol=2e-4)


@pytest.mark.parametrize("width,pair", [(144, False), (64, True)])
def test_first_surface_environment_one_map_or_pair_matches_cpu(scene, width, pair):
    """A flat panel seen along its normal mirrors one environment direction (+z); the
    pixel's environment term is the ladder blend of bilinear lookups (CPU) whether the
    renderer blended the two levels into one map (commensurate grids) or reads both."""
    from gonio_fit.viewer.render.environment import _bilinear, _to_uv, blend_exact, ladder

    rng = np.random.default_rng(7)
    image = rng.uniform(0.2, 2.0, (width // 2, width, 3)).astype(np.float32)
    env = Environment(image)
    scene.set_environment("noise", env)
    gu = gloss.reading_table().reading(math.log2(45.0), 60)  # n = 45: levels 5 and 6
    scene.set_design(DESIGN, gu)
    scene.set_settings(panel_settings(10.0, env="noise", light_intensity=0.0))
    hdr = scene.render_hdr()[24, 24]
    k_lo, k_hi, mix = ladder(scene.lobe.exponent)
    assert (k_lo, k_hi) == (5, 6)
    lo, hi = env.level(k_lo), env.level(k_hi)
    assert (blend_exact(lo, hi, mix) is None) == pair
    assert (scene._coat_environment(scene.lobe.exponent)[1] is not None) == pair
    u, v = _to_uv(np.array([0.0, 0.0, 1.0]))
    lookup = [_bilinear(m, np.array([u]), np.array([v]))[0] for m in (lo, hi)]
    env_value = (1 - mix) * lookup[0] + mix * lookup[1]
    want = scene.lobe.weight * float(gloss.fresnel(1.0)) * env_value
    assert np.allclose(hdr, want, rtol=2e-3)


def test_background_rendered_once_per_camera_environment_or_exposure(scene):
    """Model only what a scene needs: a design-only change (curve, gloss) reuses the
    cached background; camera, environment, brightness and exposure re-render it; the
    frames equal those of a fresh scene (no stale background or uniforms)."""
    from gonio_fit.viewer.render.scene import Scene, SceneSettings

    base = dict(env="constant 0.5", yaw_deg=20.0)
    scene.set_settings(SceneSettings(**base))
    scene.set_design(DESIGN, 30.0)
    scene.render()
    renders = scene.background_renders
    for cp, gu in ((DESIGN, 70.0), (BRIGHT_FACE, 70.0), (BRIGHT_FACE, 0.0)):
        scene.set_design(cp, gu)
        img = scene.render()
        assert scene.background_renders == renders
        fresh = Scene(width=48, height=48, ctx=scene.ctx)
        try:
            fresh.set_environment("constant 0.5", Environment.constant(0.5, width=32))
            fresh.set_settings(SceneSettings(**base))
            fresh.set_design(cp, gu)
            assert np.array_equal(img, fresh.render())
        finally:
            fresh.release()
    # Uncovered pixels show the environment (0.5, tone-mapped and encoded).
    assert np.all(np.abs(img[0, 0].astype(float) - encode8(np.full(3, 0.5))) <= 1.0)
    scene.set_settings(SceneSettings(**base, debug_gamut=True))
    scene.render()
    assert scene.background_renders == renders  # the debug view: not
    scene.set_settings(SceneSettings(**base, light_dir=(0.0, 1.0, 0.3)))
    scene.render()
    renders += 1
    assert scene.background_renders == renders  # the key light is drawn where it is
    for i, kw in enumerate((dict(yaw_deg=40.0), dict(exposure=2.0), dict(background=0.5),
                            dict(env="constant 1.0")), start=1):
        scene.set_settings(SceneSettings(**{**base, **kw}))
        img = scene.render()
        assert scene.background_renders == renders + i
    assert np.all(np.abs(img[0, 0].astype(float) - encode8(np.full(3, 1.0))) <= 1.0)
    scene.set_environment("constant 1.0", Environment.constant(0.25, width=32))
    img = scene.render()
    assert scene.background_renders == renders + 5
    assert np.all(np.abs(img[0, 0].astype(float) - encode8(np.full(3, 0.25))) <= 1.0)
    scene.set_settings(SceneSettings(**base, background=0.0))
    assert scene.render()[0, 0].tolist() == [0, 0, 0]  # black: a clear, no background
    assert scene.background_renders == renders + 5


def test_scenes_sharing_programs_keep_their_own_uniforms(scene):
    """Programs are cached per context and shared (the viewer's main view and
    thumbnails): each scene's frame uses its own design, never the other's uniforms."""
    from gonio_fit.viewer.render.scene import Scene, SceneSettings

    settings = SceneSettings(env="constant 0.5")
    other = Scene(width=48, height=48, ctx=scene.ctx)
    try:
        other.set_environment("constant 0.5", Environment.constant(0.5, width=32))
        for s, cp in ((scene, DESIGN), (other, BRIGHT_FACE)):
            s.set_settings(settings)
            s.set_design(cp, 50.0)
        first = scene.render()
        second = other.render()
        assert not np.array_equal(first, second)
        assert np.array_equal(scene.render(), first)
        assert np.array_equal(scene.render_hdr(), scene.render_hdr())
        assert np.array_equal(other.render(), second)
    finally:
        other.release()


def test_uniforms_written_only_where_they_differ_give_the_frames_of_a_full_write(scene):
    """Uniforms are written only where they differ from what the program holds: frames
    drawn one after another (other designs, camera, exposure, no coat, a tile grid in
    between) equal the same frames drawn after forgetting what the programs hold
    (every uniform written)."""
    from gonio_fit.viewer.render.scene import SceneSettings

    scene.set_environment("constant 0.5", Environment.constant(0.5, width=32))
    plain = SceneSettings(env="constant 0.5")
    turned = SceneSettings(env="constant 0.5", yaw_deg=40.0, exposure=2.0)
    frames = [(plain, DESIGN, 50.0), (plain, BRIGHT_FACE, 50.0), (turned, BRIGHT_FACE, 50.0),
              (turned, DESIGN, 0.0), (plain, DESIGN, 50.0)]

    def draw(settings, cp, gu):
        scene.set_settings(settings)
        scene.set_design(cp, gu)
        return scene.render()

    in_turn = [draw(*f) for f in frames[:3]]
    scene.render_tiles([{"control_points": BRIGHT_FACE + k, "gloss_gu": 20.0 * k}
                        for k in range(3)])
    in_turn += [draw(*f) for f in frames[3:]]
    assert not np.array_equal(in_turn[1], in_turn[2])  # the exposure and camera show
    for frame, image in zip(frames, in_turn, strict=True):
        for vao in scene._vaos.values():
            vao.program.extra = None
        assert np.array_equal(draw(*frame), image)


@pytest.mark.parametrize("size", [(1, 1), (1, 5), (7, 1), (37, 23), (512, 512)])
def test_rgba_read_back_to_rgb_top_down(size):
    from gonio_fit.viewer.render.scene import rgba_to_rgb_top_down

    w, h = size
    rgba = np.random.default_rng(w * h).integers(0, 256, (h, w, 4), dtype=np.uint8)
    rgba[..., 3] = 255  # what the targets hold; any value must vanish
    rgba[0, 0, 3] = 7
    img = rgba_to_rgb_top_down(rgba.tobytes(), w, h)
    assert img.shape == (h, w, 3) and img.dtype == np.uint8
    assert np.array_equal(img, rgba[::-1, :, :3])


def test_frame_with_gl_prefiltered_levels_matches_numpy_levels(scene):
    # The renderer prefilters in its GL context; the accepted difference of a glossy
    # frame against the same frame from the numpy reference levels is ΔE00 < 0.5.
    from gonio_fit.viewer.render import environment as E
    from gonio_fit.viewer.render.scene import SceneSettings

    img = E.booth(144, use_cache=False)
    reference = Environment(img, "numpy")
    reference.make_ladder(use_cache=False)
    scene.set_environment("numpy", reference)
    scene.set_environment("gl", Environment(img, "gl"))
    scene.set_design(DESIGN, 80.0)
    frames = {}
    for name in ("numpy", "gl"):
        scene.set_settings(SceneSettings(env=name, sparkle=False))
        frames[name] = scene.render_hdr().reshape(-1, 3)
    de = cs.delta_E(np.asarray(colour.linear_to_lab(frames["gl"])),
                    np.asarray(colour.linear_to_lab(frames["numpy"])), method="CIE 2000")
    assert frames["gl"].max() > 0.0 and np.max(de) < 0.5
