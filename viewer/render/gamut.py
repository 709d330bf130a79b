"""Gamut mapping of displayed pixels: :func:`gonio_fit.colorimetry.gamut_map` applied per pixel.

The one definition of the mapping is :func:`gonio_fit.colorimetry.gamut_map` (chroma
reduced at constant L* and h_ab in the data's CIELAB until the colour is inside
:func:`gonio_fit.colorimetry.in_display_gamut`). A pixel is linear display RGB, so the
renderer takes it to the data's Lab (:func:`gonio_fit.colorimetry.linear_to_lab` with
the design's illuminant and observer), maps it and takes it back:

- a pixel at or below the display white's luminance (Y <= 1) that is outside the
  gamut is the mapped colour;
- a highlight (Y > 1; no colour that bright is inside the gamut) is mapped with its
  brightness factored out: x = m (x / m) with m its largest component, x / m mapped
  (only a negative component can put it outside) and scaled back by m, for the tone
  map to compress. Scaling XYZ keeps the CIELAB hue angle (a*, b* scale together),
  so highlights keep their hue too.

The shader twin is ``gamut_map`` in ``shaders/display.glsl`` (the same test, tolerance
and bisection on the chroma scale, in float32 and 14 halvings); :func:`map_pixels` is
its CPU reference, tested against the shader through the rendered colour-shift panel.
"""

from __future__ import annotations

import numpy as np

from gonio_fit import colorimetry as colour

__all__ = ["display_white_xyz", "map_pixels", "mapped_pixels", "rgb_to_xyz_matrix"]


def rgb_to_xyz_matrix(illuminant: str = "D65", observer: str = "10",
                      display: str = "srgb") -> np.ndarray:
    """Linear display RGB -> XYZ of the data's white (Y = 1): the inverse of
    :func:`gonio_fit.colorimetry.display_matrix` (the shader's ``u_rgb_to_xyz``)."""
    return np.linalg.inv(colour.display_matrix(illuminant, observer, display))


def display_white_xyz(illuminant: str = "D65", observer: str = "10",
                      display: str = "srgb") -> np.ndarray:
    """XYZ of display RGB (1, 1, 1): the data's white (the Lab white the pixels use)."""
    return rgb_to_xyz_matrix(illuminant, observer, display) @ np.ones(3)


def _luminance(rgb, illuminant, observer, display):
    m = rgb_to_xyz_matrix(illuminant, observer, display)
    return rgb @ m[1] / display_white_xyz(illuminant, observer, display)[1]


def mapped_pixels(rgb: np.ndarray, illuminant: str = "D65", observer: str = "10",
                  display: str = "srgb") -> np.ndarray:
    """(...) bool: the pixels :func:`map_pixels` moves (the ``G`` overlay's pixels)."""
    rgb = np.asarray(rgb, dtype=np.float64)
    bright = _luminance(rgb, illuminant, observer, display) > 1.0
    scaled = np.where(bright[..., None], rgb / np.maximum(rgb.max(axis=-1), 1e-30)[..., None],
                      rgb)
    lab = colour.linear_to_lab(scaled, illuminant, observer, display)
    inside = np.asarray(colour.in_display_gamut(lab, illuminant, observer, display))
    return ~inside & (_luminance(rgb, illuminant, observer, display) > 0.0)


def map_pixels(rgb: np.ndarray, illuminant: str = "D65", observer: str = "10",
               display: str = "srgb") -> np.ndarray:
    """(..., 3) linear display RGB brought into the gamut (module docstring)."""
    rgb = np.asarray(rgb, dtype=np.float64)
    out = rgb.copy()
    move = mapped_pixels(rgb, illuminant, observer, display)
    out[(_luminance(rgb, illuminant, observer, display) <= 0.0)] = 0.0
    if not np.any(move):
        return out
    x = rgb[move]
    bright = _luminance(x, illuminant, observer, display) > 1.0
    m = np.where(bright, x.max(axis=-1), 1.0)[:, None]
    lab = colour.linear_to_lab(x / m, illuminant, observer, display)
    mapped = colour.lab_to_display_linear(colour.gamut_map(lab, illuminant, observer, display),
                                          illuminant, observer, display)
    out[move] = m * np.asarray(mapped)
    return out
