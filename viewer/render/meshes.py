"""Test geometry for the renderer: sphere, flat and curved panels, a car-like body, OBJ files.

All generators return a :class:`Mesh` of float32 positions and unit normals and
uint32 triangle indices (counter-clockwise seen from outside), centred at the
origin, y up, about unit size (sphere and car inside the unit sphere, the curved
panel within radius 1.1, the flat 2 x 2 panel larger so it fills an orthographic
test view) so one camera distance suits every shape. Normals are smooth:
analytic for the sphere and panels, area-weighted vertex normals of a smooth
parametric surface for the car body.
"""

from __future__ import annotations

import dataclasses
import os

import numpy as np

__all__ = [
    "SHAPES",
    "Mesh",
    "car_body",
    "curved_panel",
    "flat_panel",
    "load_obj",
    "mesh_by_name",
    "sphere",
    "vertex_normals",
]


@dataclasses.dataclass(frozen=True)
class Mesh:
    positions: np.ndarray  # (n, 3) float32
    normals: np.ndarray  # (n, 3) float32, unit
    indices: np.ndarray  # (m, 3) uint32

    def interleaved(self) -> np.ndarray:
        """(n, 6) float32 rows of position, normal (the vertex buffer layout)."""
        return np.ascontiguousarray(np.hstack([self.positions, self.normals]), dtype=np.float32)


def _mesh(positions, normals, indices) -> Mesh:
    n = np.asarray(normals, dtype=np.float64)
    n = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-20)
    return Mesh(
        np.ascontiguousarray(positions, dtype=np.float32),
        np.ascontiguousarray(n, dtype=np.float32),
        np.ascontiguousarray(indices, dtype=np.uint32),
    )


def _grid_indices(rows: int, cols: int, wrap_cols: bool = False) -> np.ndarray:
    """Two triangles per quad of a rows x cols vertex grid (row-major)."""
    c = cols if wrap_cols else cols - 1
    i, j = np.meshgrid(np.arange(rows - 1), np.arange(c), indexing="ij")
    a = i * cols + j
    b = i * cols + (j + 1) % cols
    d = (i + 1) * cols + j
    e = (i + 1) * cols + (j + 1) % cols
    return np.concatenate([np.stack([a, d, b], -1), np.stack([b, d, e], -1)]).reshape(-1, 3)


def vertex_normals(positions: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """Area-weighted averages of the adjacent face normals (unit length)."""
    p = np.asarray(positions, dtype=np.float64)
    tri = p[np.asarray(indices)]
    face = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])  # length = 2 * area
    normals = np.zeros_like(p)
    for k in range(3):
        np.add.at(normals, indices[:, k], face)
    return normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-20)


def sphere(radius: float = 1.0, n_lat: int = 48, n_lon: int = 96) -> Mesh:
    """UV sphere with analytic normals (poles duplicated per longitude)."""
    lat = np.linspace(0.0, np.pi, n_lat + 1)
    lon = np.linspace(0.0, 2.0 * np.pi, n_lon + 1)
    t, p = np.meshgrid(lat, lon, indexing="ij")
    n = np.stack([np.sin(t) * np.sin(p), np.cos(t), np.sin(t) * np.cos(p)], -1).reshape(-1, 3)
    return _mesh(radius * n, n, _grid_indices(n_lat + 1, n_lon + 1))


def flat_panel(size: float = 2.0, n: int = 2) -> Mesh:
    """A flat square facing +z in the plane z = 0 (the known-angle test target)."""
    u = np.linspace(-size / 2, size / 2, n)
    x, y = np.meshgrid(u, u[::-1], indexing="ij")
    pos = np.stack([x.T, y.T, np.zeros_like(x.T)], -1).reshape(-1, 3)
    normals = np.tile([0.0, 0.0, 1.0], (pos.shape[0], 1))
    return _mesh(pos, normals, _grid_indices(n, n))


