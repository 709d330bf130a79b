"""Environment maps: a procedural light booth, HDR file loading, Phong prefiltering, a disk cache.

Equirectangular convention (used by the shaders too): y is up; row j of an
(H, W, 3) image is at polar angle (j + 0.5) / H * pi from +y (row 0 is the top);
column i is at longitude phi = ((i + 0.5) / W - 0.5) * 2 pi with the direction
``(sin(theta) sin(phi), cos(theta), -sin(theta) cos(phi))``, so the image centre
looks along -z (away from the default camera, which sits on +z).

Prefiltering (Shimizu, Meyer & Wingard section 4; Akenine-Möller & Haines 2002,
"Real-Time Rendering" 2nd ed. section 8.5): the map is convolved with the
normalised Phong lobe of :mod:`gonio_fit.gloss`,

    P_n(r) = integral L(w) (n + 1) / (2 pi) max(w . r, 0)^n dw,

by filtered importance sampling (Křivánek & Colbert 2008): K lobe samples per
texel, each read from a box-filtered mip level whose texel matches the sample's
solid angle. A constant map is reproduced exactly (white furnace). Exponents are
prefiltered on a ladder n = 2^k, k = 0..12, at a resolution of at least one texel
per lobe width 1/sqrt(n), and treat the unfiltered map as level 2^13 ("mirror");
the renderer blends the two levels bracketing the design's exponent (in log2 n),
so only the two levels in use are made. Results are cached on disk as EXR files
keyed by a content hash of the source map (the booth's: its version and width,
:func:`booth_key`) and the filter parameters, in
the one user cache directory (:mod:`gonio_fit._cache`). The renderer prefilters in
its moderngl context (shaders/prefilter_frag.glsl, the same samples and pyramid; about
6x faster than numpy on llvmpipe); numpy is the reference and the path without a
context.

Level widths are taken from the chain 48, 144, 432, 1296 (16 * 3^a; capped at the
map's width), so the widths of two neighbouring levels differ by an odd factor m
(1 or 3) and every texel centre of the coarser level is a texel centre of the finer
one. Bilinear interpolation of the coarse level is then exactly the bilinear
interpolation of its linear upsampling to the fine grid, and the blend of two levels
can be made once per gloss change as one map (:meth:`Environment.blend`) that the
shader reads with a single bilinear fetch, giving the same values as blending two
fetches. The booth is made 1296 wide for that reason; a pair that does not fit
(a loaded map's own width next to level 12) is left to two fetches.

OpenImageIO is imported inside the functions that read or write files, so
``import gonio_fit`` stays light.
"""

from __future__ import annotations

import hashlib
import math
import os
import sys
import time

import numpy as np

from gonio_fit._cache import cache_dir
from gonio_fit.io.images import load_image, save_image

__all__ = [
    "LADDER_TOP",
    "MIRROR_LEVEL",
    "Environment",
    "blend_exact",
    "booth",
    "content_hash",
    "directions",
    "ladder",
    "prefilter",
]

#: Highest prefiltered ladder exponent (2^12); above it the map itself is the mirror level.
LADDER_TOP = 12
MIRROR_LEVEL = LADDER_TOP + 1
_ALGORITHM = "phong-fis-v1"
BOOTH_WIDTH = 1296  # = 3 x 432, the width of levels 10-12 (exact top-octave blends)
_BOOTH_VERSION = "booth-v2"  # v2: radiance in float32 (5e-4 relative at strip edges)


#: Cache files held back while :func:`defer_writes` is on (path, image), else None.
_HELD: list | None = None


def defer_writes(on: bool) -> None:
    """Hold back the cache files made from now on (on), or write the held ones now
    (off): a render process's first frame after a fresh install need not wait for them."""
    global _HELD
    if on:
        _HELD = [] if _HELD is None else _HELD
        return
    held, _HELD = _HELD or [], None
    for path, image in held:
        save_image(path, image)


def _store(path, image: np.ndarray) -> None:
    held = _HELD
    if held is None:
        save_image(path, image)
    else:
        held.append((path, image))


