"""Mesh generators and OBJ loading."""

from __future__ import annotations

import numpy as np
import pytest
from gonio_fit.viewer.render import meshes


@pytest.mark.parametrize("name", ["sphere", "panel", "car", "flat"])
def test_meshes_are_valid_with_unit_normals(name):
    m = meshes.mesh_by_name(name)
    assert m.positions.dtype == np.float32 and m.indices.dtype == np.uint32
    assert m.indices.max() < len(m.positions)
    assert np.allclose(np.linalg.norm(m.normals, axis=1), 1.0, atol=1e-5)
    assert np.linalg.norm(m.positions, axis=1).max() <= (1.5 if name == "flat" else 1.1)
    assert m.interleaved().shape == (len(m.positions), 7)
    assert m.materials.shape == (len(m.positions),)


@pytest.mark.parametrize("name", ["sphere", "car"])
def test_closed_meshes_wind_outwards_with_smooth_normals(name):
    m = meshes.mesh_by_name(name)
    tri = m.positions[m.indices].astype(float)
    face = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = np.linalg.norm(face, axis=1)
    ok = area > 1e-10
    vn = m.normals[m.indices].mean(axis=1)
    inwards = np.einsum("ij,ij->i", face[ok], vn[ok]) <= 0
    # counter-clockwise outside (the car: but for a few slivers where the greenhouse's
    # sections close on the belt line, inside the body)
    assert inwards.sum() <= (0 if name == "sphere" else 1e-3 * ok.sum())
    # Smooth: neighbouring vertex normals of a triangle differ by little.
    n = m.normals[m.indices]
    cosines = np.einsum("ij,ij->i", n[:, 0], n[:, 1])
    assert np.percentile(cosines[ok], 99.0) > 0.9 and np.median(cosines[ok]) > 0.99


@pytest.mark.parametrize("table", ["COARSE_MESHES", "SMALL_MESHES", "PREVIEW_MESHES"])
def test_coarse_meshes_wind_outwards_with_fewer_triangles(table):
    """The tessellations drawn on small frames (previews, Variations tiles, deferred
    previews): valid, outward, and coarser than the default (the car's wheels too)."""
    from gonio_fit.viewer.render import scene

    for name, make in getattr(scene, table).items():
        m, fine = make(), meshes.mesh_by_name(name)
        assert len(m.indices) < 0.7 * len(fine.indices)
        assert m.indices.max() < len(m.positions)
        assert np.allclose(np.linalg.norm(m.normals, axis=1), 1.0, atol=1e-5)
        tri = m.positions[m.indices].astype(float)
        face = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        ok = np.linalg.norm(face, axis=1) > 1e-10
        inwards = np.einsum("ij,ij->i", face[ok], m.normals[m.indices].mean(axis=1)[ok]) <= 0
        assert inwards.sum() <= 2e-3 * ok.sum()
        if name == "car":
            wheels = np.isin(m.materials, (meshes.TYRE, meshes.RIM))
            fine_wheels = np.isin(fine.materials, (meshes.TYRE, meshes.RIM))
            assert wheels.sum() < 0.5 * fine_wheels.sum()


def test_sphere_normals_are_radial():
    m = meshes.sphere()
    assert np.allclose(m.normals, m.positions, atol=1e-5)


def test_flat_panel_faces_plus_z():
    m = meshes.flat_panel()
    assert np.allclose(m.normals, [0, 0, 1]) and np.allclose(m.positions[:, 2], 0)


def test_obj_loading_centres_scales_and_smooths(tmp_path):
    path = tmp_path / "tetra.obj"
    path.write_text("v 0 0 0\nv 4 0 0\nv 0 4 0\nv 0 0 4\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n")
    m = meshes.mesh_by_name(str(path))
    assert len(m.indices) == 4
    assert np.isclose(np.linalg.norm(m.positions, axis=1).max(), 1.0, atol=1e-6)


def test_unknown_shape_raises():
    with pytest.raises(ValueError):
        meshes.mesh_by_name("teapot")


def test_car_has_its_parts():
    """Shoulder, arches, glass, wheels: painted body and roof, a glass greenhouse, dark
    tyres at four wheel arches, all inside the unit sphere."""
    m = meshes.car_body()
    mat = m.materials.astype(int)
    counts = np.bincount(mat, minlength=4)
    assert all(counts[k] > 0 for k in (meshes.PAINT, meshes.GLASS, meshes.TYRE, meshes.RIM))
    glass = m.positions[mat == meshes.GLASS]
    paint = m.positions[mat == meshes.PAINT]
    assert glass[:, 1].min() > np.percentile(paint[:, 1], 30)  # the cabin sits on top
    tyres = m.positions[mat == meshes.TYRE]
    low = tyres[tyres[:, 1] < tyres[:, 1].min() + 0.02]
    assert {np.sign(round(x, 1)) for x in low[:, 0]} == {-1.0, 1.0}  # front and rear
    # Wheel arches: over a wheel the painted side's lowest point is well above the sill.
    side = paint[np.abs(paint[:, 2]) > 0.8 * np.abs(paint[:, 2]).max()]
    wheel_x = low[low[:, 0] > 0, 0].mean()
    over = side[np.abs(side[:, 0] - wheel_x) < 0.03, 1].min()
    sill = side[np.abs(side[:, 0]) < 0.1, 1].min()
    assert over > sill + 0.1


def test_car_fills_the_frame_in_its_default_view(gl_context, gonio_cache):
    """The default view and distance frame the car: most of the width, nothing cut off."""
    from gonio_fit.viewer.render.camera import DEFAULT_DISTANCES, DEFAULT_VIEWS
    from gonio_fit.viewer.render.scene import Scene, SceneSettings

    scene = Scene(128, 128, ctx=gl_context)
    try:
        scene.set_design(np.array([[60.0, 5.0, 40.0], [0.0, 0.0, 40.0], [0.0, 0.0, 40.0]]), 0.0)
        yaw, pitch = DEFAULT_VIEWS["car"]
        scene.set_settings(SceneSettings(shape="car", yaw_deg=yaw, pitch_deg=pitch,
                                         distance=DEFAULT_DISTANCES["car"], background=0.0,
                                         env_lights=4, sparkle=False))
        covered = scene.render_hdr().max(axis=-1) > 0.0
    finally:
        scene.release()
    cols = np.nonzero(covered.any(axis=0))[0]
    rows = np.nonzero(covered.any(axis=1))[0]
    assert cols[-1] - cols[0] + 1 > 0.8 * 128
    assert cols[0] > 0 and cols[-1] < 127 and rows[0] > 0 and rows[-1] < 127


def test_cabin_has_a_flat_roof_and_leaning_side_glass():
    """Not a bubble: the roof's top is flat over its middle, and the side glass leans in
    (the cabin is narrower at the roof than at the belt)."""
    m = meshes.car_body()
    glass = m.positions[m.materials.astype(int) == meshes.GLASS].astype(float)
    roof = m.positions[m.materials.astype(int) == meshes.PAINT].astype(float)
    roof = roof[roof[:, 1] > glass[:, 1].max() - 0.02]  # the painted roof panel
    assert len(roof) > 0 and np.ptp(roof[:, 1]) < 0.02
    cabin = np.concatenate([glass, roof])
    middle = cabin[np.abs(cabin[:, 0] - roof[:, 0].mean()) < 0.05]  # a section mid-roof
    low, high = np.percentile(middle[:, 1], [10, 90])
    belt_width = np.abs(middle[middle[:, 1] < low, 2]).max()
    roof_width = np.abs(middle[middle[:, 1] > high, 2]).max()
    assert roof_width < 0.85 * belt_width
