"""Physical plausibility of a fitted curve: object-colour solid, L* >= 0, display gamuts.

Whether the colour at each check angle lies inside the object-colour solid
(Rösch-MacAdam: every XYZ a reflectance factor within [0, 1] can give) for the
data's illuminant and observer (:func:`gonio_fit.colorimetry.inside_object_colour_solid`).
Angles from 25° to 110° count; a colour outside the solid there fails.
Near-specular angles (< 25°) may legitimately lie outside (gloss and flake sparkle
give reflectance factors above 1): reported, not failed. Also: L* >= 0 everywhere
on the curve (the clamped quadratic is monotone between face and flop, so
min L* = min(face, flop)), and the share of check angles whose colour is inside
the sRGB and Display P3 gamuts (:func:`gonio_fit.colorimetry.in_display_gamut`;
informational).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from gonio_fit.colorimetry import in_display_gamut, inside_object_colour_solid
from gonio_fit.io.document import Sample

__all__ = ["CHECK_ANGLE_STEP_DEG", "PLAUSIBLE_RANGE_DEG", "Plausibility", "check_angles",
           "plausibility"]

#: Aspecular angles where a colour must lie inside the object-colour solid.
PLAUSIBLE_RANGE_DEG = (25.0, 110.0)
#: Check angles: every 5° from 15° to 110°, plus the sample's instrument angles.
CHECK_ANGLE_STEP_DEG = 5.0


def check_angles(sample: Sample) -> np.ndarray:
    grid = np.arange(15.0, PLAUSIBLE_RANGE_DEG[1] + 1e-9, CHECK_ANGLE_STEP_DEG)
    own = [a for a in sample.angles_deg if a >= 0]
    return np.unique(np.concatenate([grid, np.asarray(own, float)]))


@dataclasses.dataclass(frozen=True)
class Plausibility:
    angles_deg: np.ndarray
    inside_solid: np.ndarray  # bool per angle; all False when status != "ok"
    counts: np.ndarray  # bool per angle: inside PLAUSIBLE_RANGE_DEG
    solid_status: str  # "ok" or why the solid could not be built
    L_min: float
    in_srgb: np.ndarray
    in_display_p3: np.ndarray

    @property
    def outside_counted(self) -> np.ndarray:
        return self.angles_deg[self.counts & ~self.inside_solid]

    @property
    def outside_near_specular(self) -> np.ndarray:
        return self.angles_deg[~self.counts & ~self.inside_solid]

    def to_json(self) -> list[dict]:
        return [
            {"angle_deg": float(a), "inside": bool(i) if self.solid_status == "ok" else None,
             "counts": bool(c)}
            for a, i, c in zip(self.angles_deg, self.inside_solid, self.counts, strict=True)
        ]

    def gamut_json(self) -> dict:
        return {
            "angles_deg": [float(a) for a in self.angles_deg],
            "srgb_coverage": float(np.mean(self.in_srgb)),
            "display_p3_coverage": float(np.mean(self.in_display_p3)),
            "outside_srgb_deg": [float(a) for a in self.angles_deg[~self.in_srgb]],
            "outside_display_p3_deg": [float(a) for a in self.angles_deg[~self.in_display_p3]],
        }


def plausibility(sample: Sample) -> Plausibility:
    angles = check_angles(sample)
    lab = sample.evaluate(angles)
    counts = (angles >= PLAUSIBLE_RANGE_DEG[0]) & (angles <= PLAUSIBLE_RANGE_DEG[1])
    try:
        inside = inside_object_colour_solid(lab, sample.illuminant, sample.observer)
        status = "ok"
        srgb = in_display_gamut(lab, sample.illuminant, sample.observer, "srgb")
        p3 = in_display_gamut(lab, sample.illuminant, sample.observer, "p3")
    except ValueError as exc:
        inside = np.zeros(len(angles), bool)
        status = str(exc)
        srgb = p3 = np.zeros(len(angles), bool)
    L = sample.channels["L"]
    # y = flop + (face - flop)(1 - t/tc)^2 is monotone on [0, tc] and constant after.
    L_min = float(L.flop) if L.theta_c_deg <= 0 else float(min(L.face, L.flop))
    return Plausibility(angles, inside, counts, status, L_min, srgb, p3)
