"""The environment-lit subsurface maps of a Variations grid, baked on the CPU for all tiles at once.

``shaders/envmap_frag.glsl`` bakes one map per design in a GL pass of its own (a 32²
map fits one llvmpipe bin: one thread, a pass per tile). The maps are linear in the
design's colour table: per texel (direction d) and light k the shader reads the table
at the fractional index x_dk = sqrt((1 - d . L_k) / 2) (size - 1), so

    G(d)[c, a] = sum over k with N0(d) . L_k > 0 of c_c(x_dk) E_kc L_ka
               = sum over i of table[i, c] B_c[(d, a), i],

with B_c (texels x 3 rows, size columns) the lights' interpolation weights times E_kc
L_ka, which depend on the lights, the map's frame and size only. :class:`TileMapBaker`
builds B once per (lights, frame, size, table size) and bakes a grid's maps with a
matrix product per colour channel (in row blocks, see :data:`_SERIAL_PRODUCT`); the
irradiance map and N0's irradiance (the alpha channels' denominator) do not depend on
the design. The same texels as the shader's (octahedral, texel centres), so the
textures hold what ``envmap_frag.glsl`` writes, to float rounding (tested).
"""

from __future__ import annotations

import numpy as np
from gonio_fit.viewer.render.envmap import oct_decode

__all__ = ["TileMapBaker"]

#: The largest m n k of a matrix product OpenBLAS computes on the calling thread
#: (SMP_THRESHOLD_MIN x GEMM_MULTITHREAD_THRESHOLD). The bake's product is split into
#: row blocks below it: OpenBLAS's worker threads spin for a while after a product and
#: would hold the cores llvmpipe's rasterizer threads need right after (measured: 5
#: against 24 ms CPU for a 13-tile grid on the loaded 2-core machine).
_SERIAL_PRODUCT = 1 << 18
#: B's rows are padded to a multiple of this (the largest row block).
_ROW_BLOCK = 1024


class TileMapBaker:
    """Bakes the four map textures' contents (``envmap_frag.glsl``'s f_gx, f_gy, f_gz,
    f_irradiance) for many colour tables at once."""

    def __init__(self, directions: np.ndarray, rgb: np.ndarray, frame: np.ndarray, size: int,
                 lut_size: int) -> None:
        size, n = int(size), int(lut_size)
        lights = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
        e = np.asarray(rgb, dtype=np.float64).reshape(-1, 3)
        frame = np.asarray(frame, dtype=np.float64).reshape(3, 3)
        centre = (np.arange(size) + 0.5) / size
        uv = np.stack(np.meshgrid(centre, centre, indexing="xy"), axis=-1).reshape(-1, 2)
        d = oct_decode(uv) @ frame.T  # texel (row y, column x) -> world direction
        h = d + frame[:, 2]
        hh = np.sum(h * h, axis=-1, keepdims=True)
        n0 = np.where(hh > 1e-8, h / np.sqrt(np.maximum(hh, 1e-300)), d)
        cos_d = d @ lights.T  # (T, K)
        cos_n0 = n0 @ lights.T
        above = cos_n0 > 0.0
        self.size, self.lut_size = size, n
        self.n0 = n0
        self._irradiance = np.ones((d.shape[0], 4), dtype=np.float32)
        self._irradiance[:, :3] = np.maximum(cos_d, 0.0) @ e
        self.irradiance_n0 = np.where(above, cos_n0, 0.0) @ e
        x = np.sqrt(np.clip(0.5 - 0.5 * cos_d, 0.0, 1.0)) * (n - 1)
        i = np.minimum(x.astype(np.int64), n - 2)
        f = x - i
        texels = d.shape[0]
        t_idx, k_idx = np.nonzero(above)  # the (texel, light) pairs the bake sums
        rows = (t_idx[:, None] * 3 + np.arange(3)).ravel()  # row t * 3 + a of B_c
        cell = rows * n + np.repeat(i[t_idx, k_idx], 3)
        cell = np.concatenate([cell, cell + 1])  # the two table entries each pair reads
        f0 = np.repeat(f[t_idx, k_idx], 3)
        cells = texels * 3 * n
        padded = -(-texels * 3 // _ROW_BLOCK) * _ROW_BLOCK  # rows: a multiple of the block
        self._b = np.zeros((3, padded, n), dtype=np.float32)
        for c in range(3):
            w = (e[k_idx, c][:, None] * lights[k_idx]).ravel()  # E_kc L_ka
            weights = np.concatenate([w * (1.0 - f0), w * f0])
            self._b[c, :texels * 3] = np.bincount(cell, weights=weights,
                                                  minlength=cells).reshape(texels * 3, n)

    def bake(self, tables: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(maps (D, 3, size, size, 4) float32: f_gx, f_gy, f_gz of each of the D tables
        (D, lut_size, 3), irradiance (size, size, 4) float32, shared by all)."""
        tables = np.asarray(tables, dtype=np.float32).reshape(-1, self.lut_size, 3)
        count, texels = tables.shape[0], self.n0.shape[0]
        # [c, t * 3 + a, design], in row blocks whose products stay on this thread
        block = 1 << max(0, min(_ROW_BLOCK.bit_length() - 1,
                                (_SERIAL_PRODUCT // (count * self.lut_size)).bit_length() - 1))
        rows = self._b.shape[1]
        g = np.matmul(self._b.reshape(3, rows // block, block, self.lut_size),
                      tables.transpose(2, 1, 0)[:, None]).reshape(3, rows, count)
        g = g[:, :texels * 3].reshape(3, texels, 3, count)
        n0 = self.n0.astype(np.float32)
        colour = (g[:, :, 0] * n0[:, 0, None] + g[:, :, 1] * n0[:, 1, None]
                  + g[:, :, 2] * n0[:, 2, None])  # [c, t, design]
        colour /= np.maximum(self.irradiance_n0, 1e-12).T[:, :, None].astype(np.float32)
        maps = np.empty((count, 3, texels, 4), dtype=np.float32)
        maps[..., :3] = g.transpose(3, 2, 1, 0)  # f_g<a>.rgb = G[c, a] over c
        maps[..., 3] = colour.transpose(2, 0, 1)  # f_g<a>.a = colour[a]
        side = self.size
        return maps.reshape(count, 3, side, side, 4), self._irradiance.reshape(side, side, 4)
