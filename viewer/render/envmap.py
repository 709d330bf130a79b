"""The environment-lit subsurface map: the sum over the environment's lights baked per design.

Pure maths (numpy), no GL; ``shaders/envmap_frag.glsl`` bakes the map and
``shaders/scene_frag.glsl`` reads it. The subsurface layer lit by K lights is, per
pixel (normal N, view V, R_V the view mirrored about N),

    sum_k c(theta_k) E_k max(N . L_k, 0),   cos theta_k = R_V . L_k   (paper eq. 4).

The aspecular angle depends on R_V alone and N enters linearly where a light is above
the horizon, so with

    G(R) = sum over k with N0(R) . L_k > 0 of c(R . L_k) E_k L_k^T   (a 3 x 3 matrix),
    N0(R) = normalize(R + V0)   (the normal mirroring V0, the view at the object's centre, into R),

the sum is G(R_V) N: a map of G over directions (octahedral, :data:`ENV_MAP_SIZE`
squared texels, bilinear) replaces K LUT reads per pixel by three texture reads. It
is made once per design, environment and camera (K LUT reads per texel, 4096 texels
against some 10^5 shaded pixels a frame). The only approximation besides the texel
interpolation is the horizon test made with N0 instead of N: it differs only for
lights within the angle between N and N0 (half the angle between V and V0; about
10° at the edge of the sphere in the default view, 0 for an orthographic camera) of
the pixel's horizon, whose N . L_k is small there. :func:`subsurface_from_map_formula`
is that formula on the CPU (no texels), so the tests and ``gonio bench render`` can
tell the horizon error from the interpolation error, against the per-light sum and
the Monte Carlo integral (:mod:`.lights`).
"""

from __future__ import annotations

import numpy as np
from gonio_fit.viewer.render.lights import LightSet, aspecular_deg

__all__ = ["ENV_MAP_SIZE", "map_frame", "oct_decode", "oct_encode", "subsurface_from_map_formula"]

#: Texels per side of the map of a full frame (previews and tiles: half); measured
#: against the per-light sum and the Monte Carlo integral in ``gonio bench render``.
ENV_MAP_SIZE = 64


def map_frame(view0: np.ndarray) -> np.ndarray:
    """(3, 3) orthonormal frame whose columns are (t1, t2, V0): local map -> world."""
    v = np.asarray(view0, dtype=np.float64)
    v = v / np.linalg.norm(v)
    helper = np.array([0.0, 1.0, 0.0]) if abs(v[1]) < 0.99 else np.array([1.0, 0.0, 0.0])
    t1 = np.cross(helper, v)
    t1 /= np.linalg.norm(t1)
    return np.stack([t1, np.cross(v, t1), v], axis=1)


def _sign_not_zero(p: np.ndarray) -> np.ndarray:
    return np.where(p >= 0.0, 1.0, -1.0)


def oct_encode(d: np.ndarray) -> np.ndarray:
    """(..., 2) octahedral coordinates in [0, 1]^2 of (..., 3) directions (common.glsl)."""
    d = np.asarray(d, dtype=np.float64)
    p = d[..., :2] / np.sum(np.abs(d), axis=-1, keepdims=True)
    folded = (1.0 - np.abs(p[..., ::-1])) * _sign_not_zero(p)
    return 0.5 * np.where(d[..., 2:] < 0.0, folded, p) + 0.5


def oct_decode(uv: np.ndarray) -> np.ndarray:
    """(..., 3) unit directions of (..., 2) octahedral coordinates (common.glsl)."""
    p = 2.0 * np.asarray(uv, dtype=np.float64) - 1.0
    z = 1.0 - np.abs(p[..., 0]) - np.abs(p[..., 1])
    folded = (1.0 - np.abs(p[..., ::-1])) * _sign_not_zero(p)
    xy = np.where(z[..., None] < 0.0, folded, p)
    d = np.concatenate([xy, z[..., None]], axis=-1)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def subsurface_from_map_formula(lights: LightSet, colour_at, normal, view, view0) -> np.ndarray:
    """(P, 3) G(R_V) N (module docstring) for (P, 3) unit normals and views, with the
    horizon test made at N0(R_V) for the centre view ``view0`` ((3,) or one per pair,
    (P, 3)); ``colour_at`` as in
    :func:`.lights.subsurface_from_lights` (which this equals where V = V0)."""
    n = np.asarray(normal, dtype=np.float64)
    v = np.asarray(view, dtype=np.float64)
    v0 = np.asarray(view0, dtype=np.float64)
    v0 = v0 / np.linalg.norm(v0, axis=-1, keepdims=True)
    r = 2.0 * np.sum(n * v, -1, keepdims=True) * n - v
    h = r + v0
    n0 = h / np.maximum(np.linalg.norm(h, axis=-1, keepdims=True), 1e-12)
    out = np.zeros(n.shape)
    for d, e in zip(lights.directions, lights.rgb, strict=True):
        above = (n0 @ d > 0.0)[:, None]
        out += np.where(above, colour_at(aspecular_deg(n, v, d[None])) * e * (n @ d)[:, None], 0.0)
    return out
