"""QC and manufacturability checks on control-point samples (``gonio check``).

Everything here works on the *fitted curves* of :class:`gonio_fit.document.Sample`
(measured or designed) and returns plain immutable results with status values;
nothing raises for a failed check -- only for bad input (:class:`InputError`).

Checks
------
Metallic indices (:func:`metallic_indices`)
    The X-Rite/DuPont flop index (X-Rite, *A Guide to Understanding Color
    Communication* / MA-series instrument documentation; DuPont's "flop index")::

        FI = 2.69 (L*15 - L*110)^1.11 / (L*45)^0.86

    with L* read off the fitted L* curve at 15, 45 and 110 degrees aspecular. A solid
    colour gives FI ~ 0, a strong silver metallic 15 or more. Two cases are outside
    the published formula and are stated here:

    - ``L*15 < L*110`` ("reverse flop": brighter towards the flop), where the power
      of a negative number is not real. We continue the formula with its sign,
      ``FI = -2.69 |L*15 - L*110|^1.11 / (L*45)^0.86``, and set status
      ``"reverse_flop"``; the check verdict warns.
    - ``L*45 <= 0``: the denominator is zero or undefined. FI is NaN (JSON
      ``null``) with status ``"undefined"``; the verdict warns.

    Also the travel theta_c of each channel and the CIE 1976 chroma C*ab and hue
    angle h_ab (CIE 15:2004 eq. 8.12-8.13) of the face (theta = 0) and flop
    (each channel's flop value) control points.

Against a standard (:func:`compare`)
    At each instrument angle of the trial sample (its non-negative, non-excluded
    measured angles; for a sample without data, :data:`INSTRUMENT_ANGLES_DEG`) both
    *fitted curves* are evaluated and compared: CIEDE2000 (CIE 142-2001, computed
    by ``colour.delta_E(method="CIE 2000")``), and the CIELAB differences
    ``dL = L*_t - L*_s``, ``dC = C*_t - C*_s`` and the signed metric hue difference
    ``dH = 2 sqrt(C*_t C*_s) sin(dh / 2)`` (CIE 15:2004 eq. 8.16; the CIELAB, not the
    CIEDE2000-weighted, terms). Each angle passes when dE00 <= its tolerance
    (:class:`Tolerance`, default :data:`DEFAULT_TOLERANCE_DE00`).

    Angle-dependent tolerance formulas such as DIN 6175-2 or Audi2000 are *not*
    implemented: their published definitions were not available to us to implement
    and test from, so the toolkit offers a per-angle ΔE00 table instead.

Physical plausibility (:func:`plausibility`)
    Whether the colour at each check angle lies inside the object-colour solid
    (Rösch-MacAdam solid: every XYZ reachable by a reflectance factor within [0, 1])
    for the data's illuminant and observer. The solid's surface is computed by
    colour-science (``colour.volume.solid_RoschMacAdam``, the optimal "pulse wave"
    stimuli at 5 nm, 360-780 nm) and, since it is convex, tested with its convex
    hull's half-spaces. ``colour.is_within_macadam_limits`` is *not* used for the
    decision: its tabulated MacAdam limits cover only the CIE 1931 2° observer, the
    illuminants A, C and D65 and luminance factors Y = 0.1 .. 0.95 (L* ~ 38 .. 98),
    which leaves out the dark flop of every metallic; the tests check that both agree
    where the table applies. Angles from 25° to 110° count; a colour outside the
    solid there fails. Near-specular angles (< 25°) may legitimately lie outside
    (gloss and flake sparkle give reflectance factors above 1): reported, not failed.
    Also: L* >= 0 everywhere on the curve (the clamped quadratic is monotone between
    face and flop, so min L* = min(face, flop)), and the share of check angles whose
    colour is inside the sRGB and Display P3 gamuts (linear RGB in [0, 1] after
    Bradford adaptation to D65; informational).

Reachability (:func:`nearest`)
    The k nearest paints in a library of measured samples by the multi-angle colour
    difference :func:`curve_difference`: the RMS of CIEDE2000 between the two fitted
    curves at :data:`REACH_ANGLES_DEG` = 15, 25, 45, 75, 110° (the standard
    instrument geometries). The bundled sample set (:func:`bundled_library`) is always
    part of the library; a design farther than :data:`REACH_WARN_RMS_DE00` from every
    library paint warns (the paper's "steer designers towards reachable colours",
    Shimizu, Meyer & Wingard section 6).

Verdict (:func:`check_sample`)
    ``"fail"`` when a per-angle tolerance fails, L* < 0 anywhere, or a colour at
    25..110° lies outside the object-colour solid; ``"warn"`` for a reverse or
    undefined flop index, a fit status other than ok/flat, or no library paint
    within :data:`REACH_WARN_RMS_DE00`; else ``"pass"``. Every fail and warn
    comes with a reason; notes (near-specular outside the solid, gamut coverage)
    do not change the verdict.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import os
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from gonio_fit.io.document import CHANNELS, Sample
from gonio_fit.io.errors import InputError

__all__ = [
    "CHECK_ANGLE_STEP_DEG",
    "DEFAULT_TOLERANCE_DE00",
    "FLOP_ANGLES_DEG",
    "INSTRUMENT_ANGLES_DEG",
    "PLAUSIBLE_RANGE_DEG",
    "REACH_ANGLES_DEG",
    "REACH_WARN_RMS_DE00",
    "Comparison",
    "MetallicIndices",
    "Neighbour",
    "Plausibility",
    "SampleCheck",
    "Tolerance",
    "bundled_library",
    "check_sample",
    "chroma_hue",
    "compare",
    "curve_difference",
    "delta_e00",
    "flop_index",
    "gamut_inside",
    "lab_to_xyz",
    "load_samples",
    "metallic_indices",
    "nearest",
    "object_colour_solid_inside",
    "parse_tolerance",
    "plausibility",
]

FLOP_ANGLES_DEG = (15.0, 45.0, 110.0)
INSTRUMENT_ANGLES_DEG = (15.0, 25.0, 45.0, 75.0, 110.0)
REACH_ANGLES_DEG = INSTRUMENT_ANGLES_DEG
#: RMS ΔE00 over REACH_ANGLES_DEG beyond which no library paint counts as "near".
REACH_WARN_RMS_DE00 = 5.0
#: Aspecular angles where a colour must lie inside the object-colour solid.
PLAUSIBLE_RANGE_DEG = (25.0, 110.0)
#: Check angles: every 5° from 15° to 110°, plus the sample's instrument angles.
CHECK_ANGLE_STEP_DEG = 5.0

#: Default per-angle CIEDE2000 tolerance (aspecular angle -> ΔE00), a project
#: default in the spirit of automotive multi-angle QC -- looser near the specular
#: direction where readings scatter most (flake sparkle, gloss), tightest at 45°.
#: It is not any OEM's specification; pass your own with ``--tolerance``.
#: Between table angles the tolerance is interpolated linearly, outside it is held.
DEFAULT_TOLERANCE_DE00: tuple[tuple[float, float], ...] = (
    (-15.0, 2.0),
    (15.0, 1.5),
    (25.0, 1.2),
    (45.0, 1.0),
    (75.0, 1.2),
    (110.0, 1.5),
)


# --------------------------------------------------------------------------- colour


def delta_e00(lab1, lab2) -> np.ndarray:
    """CIEDE2000 (CIE 142-2001) by colour-science, over (..., 3) arrays."""
    import colour

    return np.asarray(colour.delta_E(np.asarray(lab1, float), np.asarray(lab2, float),
                                     method="CIE 2000"), dtype=float)


def chroma_hue(lab) -> tuple[np.ndarray, np.ndarray]:
    """CIE 1976 chroma C*ab and hue angle h_ab in degrees [0, 360) (CIE 15:2004 8.12-8.13)."""
    lab = np.asarray(lab, float)
    C = np.hypot(lab[..., 1], lab[..., 2])
    h = np.degrees(np.arctan2(lab[..., 2], lab[..., 1])) % 360.0
    return C, h


def _observer_cmfs_name(observer: str) -> str:
    key = str(observer).strip().rstrip("°").lower()
    if key in ("2", "1931", "cie 1931 2 degree standard observer"):
        return "CIE 1931 2 Degree Standard Observer"
    if key in ("10", "1964", "cie 1964 10 degree standard observer"):
        return "CIE 1964 10 Degree Standard Observer"
    raise ValueError(f"unknown observer {observer!r} (expected '2' or '10')")


def _white_xy(illuminant: str, observer: str) -> np.ndarray:
    import colour

    table = colour.CCS_ILLUMINANTS[_observer_cmfs_name(observer)]
    if illuminant not in table:
        raise ValueError(f"unknown illuminant {illuminant!r} for the {observer}° observer")
    return np.asarray(table[illuminant], float)


def lab_to_xyz(lab, illuminant: str = "D65", observer: str = "10") -> np.ndarray:
    """CIELAB -> CIE XYZ (white Y = 1) relative to the data's reference white."""
    import colour

    return np.asarray(colour.Lab_to_XYZ(np.asarray(lab, float), _white_xy(illuminant, observer)))


