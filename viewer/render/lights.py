"""Lights for the subsurface layer: the environment's light as a small set of directional lights.

The goniochromatic colour depends on the aspecular angle of each light direction
(paper eq. 4), so an environment cannot light it through one prefiltered
irradiance lookup: every direction w of the environment lights the paint with its
own colour c(theta(w)). The outgoing radiance of the subsurface layer is

    L_o = 1/pi  integral L_env(w) c(theta(w, N, V)) max(N . w, 0) dw

(c: linear display RGB of the curve, 1 for a white L* = 100 diffuser: a constant
environment of radiance 1 gives L_o = c). We replace the integral by a sum over K
lights made once per environment by median cut (Debevec 2005, "A median cut
algorithm for light probe sampling"): the map (weighted by solid angle) is split
recursively along the longer angular side of each region at its energy median
into K regions of equal luminous energy; each region becomes a directional light
at its energy centroid carrying the region's power,

    E_k = 1/pi  sum_{texels in k} L(w_j) dOmega_j,

so the sum is the integral evaluated with the colour and the cosine taken at the
region's centroid. Bright compact sources (the booth's strips) get many small
regions, the dim studio a few large ones. The shader then evaluates
``sum_k c(theta_k) E_k max(N . L_k, 0)`` against the curve LUT, through a map baked
once per design, environment and camera (:mod:`.envmap`), or per pixel.

:func:`monte_carlo_subsurface` is the brute-force reference of the integral on
the CPU (stratified cosine-weighted samples of the full-resolution map), used by the
tests and ``gonio bench render`` to measure the error of K lights in ΔE00.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

__all__ = [
    "normal_view_pairs",
    "DEFAULT_ENV_LIGHTS",
    "aspecular_deg",
    "LightSet",
    "median_cut",
    "monte_carlo_subsurface",
    "subsurface_from_lights",
]

#: Environment lights used by default (see ``gonio bench render`` for error and cost):
#: through the environment map their number costs only the bake (previews: about 2 ms
#: CPU for 64 lights), and 64 lights halve the error of 32 against the Monte Carlo
#: integral of the booth (mean ΔE00 0.57 against 0.91, on the sphere's pixels).
DEFAULT_ENV_LIGHTS = 64
#: The largest number of environment lights a scene accepts (uniform-array space).
MAX_ENV_LIGHTS = 256
#: Median cut runs on the map reduced to at most this width (box filter).
_CUT_WIDTH = 256
_LUMA = np.array([0.2126, 0.7152, 0.0722])


@dataclasses.dataclass(frozen=True)
class LightSet:
    """K directional lights: unit directions (K, 3) and linear RGB weights E_k (K, 3)."""

    directions: np.ndarray
    rgb: np.ndarray

    def __len__(self) -> int:
        return int(self.directions.shape[0])

    def scaled(self, factor: float) -> LightSet:
        return LightSet(self.directions, self.rgb * float(factor))


def _reduce(image: np.ndarray) -> np.ndarray:
    """Box-filter the map down to at most :data:`_CUT_WIDTH` wide (integer factor)."""
    h, w = image.shape[:2]
    f = max(1, w // _CUT_WIDTH)
    while f > 1 and (h % f or w % f):
        f -= 1
    a = np.asarray(image, dtype=np.float32)
    if f > 1:  # rows first (contiguous adds), then the columns of the f-times smaller map
        a = a.reshape(h // f, f, w * 3).sum(axis=1)
        a = a.reshape(h // f, w // f, f, 3).sum(axis=2) / (f * f)
    return a.astype(np.float64)


def _texel_geometry(h: int, w: int) -> tuple[np.ndarray, np.ndarray]:
    """(H, W, 3) texel directions and (H, 1) solid angles (environment.py convention)."""
    theta = (np.arange(h) + 0.5) / h * np.pi
    phi = ((np.arange(w) + 0.5) / w - 0.5) * 2.0 * np.pi
    t, p = np.meshgrid(theta, phi, indexing="ij")
    d = np.stack([np.sin(t) * np.sin(p), np.cos(t), -np.sin(t) * np.cos(p)], -1)
    solid = (2.0 * np.pi / w) * (np.pi / h) * np.sin(theta)[:, None]
    return d, solid


def _sat(a: np.ndarray) -> np.ndarray:
    """Summed-area table with a zero row and column in front: S[y, x] = a[:y, :x].sum()."""
    s = np.zeros((a.shape[0] + 1, a.shape[1] + 1) + a.shape[2:])
    s[1:, 1:] = a.cumsum(0).cumsum(1)
    return s


def median_cut(image: np.ndarray, count: int = DEFAULT_ENV_LIGHTS) -> LightSet:
    """``count`` lights (a power of two) for the equirect map (module docstring)."""
    count = int(count)
    if count < 1 or count & (count - 1) or count > MAX_ENV_LIGHTS:
        raise ValueError(f"light count must be a power of two in 1..{MAX_ENV_LIGHTS}, not {count}")
    img = _reduce(image)
    h, w = img.shape[:2]
    d, solid = _texel_geometry(h, w)
    power = img * solid[..., None]  # radiance x solid angle
    energy = np.maximum(power @ _LUMA, 0.0)
    e_sat = _sat(energy)
    p_sat = _sat(power)
    d_sat = _sat(energy[..., None] * d)
    sin_row = np.sin((np.arange(h) + 0.5) / h * np.pi)

    def total(sat, y0, y1, x0, x1):
        return sat[y1, x1] - sat[y0, x1] - sat[y1, x0] + sat[y0, x0]

    regions = [(0, h, 0, w)]
    while len(regions) < count:
        split = []
        for y0, y1, x0, x1 in regions:
            width_angle = (x1 - x0) * (2.0 * np.pi / w) * sin_row[(y0 + y1 - 1) // 2]
            height_angle = (y1 - y0) * (np.pi / h)
            along_x = width_angle >= height_angle
            if along_x and x1 - x0 < 2:
                along_x = False
            if not along_x and y1 - y0 < 2:
                along_x = x1 - x0 >= 2
            if along_x:
                cum = e_sat[y1, x0:x1 + 1] - e_sat[y0, x0:x1 + 1]
                n = x1 - x0
            else:
                cum = e_sat[y0:y1 + 1, x1] - e_sat[y0:y1 + 1, x0]
                n = y1 - y0
            cum = cum - cum[0]
            if n < 2:  # a single texel cannot be split: keep it, with an empty twin
                split += [(y0, y1, x0, x1), (y0, y0, x0, x0)]
                continue
            cut = int(np.searchsorted(cum, 0.5 * cum[-1])) if cum[-1] > 0 else n // 2
            cut = min(max(cut, 1), n - 1)
            if along_x:
                split += [(y0, y1, x0, x0 + cut), (y0, y1, x0 + cut, x1)]
            else:
                split += [(y0, y0 + cut, x0, x1), (y0 + cut, y1, x0, x1)]
        regions = split
    dirs, rgb = [], []
    for y0, y1, x0, x1 in regions:
        rgb.append(total(p_sat, y0, y1, x0, x1) / np.pi)
        centroid = total(d_sat, y0, y1, x0, x1)
        norm = np.linalg.norm(centroid)
        if norm <= 0:  # a dark or empty region: its geometric centre
            centroid = d[min((y0 + y1) // 2, h - 1), min((x0 + x1) // 2, w - 1)]
            norm = np.linalg.norm(centroid)
        dirs.append(centroid / norm)
    return LightSet(np.asarray(dirs, dtype=np.float64), np.asarray(rgb, dtype=np.float64))


def aspecular_deg(normal: np.ndarray, view: np.ndarray, light: np.ndarray) -> np.ndarray:
    """Paper eq. 4 for (P, 3) normals and views against (..., P, 3) light directions."""
    mirror_view = 2.0 * np.sum(normal * view, -1, keepdims=True) * normal - view
    c = np.clip(np.sum(mirror_view * light, -1), -1.0, 1.0)
    return np.degrees(np.arccos(c))


def subsurface_from_lights(lights: LightSet, colour_at, normal, view) -> np.ndarray:
    """(P, 3) sum_k c(theta_k) E_k max(N . L_k, 0) for (P, 3) unit normals and views;
    ``colour_at(theta_deg (...)) -> (..., 3)`` linear display RGB of the curve."""
    n = np.asarray(normal, dtype=np.float64)
    v = np.asarray(view, dtype=np.float64)
    out = np.zeros(n.shape)
    for d, e in zip(lights.directions, lights.rgb, strict=True):
        cos = np.maximum(n @ d, 0.0)
        out += colour_at(aspecular_deg(n, v, d[None])) * e * cos[:, None]
    return out


def _bilinear_wrap(image: np.ndarray, d: np.ndarray) -> np.ndarray:
    h, w = image.shape[:2]
    u = np.arctan2(d[..., 0], -d[..., 2]) / (2.0 * np.pi) + 0.5
    v = np.arccos(np.clip(d[..., 1], -1.0, 1.0)) / np.pi
    x = u * w - 0.5
    y = np.clip(v * h - 0.5, 0.0, h - 1.0)
    x0 = np.floor(x)
    y0 = np.minimum(np.floor(y), h - 2)
    fx, fy = (x - x0)[..., None], (y - y0)[..., None]
    x0 = x0.astype(np.int64) % w
    x1 = (x0 + 1) % w
    y0 = y0.astype(np.int64)
    y1 = y0 + 1
    top = image[y0, x0] * (1 - fx) + image[y0, x1] * fx
    bottom = image[y1, x0] * (1 - fx) + image[y1, x1] * fx
    return top * (1 - fy) + bottom * fy


def normal_view_pairs(count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(count, 3) unit normals over the upper hemisphere and (count, 3) unit views 0-70°
    from them: the test points at which a light set is checked against
    :func:`monte_carlo_subsurface` (seeded, so tests and the bench repeat)."""
    rng = np.random.default_rng(seed)
    normals, views = [], []
    for _ in range(count):
        n = rng.normal(size=3)
        n[1] = abs(n[1]) + 0.3
        n /= np.linalg.norm(n)
        t = rng.normal(size=3)
        t -= n * (t @ n)
        t /= np.linalg.norm(t)
        a = np.radians(rng.uniform(0, 70))
        normals.append(n)
        views.append(np.cos(a) * n + np.sin(a) * t)
    return np.array(normals), np.array(views)


