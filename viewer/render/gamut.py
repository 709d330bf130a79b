"""Gamut mapping of displayed pixels: reduce chroma at constant CIELAB lightness and hue.

A pixel whose linear display RGB has a negative component (or a component above 1
while its luminance Y is at most 1) is outside the display's gamut. Clipping each
channel would change its hue and lightness (the crease on the colour-shift panel);
instead the colour moves towards the neutral axis in CIELAB relative to the display
white, keeping L* and h_ab, to the gamut boundary (bisection on the chroma scale).
Colours brighter than the white (highlights, Y > 1) are left to the tone map.

The shader twin is ``gamut_map`` in ``shaders/display.glsl`` (tested against
:func:`map_to_gamut`). The Lab here is the display's own (white RGB (1, 1, 1)), not
the data's: it is the space the pixels are shown in.
"""

from __future__ import annotations

import functools

import numpy as np

from gonio_fit import colorimetry as colour

__all__ = ["display_white_xyz", "map_to_gamut", "outside_gamut", "rgb_to_xyz_matrix"]

#: Tolerance of the gamut test (the shader uses the same).
TOLERANCE = 1e-5


@functools.lru_cache(maxsize=8)
def _rgb_to_xyz(display: str) -> np.ndarray:
    # D65/2° has the display white's chromaticity, so the adaptation in the matrix is 1.
    m = np.linalg.inv(colour.display_matrix("D65", "2", display))
    m.setflags(write=False)
    return m


def rgb_to_xyz_matrix(display: str = "srgb") -> np.ndarray:
    """Linear display RGB -> XYZ (3, 3), white RGB (1, 1, 1) at Y = 1."""
    return np.array(_rgb_to_xyz(display))


def display_white_xyz(display: str = "srgb") -> np.ndarray:
    return rgb_to_xyz_matrix(display) @ np.ones(3)


def outside_gamut(rgb: np.ndarray, display: str = "srgb") -> np.ndarray:
    """(...) bool: a negative component, or one above 1 at luminance Y <= 1."""
    rgb = np.asarray(rgb, dtype=np.float64)
    y = rgb @ rgb_to_xyz_matrix(display)[1]
    top = np.where(y <= 1.0, 1.0 + TOLERANCE, np.inf)
    return (rgb.min(axis=-1) < -TOLERANCE) | (rgb.max(axis=-1) > top)


def map_to_gamut(rgb: np.ndarray, display: str = "srgb", steps: int = 40) -> np.ndarray:
    """(..., 3) the colours moved into the gamut at constant L* and h_ab (module docstring)."""
    rgb = np.asarray(rgb, dtype=np.float64)
    m = rgb_to_xyz_matrix(display)
    white = display_white_xyz(display)
    out = rgb.copy()
    bad = outside_gamut(rgb, display)
    if not np.any(bad):
        return out
    y = rgb[bad] @ m[1]
    top = np.where(y <= 1.0, 1.0 + TOLERANCE, np.inf)[:, None]
    lab = np.asarray(colour.xyz_to_lab(rgb[bad] @ m.T, white))
    m_inv = np.linalg.inv(m)
    lo, hi = np.zeros(len(lab)), np.ones(len(lab))
    for _ in range(int(steps)):
        mid = 0.5 * (lo + hi)
        scale = np.stack([np.ones_like(mid), mid, mid], -1)
        trial = np.asarray(colour.lab_to_xyz(lab * scale, white)) @ m_inv.T
        fails = (trial.min(axis=-1) < -TOLERANCE) | np.any(trial > top, axis=-1)
        hi = np.where(fails, mid, hi)
        lo = np.where(fails, lo, mid)
    scaled = lab * np.stack([np.ones_like(lo), lo, lo], -1)
    mapped = np.asarray(colour.lab_to_xyz(scaled, white)) @ m_inv.T
    mapped = np.where((y <= 0.0)[:, None], 0.0, np.clip(mapped, 0.0, top))
    out[bad] = mapped
    return out
