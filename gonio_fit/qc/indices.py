"""Metallic indices: the X-Rite/DuPont flop index, travel, face/flop chroma and hue.

The flop index (X-Rite, *A Guide to Understanding Color Communication* and the
MA-series instrument documentation; DuPont's "flop index")::

    FI = 2.69 (L*15 - L*110)^1.11 / (L*45)^0.86

with L* read off the fitted L* curve at 15, 45 and 110 degrees aspecular. A solid
colour gives FI ~ 0, a strong silver metallic 15 or more. Two cases are outside the
published formula and are stated here:

- ``L*15 < L*110`` ("reverse flop": brighter towards the flop), where the power of
  a negative number is not real. The formula is continued with its sign,
  ``FI = -2.69 |L*15 - L*110|^1.11 / (L*45)^0.86``, status ``"reverse_flop"``.
- ``L*45 <= 0``: the denominator is zero or undefined. FI is NaN (JSON ``null``),
  status ``"undefined"``.

Also the travel θc of each channel and the CIE 1976 chroma C*ab and hue angle h_ab
(:func:`gonio_fit.colorimetry.chroma_hue`) of the face (θ = 0) and flop control points.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from gonio_fit.colorimetry import chroma_hue
from gonio_fit.io.document import CHANNELS, Sample

__all__ = ["FLOP_ANGLES_DEG", "MetallicIndices", "flop_index", "json_float", "metallic_indices"]

FLOP_ANGLES_DEG = (15.0, 45.0, 110.0)


def json_float(x: float) -> float | None:
    """``x``, or ``None`` (JSON null) when not finite."""
    return None if not math.isfinite(x) else float(x)


def flop_index(L15, L45, L110) -> tuple[np.ndarray, np.ndarray]:
    """X-Rite/DuPont flop index FI = 2.69 (L*15 - L*110)^1.11 / (L*45)^0.86.

    Returns ``(value, status)`` arrays; status ``"ok"``, ``"reverse_flop"``
    (L*15 < L*110: the formula continued with its sign) or ``"undefined"``
    (L*45 <= 0: value NaN). See the module docstring.
    """
    L15, L45, L110 = (np.asarray(x, float) for x in (L15, L45, L110))
    diff = L15 - L110
    defined = L45 > 0
    safe45 = np.where(defined, L45, 1.0)
    value = np.sign(diff) * 2.69 * np.abs(diff) ** 1.11 / safe45**0.86
    value = np.where(defined, value, np.nan)
    status = np.where(~defined, "undefined", np.where(diff < 0, "reverse_flop", "ok"))
    return value, status


@dataclasses.dataclass(frozen=True)
class MetallicIndices:
    flop_index: float  # NaN when undefined
    flop_index_status: str
    L15: float
    L45: float
    L110: float
    travel_deg: dict[str, float]
    face: dict[str, float]  # L, C, h
    flop: dict[str, float]

    def to_json(self) -> dict:
        return {
            "flop_index": json_float(self.flop_index),
            "flop_index_status": self.flop_index_status,
            "L15": self.L15, "L45": self.L45, "L110": self.L110,
            "travel_deg": self.travel_deg, "face": self.face, "flop": self.flop,
        }


def metallic_indices(sample: Sample) -> MetallicIndices:
    """Flop index from the fitted L* curve, travel per channel, face/flop chroma and hue."""
    L15, L45, L110 = (float(v) for v in sample.evaluate(np.array(FLOP_ANGLES_DEG))[:, 0])
    fi, status = flop_index(L15, L45, L110)
    cp = sample.control_points()
    out = {}
    for key, col in (("face", 0), ("flop", 1)):
        lab = cp[:, col]
        C, h = chroma_hue(lab)
        out[key] = {"L": float(lab[0]), "C": float(C), "h": float(h)}
    return MetallicIndices(
        flop_index=float(fi), flop_index_status=str(status), L15=L15, L45=L45, L110=L110,
        travel_deg={c: float(sample.channels[c].theta_c_deg) for c in CHANNELS},
        face=out["face"], flop=out["flop"],
    )