def monte_carlo_subsurface(image: np.ndarray, colour_at, normal, view, samples: int = 65536,
                           seed: int = 0) -> np.ndarray:
    """(P, 3) brute-force estimate of the integral of the module docstring for each
    (normal, view) pair: ``samples`` stratified cosine-weighted directions around N
    (jittered sqrt(samples)^2 grid, Malley's method), each reading the full-resolution
    map bilinearly; the cosine / pi cancels the sampling density, so the estimate is
    the mean of L(w) c(theta(w))."""
    image = np.asarray(image, dtype=np.float64)
    rng = np.random.default_rng(seed)
    side = int(math.isqrt(int(samples)))
    out = []
    for n, v in zip(np.asarray(normal, float), np.asarray(view, float), strict=True):
        i, j = np.meshgrid(np.arange(side), np.arange(side), indexing="ij")
        u1 = ((i + rng.random(i.shape)) / side).ravel()
        u2 = ((j + rng.random(j.shape)) / side).ravel()
        r, phi = np.sqrt(u1), 2.0 * np.pi * u2
        local = np.stack([r * np.cos(phi), r * np.sin(phi), np.sqrt(np.maximum(0.0, 1 - u1))], -1)
        helper = np.array([0.0, 1.0, 0.0]) if abs(n[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
        t1 = np.cross(helper, n)
        t1 /= np.linalg.norm(t1)
        t2 = np.cross(n, t1)
        w = local[:, :1] * t1 + local[:, 1:2] * t2 + local[:, 2:] * n
        radiance = _bilinear_wrap(image, w)
        theta = aspecular_deg(n[None], v[None], w)
        out.append(np.mean(radiance * colour_at(theta), axis=0))
    return np.asarray(out)