@functools.lru_cache(maxsize=8)
def _solid_halfspaces(illuminant: str, observer: str) -> np.ndarray:
    """(m, 4) half-spaces n.x + d <= 0 of the object-colour solid (XYZ, white Y = 1)."""
    import colour
    from colour.volume import solid_RoschMacAdam
    from colour.volume.spectrum import SPECTRAL_SHAPE_OUTER_SURFACE_XYZ
    from scipy.spatial import ConvexHull

    if illuminant not in colour.SDS_ILLUMINANTS:
        raise ValueError(f"no spectral distribution for illuminant {illuminant!r}")
    shape = SPECTRAL_SHAPE_OUTER_SURFACE_XYZ
    cmfs = colour.MSDS_CMFS[_observer_cmfs_name(observer)].copy().align(shape)
    sd = colour.SDS_ILLUMINANTS[illuminant].copy().align(shape)
    vertices = np.asarray(solid_RoschMacAdam(cmfs, sd), float)
    # The integrated white (reflectance 1 everywhere) differs from the tabulated
    # white of the Lab conversion in the 4th decimal; scale per axis so the white
    # vertex is exactly the Lab white (a von Kries scaling in XYZ, negligible
    # elsewhere) -- otherwise L* = 100 neutral would read as "outside".
    integrated_white = vertices[np.argmax(vertices[:, 1])]
    xy = _white_xy(illuminant, observer)
    tabulated_white = np.array([xy[0] / xy[1], 1.0, (1 - xy[0] - xy[1]) / xy[1]])
    vertices = vertices * (tabulated_white / integrated_white)
    return ConvexHull(vertices).equations


