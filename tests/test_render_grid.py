"""The Variations grid (Scene.render_tiles): the sphere without a mesh, other shapes from theirs."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy import ndimage

DESIGN = np.array([[62.0, 38.0, 34.0], [-28.0, -14.0, 30.0], [-6.0, 4.0, 40.0]])
DESIGNS = [{"control_points": DESIGN + [[3.0 * i, 0.0, 0.0], [0.0] * 3, [0.0] * 3],
            "gloss_gu": 30.0 + 20.0 * i} for i in range(3)]


@pytest.fixture
def scene(gl_context, gonio_cache):
    from gonio_fit.viewer.render.environment import Environment, booth
    from gonio_fit.viewer.render.scene import Scene

    s = Scene(width=40, height=40, ctx=gl_context)
    s.set_environment("small booth", Environment(booth(144), "small booth"))
    yield s
    s.release()


def _interior(mask, steps=2):
    """The mask shrunk by ``steps`` pixels."""
    return ndimage.binary_erosion(mask, iterations=steps)


def _object_mask(scene, settings):
    scene.set_settings(dataclasses.replace(settings, background=0.0))
    mask = scene.render_hdr().max(axis=-1) > 0.0
    scene.set_settings(settings)
    return mask


@pytest.mark.parametrize(("shape", "sphere_tiles"), [("panel", True), ("sphere", False)])
def test_mesh_tiles_are_the_frames_of_their_designs(scene, shape, sphere_tiles):
    """A meshed shape's tiles (and the sphere's from its mesh, the reference) against one
    render() per design: the same pixels up to the dither (placed by window position)
    and the coat's two ladder levels mixed in the shader instead of blended on the CPU;
    with sparkle on (tiles are full frames)."""
    from gonio_fit.viewer.render.scene import SceneSettings

    scene.sphere_tiles = sphere_tiles
    scene.set_settings(SceneSettings(shape=shape, env="small booth"))
    tiles = scene.render_tiles(DESIGNS)
    assert len(tiles) == 3 and all(t.shape == (40, 40, 3) for t in tiles)
    assert not np.array_equal(tiles[0], tiles[2])
    for d, tile in zip(DESIGNS, tiles, strict=True):
        scene.set_design(**d)
        diff = np.abs(tile.astype(int) - scene.render().astype(int))
        assert np.mean(diff) < 0.6 and np.percentile(diff, 99) <= 3
    with pytest.raises(ValueError):
        scene.set_settings(SceneSettings(env="small booth", preview=True))
        scene.render_tiles(DESIGNS)


@pytest.mark.parametrize("camera", [{}, {"yaw_deg": 30.0, "pitch_deg": 20.0},
                                    {"projection": "orthographic", "distance": 2.5}])
def test_sphere_tiles_are_the_exact_sphere(scene, monkeypatch, camera):
    """The sphere's tiles (no mesh: the ray meets the sphere per pixel) against frames of a
    finely tessellated sphere (144 x 288: what the analytic sphere is the limit of):
    inside the silhouette the same pixels up to the dither and the coat's ladder
    levels; along it anti-aliased coverage close to 4x multisampling's; the
    background untouched. The coarse mesh a 40 px frame draws differs more than this."""
    from gonio_fit.viewer.render import scene as scene_module
    from gonio_fit.viewer.render.meshes import sphere
    from gonio_fit.viewer.render.scene import SceneSettings

    settings = SceneSettings(env="small booth", sparkle=False, **camera)
    scene.set_settings(settings)
    tiles = scene.render_tiles(DESIGNS)
    for table in (scene_module.SHAPE_MESHES, scene_module.COARSE_MESHES,
                  scene_module.SMALL_MESHES):
        monkeypatch.setitem(table, "sphere", lambda: sphere(n_lat=144, n_lon=288))
    fine = scene_module.Scene(40, 40, ctx=scene.ctx)
    try:
        fine.set_environment("small booth", scene.environment())
        mask = _object_mask(fine, settings)
        inner, outer = _interior(mask), _interior(~mask)
        edge = ~inner & ~outer
        for d, tile in zip(DESIGNS, tiles, strict=True):
            fine.set_design(**d)
            diff = np.abs(tile.astype(int) - fine.render().astype(int)).max(axis=-1)
            assert np.percentile(diff[inner], 99) <= 2 and diff[inner].max() <= 4
            assert np.mean(diff[edge]) < 4.0
            assert diff[outer].max() == 0
    finally:
        fine.release()


def test_sphere_tiles_keep_their_sparkle(scene):
    """Flakes on the sphere's tiles: sparkle on adds bright isolated pixels where
    sparkle off has none, as many as the mesh-drawn tiles show (within a factor)."""
    from gonio_fit.viewer.render.scene import SceneSettings

    scene.resize(96, 96)
    counts = {}
    for sphere_tiles in (True, False):
        scene.sphere_tiles = sphere_tiles
        shown = {}
        for sparkle in (True, False):
            scene.set_settings(SceneSettings(env="small booth", sparkle=sparkle))
            shown[sparkle] = scene.render_tiles(DESIGNS[:1])[0].astype(int)
        lifted = (shown[True] - shown[False]).max(axis=-1)
        counts[sphere_tiles] = int(np.sum(lifted > 24))
    assert counts[True] > 10
    assert 0.5 < counts[True] / counts[False] < 2.0


def test_sphere_tile_silhouette_is_antialiased_and_stays_in_the_disk(scene, monkeypatch):
    """Over a black background a bright sphere's silhouette pixels take intermediate
    levels (coverage from the distance to the edge: a smooth edge, not stair steps):
    about one per pixel of the perimeter. Every pixel the sphere touches lies inside
    the depth prepass's disk, so the prepass (which only lets llvmpipe skip shading)
    changes no pixel: the same tiles as shading every pixel of the tile."""
    from gonio_fit.viewer.render import scene as scene_module
    from gonio_fit.viewer.render.scene import SceneSettings
    from gonio_fit.viewer.render.tiles import disk_radius

    scene.resize(64, 64)
    settings = SceneSettings(env="small booth", background=0.0, sparkle=False)
    scene.set_settings(settings)
    bright = [{"control_points": np.array([[90.0, 80.0, 30.0], [0.0, 0.0, 10.0],
                                           [0.0, 0.0, 20.0]]), "gloss_gu": 0.0}]
    tile = scene.render_tiles(bright)[0].astype(int)
    level = tile.max(axis=-1)
    inside = level >= 40
    core = _interior(inside, 1)
    partial = (level > 3) & (level < 40)
    perimeter = np.sum(inside & ~core)
    assert np.sum(partial) > 0.6 * perimeter
    rx, ry = disk_radius(settings, 1.0)
    y, x = np.mgrid[0:64, 0:64] + 0.5
    r_px = np.hypot((x - 32.0) / (rx * 32.0), (y - 32.0) / (ry * 32.0))
    assert np.all(level[r_px > 1.0 + 1.0 / (rx * 32.0)] == 0)

    # a disk over the whole tile: no pixel skipped
    monkeypatch.setattr(scene_module, "disk_radius", lambda settings, aspect: (2.0, 2.0))
    np.testing.assert_array_equal(scene.render_tiles(bright)[0], tile)


def test_the_camera_inside_the_sphere_draws_the_mesh_path(scene):
    from gonio_fit.viewer.render.scene import SceneSettings
    from gonio_fit.viewer.render.tiles import disk_radius

    settings = SceneSettings(env="small booth", distance=0.8)
    assert disk_radius(settings, 1.0) is None
    scene.set_settings(settings)
    tiles = scene.render_tiles(DESIGNS[:1])
    scene.set_design(**DESIGNS[0])
    assert np.abs(tiles[0].astype(int) - scene.render().astype(int)).max() <= 3


def test_the_tile_program_is_the_scene_program_with_a_new_entry_point():
    from gonio_fit.viewer.render.tiles import sphere_tile_source

    text = sphere_tile_source({"ENCODE": 1, "FLAKES": 1})
    assert text.startswith("#version") and text.count("#version") == 1
    assert "void scene_main()" in text and text.count("void main()") == 1
    assert "in vec3 v_world;" not in text and "vec3 v_world;" in text


@pytest.mark.parametrize("camera", [{}, {"yaw_deg": 50.0, "pitch_deg": -30.0}])
def test_tile_maps_baked_on_the_cpu_are_the_gl_bakes(scene, camera):
    """The grid's environment-lit subsurface maps, baked together on the CPU
    (tile_maps.TileMapBaker), hold what envmap_frag.glsl writes for each design."""
    from gonio_fit.viewer.render.scene import SceneSettings

    scene.set_settings(SceneSettings(env="small booth", **camera))
    states = []
    for d in DESIGNS:
        scene.set_design(**d)
        states.append(scene._frame_state(True, scene.design, tile=True))
    baked = scene._tile_env_maps(states)
    size = states[0]["env_map"]["size"]
    for state, textures in zip(states, baked, strict=True):
        scene._env_map_slots = 4
        reference = scene._env_map(state)
        assert len(textures) == len(reference) == 4
        for tex, ref in zip(textures, reference, strict=True):
            got = np.frombuffer(tex.read(), dtype=np.float32).reshape(size, size, 4)
            want = np.frombuffer(ref.read(), dtype=np.float32).reshape(size, size, 4)
            np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-5 * np.abs(want).max())
    # inputs with interpolation qualifiers become globals too
    from gonio_fit.viewer.render.tiles import _INPUT

    assert _INPUT.sub(r"\1\2", "flat in int a;\ncentroid in vec3 b;\nuniform vec3 in_c;\n") \
        == "int a;\nvec3 b;\nuniform vec3 in_c;\n"
