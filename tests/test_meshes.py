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
    assert m.interleaved().shape == (len(m.positions), 6)


@pytest.mark.parametrize("name", ["sphere", "car"])
def test_closed_meshes_wind_outwards_with_smooth_normals(name):
    m = meshes.mesh_by_name(name)
    tri = m.positions[m.indices].astype(float)
    face = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = np.linalg.norm(face, axis=1)
    ok = area > 1e-10
    vn = m.normals[m.indices].mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", face[ok], vn[ok]) > 0)  # counter-clockwise outside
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