def curved_panel(width: float = 1.8, height: float = 1.2, radius: float = 1.6, n: int = 96) -> Mesh:
    """A test panel bent around the vertical axis (a cylinder section), convex towards +z.

    The curvature sweeps the aspecular angle across the panel, as a bent drawdown
    panel does in a light booth.
    """
    half = width / (2.0 * radius)
    phi = np.linspace(-half, half, n)
    y = np.linspace(height / 2, -height / 2, max(n // 2, 2))
    P, Y = np.meshgrid(phi, y, indexing="xy")
    normals = np.stack([np.sin(P), np.zeros_like(P), np.cos(P)], -1)
    pos = radius * normals + np.stack([0 * P, Y, 0 * P - radius], -1)
    pos[..., 2] += radius * (1 - np.cos(half)) / 2  # centre the panel on z = 0
    return _mesh(pos.reshape(-1, 3), normals.reshape(-1, 3), _grid_indices(len(y), n))


def _smoothstep(e0, e1, x):
    t = np.clip((x - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3 - 2 * t)


def car_body(n_length: int = 160, n_around: int = 128) -> Mesh:
    """A car-like body (our own generator): a lofted superellipse section along x.

    Length along x (nose at +x), up y. Each station x in [-1, 1] has a rounded
    section (superellipse exponent 2.6 below, 3.5 above) between a floor line and a
    roof line that carries a cabin (windscreen rake at the front, fastback behind);
    the upper part narrows (tumblehome) under the cabin, and the plan view tapers at
    nose and tail. The ends close smoothly because the half-width goes to 0 there.
    """
    s = np.linspace(0.0, np.pi, n_length)
    x = -np.cos(s)  # denser stations at the rounded ends
    v = np.linspace(0.0, 2.0 * np.pi, n_around, endpoint=False)
    X, V = np.meshgrid(x, v, indexing="ij")
    end = np.clip(1.0 - np.abs(X) ** 3.0, 0.0, 1.0)
    half_width = 0.44 * end ** (1 / 3.0) * (1.0 - 0.06 * X)
    floor = -0.26 + 0.07 * _smoothstep(0.6, 1.0, np.abs(X))
    hood = 0.07 - 0.09 * _smoothstep(0.4, 1.0, X) - 0.03 * _smoothstep(0.6, 1.0, -X)
    cabin = _smoothstep(0.42, 0.08, X) * _smoothstep(-0.8, -0.2, X)
    roof = hood + 0.27 * cabin
    mid = 0.5 * (floor + roof)
    half_height = 0.5 * (roof - floor) * end ** (1 / 6.0)
    cv, sv = np.cos(V), np.sin(V)
    upper = sv > 0
    exp = np.where(upper, 3.5, 2.6)
    sy = np.sign(sv) * np.abs(sv) ** (2 / exp)
    sz = np.sign(cv) * np.abs(cv) ** (2 / exp)
    tumblehome = 1.0 - 0.28 * cabin * np.clip(sy, 0.0, 1.0) ** 2
    pos = np.stack([X, mid + half_height * sy, half_width * tumblehome * sz], -1).reshape(-1, 3)
    idx = _grid_indices(n_length, n_around, wrap_cols=True)
    # Quads collapse to points at the two ends; drop zero-area triangles.
    tri = pos[idx]
    area = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    idx = idx[area > 1e-12]
    normals = vertex_normals(pos, idx)
    scale = 1.0 / np.max(np.linalg.norm(pos, axis=1))
    return _mesh(pos * scale, normals, idx)


def load_obj(path: str | os.PathLike) -> Mesh:
    """An OBJ file through trimesh, centred and scaled into the unit sphere, smooth normals."""
    import trimesh

    loaded = trimesh.load(os.fspath(path), force="mesh", process=True)
    pos = np.asarray(loaded.vertices, dtype=np.float64)
    idx = np.asarray(loaded.faces, dtype=np.int64)
    centre = 0.5 * (pos.min(axis=0) + pos.max(axis=0))
    pos = pos - centre
    pos = pos / np.max(np.linalg.norm(pos, axis=1))
    return _mesh(pos, vertex_normals(pos, idx), idx)


SHAPES = ("sphere", "panel", "car", "flat")


def mesh_by_name(name: str) -> Mesh:
    """``sphere``, ``panel`` (curved), ``car``, ``flat`` or a path to an .obj file."""
    makers = {"sphere": sphere, "panel": curved_panel, "car": car_body, "flat": flat_panel}
    if name in makers:
        return makers[name]()
    if str(name).lower().endswith(".obj"):
        return load_obj(name)
    raise ValueError(f"unknown shape {name!r}; use one of {', '.join(SHAPES)} or an .obj file")