def object_colour_solid_inside(lab, illuminant: str = "D65", observer: str = "10",
                               tolerance: float = 1e-7) -> np.ndarray:
    """Whether each CIELAB colour lies inside the object-colour (Rösch-MacAdam) solid.

    The solid is colour-science's ``solid_RoschMacAdam`` for the illuminant's
    spectral distribution and the observer's colour-matching functions (5 nm);
    see the module docstring for why not ``colour.is_within_macadam_limits``.
    """
    xyz = lab_to_xyz(lab, illuminant, observer)
    eq = _solid_halfspaces(str(illuminant), str(observer))
    flat = xyz.reshape(-1, 3)
    inside = np.all(flat @ eq[:, :3].T + eq[:, 3] <= tolerance, axis=1)
    return inside.reshape(xyz.shape[:-1])


def lab_to_linear_rgb(lab, illuminant: str = "D65", observer: str = "10",
                      space: str = "sRGB") -> np.ndarray:
    """CIELAB -> linear RGB of a display space (colour-science, Bradford to its white)."""
    import colour

    xyz = lab_to_xyz(lab, illuminant, observer)
    return np.asarray(colour.XYZ_to_RGB(xyz, space, illuminant=_white_xy(illuminant, observer),
                                        chromatic_adaptation_transform="Bradford",
                                        apply_cctf_encoding=False), float)