def content_hash(image: np.ndarray, *parts: object) -> str:
    """SHA-256 of the image's shape and float32 bytes plus extra key parts (hex)."""
    h = hashlib.sha256()
    a = np.ascontiguousarray(image, dtype=np.float32)
    h.update(repr(a.shape).encode())
    h.update(a.tobytes())
    for p in parts:
        h.update(repr(p).encode())
    return h.hexdigest()


class _Progress:
    """A one-line progress note on stderr, only on a terminal and only after 1 s."""

    def __init__(self, label: str) -> None:
        self.label = label
        self.start = time.monotonic()
        self.shown = False
        self.enabled = sys.stderr.isatty()

    def update(self, fraction: float) -> None:
        if not self.enabled or time.monotonic() - self.start < 1.0:
            return
        self.shown = True
        bar = "#" * int(30 * fraction)
        sys.stderr.write(f"\r{self.label} [{bar:<30}] {100 * fraction:3.0f}%")
        sys.stderr.flush()

    def done(self) -> None:
        if self.shown:
            sys.stderr.write("\n")
            sys.stderr.flush()


def directions(height: int, width: int) -> np.ndarray:
    """(H, W, 3) unit directions of the texel centres (module docstring convention)."""
    theta = (np.arange(height) + 0.5) / height * np.pi
    phi = ((np.arange(width) + 0.5) / width - 0.5) * 2.0 * np.pi
    t, p = np.meshgrid(theta, phi, indexing="ij")
    return np.stack([np.sin(t) * np.sin(p), np.cos(t), -np.sin(t) * np.cos(p)], -1)


