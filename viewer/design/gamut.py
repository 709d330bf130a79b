"""The one gamut test of the viewer: warning, wheel and palette all ask this module.

The test itself is :func:`gonio_fit.colorimetry.in_display_gamut` (the project's one
colour path). Until the colour helper's function lands in this branch, a thin
local fallback with the same name and signature stands in (CIELAB of the data's
white -> linear display RGB by :func:`gonio_fit.colorimetry.lab_to_display_linear`,
inside when every component is in [0, 1] within a 0.1 % rounding margin); delete
it when ``in_display_gamut`` is there.
"""

from __future__ import annotations

import numpy as np

try:
    from gonio_fit.colorimetry import in_display_gamut
except ImportError:  # the colour helper's function has not landed yet: fallback
    _TOLERANCE = 1e-3

    def in_display_gamut(lab, illuminant: str = "D65", observer: str = "10",
                         display: str = "srgb") -> np.ndarray:
        """Whether each CIELAB colour is displayable (linear RGB in [0, 1])."""
        from gonio_fit.colorimetry import lab_to_display_linear

        rgb = np.asarray(lab_to_display_linear(np.asarray(lab, float), illuminant, observer,
                                               display))
        return np.all((rgb >= -_TOLERANCE) & (rgb <= 1.0 + _TOLERANCE), axis=-1)


__all__ = ["GAMUT_ANGLES_DEG", "in_display_gamut", "outside_angles"]

#: Angles at which a design is checked against the display gamut (the rendered range).
GAMUT_ANGLES_DEG = np.linspace(0.0, 110.0, 23)


def outside_angles(curve_lab: np.ndarray, illuminant: str, observer: str,
                   display: str = "srgb") -> np.ndarray:
    """The entries of :data:`GAMUT_ANGLES_DEG` whose colour (``curve_lab`` (23, 3))
    the display cannot show."""
    inside = np.asarray(in_display_gamut(curve_lab, illuminant, observer, display), bool)
    return GAMUT_ANGLES_DEG[~inside]