def lab_to_srgb_encoded(lab, illuminant: str = "D65", observer: str = "10") -> np.ndarray:
    """CIELAB -> sRGB (IEC 61966-2-1 encoded) in [0, 1], clipped in linear light."""
    import colour

    linear = np.clip(lab_to_linear_rgb(lab, illuminant, observer, "sRGB"), 0.0, 1.0)
    return np.asarray(colour.cctf_encoding(linear, function="sRGB"), float)


def gamut_inside(lab, illuminant: str = "D65", observer: str = "10", space: str = "sRGB",
                 tolerance: float = 1e-3) -> np.ndarray:
    """Whether each colour is displayable in ``space`` (linear RGB within [0, 1]).

    ``tolerance`` absorbs the rounding of published RGB matrices (the data white maps
    to 1 +- 2e-4) -- a 0.1 % margin, far below one 8-bit display step at the top."""
    rgb = lab_to_linear_rgb(lab, illuminant, observer, space)
    return np.all((rgb >= -tolerance) & (rgb <= 1 + tolerance), axis=-1)


# ------------------------------------------------------------------ metallic indices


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
            "flop_index": _json_float(self.flop_index),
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


# ----------------------------------------------------------------------- tolerances


@dataclasses.dataclass(frozen=True)
class Tolerance:
    """Per-angle ΔE00 tolerance: a table interpolated linearly, held beyond its ends."""

    table: tuple[tuple[float, float], ...] = DEFAULT_TOLERANCE_DE00

    def __post_init__(self):
        if not self.table:
            raise ValueError("a tolerance table needs at least one angle")
        angles = [a for a, _ in self.table]
        if sorted(angles) != angles or len(set(angles)) != len(angles):
            raise ValueError("tolerance angles must be distinct and increasing")
        for a, t in self.table:
            if not (math.isfinite(a) and math.isfinite(t) and t > 0):
                raise ValueError(f"tolerance at {a:g}° must be a positive number, got {t!r}")

    def at(self, angles_deg) -> np.ndarray:
        a = np.array([x for x, _ in self.table])
        t = np.array([y for _, y in self.table])
        return np.interp(np.asarray(angles_deg, float), a, t)

    def describe(self) -> str:
        return ", ".join(f"{a:g}°: {t:g}" for a, t in self.table)


def parse_tolerance(spec: str | None) -> Tolerance:
    """A tolerance from ``--tolerance SPEC``.

    SPEC is one of: a number (ΔE00 at every angle), a table ``"15:1.5,45:1.0,110:1.5"``
    (angle:ΔE00 pairs), or a JSON file ``{"schema": "gonio-fit.tolerance",
    "version": 1, "delta_e00": {"15": 1.5, "45": 1.0, ...}}``. ``None``: the default.
    """
    if spec is None:
        return Tolerance()
    text = spec.strip()
    where = "--tolerance"
    if text.endswith(".json") or (os.path.sep in text) or Path(text).is_file():
        path = Path(text)
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
        except OSError as exc:
            raise InputError(f"cannot read tolerance file: {exc}", file=str(path)) from None
        except json.JSONDecodeError as exc:
            raise InputError(f"invalid JSON: {exc.msg}", file=str(path), line=exc.lineno,
                             column=exc.colno) from None
        if not isinstance(doc, dict) or doc.get("schema") != "gonio-fit.tolerance":
            raise InputError("unknown schema (expected 'gonio-fit.tolerance')", file=str(path),
                             where="schema")
        if doc.get("version") != 1:
            raise InputError(f"unsupported version {doc.get('version')!r}", file=str(path),
                             where="version")
        table = doc.get("delta_e00")
        if not isinstance(table, dict) or not table:
            raise InputError("expected an object angle -> ΔE00", file=str(path),
                             where="delta_e00")
        pairs = []
        for k, v in table.items():
            try:
                angle = float(k)
            except ValueError:
                raise InputError(f"angle {k!r} is not a number", file=str(path),
                                 where=f"delta_e00.{k}") from None
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise InputError(f"expected a number, got {v!r}", file=str(path),
                                 where=f"delta_e00.{k}")
            pairs.append((angle, float(v)))
        source, place = str(path), "delta_e00"
    else:
        source, place = None, where
        try:
            if ":" not in text:
                value = float(text)
                pairs = [(0.0, value)]
            else:
                pairs = []
                for item in text.split(","):
                    a, t = item.split(":")
                    pairs.append((float(a), float(t)))
        except ValueError:
            raise InputError(
                f"cannot read tolerance {spec!r} (expected a number, 'angle:dE,...' or a "
                "JSON file)", where=where) from None
    try:
        return Tolerance(tuple(sorted(pairs)))
    except ValueError as exc:
        raise InputError(str(exc), file=source, where=place) from None