def _to_uv(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    u = np.arctan2(d[..., 0], -d[..., 2]) / (2.0 * np.pi) + 0.5
    v = np.arccos(np.clip(d[..., 1], -1.0, 1.0)) / np.pi
    return u, v


def _soft_box(x: np.ndarray, half: float, edge: np.ndarray) -> np.ndarray:
    """1 inside |x| < half, 0 outside, with a smooth edge of width ``edge``."""
    t = np.clip((half - np.abs(x)) / edge + 0.5, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _booth_radiance(d: np.ndarray) -> np.ndarray:
    """Radiance of the light booth in directions d (..., 3): linear RGB, D65 white."""
    y = d[..., 1]
    studio = 0.012 + 0.05 * np.clip((y + 0.2) / 1.2, 0.0, 1.0) ** 1.5
    out = np.repeat(studio[..., None], 3, axis=-1) * np.array([1.0, 0.98, 0.95], dtype=d.dtype)
    # Ceiling (y = 1.2 above the object): five strip lights along z.
    up = y > 1e-3
    s = np.where(up, 1.2 / np.maximum(y, 1e-3), 0.0)
    px, pz = d[..., 0] * s, d[..., 2] * s
    edge = np.maximum(0.004 * s, 0.004)
    strips = sum(_soft_box(px - x0, 0.06, edge) for x0 in (-1.0, -0.5, 0.0, 0.5, 1.0))
    ceiling = strips * _soft_box(pz, 1.6, edge) * up
    # Side walls (x = +-1.8): one horizontal strip each at y = 0.35, for the flanks.
    ax = np.abs(d[..., 0])
    side = ax > 1e-3
    w = np.where(side, 1.8 / np.maximum(ax, 1e-3), 0.0)
    wedge = np.maximum(0.004 * w, 0.004)
    walls = _soft_box(d[..., 1] * w - 0.35, 0.04, wedge) * _soft_box(d[..., 2] * w, 1.3, wedge)
    walls = walls * side
    return out + (14.0 * ceiling + 8.0 * walls)[..., None]


def _generate_booth(width: int, *, symmetric: bool = True, fast: bool = True) -> np.ndarray:
    """The booth at 2 x 2 supersampling. The booth is mirror-symmetric in x and in z,
    and so is the sample pattern (column offsets 1/4 and 3/4 swap under either mirror),
    so for a width divisible by 4 one quarter of the columns (longitudes 0 to pi/2) is
    computed and mirrored: column i mirrors to W-1-i (x) and to W/2-1-i mod W (z).

    ``fast`` (the default): :func:`_booth_radiance`'s own float32 operations, but those
    that depend on the row alone (y, the studio gradient, the ceiling's scale and edge)
    made once per row, the directions as outer products of the row's and the column's
    sines and cosines, and the ceiling strips only on the rows above the horizon (below
    it they are multiplied by 0): bit-identical to ``fast=False`` (tested), 3x faster."""
    height = width // 2
    quarter = symmetric and width % 4 == 0
    columns = np.arange(width // 2, 3 * width // 4) if quarter else np.arange(width)
    acc = np.zeros((height, len(columns), 3), dtype=np.float64)
    offsets = ((0.25, 0.25), (0.75, 0.25), (0.25, 0.75), (0.75, 0.75))  # 2 x 2 supersampling
    for oy, ox in offsets:
        theta = (np.arange(height) + oy) / height * np.pi
        phi = ((columns + ox) / width - 0.5) * 2.0 * np.pi
        if fast:
            acc += _booth_rows(theta, phi)
            continue
        t, p = np.meshgrid(theta, phi, indexing="ij")
        d = np.stack([np.sin(t) * np.sin(p), np.cos(t), -np.sin(t) * np.cos(p)], -1)
        acc += _booth_radiance(d.astype(np.float32))  # float32: 2x faster, 5e-4 relative
    image = (acc / len(offsets)).astype(np.float32)
    if quarter:
        right = np.concatenate([image, image[:, ::-1]], axis=1)  # longitudes 0..pi
        image = np.concatenate([right[:, ::-1], right], axis=1)
    return np.ascontiguousarray(image)


def _booth_rows(theta: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """:func:`_booth_radiance` on the grid of polar angles ``theta`` (rows) and
    longitudes ``phi`` (columns), element for element the same float32 operations."""
    f32 = np.float32
    st = np.sin(theta)
    dx = np.multiply.outer(st, np.sin(phi)).astype(f32)
    dz = np.multiply.outer(-st, np.cos(phi)).astype(f32)
    y = np.cos(theta).astype(f32)
    studio = 0.012 + 0.05 * np.clip((y + 0.2) / 1.2, 0.0, 1.0) ** 1.5
    up = y > 1e-3
    s = np.where(up, 1.2 / np.maximum(y, 1e-3), 0.0).astype(f32)
    edge = np.maximum(0.004 * s, 0.004)
    light = np.zeros(dx.shape, dtype=f32)
    rows = np.flatnonzero(up)
    if rows.size:
        s_up, e_up = s[rows, None], edge[rows, None]
        px, pz = dx[rows] * s_up, dz[rows] * s_up
        strips = sum(_soft_box(px - x0, 0.06, e_up) for x0 in (-1.0, -0.5, 0.0, 0.5, 1.0))
        light[rows] = 14.0 * (strips * _soft_box(pz, 1.6, e_up))
    ax = np.abs(dx)
    side = ax > 1e-3
    w = np.where(side, 1.8 / np.maximum(ax, 1e-3), 0.0)
    wedge = np.maximum(0.004 * w, 0.004)
    walls = _soft_box(y[:, None] * w - 0.35, 0.04, wedge) * _soft_box(dz * w, 1.3, wedge)
    light += 8.0 * (walls * side)
    tint = np.array([1.0, 0.98, 0.95], dtype=f32)
    return (studio[:, None] * tint)[:, None, :] + light[..., None]


def booth_key(width: int = BOOTH_WIDTH) -> str:
    """The booth's cache key: it is made by this module, so its version and width name
    it (no content hash of its 10 MB needed to find its prefiltered levels)."""
    return hashlib.sha256(f"{_BOOTH_VERSION}:{width}".encode()).hexdigest()[:16]


def booth(width: int = BOOTH_WIDTH, *, use_cache: bool = True) -> np.ndarray:
    """The procedural paint-inspection light booth, (width/2, width, 3) float32 linear RGB.

    Five ceiling strip lights (radiance 14) along the viewing axis and a strip on
    each side wall (radiance 8) over a dim grey studio (0.01 floor to 0.06 ceiling).
    Made by the project and cached as EXR.
    """
    if width < 16 or width % 2:
        raise ValueError(f"booth width must be an even number >= 16, not {width}")
    path = cache_dir() / f"booth-{width}-{booth_key(width)}.exr" if use_cache else None
    if path is not None and path.exists():
        try:
            return load_image(path)
        except (OSError, ValueError):
            pass  # a damaged cache file is remade below
    image = _generate_booth(width)
    if path is not None:
        _store(path, image)
    return image


def _downsample(image: np.ndarray) -> np.ndarray:
    h, w = image.shape[:2]
    a = image[: h // 2 * 2, : w // 2 * 2]
    return ((a[0::2, 0::2] + a[1::2, 0::2]) + (a[0::2, 1::2] + a[1::2, 1::2])) * 0.25


def _bilinear(image: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Bilinear lookup, wrapping in u (longitude) and clamping in v."""
    h, w = image.shape[:2]
    flat = image.reshape(h * w, image.shape[2])
    x = u * w - 0.5
    y = np.clip(v * h - 0.5, 0.0, h - 1.0)
    x0 = np.floor(x)
    y0 = np.minimum(np.floor(y), h - 2) if h > 1 else np.zeros_like(y)
    fx = (x - x0)[..., None].astype(image.dtype)
    fy = (y - y0)[..., None].astype(image.dtype)
    ix0 = x0.astype(np.intp) % w
    ix1 = ix0 + 1
    ix1[ix1 == w] = 0
    iy0 = y0.astype(np.intp)
    r0 = iy0 * w
    r1 = np.minimum(iy0 + 1, h - 1) * w
    top = np.take(flat, r0 + ix0, axis=0) * (1 - fx) + np.take(flat, r0 + ix1, axis=0) * fx
    bottom = np.take(flat, r1 + ix0, axis=0) * (1 - fx) + np.take(flat, r1 + ix1, axis=0) * fx
    return top * (1 - fy) + bottom * fy


#: Level widths: 16 * 3^a (module docstring: neighbouring levels differ by an odd factor).
_WIDTH_CHAIN = tuple(16 * 3**a for a in range(1, 9))


def _level_width(exponent: float, base_width: int) -> int:
    """At least one output texel per lobe width 1/sqrt(n + 1): the first chain width
    >= 2 pi sqrt(n + 1), at most the map's own width."""
    wanted = 2.0 * math.pi * math.sqrt(exponent + 1.0)
    width = next(w for w in _WIDTH_CHAIN if w >= wanted or w == _WIDTH_CHAIN[-1])
    return int(min(width, base_width))


def _samples_for(exponent: float) -> int:
    return 96 if exponent < 64 else 32


def _pyramid(image: np.ndarray) -> list[np.ndarray]:
    """The 2 x 2 box pyramid of the map (level sizes floor(size / 2^l), as GL mip levels)."""
    pyramid = [np.asarray(image, dtype=np.float32)]
    while pyramid[-1].shape[1] > 8 and pyramid[-1].shape[0] > 4:
        pyramid.append(_downsample(pyramid[-1]))
    return pyramid


def _lobe_samples(exponent: float, samples: int, texel0: float, levels: int) -> np.ndarray:
    """(samples, 5): cos(alpha), sin(alpha), cos(phi), sin(phi) and the pyramid level of
    detail of each deterministic stratified lobe sample (cos(alpha) = u^(1/(n+1)), the
    Phong CDF; phi on the golden-ratio sequence; the level whose texel matches the
    sample's solid angle 1 / (K pdf))."""
    golden = (math.sqrt(5.0) - 1.0) / 2.0
    out = np.zeros((samples, 5))
    for k in range(samples):
        u = (k + 0.5) / samples
        cos_a = u ** (1.0 / (exponent + 1.0))
        sin_a = math.sqrt(max(0.0, 1.0 - cos_a * cos_a))
        phi = 2.0 * math.pi * ((k * golden) % 1.0)
        pdf = (exponent + 1.0) / (2.0 * math.pi) * cos_a**exponent
        lod = max(0.0, 0.5 * math.log2(1.0 / (samples * pdf) / texel0) + 0.5)
        out[k] = cos_a, sin_a, math.cos(phi), math.sin(phi), min(lod, levels - 1.0)
    return out


def _texel0(image: np.ndarray) -> float:
    h0, w0 = image.shape[:2]
    return (2.0 * np.pi / w0) * (np.pi / h0)


def _prefilter_compute(image: np.ndarray, exponent: float, width: int, samples: int,
                       pyramid=None) -> np.ndarray:
    height = width // 2
    pyramid = pyramid or _pyramid(image)
    lobe = _lobe_samples(exponent, samples, _texel0(image), len(pyramid))
    r = directions(height, width).astype(np.float32)
    # Orthonormal frame around each output direction r.
    helper = np.where(np.abs(r[..., 1:2]) < 0.999, [0.0, 1.0, 0.0], [1.0, 0.0, 0.0])
    helper = helper.astype(np.float32)
    t1 = np.cross(helper, r)
    t1 /= np.linalg.norm(t1, axis=-1, keepdims=True)
    t2 = np.cross(r, t1)
    acc = np.zeros((height, width, 3), dtype=np.float64)
    progress = _Progress(f"prefiltering environment for Phong exponent {exponent:g}")
    for k, (cos_a, sin_a, cos_p, sin_p, lod) in enumerate(lobe):
        d = float(cos_a) * r + float(sin_a) * (float(cos_p) * t1 + float(sin_p) * t2)
        l0 = int(math.floor(lod))
        frac = lod - l0
        uu, vv = _to_uv(d)
        value = _bilinear(pyramid[l0], uu, vv)
        if frac > 0 and l0 + 1 < len(pyramid):
            value = (1 - frac) * value + frac * _bilinear(pyramid[l0 + 1], uu, vv)
        acc += value
        progress.update((k + 1) / samples)
    progress.done()
    return (acc / samples).astype(np.float32)


def _prefilter_gl(ctx, image: np.ndarray, exponent: float, width: int,
                  samples: int, pyramid: list[np.ndarray] | None = None) -> np.ndarray:
    """:func:`_prefilter_compute` as one fragment-shader pass in the moderngl context
    ``ctx`` (shaders/prefilter_frag.glsl; the pyramid uploaded as the mip chain)."""
    import moderngl
    from gonio_fit.viewer.render import context as gl

    height = width // 2
    pyramid = pyramid or _pyramid(image)
    lobe = _lobe_samples(exponent, samples, _texel0(image), len(pyramid))
    # Only the levels the samples read are uploaded: from the finest one in use (its
    # texture level 0; the levels of detail shifted to match) to the coarsest.
    base = int(math.floor(lobe[:, 4].min()))
    top = min(int(math.ceil(lobe[:, 4].max())), len(pyramid) - 1)
    lobe[:, 4] -= base
    src = gl.mip_texture(ctx, pyramid[base:top + 1])
    src.repeat_x, src.repeat_y = True, False
    target = ctx.texture((width, height), 4, dtype="f4")
    fbo = ctx.framebuffer(color_attachments=[target])
    prog = gl.program(ctx, "fullscreen_vert.glsl", "prefilter_frag.glsl")
    vao = ctx.vertex_array(prog, [])
    try:
        if "u_orthographic" in prog:
            prog["u_orthographic"].value = True
        prog["u_size"].value = (float(width), float(height))
        prog["u_samples"].value = int(samples)
        padded = np.zeros((96, 5), dtype=np.float32)
        padded[:samples] = lobe
        prog["u_lobe"].write(np.ascontiguousarray(padded[:, :4]).tobytes())
        prog["u_lod"].write(np.ascontiguousarray(padded[:, 4]).tobytes())
        prog["u_map"].value = 0
        src.use(0)
        fbo.use()
        fbo.viewport = (0, 0, width, height)
        ctx.disable(moderngl.BLEND | moderngl.DEPTH_TEST | moderngl.CULL_FACE)
        vao.render(moderngl.TRIANGLES, vertices=3)
        data = fbo.read(components=4, dtype="f4")
    finally:
        gl.parking_framebuffer(ctx).use()
        for obj in (vao, fbo, target, src):
            obj.release()
    return np.frombuffer(data, dtype=np.float32).reshape(height, width, 4)[..., :3].copy()


def prefilter(image: np.ndarray, exponent: float, *, use_cache: bool = True,
              ctx=None, image_key: str | None = None,
              pyramid=None) -> np.ndarray:
    """The map convolved with the normalised Phong lobe of ``exponent`` (cached on disk).

    With a moderngl context ``ctx`` the filter runs as a shader pass there (6x faster
    than numpy on llvmpipe at the top level); the two implementations share the cache
    key: they agree to 2e-3 relative on average and 2 % in the worst texel (GL's
    texture filtering precision), tests/test_environment.py. ``image_key``: the image's
    :func:`content_hash` when known (:attr:`Environment.key`), so that the map is
    hashed once per environment, not once per level; ``pyramid``: a function giving its
    :func:`_pyramid` (:attr:`Environment.pyramid`, made once per environment, and only
    when a level is not in the cache), likewise."""
    image = np.asarray(image, dtype=np.float32)
    width = _level_width(float(exponent), image.shape[1])
    samples = _samples_for(float(exponent))
    path = None
    if use_cache:
        image_key = image_key or content_hash(image)[:16]
        key = hashlib.sha256(repr((image_key, _ALGORITHM, float(exponent), width,
                                   samples)).encode()).hexdigest()[:24]
        path = cache_dir() / f"prefilter-{key}.exr"
        if path.exists():
            try:
                return load_image(path)
            except (OSError, ValueError):
                pass
    pyramid = pyramid() if pyramid is not None else None
    if ctx is not None:
        result = _prefilter_gl(ctx, image, float(exponent), width, samples, pyramid)
    else:
        result = _prefilter_compute(image, float(exponent), width, samples, pyramid)
    if path is not None:
        _store(path, result)
    return result


def ladder(exponent: float) -> tuple[int, int, float]:
    """Ladder levels (k_lo, k_hi) bracketing log2(exponent) and the blend weight of k_hi.

    Level k is the map prefiltered with n = 2^k for k <= :data:`LADDER_TOP`, and the
    unfiltered map for k = :data:`MIRROR_LEVEL`.
    """
    x = min(max(math.log2(max(exponent, 1.0)), 0.0), float(MIRROR_LEVEL))
    lo = min(int(math.floor(x)), MIRROR_LEVEL - 1)
    return lo, lo + 1, x - lo


def _odd_ratio(fine: int, coarse: int) -> int | None:
    if coarse <= 0 or fine % coarse:
        return None
    m = fine // coarse
    return m if m % 2 == 1 else None


def _upsample_axis(image: np.ndarray, m: int, axis: int, wrap: bool) -> np.ndarray:
    """Linear interpolation of texel-centred samples onto an m-times finer centred grid
    (m odd: the coarse centres are fine centres), wrapping or clamping at the ends."""
    n = image.shape[axis]
    x = (np.arange(n * m) + 0.5) / m - 0.5  # fine centres in coarse texel units
    i0 = np.floor(x).astype(np.int64)
    f = x - i0
    if wrap:
        a, b = i0 % n, (i0 + 1) % n
    else:
        a, b = np.clip(i0, 0, n - 1), np.clip(i0 + 1, 0, n - 1)
    shape = [1] * image.ndim
    shape[axis] = n * m
    f = f.reshape(shape)
    return np.take(image, a, axis=axis) * (1 - f) + np.take(image, b, axis=axis) * f


def blend_exact(lo: np.ndarray, hi: np.ndarray, mix: float) -> np.ndarray | None:
    """(1 - mix) lo + mix hi on hi's grid, such that bilinear lookups of the result
    equal the blend of bilinear lookups of lo and hi (wrapping in u, clamping in v);
    None when hi's size is not the same odd multiple of lo's in both directions."""
    m = _odd_ratio(hi.shape[1], lo.shape[1])
    if m is None or _odd_ratio(hi.shape[0], lo.shape[0]) != m:
        return None
    fine = np.asarray(lo, dtype=np.float64)
    if m > 1:
        fine = _upsample_axis(_upsample_axis(fine, m, 1, True), m, 0, False)
    return ((1.0 - mix) * fine + mix * np.asarray(hi, dtype=np.float64)).astype(np.float32)


class Environment:
    """A source map plus its prefiltered ladder levels, made on demand and kept in memory."""

    def __init__(self, image: np.ndarray, name: str = "environment",
                 key: str | None = None) -> None:
        """``key``: what names the map in the cache (default: its :func:`content_hash`)."""
        self.image = np.ascontiguousarray(image, dtype=np.float32)
        self.name = name
        self.key = key or content_hash(self.image)[:16]
        self._levels: dict[int, np.ndarray] = {}
        self._pyramid: list[np.ndarray] | None = None

    @property
    def pyramid(self) -> list[np.ndarray]:
        """The map's box pyramid (:func:`_pyramid`), made once for all its levels."""
        if self._pyramid is None:
            self._pyramid = _pyramid(self.image)
        return self._pyramid

    @classmethod
    def from_spec(cls, spec: str | os.PathLike) -> Environment:
        """``"booth"`` (the procedural default) or a path to an .hdr/.exr equirect map."""
        if str(spec) == "booth":
            return cls(booth(), "booth", key=f"booth-{booth_key()}")
        return cls(load_image(spec), os.fspath(spec))

    @classmethod
    def constant(cls, value: float, width: int = 64) -> Environment:
        """A uniform map (white furnace when value = 1)."""
        return cls(np.full((width // 2, width, 3), value, dtype=np.float32), f"constant {value}")

    def blend(self, exponent: float, *,
              ctx=None) -> tuple[np.ndarray | None, tuple[int, int, float]]:
        """The one map for ``exponent`` (a level, or its two levels blended exactly,
        :func:`blend_exact`) and the ladder position; the map is None when the two
        levels do not share a grid (the renderer then reads both). ``ctx``: as in
        :meth:`level`."""
        k_lo, k_hi, mix = ladder(exponent)
        if mix <= 0.0:
            return self.level(k_lo, ctx=ctx), (k_lo, k_hi, mix)
        if mix >= 1.0:
            return self.level(k_hi, ctx=ctx), (k_lo, k_hi, mix)
        lo, hi = self.level(k_lo, ctx=ctx), self.level(k_hi, ctx=ctx)
        return blend_exact(lo, hi, mix), (k_lo, k_hi, mix)

    def make_ladder(self, *, workers: int = 2, use_cache: bool = True, ctx=None) -> None:
        """Make every ladder level now (each read from the disk cache when there, else
        prefiltered and written there), so that no later gloss change waits for a
        prefilter: once per environment, e.g. from a worker thread while a window
        opens (numpy releases the GIL in the filtering, so ``workers`` levels run at
        once). The costly levels (largest width) start first. With a moderngl context
        ``ctx`` the levels are prefiltered there instead, one after another in the
        calling thread (the context's), about 6x faster than numpy on llvmpipe."""
        from concurrent.futures import ThreadPoolExecutor

        todo = sorted((k for k in range(MIRROR_LEVEL) if k not in self._levels),
                      key=lambda k: -_level_width(float(2**k), self.image.shape[1]))
        if ctx is not None:
            for k in todo:
                self.level(k, use_cache=use_cache, ctx=ctx)
            return
        with ThreadPoolExecutor(max_workers=max(1, int(workers))) as pool:
            made = list(pool.map(
                lambda k: prefilter(self.image, float(2**k), use_cache=use_cache,
                                    image_key=self.key, pyramid=lambda: self.pyramid),
                todo))
        self._levels.update(zip(todo, made, strict=True))

    def level(self, k: int, *, use_cache: bool = True, ctx=None) -> np.ndarray:
        """Ladder level k (see :func:`ladder`); a level not in memory nor on disk is
        prefiltered in the moderngl context ``ctx`` when given (:func:`prefilter`)."""
        if k not in self._levels:
            if k >= MIRROR_LEVEL:
                self._levels[k] = self.image
            else:
                self._levels[k] = prefilter(self.image, float(2**k), use_cache=use_cache,
                                             ctx=ctx, image_key=self.key,
                                             pyramid=lambda: self.pyramid)
        return self._levels[k]
