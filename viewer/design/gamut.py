"""The one gamut test of the viewer: warning, wheel and palette all ask this module.

The test itself is :func:`gonio_fit.colorimetry.in_display_gamut` (the project's one
colour path); this module fixes the angles it is asked at.
"""

from __future__ import annotations

import numpy as np

from gonio_fit.colorimetry import in_display_gamut

__all__ = ["GAMUT_ANGLES_DEG", "in_display_gamut", "outside_angles", "wheel_rgb"]

#: Angles at which a design is checked against the display gamut (the rendered range).
GAMUT_ANGLES_DEG = np.linspace(0.0, 110.0, 23)


def outside_angles(curve_lab: np.ndarray, illuminant: str, observer: str,
                   display: str = "srgb") -> np.ndarray:
    """The entries of :data:`GAMUT_ANGLES_DEG` whose colour (``curve_lab`` (23, 3))
    the display cannot show."""
    inside = np.asarray(in_display_gamut(curve_lab, illuminant, observer, display), bool)
    return GAMUT_ANGLES_DEG[~inside]


def wheel_rgb(L: float, extent: float, size: int = 96, illuminant: str = "D65",
              observer: str = "10") -> np.ndarray:
    """The a*-b* plane at lightness ``L`` as an (size, size, 3) uint8 image.

    Index [i, j] is a* = -extent + (i + 0.5) * 2 extent / size (first axis, as
    pyqtgraph's ImageItem reads it) and b* likewise along j. Colours outside the
    display gamut (the one test, the same the design's warning uses) are dimmed so
    the wheel shows where the gamut ends.
    """
    from gonio_fit.colorimetry import lab_to_display_linear, srgb_encode

    c = -extent + (np.arange(size) + 0.5) * (2 * extent / size)
    a, b = np.meshgrid(c, c, indexing="ij")
    lab = np.stack([np.full_like(a, L), a, b], axis=-1)
    lin = np.asarray(lab_to_display_linear(lab, illuminant, observer))
    inside = np.asarray(in_display_gamut(lab, illuminant, observer), bool)
    rgb = np.asarray(srgb_encode(np.clip(lin, 0.0, 1.0)))
    rgb = np.where(inside[..., None], rgb, 0.35 * rgb + 0.65 * 0.5)
    return np.asarray(np.round(rgb * 255), dtype=np.uint8)