# --------------------------------------------------------------------- comparison


def instrument_angles(sample: Sample) -> np.ndarray:
    """The trial's own non-negative, non-excluded measured angles (sorted, distinct)."""
    excluded = set(sample.excluded_angles_deg)
    angles = sorted({a for a in sample.angles_deg if a >= 0 and a not in excluded})
    return np.array(angles if angles else INSTRUMENT_ANGLES_DEG, float)


@dataclasses.dataclass(frozen=True)
class Comparison:
    standard: str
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
            {"angle_deg": float(a), "delta_e00": float(e), "dL": float(dl), "dC": float(dc),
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


def compare(trial: Sample, standard: Sample, tolerance: Tolerance | None = None,
            angles_deg=None) -> Comparison:
    """Per-angle ΔE00, ΔL*, ΔC*, ΔH* of the fitted curves, trial against standard.

    Raises ValueError when the two are not in the same colour space (illuminant,
    observer): their CIELAB values are not comparable.
    """
    if (trial.illuminant, trial.observer) != (standard.illuminant, standard.observer):
        raise ValueError(
            f"{trial.name!r} is CIELAB {trial.illuminant}/{trial.observer}° but the standard "
            f"{standard.name!r} is {standard.illuminant}/{standard.observer}°; not comparable")
    tolerance = Tolerance() if tolerance is None else tolerance
    angles = instrument_angles(trial) if angles_deg is None else np.asarray(angles_deg, float)
    t = trial.evaluate(angles)
    s = standard.evaluate(angles)
    de = delta_e00(t, s)
    dL, dC, dH = lab_differences(t, s)
    tol = tolerance.at(angles)
    return Comparison(standard.name, angles, de, dL, dC, dH, tol, de <= tol)


# ---------------------------------------------------------------- plausibility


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
        inside = object_colour_solid_inside(lab, sample.illuminant, sample.observer)
        status = "ok"
        srgb = gamut_inside(lab, sample.illuminant, sample.observer, "sRGB")
        p3 = gamut_inside(lab, sample.illuminant, sample.observer, "Display P3")
    except ValueError as exc:
        inside = np.zeros(len(angles), bool)
        status = str(exc)
        srgb = p3 = np.zeros(len(angles), bool)
    L = sample.channels["L"]
    # y = flop + (face - flop)(1 - t/tc)^2 is monotone on [0, tc] and constant after.
    L_min = float(L.flop) if L.theta_c_deg <= 0 else float(min(L.face, L.flop))
    return Plausibility(angles, inside, counts, status, L_min, srgb, p3)


# ------------------------------------------------------------------- reachability


def curve_difference(a: Sample, b: Sample, angles_deg=REACH_ANGLES_DEG) -> float:
    """RMS CIEDE2000 between two fitted curves at ``angles_deg`` (default 15..110°)."""
    angles = np.asarray(angles_deg, float)
    de = delta_e00(a.evaluate(angles), b.evaluate(angles))
    return float(np.sqrt(np.mean(de**2)))


@dataclasses.dataclass(frozen=True)
class Neighbour:
    name: str
    source: str
    difference: float

    def to_json(self) -> dict:
        return {"name": self.name, "source": self.source, "difference": self.difference}


def nearest(sample: Sample, library: Sequence[Sample], k: int = 3) -> list[Neighbour]:
    """The ``k`` library paints nearest to ``sample`` by :func:`curve_difference`.

    Library paints in another colour space (illuminant/observer) are left out.
    """
    found = [
        Neighbour(p.name, p.source, curve_difference(sample, p))
        for p in library
        if (p.illuminant, p.observer) == (sample.illuminant, sample.observer)
    ]
    found.sort(key=lambda n: n.difference)
    return found[:k]


@functools.lru_cache(maxsize=1)
def bundled_library() -> tuple[Sample, ...]:
    """The bundled sample panels (:mod:`gonio_fit.testing.samples`), fitted: all replicates,
    non-negative angles (45as-15 is beyond the specular direction and left out)."""
    from gonio_fit.fit import fit
    from gonio_fit.io.document import sample_from_fit
    from gonio_fit.testing import samples

    by_name: dict[str, list] = {}
    for r in samples.readings():
        by_name.setdefault(r.name, []).append(r)
    names = list(by_name)
    used = {n: [r for r in by_name[n] if r.aspecular_deg >= 0] for n in names}
    # Every panel has the same geometries and replicates: one batched fit call.
    angles = np.array([[r.aspecular_deg for r in used[n]] for n in names])
    lab = np.array([[r.lab for r in used[n]] for n in names])  # (panels, n, 3)
    values = np.moveaxis(lab, -1, 1)  # (panels, 3, n)
    result = fit(np.broadcast_to(angles[:, None, :], values.shape), values)
    out = []
    for i, name in enumerate(names):
        out.append(sample_from_fit(
            name=name, angles_deg=angles[i], lab=lab[i], fit_result=result[i],
            source="gonio_fit.testing.samples (bundled)", illumination_deg=samples.ILLUMINATION_DEG,
            excluded_angles_deg=[r.aspecular_deg for r in by_name[name] if r.aspecular_deg < 0],
            kind="measured",
        ))
    return tuple(out)


def load_samples(path: str | os.PathLike) -> list[Sample]:
    """Samples from a control-point document (``.json``) or an instrument export
    (anything else: read and fitted by the lab pipeline, :func:`gonio_fit.pipeline.fit_paths`)."""
    p = Path(path)
    if p.suffix.lower() == ".json":
        from gonio_fit.io.document import load

        return load(p)
    if not p.exists():
        raise InputError("no such file", file=str(p))
    from gonio_fit.pipeline import fit_paths

    return list(fit_paths([p]))


# ------------------------------------------------------------------------ verdict


@dataclasses.dataclass(frozen=True)
class SampleCheck:
    sample: Sample
    indices: MetallicIndices
    comparison: Comparison | None
    plausibility: Plausibility
    nearest: list[Neighbour]
    verdict: str  # "pass" | "warn" | "fail"
    reasons: list[str]
    notes: list[str]

    def to_json(self) -> dict:
        s = self.sample
        return {
            "name": s.name,
            "source": s.source,
            "kind": s.kind,
            "illuminant": s.illuminant,
            "observer": s.observer,
            "flop_index": _json_float(self.indices.flop_index),
            "metallic_indices": self.indices.to_json(),
            "standard": None if self.comparison is None else self.comparison.standard,
            "per_angle": [] if self.comparison is None else self.comparison.to_json(),
            "in_object_colour_solid": self.plausibility.to_json(),
            "L_min": self.plausibility.L_min,
            "gamut": self.plausibility.gamut_json(),
            "nearest": [n.to_json() for n in self.nearest],
            "verdict": self.verdict,
            "reasons": list(self.reasons),
            "notes": list(self.notes),
        }


def _angles_text(angles) -> str:
    return ", ".join(f"{a:g}°" for a in angles)


def check_sample(sample: Sample, standard: Sample | None = None,
                 tolerance: Tolerance | None = None, library: Sequence[Sample] = (),
                 k: int = 3) -> SampleCheck:
    """All checks of one sample and its verdict (see the module docstring)."""
    fails: list[str] = []
    warns: list[str] = []
    notes: list[str] = []
    indices = metallic_indices(sample)
    if indices.flop_index_status == "reverse_flop":
        warns.append(f"reverse flop: L*15 = {indices.L15:.2f} < L*110 = {indices.L110:.2f} "
                     f"(flop index continued with its sign: {indices.flop_index:.2f})")
    elif indices.flop_index_status == "undefined":
        warns.append(f"flop index undefined: L*45 = {indices.L45:.2f} <= 0")
    for c in CHANNELS:
        status = sample.channels[c].status
        if status not in ("ok", "flat"):
            warns.append(f"fit status of {c}* is {status!r}")

    comparison = None
    if standard is not None:
        comparison = compare(sample, standard, tolerance)
        bad = ~comparison.passed
        if bad.any():
            detail = ", ".join(
                f"{a:g}° ΔE00 {e:.2f} > {t:.2f}"
                for a, e, t in zip(comparison.angles_deg[bad], comparison.delta_e00[bad],
                                   comparison.tolerance[bad], strict=True))
            fails.append(f"out of tolerance against {standard.name!r}: {detail}")

    plaus = plausibility(sample)
    if plaus.solid_status != "ok":
        warns.append(f"object-colour solid not checked: {plaus.solid_status}")
    else:
        if len(plaus.outside_counted):
            fails.append("outside the object-colour solid (no reflectance within [0, 1] gives "
                         f"it) at {_angles_text(plaus.outside_counted)}")
        if len(plaus.outside_near_specular):
            notes.append("outside the object-colour solid near specular at "
                         f"{_angles_text(plaus.outside_near_specular)} (legitimate for gloss "
                         "and sparkle; not failed)")
        srgb = float(np.mean(plaus.in_srgb))
        p3 = float(np.mean(plaus.in_display_p3))
        if srgb < 1 or p3 < 1:
            notes.append(f"display gamut coverage over {plaus.angles_deg[0]:g}..."
                         f"{plaus.angles_deg[-1]:g}°: sRGB {srgb:.0%}, Display P3 {p3:.0%}")
    if plaus.L_min < 0:
        fails.append(f"L* goes below 0 (minimum {plaus.L_min:.2f})")
    if any(row[0] < 0 for row in sample.lab):
        fails.append("a measured L* is below 0")

    pool = list(library) + list(bundled_library())
    neighbours = nearest(sample, pool, k)
    if not neighbours:
        warns.append(f"no library paint in {sample.illuminant}/{sample.observer}° to compare "
                     "reachability with")
    elif neighbours[0].difference > REACH_WARN_RMS_DE00:
        warns.append(
            f"possibly unreachable: nearest library paint {neighbours[0].name!r} is "
            f"{neighbours[0].difference:.1f} RMS ΔE00 away (> {REACH_WARN_RMS_DE00:g})")

    verdict = "fail" if fails else "warn" if warns else "pass"
    reasons = [f"fail: {r}" for r in fails] + [f"warn: {r}" for r in warns]
    return SampleCheck(sample, indices, comparison, plaus, neighbours, verdict, reasons, notes)


def check_document(samples: Iterable[Sample], **kwargs) -> list[SampleCheck]:
    return [check_sample(s, **kwargs) for s in samples]


def _json_float(x: float) -> float | None:
    return None if not math.isfinite(x) else float(x)
