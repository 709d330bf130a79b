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
