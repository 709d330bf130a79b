"""Metallic sparkle: the procedural flake layer's parameters, per paint type and from measurements.

Flakes are drawn by the scene shader (``flake_glint`` in ``shaders/scene_frag.glsl``):
one candidate flake per cubic cell of side 1 / ``cells_per_unit`` in object space,
present with probability ``density``, a disc of radius ``size`` cells, its normal
tilted from the surface normal by up to ``spread_deg``; a flake mirrors the
environment and the key light along its own normal with reflectance ``intensity``.
Everything is fixed in object space (a hash of the cell), so the sparkle does not
change from frame to frame at rest and moves with the object.

Defaults by paint type, told from the curve: a solid's colour does not change
with angle (face and flop lightness within :data:`SOLID_TRAVEL_L` of each other),
so it has no flakes; other paints get the metallic defaults. Measured texture
values (BYK-mac sparkle grade/intensity/area and graininess, read into
``Sample.extra["texture"]``) override them: sparkle area (S_a, percent of the
image covered by sparkle spots, about 0..60) sets the density, sparkle intensity
(S_i, about 0..20) the flake reflectance, graininess (G, about 0..12) the flake size.
These maps are plausible scalings chosen here, not a fitted model of the instrument.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

import numpy as np

__all__ = ["METALLIC", "NO_FLAKES", "SOLID_TRAVEL_L", "Flakes", "flakes_for"]


@dataclasses.dataclass(frozen=True)
class Flakes:
    """Flake layer parameters (``intensity`` 0 switches the layer off)."""

    cells_per_unit: float = 160.0
    density: float = 0.35
    size: float = 0.32
    spread_deg: float = 14.0
    intensity: float = 0.0

    @property
    def on(self) -> bool:
        return self.intensity > 0.0 and self.density > 0.0

    def validated(self) -> Flakes:
        if not (self.cells_per_unit > 0 and math.isfinite(self.cells_per_unit)):
            raise ValueError(f"flake cells per unit must be > 0, not {self.cells_per_unit}")
        if not (0.0 <= self.density <= 1.0):
            raise ValueError(f"flake density must be in [0, 1], not {self.density}")
        if not (0.0 < self.size <= 0.5):
            raise ValueError(f"flake size must be in (0, 0.5] cells, not {self.size}")
        if not (0.0 <= self.spread_deg < 90.0):
            raise ValueError(f"flake spread must be in [0, 90) degrees, not {self.spread_deg}")
        if not (self.intensity >= 0.0 and math.isfinite(self.intensity)):
            raise ValueError(f"flake intensity must be >= 0, not {self.intensity}")
        return self


NO_FLAKES = Flakes(intensity=0.0)
METALLIC = Flakes(intensity=0.06)
#: |L*(face) - L*(flop)| below this: a solid colour (no flop, no flakes).
SOLID_TRAVEL_L = 5.0


def _texture_values(texture: Mapping | None) -> dict[str, float]:
    """The measured values of the first geometry that has any ('all' first)."""
    if not texture:
        return {}
    keys = sorted(texture, key=lambda k: (k != "all", str(k)))
    for k in keys:
        values = texture[k]
        if isinstance(values, Mapping):
            out = {n: float(v) for n, v in values.items()
                   if isinstance(v, int | float) and math.isfinite(float(v))}
            if out:
                return out
    return {}


def flakes_for(control_points: np.ndarray, texture: Mapping | None = None) -> Flakes:
    """The flake layer for a design: off for a solid, the metallic defaults otherwise,
    driven by measured sparkle values when ``texture`` (``Sample.extra["texture"]``) has them."""
    cp = np.asarray(control_points, dtype=np.float64).reshape(3, 3)
    measured = _texture_values(texture)
    if not measured and abs(cp[0, 0] - cp[0, 1]) < SOLID_TRAVEL_L:
        return NO_FLAKES
    changes = {}
    if "sparkle_area" in measured:
        changes["density"] = min(1.0, max(0.0, measured["sparkle_area"] / 60.0))
    if "sparkle_intensity" in measured:
        changes["intensity"] = max(0.0, 0.012 * measured["sparkle_intensity"])
    elif "sparkle_grade" in measured:
        changes["intensity"] = max(0.0, 0.006 * measured["sparkle_grade"])
    if "graininess" in measured:
        changes["size"] = min(0.5, max(0.12, 0.12 + 0.03 * measured["graininess"]))
    return dataclasses.replace(METALLIC, **changes).validated()
