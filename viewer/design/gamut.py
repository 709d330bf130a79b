"""The one gamut test of the viewer: warning, wheel and palette all ask this module.

The test itself is :func:`gonio_fit.colorimetry.in_display_gamut` (the project's one
colour path); this module fixes the angles it is asked at.
"""

from __future__ import annotations

import numpy as np

from gonio_fit.colorimetry import in_display_gamut

__all__ = ["GAMUT_ANGLES_DEG", "in_display_gamut", "outside_angles"]

#: Angles at which a design is checked against the display gamut (the rendered range).
GAMUT_ANGLES_DEG = np.linspace(0.0, 110.0, 23)


def outside_angles(curve_lab: np.ndarray, illuminant: str, observer: str,
                   display: str = "srgb") -> np.ndarray:
    """The entries of :data:`GAMUT_ANGLES_DEG` whose colour (``curve_lab`` (23, 3))
    the display cannot show."""
    inside = np.asarray(in_display_gamut(curve_lab, illuminant, observer, display), bool)
    return GAMUT_ANGLES_DEG[~inside]
