"""Edits of a design (paper section 5.1-5.3, 5.5): pure functions returning a new Design.

- data-point edits (5.1) move points and refit the curve with the exact fitter;
- hue/saturation/brightness (5.2) rotate and scale all points in a*b* about the
  neutral axis and shift L*, keeping the relative spacing, then refit;
- face/flop/travel θc edits (5.3) change control points and regenerate the data
  points from the curve;
- gloss (5.5) sets the 60° gloss;
- the model (issue 14, item 3): :func:`set_model` switches a design between the
  clamped quadratic and the stretched exponential; on a stretched design the same
  face/flop/travel edits move its face (at 15°), flop and shared τ, and
  :func:`set_sharpness` its p.

Degenerate requests never raise: values are clamped and the result's flags say so.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable

import numpy as np
from gonio_fit.viewer.design.state import (
    AB_LIMIT,
    GLOSS_RANGE_GU,
    MODELS,
    SEXP_SHARPNESS_RANGE,
    SEXP_TAU_RANGE_DEG,
    TRAVEL_MAX_DEG,
    TRAVEL_MIN_DEG,
    Design,
    Stretched,
    clamp,
    clamp_lab,
    clamped_control,
    limits,
    rebuild,
    refit,
    regenerate,
    regenerate_stretched,
)

from gonio_fit.measured import ResidualLayer

#: Clamping flags an edit that changes neither data nor control points keeps.
_KEPT_FLAGS = frozenset({"travel_clamped", "lab_clamped", "gloss_clamped"})

__all__ = [
    "hsb_handle",
    "hsb_transform",
    "move_arrow",
    "move_hsb_handle",
    "move_point",
    "move_point_ab",
    "set_ab",
    "set_control",
    "set_face_ab",
    "set_flop_ab",
    "set_fade",
    "set_gloss",
    "set_model",
    "set_sharpness",
    "set_travel",
    "shift_lightness",
]


# -- data-point editor (paper 5.1) ------------------------------------------------


def move_point(design: Design, index: int, channel: int, value: float) -> Design:
    """Set data point ``index`` of channel ``channel`` (0 L*, 1 a*, 2 b*) and refit."""
    lab = design.lab_array()
    lo, hi = limits(channel)
    v = float(value) if math.isfinite(float(value)) else lab[index, channel]
    lab[index, channel] = clamp(v, lo, hi)
    flags = {"lab_clamped"} if lab[index, channel] != v else set()
    return refit(design, lab, flags)


def move_point_ab(design: Design, index: int, a: float, b: float) -> Design:
    """Move data point ``index`` on the a*-b* plot and refit."""
    lab = design.lab_array()
    req = np.array([lab[index, 0], a, b], dtype=float)
    req = np.where(np.isfinite(req), req, lab[index])
    lab[index], clamped = clamp_lab(req)
    return refit(design, lab, {"lab_clamped"} if clamped else set())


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
    out, clamped = clamp_lab(out)
    return refit(design, out, {"lab_clamped"} if clamped else set())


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
        lab, clamped = clamp_lab(lab)
        return refit(design, lab, {"neutral_hue"} | ({"lab_clamped"} if clamped else set()))
    hue = math.degrees(math.atan2(b, a) - math.atan2(b0, a0))
    return hsb_transform(design, hue_deg=hue, saturation=math.hypot(a, b) / c0)


# -- face, flop and travel picker (paper 5.3) --------------------------------------


def set_control(
    design: Design,
    channel: int,
    face: float | None = None,
    flop: float | None = None,
    theta_c_deg: float | None = None,
) -> Design:
    """Edit control points of one channel (handles on the L*, a*, b* plots).

    Travel is dragged horizontally, face and flop vertically; the data points and
    coefficients are regenerated from the new curve. On a stretched design the travel
    is τ, shared by the three channels.
    """
    if design.stretched is not None:
        return _set_stretched(design, channel, face, flop, theta_c_deg)
    control = design.control_points()
    flags: set[str] = set()
    for j, v in enumerate((face, flop, theta_c_deg)):
        if v is None:
            continue
        v = float(v)
        if not math.isfinite(v):
            continue
        lo, hi = (TRAVEL_MIN_DEG, TRAVEL_MAX_DEG) if j == 2 else limits(channel)
        control[channel, j] = clamp(v, lo, hi)
        if control[channel, j] != v:
            flags.add("travel_clamped" if j == 2 else "lab_clamped")
    return regenerate(design, control, flags)


def _moved(st: Stretched, channel: int, face, flop, tau_deg,
           flags: set[str]) -> Stretched:
    """``st`` with one channel's face/flop and the shared τ set (None: kept), clamped;
    what was clamped is added to ``flags``."""
    face_v, flop_v = list(st.face), list(st.flop)
    tau = st.tau_deg
    lo, hi = limits(channel)
    for values, v in ((face_v, face), (flop_v, flop)):
        if v is None or not math.isfinite(float(v)):
            continue
        values[channel] = clamp(float(v), lo, hi)
        if values[channel] != float(v):
            flags.add("lab_clamped")
    if tau_deg is not None and math.isfinite(float(tau_deg)):
        tau = clamp(float(tau_deg), *SEXP_TAU_RANGE_DEG)
        if tau != float(tau_deg):
            flags.add("travel_clamped")
    return st.replace(face=tuple(face_v), flop=tuple(flop_v), tau_deg=tau)


def _set_stretched(design: Design, channel: int, face, flop, tau_deg) -> Design:
    flags: set[str] = set()
    st = _moved(design.stretched, channel, face, flop, tau_deg, flags)
    return regenerate_stretched(design, st, flags)


def set_sharpness(design: Design, sharpness: float) -> Design:
    """A stretched design's sharpness p (clamped to the fit's range); a clamped design is
    returned as is (the paper's curve has no such handle)."""
    p = float(sharpness)
    if design.stretched is None or not math.isfinite(p):
        return design
    c = clamp(p, *SEXP_SHARPNESS_RANGE)
    return regenerate_stretched(design, design.stretched.replace(sharpness=c),
                                {"travel_clamped"} if c != p else set())


def set_model(design: Design, model: str) -> Design:
    """The design with ``model`` ("clamped" or "sexp") as its curve.

    To "sexp": the stretched exponential fitted globally to the data points (minus
    the faded residual layer); back to "clamped": the paper's control points, which
    every edit kept fitted. Data points stay; a kept residual layer is rebuilt against
    the new model, so the curve still passes through the readings at fade 1. Raises
    ValueError for a model not in :data:`MODELS`, or where the stretched fit cannot
    run (fewer than 3 angles above 0°).
    """
    if model not in MODELS:
        raise ValueError(f"model must be one of {', '.join(MODELS)}, not {model!r}")
    if model == design.model:
        return design
    angles = np.asarray(design.angles_deg, dtype=float)
    target = design.lab_array() - design.residual_at(angles)
    st = Stretched.fitted(angles, target) if model == "sexp" else None
    new = dataclasses.replace(design, stretched=st)
    residual = design.residual
    if residual is not None:
        at = np.asarray(residual.angles_deg)
        full = design.model_curve(at) + residual.with_fade(1.0)(at)
        residual = ResidualLayer(at, full - new.model_curve(at), residual.fade)
    kept = design.flags & _KEPT_FLAGS
    if st is None:
        return rebuild(new, lab=design.lab_array(), control=design.control_points(),
                       status=design.status, edit_flags=kept, residual=residual)
    return refit(new, design.lab_array(), kept, refit_stretched=False, residual=residual)


def set_travel(design: Design, theta_c_deg: float, channels: Iterable[int] = (0, 1, 2)) -> Design:
    """Set the travel of several channels at once (a stretched design's shared τ)."""
    if design.stretched is not None:
        return _set_stretched(design, 0, None, None, theta_c_deg)
    control = design.control_points()
    flags: set[str] = set()
    for k in channels:
        tc = float(theta_c_deg) if math.isfinite(float(theta_c_deg)) else control[k, 2]
        control[k, 2] = clamp(tc, TRAVEL_MIN_DEG, TRAVEL_MAX_DEG)
        if control[k, 2] != tc:
            flags.add("travel_clamped")
    return regenerate(design, control, flags)


def set_ab(design: Design, column: int, a: float, b: float) -> Design:
    """a*, b* of the face (``column`` 0) or flop (1) control points."""
    if design.stretched is not None:
        flags: set[str] = set()
        st = design.stretched
        for k, v in ((1, a), (2, b)):
            st = _moved(st, k, v if column == 0 else None, v if column == 1 else None, None,
                        flags)
        return regenerate_stretched(design, st, flags)
    control = design.control_points()
    flags: set[str] = set()
    for k, v in ((1, a), (2, b)):
        v = float(v) if math.isfinite(float(v)) else control[k, column]
        control[k, column] = clamp(v, -AB_LIMIT, AB_LIMIT)
        if control[k, column] != v:
            flags.add("lab_clamped")
    return regenerate(design, control, flags)


def set_face_ab(design: Design, a: float, b: float) -> Design:
    """Drag the arrowhead (the face colour) on the a*-b* plot."""
    return set_ab(design, 0, a, b)


def set_flop_ab(design: Design, a: float, b: float) -> Design:
    """Drag the arrow's tail (the flop colour) on the a*-b* plot."""
    return set_ab(design, 1, a, b)


def move_arrow(design: Design, da: float, db: float) -> Design:
    """Drag the whole arrow: face and flop a*b* move together by (da, db)."""
    if design.stretched is not None:
        flags: set[str] = set()
        st, h = design.stretched, design.handles()
        for k, d in ((1, da), (2, db)):
            st = _moved(st, k, h[k, 0] + d, h[k, 1] + d, None, flags)
        return regenerate_stretched(design, st, flags & {"lab_clamped"})
    control = design.control_points()
    requested = control.copy()
    requested[1, :2] += da
    requested[2, :2] += db
    new, flags = clamped_control(requested)
    control[1:, :2] = new[1:, :2]
    return regenerate(design, control, flags & {"lab_clamped"})


# -- gloss (paper 5.5) ---------------------------------------------------------------


def set_gloss(design: Design, gloss_gu: float) -> Design:
    """60° gloss in GU, clamped to 0..100 (the virtual glossmeter's range)."""
    g = float(gloss_gu)
    if not math.isfinite(g):
        return design
    c = clamp(g, *GLOSS_RANGE_GU)
    flags = (design.flags - {"gloss_clamped"}) | ({"gloss_clamped"} if c != g else set())
    return dataclasses.replace(design, gloss_gu=c, flags=frozenset(flags), kind="designed")


# -- the measurement kept (residual layer) -----------------------------------------


def set_fade(design: Design, fade: float) -> Design:
    """Fade the residual layer (0 = the bare clamped quadratic, 1 = through the readings);
    clamped to 0..1. Data and control points stay; a design without a layer is returned
    as is."""
    f = float(fade)
    if design.residual is None or not math.isfinite(f):
        return design
    f = clamp(f, 0.0, 1.0)
    if f == design.residual.fade:
        return design
    layer = design.residual.with_fade(f)
    return rebuild(design, lab=design.lab_array(), control=design.control_points(),
                   status=design.status, edit_flags=design.flags & _KEPT_FLAGS,
                   residual=layer)
