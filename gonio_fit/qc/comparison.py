"""A sample against its standard, per angle, under the same illumination.

A multi-angle instrument measures a panel under one or more illumination angles
(45° on MA9x/BYK-mac, 15° and 45° on MA-T12); the curves of a panel under
different illuminations are different curves. :func:`standard_curve` picks, among
the standard's curves, the one of the same illumination angle and the same
CIELAB conditions (illuminant/observer) as the trial -- never one of another
illumination -- and says why when there is none.

:func:`compare` evaluates both *fitted curves* at the angles both were measured at
(their non-negative, non-excluded measured angles in common; for a designed
sample without data, :data:`INSTRUMENT_ANGLES_DEG`) and gives CIEDE2000 (CIE
142-2001, :func:`gonio_fit.colorimetry.delta_e00`), and the CIELAB differences
``dL = L*_t - L*_s``, ``dC = C*_t - C*_s`` and the signed metric hue difference
``dH = 2 sqrt(C*_t C*_s) sin(dh / 2)`` (CIE 15:2004 eq. 8.16; the CIELAB, not the
CIEDE2000-weighted, terms). Each angle passes when ΔE00 <= its tolerance.

A user's tolerance table may name angles the instrument did not measure (35° between 25°
and 45°, say). Those inside both samples' measured ranges are compared too, and
there a measured sample is evaluated by its *measured curve*
(:func:`gonio_fit.measured.measured_curve`, the monotone Hermite through its
readings), which predicts between readings better than the three-handle model.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from gonio_fit.colorimetry import chroma_hue, delta_e00
from gonio_fit.io.document import Sample
from gonio_fit.qc.tolerances import DEFAULT_TOLERANCE_DE00, Tolerance

__all__ = ["INSTRUMENT_ANGLES_DEG", "Comparison", "common_angles", "compare", "same_conditions",
           "same_illumination",
           "describe_conditions", "instrument_angles", "lab_differences", "standard_curve"]

INSTRUMENT_ANGLES_DEG = (15.0, 25.0, 45.0, 75.0, 110.0)


def describe_conditions(sample: Sample) -> str:
    """'45° illumination, D65/10°' (or 'illumination not stated, D65/10°')."""
    ill = ("illumination not stated" if sample.illumination_deg is None
           else f"{sample.illumination_deg:g}° illumination")
    return f"{ill}, {sample.illuminant}/{sample.observer}°"


def instrument_angles(sample: Sample) -> np.ndarray:
    """The sample's own non-negative, non-excluded measured angles (sorted, distinct);
    :data:`INSTRUMENT_ANGLES_DEG` for a sample without data (a design)."""
    excluded = set(sample.excluded_angles_deg)
    angles = sorted({a for a in sample.angles_deg if a >= 0 and a not in excluded})
    return np.array(angles if angles else INSTRUMENT_ANGLES_DEG, float)


def common_angles(trial: Sample, standard: Sample) -> np.ndarray:
    """The angles both were measured at (a design without data takes the other's)."""
    t, s = instrument_angles(trial), instrument_angles(standard)
    if not trial.angles_deg:
        return s
    if not standard.angles_deg:
        return t
    return np.intersect1d(t, s)


def same_conditions(a: Sample, b: Sample) -> bool:
    from gonio_fit.colorimetry import parse_illuminant, parse_observer

    def key(s):
        try:
            return parse_illuminant(s.illuminant), parse_observer(s.observer)
        except ValueError:
            return s.illuminant, s.observer

    return key(a) == key(b)


def same_illumination(a: Sample, b: Sample) -> bool:
    if a.illumination_deg is None or b.illumination_deg is None:
        return a.illumination_deg is None and b.illumination_deg is None
    return abs(a.illumination_deg - b.illumination_deg) < 1e-9


def standard_curve(trial: Sample, curves: Sequence[Sample]) -> tuple[Sample | None, str]:
    """The standard's curve for ``trial`` (same illumination and CIELAB conditions).

    Returns ``(curve, "")`` or ``(None, why)``: the message names the trial's
    illumination and conditions and what the standard has."""
    for c in curves:
        if same_illumination(trial, c) and same_conditions(trial, c):
            return c, ""
    name = curves[0].name if curves else "?"
    have = "; ".join(describe_conditions(c) for c in curves) or "no curves"
    return None, (f"no curve of the standard {name!r} under {describe_conditions(trial)} "
                  f"(the standard has: {have}); not compared")


@dataclasses.dataclass(frozen=True)
class Comparison:
    standard: str
    illumination_deg: float | None
    angles_deg: np.ndarray
    delta_e00: np.ndarray
    dL: np.ndarray
    dC: np.ndarray
    dH: np.ndarray
    tolerance: np.ndarray
    passed: np.ndarray

    @property
    def all_pass(self) -> bool:
        return bool(np.all(self.passed))

    def to_json(self) -> list[dict]:
        return [
            {"angle_deg": float(a), "illumination_deg": self.illumination_deg,
             "delta_e00": float(e), "dL": float(dl), "dC": float(dc),
             "dH": float(dh), "tolerance_delta_e00": float(t), "pass": bool(p)}
            for a, e, dl, dc, dh, t, p in zip(self.angles_deg, self.delta_e00, self.dL, self.dC,
                                               self.dH, self.tolerance, self.passed, strict=True)
        ]


def lab_differences(trial_lab, standard_lab):
    """(dL, dC, dH) trial minus standard: CIELAB lightness, chroma and metric hue difference.

    ``dH = 2 sqrt(C_t C_s) sin(dh/2)`` with dh the hue-angle difference wrapped to
    (-180, 180] (CIE 15:2004 eq. 8.16, signed by the direction of the hue change).
    """
    t = np.asarray(trial_lab, float)
    s = np.asarray(standard_lab, float)
    Ct, ht = chroma_hue(t)
    Cs, hs = chroma_hue(s)
    dh = (ht - hs + 180.0) % 360.0 - 180.0
    dH = 2.0 * np.sqrt(Ct * Cs) * np.sin(np.radians(dh) / 2.0)
    return t[..., 0] - s[..., 0], Ct - Cs, dH


def _measured_span(sample: Sample) -> tuple[float, float] | None:
    from gonio_fit.measured import has_readings

    if not has_readings(sample):
        return None
    a = instrument_angles(sample)
    return float(a[0]), float(a[-1])


def _with_tolerance_angles(angles: np.ndarray, tolerance: Tolerance, trial: Sample,
                           standard: Sample) -> np.ndarray:
    """``angles`` plus the angles a user's tolerance table names inside both measured
    ranges (the default table's angles are the instrument's own)."""
    spans = [_measured_span(trial), _measured_span(standard)]
    if tolerance.table == DEFAULT_TOLERANCE_DE00 or any(s is None for s in spans):
        return angles
    lo, hi = max(s[0] for s in spans), min(s[1] for s in spans)
    extra = [a for a, _ in tolerance.table if lo <= a <= hi]
    return np.array(sorted(set(angles.tolist()) | set(extra)), float)


def _lab_at(sample: Sample, angles: np.ndarray) -> np.ndarray:
    """The fitted curve at the sample's measured angles; its measured curve elsewhere."""
    lab = np.array(sample.evaluate(angles), float)
    if _measured_span(sample) is None:
        return lab
    off = ~np.isin(angles, instrument_angles(sample))
    if off.any():
        from gonio_fit.measured import measured_curve

        lab[off] = measured_curve(sample)(angles[off])
    return lab


def compare(trial: Sample, standard: Sample, tolerance: Tolerance | None = None,
            angles_deg=None) -> Comparison:
    """Per-angle ΔE00, ΔL*, ΔC*, ΔH* of the fitted curves, trial against standard, at
    :func:`common_angles` (or ``angles_deg``).

    Raises ValueError when the two are not comparable: another colour space
    (illuminant, observer) or another illumination angle."""
    if not same_conditions(trial, standard) or not same_illumination(trial, standard):
        raise ValueError(
            f"{trial.name!r} is {describe_conditions(trial)} but the standard "
            f"{standard.name!r} is {describe_conditions(standard)}; not comparable")
    tolerance = Tolerance() if tolerance is None else tolerance
    angles = (_with_tolerance_angles(common_angles(trial, standard), tolerance, trial, standard)
              if angles_deg is None else np.asarray(angles_deg, float))
    t = _lab_at(trial, angles)
    s = _lab_at(standard, angles)
    de = delta_e00(t, s)
    dL, dC, dH = lab_differences(t, s)
    tol = tolerance.at(angles)
    return Comparison(standard.name, trial.illumination_deg, angles, de, dL, dC, dH, tol,
                      de <= tol)
