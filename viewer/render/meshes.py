"""Test geometry for the renderer: sphere, flat and curved panels, a car-like body, OBJ files.

All generators return a :class:`Mesh` of float32 positions and unit normals and
uint32 triangle indices (counter-clockwise seen from outside), centred at the
origin, y up, about unit size (sphere and car inside the unit sphere, the curved
panel within radius 1.1, the flat 2 x 2 panel larger so it fills an orthographic
test view) so one camera distance suits every shape. Normals are smooth:
analytic for the sphere and panels, area-weighted vertex normals of smooth
parametric surfaces for the car's parts. Each vertex carries a material id (0 =
paint; the car's glass, tyres and rims have their own).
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
    materials: np.ndarray  # (n,) float32 material ids (0 = paint)

    def interleaved(self) -> np.ndarray:
        """(n, 7) float32 rows of position, normal, material (the vertex buffer layout)."""
        return np.ascontiguousarray(
            np.hstack([self.positions, self.normals, self.materials[:, None]]), dtype=np.float32)


def _mesh(positions, normals, indices, materials=None) -> Mesh:
    n = np.asarray(normals, dtype=np.float64)
    n = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-20)
    if materials is None:
        materials = np.zeros(len(n))
    return Mesh(
        np.ascontiguousarray(positions, dtype=np.float32),
        np.ascontiguousarray(n, dtype=np.float32),
        np.ascontiguousarray(indices, dtype=np.uint32),
        np.ascontiguousarray(materials, dtype=np.float32),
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


def _oriented(pos: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """The triangles wound counter-clockwise seen from outside (positive signed volume
    about the part's centroid), without zero-area triangles."""
    p = pos - pos.mean(axis=0)
    tri = p[idx]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    idx = idx[np.linalg.norm(cross, axis=1) > 1e-12]
    tri = p[idx]
    volume = np.einsum("ij,ij->", tri[:, 0], np.cross(tri[:, 1], tri[:, 2]))
    return idx if volume > 0 else idx[:, ::-1].copy()


def _superellipse(v: np.ndarray, exponent: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """(cos-like, sin-like) of a superellipse |x|^e + |y|^e = 1 at parameter angle v."""
    c, s = np.cos(v), np.sin(v)
    return (np.sign(c) * np.abs(c) ** (2.0 / exponent), np.sign(s) * np.abs(s) ** (2.0 / exponent))


def _soft_max(a, b, k=0.012):
    """A smooth maximum (log-sum-exp of width k): rounded arch corners."""
    m = np.maximum(a, b)
    return m + k * np.log(np.exp((a - m) / k) + np.exp((b - m) / k))


#: Car proportions (length 2, nose at +x): wheel centres, wheel radius, ground.
_GROUND = -0.30
_WHEEL_X = (0.60, -0.62)
_WHEEL_RADIUS = 0.15
_WHEEL_WIDTH = 0.11


def _car_half_width(x):
    return 0.40 * np.clip(1.0 - np.abs(x) ** 6, 0.0, 1.0) ** (1.0 / 4.0) * (1.0 - 0.03 * x)


def _car_lower(n_length: int, n_around: int) -> tuple[np.ndarray, np.ndarray]:
    """The painted lower body: a loft of boxy superellipse sections (exponent 4.5)
    between a floor line cut by the wheel arches and a bonnet/belt/deck line, with
    a shoulder crease (a ridge at 70 % of the side's height, tumblehome above it)."""
    s = np.linspace(0.0, np.pi, n_length)
    x = -np.cos(s)
    v = np.linspace(0.0, 2.0 * np.pi, n_around, endpoint=False)
    X, V = np.meshgrid(x, v, indexing="ij")
    end = np.clip(1.0 - np.abs(X) ** 8, 0.0, 1.0) ** (1.0 / 6.0)
    floor = _GROUND + 0.065 + 0.05 * _smoothstep(0.75, 1.0, np.abs(X))
    for xw in _WHEEL_X:
        r = _WHEEL_RADIUS + 0.025
        arch = _GROUND + _WHEEL_RADIUS + np.sqrt(np.clip(r * r - (X - xw) ** 2, 0.0, None)) - 0.02
        arch = np.where(np.abs(X - xw) < r, arch, _GROUND)
        floor = _soft_max(floor, arch)
    top = (0.095 - 0.085 * _smoothstep(0.25, 1.0, X) ** 1.3  # bonnet falls to the nose
           - 0.035 * _smoothstep(-0.72, -1.0, X)                # deck to the tail
           + 0.015 * _smoothstep(0.3, -0.2, X) * _smoothstep(-0.9, -0.4, X))  # belt
    mid, half = 0.5 * (floor + top), 0.5 * (top - floor) * end
    cz, sy = _superellipse(V, 4.5)
    yn = sy  # -1 floor .. 1 top
    shoulder = 1.0 + 0.03 * np.exp(-(((yn - 0.45) / 0.09) ** 2))
    tumble = 1.0 - 0.10 * np.clip((yn - 0.45) / 0.55, 0.0, 1.0) ** 2
    under = 1.0 - 0.05 * np.clip(-yn, 0.0, 1.0) ** 2
    half_width = _car_half_width(X) * end
    z = half_width * shoulder * tumble * under * cz
    pos = np.stack([X, mid + half * sy, z], -1).reshape(-1, 3)
    return pos, _grid_indices(n_length, n_around, wrap_cols=True)


def _car_cabin(n_length: int, n_around: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The greenhouse: glass, with a painted roof. In side view a raked windscreen and a
    steeper rear window, straight lines from their bases on the belt (x = 0.34 and
    x = -0.64) to a flat roof, corners rounded; in section a boxy superellipse
    (exponent 6) whose side glass leans inwards (tumblehome: the roof 70 % of the
    belt's width); in plan it narrows a little towards the front. Sunk into the belt
    line so no gap shows."""
    x_rear, x_front = -0.64, 0.34
    roof_rear, roof_front = -0.40, -0.04
    base, height = 0.07, 0.235
    s = np.linspace(0.0, np.pi, n_length)
    x = x_rear + (x_front - x_rear) * 0.5 * (1.0 - np.cos(s))
    v = np.linspace(0.0, 2.0 * np.pi, n_around, endpoint=False)
    X, V = np.meshgrid(x, v, indexing="ij")
    front = (x_front - X) / (x_front - roof_front)  # 0 at the windscreen base, 1 at the roof
    rear = (X - x_rear) / (roof_rear - x_rear)
    k = 0.06  # corner rounding (a smooth minimum)
    rise = -k * np.log(np.exp(-front / k) + np.exp(-rear / k) + np.exp(-1.0 / k))
    rise = np.clip(rise, 0.0, 1.0) * (1.0 - 0.02 * (X - roof_rear) * (X - roof_front))
    roof = base + height * rise
    mid, half = 0.5 * (base + roof), 0.5 * (roof - base)
    cz, sy = _superellipse(V, 6.0)
    up = 0.5 * (np.clip(sy, -1.0, 1.0) + 1.0)  # 0 at the belt, 1 at the roof
    belt = 0.37 * (1.0 - 0.06 * (X - x_rear) / (x_front - x_rear))
    width = belt * (1.0 - 0.30 * up)
    pos = np.stack([X, mid + half * sy, width * cz], -1).reshape(-1, 3)
    idx = _grid_indices(n_length, n_around, wrap_cols=True)
    roof_panel = ((sy > 0.93) & (rise > 0.97)).reshape(-1)
    return pos, idx, roof_panel


def _wheel(x_centre: float, side: float, n_around: int = 40, n_section: int = 24):
    """A tyre (a torus of rounded-square section) and a rim disc facing outwards."""
    rho0, radial, axial = _WHEEL_RADIUS - 0.035, 0.035, 0.5 * _WHEEL_WIDTH
    a = np.linspace(0.0, 2.0 * np.pi, n_around, endpoint=False)
    b = np.linspace(0.0, 2.0 * np.pi, n_section, endpoint=False)
    A, B = np.meshgrid(a, b, indexing="ij")
    cb, sb = _superellipse(B, 4.0)
    rho = rho0 + radial * cb
    zc = side * (_car_half_width(x_centre) - 1.15 * axial)
    y0 = _GROUND + _WHEEL_RADIUS
    tyre = np.stack([x_centre + rho * np.cos(A), y0 + rho * np.sin(A), zc + axial * sb], -1)
    tyre_idx = _grid_indices(n_around, n_section, wrap_cols=True)
    # close the ring in the first direction too
    ring = np.arange(n_section)
    seam_a, seam_b = (n_around - 1) * n_section + ring, ring
    nxt = (ring + 1) % n_section
    last_next = (n_around - 1) * n_section + nxt
    seam = np.concatenate([np.stack([seam_a, seam_b, last_next], -1),
                           np.stack([seam_b, nxt, last_next], -1)])
    tyre_idx = np.concatenate([tyre_idx, seam])
    # rim: a shallow dish inside the tyre, on the outer face
    r = np.linspace(0.0, rho0 - radial * 0.2, 6)
    R, A2 = np.meshgrid(r, a, indexing="ij")
    dish = zc + side * (axial * 0.55 - 0.012 * (1.0 - (R / r[-1]) ** 2))
    rim = np.stack([x_centre + R * np.cos(A2), y0 + R * np.sin(A2), dish], -1).reshape(-1, 3)
    rim_idx = _grid_indices(len(r), n_around, wrap_cols=True)
    if side > 0:
        rim_idx = rim_idx[:, ::-1]
    return tyre.reshape(-1, 3), _oriented(tyre.reshape(-1, 3), tyre_idx), rim, rim_idx


#: Material ids (the shader's v_material): paint, glass, tyre, rim, and trim.
PAINT, GLASS, TYRE, RIM = 0, 1, 2, 3


def car_body(n_length: int = 160, n_around: int = 96) -> Mesh:
    """A car (our own generator; length along x, nose at +x, y up).

    Painted lower body with a shoulder crease and four wheel arches
    (:func:`_car_lower`), a separate glass greenhouse with a painted roof
    (:func:`_car_cabin`), four dark tyres with grey rims, and a dark floor pan that
    closes the arches from inside. Smooth (area-weighted) normals per part; the
    parts are scaled together into the unit sphere. ``materials`` holds each
    vertex's material id (:data:`PAINT`, :data:`GLASS`, :data:`TYRE`, :data:`RIM`).
    """
    parts = []
    pos, idx = _car_lower(n_length, n_around)
    idx = _oriented(pos, idx)
    parts.append((pos, idx, np.full(len(pos), PAINT)))
    pos, idx, roof = _car_cabin(max(n_length // 2, 8), max(n_around // 2, 8))
    parts.append((pos, _oriented(pos, idx), np.where(roof, PAINT, GLASS)))
    # floor pan: a dark box between the arches, inside the body
    hw = 0.8 * _car_half_width(0.0) - 0.5 * _WHEEL_WIDTH
    box_x, box_y = (-0.80, 0.78), (_GROUND + 0.075, -0.06)
    corners = np.array([[x, y, z] for x in box_x for y in box_y for z in (-hw, hw)])
    faces = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                      [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    parts.append((corners, _oriented(corners, faces), np.full(8, TYRE)))
    # the wheels' tessellation follows the body's (40 x 24 at the default 96 around):
    # at the coarse meshes' sizes they would otherwise be most of the triangles
    wheel_around = max(16, round(40 * n_around / 96))
    wheel_section = max(8, round(24 * n_around / 96))
    for xw in _WHEEL_X:
        for side in (-1.0, 1.0):
            tp, ti, rp, ri = _wheel(xw, side, wheel_around, wheel_section)
            parts.append((tp, ti, np.full(len(tp), TYRE)))
            parts.append((rp, ri, np.full(len(rp), RIM)))
    positions, indices, normals, materials, offset = [], [], [], [], 0
    for pos, idx, mat in parts:
        positions.append(pos)
        normals.append(vertex_normals(pos, idx))
        indices.append(idx + offset)
        materials.append(mat)
        offset += len(pos)
    pos = np.concatenate(positions)
    scale = 1.0 / np.max(np.linalg.norm(pos, axis=1))
    return _mesh(pos * scale, np.concatenate(normals), np.concatenate(indices),
                 np.concatenate(materials))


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
