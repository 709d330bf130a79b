"""Design state of the interactive viewer: plain Python, no Qt.

Shimizu, Meyer & Wingard, *Interactive Goniochromatic Color Design*, section 5. A
design is one goniochromatic colour held in the paper's three synchronised forms
(section 2.1):

- **data points**: L*, a*, b* at aspecular angles (:attr:`Design.lab`),
- **control points**: face, flop and travel theta_c per channel
  (:attr:`Design.control`), and
- **coefficients** A, B, C of the clamped quadratic (:meth:`Design.coefficients`,
  always derived from the control points by paper eq. 3),

plus a 60° gloss value (section 5.5). Every edit is a pure function returning a new
immutable :class:`Design`:

- data-point edits (5.1) move points and refit the curve with the exact fitter
  :func:`gonio_fit.fit_one`;
- hue/saturation/brightness (5.2) rotate and scale all points in a*b* about the
  neutral axis and shift L*, keeping the relative spacing, then refit;
- face/flop/travel edits (5.3) change control points and regenerate the data
  points from the curve;
- variations (5.4) are grids of edited designs around the current one;
- the palette (5.6) is a list of designs; :class:`History` gives undo/redo.

Degenerate requests never raise: travel is clamped to
[:data:`TRAVEL_MIN_DEG`, :data:`TRAVEL_MAX_DEG`], L* to [0, :data:`L_MAX`], a* and b*
to ±:data:`AB_LIMIT`, gloss to 0..100 GU, and the result carries :attr:`Design.flags`
saying what was clamped and what is degenerate (face = flop, colours outside the
sRGB gamut) so the window can show it.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from gonio_fit import gloss
from gonio_fit.fit import fit_one
from gonio_fit.io import document
from gonio_fit.io.document import ChannelFit, Sample
from gonio_fit.model import control_to_coefficients, evaluate

__all__ = [
    "AB_LIMIT",
    "CHANNELS",
    "DEFAULT_GLOSS_GU",
    "FLAG_TEXT",
    "GLOSS_RANGE_GU",
    "L_MAX",
    "TRAVEL_MAX_DEG",
    "TRAVEL_MIN_DEG",
    "VARIATION_CATEGORIES",
    "Design",
    "History",
    "Palette",
    "Variation",
    "VariationSteps",
    "bundled_samples",
    "describe_flags",
    "design_from_control",
    "design_from_sample",
    "design_to_sample",
    "designs_from_samples",
    "export_for_manufacture",
    "hsb_handle",
    "hsb_transform",
    "load_designs",
    "move_arrow",
    "move_hsb_handle",
    "move_point",
    "move_point_ab",
    "out_of_srgb_gamut",
    "save_designs",
    "set_control",
    "set_face_ab",
    "set_flop_ab",
    "set_gloss",
    "set_travel",
    "shift_lightness",
    "variations",
]

CHANNELS = ("L", "a", "b")
#: Travel theta_c below this is a step at 0° (the curve is flop everywhere); a
#: drag to 0 or below stops here.
TRAVEL_MIN_DEG = 1.0
#: Aspecular angles end at 180°; a travel dragged past it stops here.
TRAVEL_MAX_DEG = 180.0
#: Metallic faces read well above L* = 100 near specular (the flakes mirror the
#: light source), so lightness is allowed up to this.
L_MAX = 200.0
#: a*, b* limit: beyond any real surface colour, and the a*-b* plot's range.
AB_LIMIT = 150.0
GLOSS_RANGE_GU = (0.0, 100.0)
DEFAULT_GLOSS_GU = gloss.DEFAULT_GLOSS_GU  # one definition, in gonio_fit.gloss
#: Angles at which the curve is checked against the sRGB gamut (the rendered range).
_GAMUT_ANGLES = np.linspace(0.0, 110.0, 23)
#: Standard multi-angle instrument geometries (45as15 ... 45as110) for export.
MANUFACTURE_ANGLES_DEG = (15.0, 25.0, 45.0, 75.0, 110.0)
_FLAT_TOL = 1e-9

FLAG_TEXT = {
    "travel_clamped": f"travel clamped to {TRAVEL_MIN_DEG:g}..{TRAVEL_MAX_DEG:g}°",
    "lab_clamped": f"colour clamped to L* 0..{L_MAX:g}, a*/b* ±{AB_LIMIT:g}",
    "gloss_clamped": "gloss clamped to 0..100 GU",
    "face_equals_flop": "face = flop in {channels}: no colour travel there",
    "out_of_gamut": "some colours lie outside the sRGB gamut (shown clipped)",
    "fit_non_unique": "fit not unique in {channels} (travel not determined by the data)",
    "fit_at_bound": "fitted travel at the 180° bound in {channels}",
    "neutral_hue": "colour is neutral: hue/saturation handle moved all points instead",
}


def _clamp(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


def _limits(channel: int) -> tuple[float, float]:
    return (0.0, L_MAX) if channel == 0 else (-AB_LIMIT, AB_LIMIT)


@dataclasses.dataclass(frozen=True)
class Design:
    """One goniochromatic colour: data points, control points, gloss (immutable).

    ``lab[i]`` is (L*, a*, b*) at ``angles_deg[i]``; ``control[k]`` is (face, flop,
    theta_c_deg) of channel ``CHANNELS[k]``; ``status[k]`` the fit status of that
    channel (``ok``, ``flat``, ``non_unique``, ``at_bound``) or, after a control-point
    edit, ``ok``/``flat``/``at_bound`` of the edited curve.
    """

    name: str
    angles_deg: tuple[float, ...]
    lab: tuple[tuple[float, float, float], ...]
    control: tuple[tuple[float, float, float], ...]
    gloss_gu: float = DEFAULT_GLOSS_GU
    status: tuple[str, str, str] = ("ok", "ok", "ok")
    flags: frozenset[str] = frozenset()
    flag_channels: tuple[tuple[str, str], ...] = ()
    kind: str = "designed"
    source: str = ""
    illuminant: str = "D65"
    observer: str = "10"
    illumination_deg: float | None = 45.0
    #: The uncertainty band of a measured fit (document extra "bands"), dropped by
    #: any edit since it describes the measurement, not the design.
    bands: Any = dataclasses.field(default=None, compare=False)

    def lab_array(self) -> np.ndarray:
        """Data points, shape (n, 3)."""
        return np.array(self.lab, dtype=float).reshape(-1, 3)

    def control_points(self) -> np.ndarray:
        """(3, 3): rows L, a, b; columns face, flop, theta_c_deg (the renderer's input)."""
        return np.array(self.control, dtype=float)

    def coefficients(self) -> np.ndarray:
        """(3, 3): rows L, a, b; columns A, B, C (paper eq. 3)."""
        cp = self.control_points()
        A, B, C = control_to_coefficients(cp[:, 0], cp[:, 1], cp[:, 2])
        return np.stack([np.asarray(A), np.asarray(B), np.asarray(C)], axis=1)

    def curve(self, angles_deg: ArrayLikeFloat) -> np.ndarray:
        """The clamped-quadratic L*, a*, b* at ``angles_deg``: shape (..., 3)."""
        cp = self.control_points()
        theta = np.asarray(angles_deg, dtype=float)[..., None]
        return np.asarray(evaluate(theta, cp[:, 0], cp[:, 1], cp[:, 2]))

    def face(self) -> np.ndarray:
        return self.control_points()[:, 0]

    def flop(self) -> np.ndarray:
        return self.control_points()[:, 1]

    def travel(self) -> np.ndarray:
        return self.control_points()[:, 2]

    def messages(self) -> list[str]:
        return describe_flags(self)


ArrayLikeFloat = Sequence[float] | np.ndarray | float


def describe_flags(design: Design) -> list[str]:
    """Human-readable lines for :attr:`Design.flags` (what the window shows)."""
    per = dict(design.flag_channels)
    return [FLAG_TEXT[f].format(channels=per.get(f, "")) for f in sorted(design.flags)]


def out_of_srgb_gamut(lab: np.ndarray, illuminant: str = "D65", observer: str = "10") -> bool:
    """True when some colour lies outside the sRGB gamut (IEC 61966-2-1).

    Colour-science converts CIELAB -> XYZ (under the design's illuminant/observer
    white) -> linear sRGB. A colour is outside when a component is negative, or
    when it is no lighter than white (L* <= 100) and a component exceeds 1:
    metallic faces above L* = 100 are brighter than diffuse white by nature, which
    the renderer's tone mapping handles, so they are not counted.
    """
    import colour

    lab = np.asarray(lab, dtype=float).reshape(-1, 3)
    obs = {
        "2": "CIE 1931 2 Degree Standard Observer",
        "10": "CIE 1964 10 Degree Standard Observer",
    }.get(str(observer), "CIE 1964 10 Degree Standard Observer")
    white = colour.CCS_ILLUMINANTS[obs].get(illuminant, colour.CCS_ILLUMINANTS[obs]["D65"])
    xyz = colour.Lab_to_XYZ(lab, white)
    rgb = colour.XYZ_to_RGB(
        xyz, "sRGB", illuminant=white, chromatic_adaptation_transform="CAT02",
        apply_cctf_encoding=False,
    )
    tol = 2e-3
    negative = np.any(rgb < -tol, axis=-1)
    too_bright = (lab[:, 0] <= 100.0) & np.any(rgb > 1.0 + tol, axis=-1)
    return bool(np.any(negative | too_bright))


def _state_flags(
    control: np.ndarray, status: Sequence[str], lab: np.ndarray, illuminant: str, observer: str,
    edit_flags: Iterable[str],
) -> tuple[frozenset[str], tuple[tuple[str, str], ...]]:
    flags = set(edit_flags)
    per: dict[str, list[str]] = {}
    for k, ch in enumerate(CHANNELS):
        face, flop, tc = control[k]
        if abs(face - flop) <= _FLAT_TOL * max(1.0, abs(face)) or tc <= 0:
            per.setdefault("face_equals_flop", []).append(f"{ch}*")
        if status[k] == "non_unique":
            per.setdefault("fit_non_unique", []).append(f"{ch}*")
        if status[k] == "at_bound":
            per.setdefault("fit_at_bound", []).append(f"{ch}*")
    flags.update(per)
    cp = control
    curve = np.asarray(evaluate(_GAMUT_ANGLES[:, None], cp[:, 0], cp[:, 1], cp[:, 2]))
    if out_of_srgb_gamut(np.concatenate([curve, lab.reshape(-1, 3)]), illuminant, observer):
        flags.add("out_of_gamut")
    return frozenset(flags), tuple(sorted((k, ", ".join(v)) for k, v in per.items()))


def _rebuild(
    design: Design, *, lab: np.ndarray, control: np.ndarray, status: Sequence[str],
    edit_flags: Iterable[str] = (), **changes: Any,
) -> Design:
    """A new Design with the given data/control points; recomputes the flags."""
    illuminant = changes.get("illuminant", design.illuminant)
    observer = changes.get("observer", design.observer)
    flags, per = _state_flags(control, status, lab, illuminant, observer, edit_flags)
    changes.setdefault("kind", "designed")
    changes.setdefault("bands", None)
    return dataclasses.replace(
        design,
        lab=tuple(tuple(float(v) for v in row) for row in lab),
        control=tuple(tuple(float(v) for v in row) for row in control),
        status=tuple(str(s) for s in status),
        flags=flags,
        flag_channels=per,
        **changes,
    )


def _refit(design: Design, lab: np.ndarray, edit_flags: Iterable[str] = (), **changes) -> Design:
    """Paper 5.1: new data points, clamped curve refitted with the exact fitter."""
    angles = np.asarray(design.angles_deg, dtype=float)
    result = fit_one(angles, lab.T)
    control = np.stack(
        [np.asarray(result.face), np.asarray(result.flop), np.asarray(result.theta_c_deg)], axis=1
    )
    return _rebuild(
        design, lab=lab, control=control, status=list(np.asarray(result.status)),
        edit_flags=edit_flags, **changes,
    )


def _curve_status(control: np.ndarray) -> list[str]:
    out = []
    for face, flop, tc in control:
        if abs(face - flop) <= _FLAT_TOL * max(1.0, abs(face)) or tc <= 0:
            out.append("flat")
        elif tc >= TRAVEL_MAX_DEG:
            out.append("at_bound")
        else:
            out.append("ok")
    return out


def _regenerate(design: Design, control: np.ndarray, edit_flags: Iterable[str] = ()) -> Design:
    """Paper 5.3: new control points; data points re-sampled from the curve."""
    angles = np.asarray(design.angles_deg, dtype=float)
    lab = np.asarray(evaluate(angles[:, None], control[:, 0], control[:, 1], control[:, 2]))
    return _rebuild(
        design, lab=lab, control=control, status=_curve_status(control), edit_flags=edit_flags
    )


def _clamp_lab(lab: np.ndarray) -> tuple[np.ndarray, bool]:
    lo = np.array([0.0, -AB_LIMIT, -AB_LIMIT])
    hi = np.array([L_MAX, AB_LIMIT, AB_LIMIT])
    clamped = np.clip(lab, lo, hi)
    return clamped, bool(np.any(clamped != lab))


# -- building and saving -----------------------------------------------------------


def _mean_by_angle(
    angles: Sequence[float], lab: Sequence[Sequence[float]], excluded: Iterable[float]
) -> tuple[np.ndarray, np.ndarray]:
    """Distinct non-negative, non-excluded angles and the mean L*a*b* (replicates) at each."""
    a = np.asarray(angles, dtype=float)
    v = np.asarray(lab, dtype=float).reshape(-1, 3)
    keep = (a >= 0) & ~np.isin(a, np.asarray(list(excluded), dtype=float))
    a, v = a[keep], v[keep]
    uniq = np.unique(a)
    means = np.stack([v[a == u].mean(axis=0) for u in uniq]) if len(uniq) else np.zeros((0, 3))
    return uniq, means


def design_from_sample(sample: Sample, gloss_gu: float | None = None) -> Design:
    """A design from a control-point document sample (measured or designed).

    The data points are the sample's non-excluded, non-negative angles, replicates
    averaged (a least-squares fit to equal-count replicates equals the fit to their
    means); the control points are the document's, unchanged.
    """
    angles, lab = _mean_by_angle(sample.angles_deg, sample.lab, sample.excluded_angles_deg)
    if len(angles) < 3:
        raise ValueError(
            f"sample {sample.name!r} has {len(angles)} usable angle(s); a design needs at least 3"
        )
    gu = gloss_gu if gloss_gu is not None else sample.extra.get("gloss_gu", DEFAULT_GLOSS_GU)
    try:
        gu = float(gu)
    except (TypeError, ValueError):
        gu = DEFAULT_GLOSS_GU
    if not math.isfinite(gu):
        gu = DEFAULT_GLOSS_GU
    control = sample.control_points()
    status = [sample.channels[c].status for c in CHANNELS]
    base = Design(
        name=sample.name, angles_deg=tuple(float(a) for a in angles), lab=(), control=(),
        source=sample.source, illuminant=sample.illuminant, observer=sample.observer,
        illumination_deg=sample.illumination_deg,
    )
    edit = {"gloss_clamped"} if not GLOSS_RANGE_GU[0] <= gu <= GLOSS_RANGE_GU[1] else set()
    return _rebuild(
        base, lab=lab, control=control, status=status, edit_flags=edit,
        gloss_gu=_clamp(gu, *GLOSS_RANGE_GU), kind=sample.kind, bands=sample.extra.get("bands"),
    )


def design_from_control(
    name: str,
    control: np.ndarray,
    angles_deg: Sequence[float] = MANUFACTURE_ANGLES_DEG,
    gloss_gu: float = DEFAULT_GLOSS_GU,
) -> Design:
    """A new design from control points (3, 3); data points sampled at ``angles_deg``."""
    base = Design(name=name, angles_deg=tuple(float(a) for a in angles_deg), lab=(), control=())
    base = dataclasses.replace(base, gloss_gu=_clamp(float(gloss_gu), *GLOSS_RANGE_GU))
    control, flags = _clamped_control(np.asarray(control, dtype=float))
    return _regenerate(base, control, flags)


def design_to_sample(design: Design) -> Sample:
    """The design as a control-point document sample, ``extra["kind"]`` and ``"gloss_gu"``.

    Channel records carry the design's control points, the coefficients derived
    from them (paper eq. 3), the residual sum of squares of the data points against
    the curve and the status; ``fit_rms_delta_e00`` is the RMS CIEDE2000 between
    data points and curve (colour-science).
    """
    import colour

    lab = design.lab_array()
    curve = design.curve(np.asarray(design.angles_deg))
    coeffs = design.coefficients()
    rss = np.sum((lab - curve) ** 2, axis=0)
    channels = {
        c: ChannelFit(
            face=design.control[k][0], flop=design.control[k][1],
            theta_c_deg=design.control[k][2], A=float(coeffs[k, 0]), B=float(coeffs[k, 1]),
            C=float(coeffs[k, 2]), rss=float(rss[k]), status=design.status[k],
        )
        for k, c in enumerate(CHANNELS)
    }
    de = np.asarray(colour.delta_E(lab, curve, method="CIE 2000"))
    extra: dict[str, Any] = {"kind": design.kind, "gloss_gu": float(design.gloss_gu)}
    if design.bands is not None:
        extra["bands"] = design.bands
    return Sample(
        name=design.name, source=design.source or "gonio view",
        illumination_deg=design.illumination_deg, illuminant=design.illuminant,
        observer=design.observer, angles_deg=tuple(design.angles_deg), lab=tuple(design.lab),
        excluded_angles_deg=(), clamp="per-channel", channels=channels,
        fit_rms_delta_e00=float(np.sqrt(np.mean(de**2))), extra=extra,
    )


def save_designs(path: str | os.PathLike, designs: Iterable[Design]) -> None:
    """Save designs as a control-point document (atomic write)."""
    document.save(path, [design_to_sample(d) for d in designs])


def load_designs(path: str | os.PathLike) -> list[Design]:
    """Every sample of a control-point document as a design (raises InputError)."""
    return [design_from_sample(s) for s in document.load(path)]


def export_for_manufacture(
    design: Design, angles_deg: Sequence[float] = MANUFACTURE_ANGLES_DEG
) -> Design:
    """The design's curve sampled at the standard instrument geometries (45as15..110).

    What a paint lab matches against: the same control points and gloss, data points
    exactly on the curve at the angles a multi-angle spectrophotometer measures.
    """
    angles = tuple(float(a) for a in angles_deg)
    moved = dataclasses.replace(design, angles_deg=angles, illumination_deg=45.0)
    kept = design.flags & {"travel_clamped", "lab_clamped", "gloss_clamped"}
    return _regenerate(moved, design.control_points(), kept)


# -- data-point editor (paper 5.1) ------------------------------------------------


def move_point(design: Design, index: int, channel: int, value: float) -> Design:
    """Set data point ``index`` of channel ``channel`` (0 L*, 1 a*, 2 b*) and refit."""
    lab = design.lab_array()
    lo, hi = _limits(channel)
    v = float(value) if math.isfinite(float(value)) else lab[index, channel]
    lab[index, channel] = _clamp(v, lo, hi)
    flags = {"lab_clamped"} if lab[index, channel] != v else set()
    return _refit(design, lab, flags)


def move_point_ab(design: Design, index: int, a: float, b: float) -> Design:
    """Move data point ``index`` on the a*-b* plot and refit."""
    lab = design.lab_array()
    req = np.array([lab[index, 0], a, b], dtype=float)
    req = np.where(np.isfinite(req), req, lab[index])
    lab[index], clamped = _clamp_lab(req)
    return _refit(design, lab, {"lab_clamped"} if clamped else set())


# -- hue, saturation, brightness (paper 5.2) ---------------------------------------


def hsb_transform(
    design: Design, hue_deg: float = 0.0, saturation: float = 1.0, brightness: float = 0.0
) -> Design:
    """Rotate a*b* by ``hue_deg`` and scale by ``saturation`` about the neutral axis
    (a* = b* = 0), shift L* by ``brightness``; all data points as a group, then refit.

    Rotation keeps the distances between the points, scaling keeps their ratios and
    the shift keeps the L* differences: the relative spacing of the colour family is
    kept (paper 5.2), unless a point is clamped (flag ``lab_clamped``).
    """
    lab = design.lab_array()
    h = math.radians(float(hue_deg))
    s = max(0.0, float(saturation)) if math.isfinite(float(saturation)) else 1.0
    rot = np.array([[math.cos(h), -math.sin(h)], [math.sin(h), math.cos(h)]])
    out = lab.copy()
    out[:, 1:] = s * lab[:, 1:] @ rot.T
    out[:, 0] = lab[:, 0] + (float(brightness) if math.isfinite(float(brightness)) else 0.0)
    out, clamped = _clamp_lab(out)
    return _refit(design, out, {"lab_clamped"} if clamped else set())


def shift_lightness(design: Design, delta_L: float) -> Design:
    """Brightness: drag the line through the mean L* by ``delta_L`` (paper 5.2)."""
    return hsb_transform(design, brightness=delta_L)


def hsb_handle(design: Design) -> tuple[float, float, float]:
    """(mean a*, mean b*, mean L*) of the data points: where the HSB handles sit."""
    lab = design.lab_array()
    m = lab.mean(axis=0)
    return float(m[1]), float(m[2]), float(m[0])


def move_hsb_handle(design: Design, a: float, b: float) -> Design:
    """Drag the hue/saturation handle (the mean a*b*) to (a, b).

    The angle change about the neutral axis is the hue rotation, the ratio of
    distances from it the saturation scale. A neutral colour (mean chroma below
    0.5) has no hue to rotate: its points are moved as a group instead (flag
    ``neutral_hue``).
    """
    a0, b0, _ = hsb_handle(design)
    c0 = math.hypot(a0, b0)
    if not (math.isfinite(a) and math.isfinite(b)):
        return design
    if c0 < 0.5:
        lab = design.lab_array()
        lab[:, 1] += a - a0
        lab[:, 2] += b - b0
        lab, clamped = _clamp_lab(lab)
        return _refit(design, lab, {"neutral_hue"} | ({"lab_clamped"} if clamped else set()))
    hue = math.degrees(math.atan2(b, a) - math.atan2(b0, a0))
    return hsb_transform(design, hue_deg=hue, saturation=math.hypot(a, b) / c0)


# -- face, flop and travel picker (paper 5.3) --------------------------------------


def _clamped_control(control: np.ndarray) -> tuple[np.ndarray, set[str]]:
    flags: set[str] = set()
    c = np.array(control, dtype=float)
    bad = ~np.isfinite(c)
    if np.any(bad):
        c[bad] = 0.0
        flags.add("lab_clamped")
    for k in range(3):
        lo, hi = _limits(k)
        for j in (0, 1):
            v = _clamp(c[k, j], lo, hi)
            if v != c[k, j]:
                flags.add("lab_clamped")
                c[k, j] = v
        tc = _clamp(c[k, 2], TRAVEL_MIN_DEG, TRAVEL_MAX_DEG)
        if tc != c[k, 2]:
            flags.add("travel_clamped")
            c[k, 2] = tc
    return c, flags


def set_control(
    design: Design,
    channel: int,
    face: float | None = None,
    flop: float | None = None,
    theta_c_deg: float | None = None,
) -> Design:
    """Edit control points of one channel (handles on the L*, a*, b* plots).

    Travel is dragged horizontally, face and flop vertically; the data points and
    coefficients are regenerated from the new curve.
    """
    control = design.control_points()
    flags: set[str] = set()
    for j, v in enumerate((face, flop, theta_c_deg)):
        if v is None:
            continue
        v = float(v)
        if not math.isfinite(v):
            continue
        lo, hi = (TRAVEL_MIN_DEG, TRAVEL_MAX_DEG) if j == 2 else _limits(channel)
        control[channel, j] = _clamp(v, lo, hi)
        if control[channel, j] != v:
            flags.add("travel_clamped" if j == 2 else "lab_clamped")
    return _regenerate(design, control, flags)


def set_travel(design: Design, theta_c_deg: float, channels: Iterable[int] = (0, 1, 2)) -> Design:
    """Set the travel of several channels at once."""
    control = design.control_points()
    flags: set[str] = set()
    for k in channels:
        tc = float(theta_c_deg) if math.isfinite(float(theta_c_deg)) else control[k, 2]
        control[k, 2] = _clamp(tc, TRAVEL_MIN_DEG, TRAVEL_MAX_DEG)
        if control[k, 2] != tc:
            flags.add("travel_clamped")
    return _regenerate(design, control, flags)


def _set_ab(design: Design, column: int, a: float, b: float) -> Design:
    control = design.control_points()
    flags: set[str] = set()
    for k, v in ((1, a), (2, b)):
        v = float(v) if math.isfinite(float(v)) else control[k, column]
        control[k, column] = _clamp(v, -AB_LIMIT, AB_LIMIT)
        if control[k, column] != v:
            flags.add("lab_clamped")
    return _regenerate(design, control, flags)


def set_face_ab(design: Design, a: float, b: float) -> Design:
    """Drag the arrowhead (the face colour) on the a*-b* plot."""
    return _set_ab(design, 0, a, b)


def set_flop_ab(design: Design, a: float, b: float) -> Design:
    """Drag the arrow's tail (the flop colour) on the a*-b* plot."""
    return _set_ab(design, 1, a, b)


def move_arrow(design: Design, da: float, db: float) -> Design:
    """Drag the whole arrow: face and flop a*b* move together by (da, db)."""
    control = design.control_points()
    requested = control.copy()
    requested[1, :2] += da
    requested[2, :2] += db
    new, flags = _clamped_control(requested)
    control[1:, :2] = new[1:, :2]
    return _regenerate(design, control, flags & {"lab_clamped"})


# -- gloss (paper 5.5) ---------------------------------------------------------------


def set_gloss(design: Design, gloss_gu: float) -> Design:
    """60° gloss in GU, clamped to 0..100 (the virtual glossmeter's range)."""
    g = float(gloss_gu)
    if not math.isfinite(g):
        return design
    c = _clamp(g, *GLOSS_RANGE_GU)
    flags = (design.flags - {"gloss_clamped"}) | ({"gloss_clamped"} if c != g else set())
    return dataclasses.replace(design, gloss_gu=c, flags=frozenset(flags), kind="designed")


# -- variations (paper 5.4) ----------------------------------------------------------

VARIATION_CATEGORIES = ("face", "flop", "travel_gloss")


@dataclasses.dataclass(frozen=True)
class VariationSteps:
    """How far one variation step goes; :meth:`scaled` is the user's step control."""

    colour: float = 5.0  # CIELAB units per step in L*, a* or b*
    travel_pct: float = 20.0  # travel theta_c change per step, percent
    gloss_gu: float = 10.0

    def scaled(self, factor: float) -> VariationSteps:
        f = max(0.0, float(factor))
        return VariationSteps(self.colour * f, self.travel_pct * f, self.gloss_gu * f)


@dataclasses.dataclass(frozen=True)
class Variation:
    """One cell of a variations grid: ``row``/``col`` place it, ``design`` is the edit."""

    label: str
    row: int
    col: int
    design: Design
    is_current: bool = False


def _colour_variations(design: Design, column: int, step: float) -> list[Variation]:
    """3 x 3 a*b* grid (col: a* -,0,+; row: b* +,0,-) and an L* column at col 3."""
    what = "face" if column == 0 else "flop"
    out = []
    cp = design.control_points()
    for row, db in enumerate((1, 0, -1)):
        for col, da in enumerate((-1, 0, 1)):
            if da == 0 and db == 0:
                out.append(Variation("current", row, col, design, True))
                continue
            words = [w for w, d in (("redder", da > 0), ("greener", da < 0),
                                    ("yellower", db > 0), ("bluer", db < 0)) if d]
            new = _set_ab(design, column, cp[1, column] + da * step, cp[2, column] + db * step)
            out.append(Variation(f"{what} {' '.join(words)}", row, col, new))
    for row, dl, word in ((0, 1, "lighter"), (2, -1, "darker")):
        kwargs = {"face" if column == 0 else "flop": cp[0, column] + dl * step}
        out.append(Variation(f"{what} {word}", row, 3, set_control(design, 0, **kwargs)))
    out.append(Variation("current", 1, 3, design, True))
    return out


def _travel_gloss_variations(design: Design, steps: VariationSteps) -> list[Variation]:
    """3 x 3 grid: col = travel shorter / same / longer, row = gloss higher / same / lower."""
    out = []
    for row, dg in enumerate((1, 0, -1)):
        for col, dt in enumerate((-1, 0, 1)):
            if dt == 0 and dg == 0:
                out.append(Variation("current", row, col, design, True))
                continue
            new = design
            words = []
            if dt:
                factor = (1.0 + steps.travel_pct / 100.0) ** dt
                control = design.control_points()
                control[:, 2] = control[:, 2] * factor
                control, flags = _clamped_control(control)
                new = _regenerate(new, control, flags & {"travel_clamped"})
                words.append("longer travel" if dt > 0 else "shorter travel")
            if dg:
                new = set_gloss(new, design.gloss_gu + dg * steps.gloss_gu)
                words.append("glossier" if dg > 0 else "less gloss")
            out.append(Variation(", ".join(words), row, col, new))
    return out


def variations(
    design: Design, category: str, steps: VariationSteps = VariationSteps()
) -> list[Variation]:
    """The variations grid of one category (paper 5.4), current design in the centre.

    ``face`` / ``flop``: a 3 x 3 grid of face (flop) colours one colour step apart
    in a* (columns, greener to redder) and b* (rows, yellower at the top), plus a
    fourth column lighter / current / darker in L*. ``travel_gloss``: 3 x 3, travel
    shorter to longer across, gloss higher to lower down.
    """
    if category == "face":
        return _colour_variations(design, 0, steps.colour)
    if category == "flop":
        return _colour_variations(design, 1, steps.colour)
    if category == "travel_gloss":
        return _travel_gloss_variations(design, steps)
    raise ValueError(f"unknown variations category {category!r} (one of {VARIATION_CATEGORIES})")


# -- undo/redo and palette -------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class History:
    """Undo/redo: ``past`` (oldest first), ``present``, ``future`` (next redo first)."""

    present: Design
    past: tuple[Design, ...] = ()
    future: tuple[Design, ...] = ()
    limit: int = 500

    def commit(self, design: Design) -> History:
        """Make ``design`` current; a no-op when it equals the present one."""
        if design == self.present:
            return self
        past = (self.past + (self.present,))[-self.limit :]
        return History(design, past, (), self.limit)

    @property
    def can_undo(self) -> bool:
        return bool(self.past)

    @property
    def can_redo(self) -> bool:
        return bool(self.future)

    def undo(self) -> History:
        if not self.past:
            return self
        return History(self.past[-1], self.past[:-1], (self.present,) + self.future, self.limit)

    def redo(self) -> History:
        if not self.future:
            return self
        return History(self.future[0], self.past + (self.present,), self.future[1:], self.limit)


@dataclasses.dataclass(frozen=True)
class Palette:
    """The designs made or opened in this session (paper 5.6), oldest first."""

    entries: tuple[Design, ...] = ()

    def add(self, design: Design) -> Palette:
        """Append ``design`` unless an equal design is already there."""
        if design in self.entries:
            return self
        return Palette(self.entries + (design,))

    def remove(self, index: int) -> Palette:
        return Palette(self.entries[:index] + self.entries[index + 1 :])

    def __len__(self) -> int:
        return len(self.entries)

    def save(self, path: str | os.PathLike) -> None:
        save_designs(path, self.entries)

    @staticmethod
    def load(path: str | os.PathLike) -> Palette:
        return Palette(tuple(load_designs(path)))


def designs_from_samples(samples: Iterable[Sample]) -> list[Design]:
    """Designs for every sample that has at least three usable angles."""
    out = []
    for s in samples:
        try:
            out.append(design_from_sample(s))
        except ValueError:
            continue
    return out


def bundled_samples() -> list[Sample]:
    """The bundled sample panels (:mod:`gonio_fit.testing.samples`) fitted as documents.

    All replicates at the non-negative geometries are fitted (45as-15 lies on the
    far side of specular and is excluded, as the importer does).
    """
    from gonio_fit.io.document import sample_from_fit
    from gonio_fit.testing import samples as bundled

    by_name: dict[str, list] = {}
    for r in bundled.readings():
        by_name.setdefault(r.name, []).append(r)
    out = []
    for name, rows in by_name.items():
        angles = np.array([r.aspecular_deg for r in rows])
        lab = np.array([r.lab for r in rows])
        keep = angles >= 0
        result = fit_one(angles[keep], lab[keep].T)
        out.append(
            sample_from_fit(
                name=name, angles_deg=angles, lab=lab, fit_result=result,
                source="gonio_fit.testing.samples (bundled)",
                illumination_deg=float(bundled.ILLUMINATION_DEG),
                excluded_angles_deg=sorted(set(angles[~keep].tolist())),
                kind="measured",
            )
        )
    return out
