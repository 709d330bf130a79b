"""The paper's palette bar (Shimizu, Meyer & Wingard section 5.6), drawn on the CPU."""

from __future__ import annotations

import math

import numpy as np
from gonio_fit.viewer.render.lut import curve_lab

from gonio_fit import colorimetry as colour

__all__ = ["STRIP_BORDER_FRACTION", "strip_image"]

#: Height of the gloss frame above and below the palette bar, as a fraction of the height.
STRIP_BORDER_FRACTION = 0.08


def strip_image(
    control_points: np.ndarray,
    gloss_gu: float,
    width: int,
    height: int,
    strip_max_deg: float = 110.0,
    illuminant: str = "D65",
    observer: str = "10",
    display: str = "srgb",
) -> np.ndarray:
    """The palette bar as (H, W, 3) uint8.

    Column x shows the subsurface colour at theta = strip_max * (x + 0.5) / W,
    converted to linear display RGB, clipped to [0, 1] and sRGB-encoded (no tone
    map: a colorimetric swatch). A frame of ``floor(0.08 H)`` rows (at least one when
    H >= 10, never more than 10 % of H) above and below the bar shows the gloss as
    its grey level, round(255 * GU / 100) with GU clipped to 0..100; the left and
    right edges carry no frame, so every column keeps its angle.
    """
    width, height = int(width), int(height)
    if width < 1 or height < 1:
        raise ValueError(f"strip size must be positive, not {width}x{height}")
    if not (strip_max_deg > 0 and math.isfinite(strip_max_deg)):
        raise ValueError(f"strip maximum angle must be > 0, not {strip_max_deg}")
    theta = strip_max_deg * (np.arange(width) + 0.5) / width
    lab = curve_lab(theta, control_points)
    rgb = np.asarray(colour.lab_to_display_linear(lab, illuminant, observer, display))
    row = np.round(np.asarray(colour.srgb_encode(rgb)) * 255.0).astype(np.uint8)
    img = np.repeat(row[None, :, :], height, axis=0)
    border = max(1, int(STRIP_BORDER_FRACTION * height)) if height >= 10 else 0
    if border:
        grey = np.uint8(round(255.0 * min(max(float(gloss_gu), 0.0), 100.0) / 100.0))
        img[:border] = grey
        img[height - border :] = grey
    return img
