"""One design and how every edit rebuilds it (paper section 2.1 and 5).

A :class:`Design` holds one goniochromatic colour in the paper's three synchronised
forms: data points (L*, a*, b* at aspecular angles), control points (face, flop and
travel θc per channel) and the coefficients A, B, C derived from the control points
(paper eq. 3), plus a 60° gloss value (section 5.5). Designs are immutable; the
helpers here rebuild one after an edit and recompute what the window warns about
(:attr:`Design.flags`).

A design opened from a measured sample also keeps what the three handles cannot
hold: its :class:`~gonio_fit.measured.ResidualLayer` (readings minus the fitted
clamped quadratic, interpolated between the readings, zero at 0° and 180°, times a
fade in 0..1). Its curve (:meth:`Design.curve`, what the plots show and the
renderer's table is built from) is ``model + fade · layer``: with the fitted handles
and fade 1 it passes exactly through the readings. A handle edit moves the model
and the layer rides on it unchanged (it is stored against the aspecular angle); a
data-point edit refits the model to the data points minus the faded layer, so the
curve stays the best fit to the points. The control points stay the paper's.

A design may use the stretched exponential instead (issue 14, item 3;
:mod:`gonio_fit.fit.stretched`): :class:`Stretched` holds its face (at 15°) and flop
per channel and the travel τ and sharpness p shared by the three. Its curve is then
the design's model and the handles (:meth:`Design.handles`) are face, flop and τ;
``control`` stays the paper's clamped quadratic, refitted to the data points after
every edit, so what is exported is still what formulation software reads. A
data-point edit refits the stretched face and flop with τ and p held (closed form,
fast enough for every mouse move); :func:`gonio_fit.viewer.design.edits.set_model`
fits all four globally (tenths of a second), once. The clamped quadratic stays the
default.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from gonio_fit.viewer.design.gamut import GAMUT_ANGLES_DEG, outside_angles

from gonio_fit import gloss
from gonio_fit.fit import fit_one
from gonio_fit.fit import stretched as sexp
from gonio_fit.measured import ResidualLayer
from gonio_fit.model import control_to_coefficients, evaluate

__all__ = [
    "AB_LIMIT",
    "CHANNELS",
    "DEFAULT_GLOSS_GU",
    "FLAG_TEXT",
    "GLOSS_RANGE_GU",
    "L_MAX",
    "MANUFACTURE_ANGLES_DEG",
    "TRAVEL_MAX_DEG",
    "TRAVEL_MIN_DEG",
    "Design",
    "Stretched",
    "describe_flags",
    "design_from_control",
]

CHANNELS = ("L", "a", "b")
#: Travel θc below this is a step at 0° (the curve is flop everywhere); a drag to 0
#: or below stops here.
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
#: Standard multi-angle instrument geometries (45as15 ... 45as110) for export.
MANUFACTURE_ANGLES_DEG = (15.0, 25.0, 45.0, 75.0, 110.0)
_FLAT_TOL = 1e-9

FLAG_TEXT = {
    "travel_clamped": f"travel θc clamped to {TRAVEL_MIN_DEG:g}..{TRAVEL_MAX_DEG:g}°",
    "lab_clamped": f"colour clamped to L* 0..{L_MAX:g}, a*/b* ±{AB_LIMIT:g}",
    "gloss_clamped": "gloss clamped to 0..100 GU",
    "face_equals_flop": "face = flop in {detail}: no colour travel there",
    "out_of_gamut": "outside the display gamut at {detail} (brighter than white or too "
                    "saturated; shown gamut-mapped)",
    "fit_non_unique": "fit not unique in {detail} (travel θc not determined by the data)",
    "fit_at_bound": "fitted travel θc at the 180° bound in {detail}",
    "neutral_hue": "colour is neutral: hue/saturation handle moved all points instead",
}


def clamp(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


def limits(channel: int) -> tuple[float, float]:
    return (0.0, L_MAX) if channel == 0 else (-AB_LIMIT, AB_LIMIT)


ArrayLikeFloat = Sequence[float] | np.ndarray | float
MODELS = ("clamped", "sexp")
#: The travel τ a handle can set (the plot's angle range; the fit allows up to
#: :data:`gonio_fit.fit.stretched.TAU_MAX_DEG`).
SEXP_TAU_RANGE_DEG = (sexp.TAU_MIN_DEG, TRAVEL_MAX_DEG)
SEXP_SHARPNESS_RANGE = (sexp.P_MIN, sexp.P_MAX)


@dataclasses.dataclass(frozen=True)
class Stretched:
    """A design's stretched-exponential model: ``flop + (face - flop) exp(s(15°) - s(θ))``
    with ``s(θ) = (θ/τ)^p``, θ held to ``[lo_deg, hi_deg]`` outside it
    (:func:`gonio_fit.fit.stretched.evaluate`)."""

    face: tuple[float, float, float]
    flop: tuple[float, float, float]
    tau_deg: float
    sharpness: float
    lo_deg: float
    hi_deg: float

    def __call__(self, angles_deg: ArrayLikeFloat) -> np.ndarray:
        """L*, a*, b* at ``angles_deg``: shape (..., 3)."""
        theta = np.asarray(angles_deg, dtype=float)[..., None]
        return np.asarray(sexp.evaluate(theta, np.array(self.face), np.array(self.flop),
                                        self.tau_deg, self.sharpness, self.lo_deg,
                                        self.hi_deg))

    def basis(self, angles_deg: ArrayLikeFloat) -> np.ndarray:
        """The shape (face 1, flop 0) at ``angles_deg``: the curve is flop + (face - flop)
        times this."""
        theta = np.asarray(angles_deg, dtype=float)
        return np.asarray(sexp.evaluate(theta, 1.0, 0.0, self.tau_deg, self.sharpness,
                                        self.lo_deg, self.hi_deg))

    def handles(self) -> np.ndarray:
        """(3, 3): rows L, a, b; columns face, flop, τ."""
        return np.stack([self.face, self.flop, [self.tau_deg] * 3], axis=1).astype(float)

    def replace(self, **changes: Any) -> Stretched:
        return dataclasses.replace(self, **changes)

    def refit_linear(self, angles_deg: np.ndarray, lab: np.ndarray) -> Stretched:
        """Face and flop of every channel refitted to ``lab`` (n, 3) by least squares
        with τ and p held (linear in flop and face - flop: closed form)."""
        phi = self.basis(angles_deg)
        X = np.stack([np.ones_like(phi), phi], axis=1)
        coef, *_ = np.linalg.lstsq(X, np.asarray(lab, dtype=float), rcond=None)
        flop, delta = coef
        return self.replace(face=tuple(float(v) for v in flop + delta),
                            flop=tuple(float(v) for v in flop))

    def to_json(self) -> dict:
        return {"face": list(self.face), "flop": list(self.flop), "tau_deg": self.tau_deg,
                "sharpness": self.sharpness, "range_deg": [self.lo_deg, self.hi_deg]}

    @staticmethod
    def from_json(data: dict) -> Stretched:
        """Raises KeyError, TypeError or ValueError on malformed data."""
        lo, hi = (float(v) for v in data["range_deg"])
        out = Stretched(tuple(float(v) for v in data["face"]),
                        tuple(float(v) for v in data["flop"]), float(data["tau_deg"]),
                        float(data["sharpness"]), lo, hi)
        values = [*out.face, *out.flop, out.tau_deg, out.sharpness, lo, hi]
        if len(out.face) != 3 or len(out.flop) != 3 or not np.all(np.isfinite(values)):
            raise ValueError("stretched model: face and flop need 3 finite values each")
        if not (0.0 < lo <= hi and out.tau_deg > 0 and out.sharpness > 0):
            raise ValueError("stretched model: range, tau_deg and sharpness must be positive")
        return out

    @staticmethod
    def fitted(angles_deg: np.ndarray, lab: np.ndarray) -> Stretched:
        """The globally optimal fit (:func:`gonio_fit.fit.stretched.fit`) to ``lab`` (n, 3)."""
        f = sexp.fit(np.asarray(angles_deg, dtype=float), np.asarray(lab, dtype=float))
        return Stretched(tuple(float(v) for v in f.face), tuple(float(v) for v in f.flop),
                         float(f.tau_deg), float(f.sharpness), float(f.lo_deg),
                         float(f.hi_deg))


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
    #: Per flag, what it is about (channels, or angles for ``out_of_gamut``).
    flag_channels: tuple[tuple[str, str], ...] = ()
    kind: str = "designed"
    source: str = ""
    illuminant: str = "D65"
    observer: str = "10"
    illumination_deg: float | None = 45.0
    #: The uncertainty band of a measured fit (document extra "bands"), dropped by
    #: any edit since it describes the measurement, not the design.
    bands: Any = dataclasses.field(default=None, compare=False)
    #: The measurement kept (measured designs): ``curve = model + residual``; None for
    #: a bare clamped-quadratic design. Compared by identity (edits that keep it keep
    #: the same object).
    residual: ResidualLayer | None = None
    #: The stretched-exponential model, when the design uses it (None: the clamped
    #: quadratic, the default).
    stretched: Stretched | None = None

    @property
    def model(self) -> str:
        """``"clamped"`` (the paper's) or ``"sexp"`` (the stretched exponential)."""
        return "clamped" if self.stretched is None else "sexp"

    @property
    def face_angle_deg(self) -> float:
        """Where the face handle sits: 0° (clamped) or 15° (stretched)."""
        return 0.0 if self.stretched is None else sexp.FACE_ANGLE_DEG

    def handles(self) -> np.ndarray:
        """(3, 3) face, flop, travel of the design's model per channel (clamped: the
        control points; stretched: face, flop and the shared τ)."""
        return self.control_points() if self.stretched is None else self.stretched.handles()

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

    def model_curve(self, angles_deg: ArrayLikeFloat) -> np.ndarray:
        """The design's bare model (the stretched exponential if it uses one, else the
        clamped quadratic) at ``angles_deg``: shape (..., 3)."""
        if self.stretched is not None:
            return self.stretched(angles_deg)
        return self.clamped_curve(angles_deg)

    def clamped_curve(self, angles_deg: ArrayLikeFloat) -> np.ndarray:
        """The paper's clamped quadratic of the control points at ``angles_deg`` (..., 3)."""
        cp = self.control_points()
        theta = np.asarray(angles_deg, dtype=float)[..., None]
        return np.asarray(evaluate(theta, cp[:, 0], cp[:, 1], cp[:, 2]))

    def curve(self, angles_deg: ArrayLikeFloat) -> np.ndarray:
        """The design's L*, a*, b* at ``angles_deg`` (..., 3): the clamped quadratic plus
        the faded residual layer where the design keeps one."""
        model_lab = self.model_curve(angles_deg)
        if self.residual is None:
            return model_lab
        return self.residual.apply(angles_deg, model_lab)

    def residual_at(self, angles_deg: ArrayLikeFloat) -> np.ndarray:
        """The faded residual at ``angles_deg`` (..., 3); zeros without a layer."""
        theta = np.asarray(angles_deg, dtype=float)
        if self.residual is None:
            return np.zeros(theta.shape + (3,))
        return np.asarray(self.residual(theta))

    def face(self) -> np.ndarray:
        return self.control_points()[:, 0]

    def flop(self) -> np.ndarray:
        return self.control_points()[:, 1]

    def travel(self) -> np.ndarray:
        """Travel θc per channel (degrees): where the curve reaches its flop."""
        return self.control_points()[:, 2]

    def messages(self) -> list[str]:
        return describe_flags(self)


def describe_flags(design: Design) -> list[str]:
    """Human-readable lines for :attr:`Design.flags` (what the window shows)."""
    per = dict(design.flag_channels)
    return [FLAG_TEXT[f].format(detail=per.get(f, "")) for f in sorted(design.flags)]


def _angle_ranges(angles: np.ndarray, step: float) -> str:
    """``0–20°, 90–110°`` for consecutive runs of a regular angle grid."""
    runs: list[list[float]] = []
    for a in angles:
        if runs and a - runs[-1][-1] <= step * 1.01:
            runs[-1].append(a)
        else:
            runs.append([a])
    return ", ".join(f"{r[0]:g}°" if len(r) == 1 else f"{r[0]:g}–{r[-1]:g}°" for r in runs)


def _state_flags(
    control: np.ndarray, status: Sequence[str], illuminant: str, observer: str,
    edit_flags: Iterable[str], residual: ResidualLayer | None = None,
    stretched: Stretched | None = None,
) -> tuple[frozenset[str], tuple[tuple[str, str], ...]]:
    flags = set(edit_flags)
    per: dict[str, list[str]] = {}
    handles = control if stretched is None else stretched.handles()
    for k, ch in enumerate(CHANNELS):
        face, flop, tc = handles[k]
        if abs(face - flop) <= _FLAT_TOL * max(1.0, abs(face)) or tc <= 0:
            per.setdefault("face_equals_flop", []).append(f"{ch}*")
        if status[k] == "non_unique":
            per.setdefault("fit_non_unique", []).append(f"{ch}*")
        if status[k] == "at_bound":
            per.setdefault("fit_at_bound", []).append(f"{ch}*")
    flags.update(per)
    detail = {k: ", ".join(v) for k, v in per.items()}
    cp = control
    if stretched is None:
        curve = np.asarray(evaluate(GAMUT_ANGLES_DEG[:, None], cp[:, 0], cp[:, 1], cp[:, 2]))
    else:
        curve = stretched(GAMUT_ANGLES_DEG)
    if residual is not None:
        curve = residual.apply(GAMUT_ANGLES_DEG, curve)
    outside = outside_angles(curve, illuminant, observer)
    if outside.size:
        flags.add("out_of_gamut")
        detail["out_of_gamut"] = _angle_ranges(outside, GAMUT_ANGLES_DEG[1])
    return frozenset(flags), tuple(sorted(detail.items()))


def rebuild(
    design: Design, *, lab: np.ndarray, control: np.ndarray, status: Sequence[str],
    edit_flags: Iterable[str] = (), **changes: Any,
) -> Design:
    """A new Design with the given data/control points; recomputes the flags."""
    illuminant = changes.get("illuminant", design.illuminant)
    observer = changes.get("observer", design.observer)
    residual = changes.get("residual", design.residual)
    stretched = changes.get("stretched", design.stretched)
    flags, per = _state_flags(control, status, illuminant, observer, edit_flags, residual,
                              stretched)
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


def refit(design: Design, lab: np.ndarray, edit_flags: Iterable[str] = (), *,
          refit_stretched: bool = True, **changes) -> Design:
    """Paper 5.1: new data points, clamped curve refitted with the exact fitter (to the
    data points minus the faded residual layer, if the design keeps one); a stretched
    model's face and flop refitted with its τ and p held."""
    angles = np.asarray(design.angles_deg, dtype=float)
    residual = changes.get("residual", design.residual)
    target = lab if residual is None else lab - np.asarray(residual(angles))
    stretched = changes.get("stretched", design.stretched)
    if stretched is not None and refit_stretched:
        changes["stretched"] = stretched.refit_linear(angles, target)
    result = fit_one(angles, target.T)
    control = np.stack(
        [np.asarray(result.face), np.asarray(result.flop), np.asarray(result.theta_c_deg)], axis=1
    )
    return rebuild(
        design, lab=lab, control=control, status=list(np.asarray(result.status)),
        edit_flags=edit_flags, **changes,
    )


def regenerate_stretched(design: Design, stretched: Stretched, edit_flags: Iterable[str] = (),
                         **changes: Any) -> Design:
    """A stretched handle edit: data points re-sampled from the new curve (with the
    residual layer, if kept), the paper's control points refitted to them."""
    angles = np.asarray(design.angles_deg, dtype=float)
    lab = stretched(angles)
    residual = changes.get("residual", design.residual)
    if residual is not None:
        lab = residual.apply(angles, lab)
    return refit(design, lab, edit_flags, refit_stretched=False, stretched=stretched, **changes)


def curve_status(control: np.ndarray) -> list[str]:
    out = []
    for face, flop, tc in control:
        if abs(face - flop) <= _FLAT_TOL * max(1.0, abs(face)) or tc <= 0:
            out.append("flat")
        elif tc >= TRAVEL_MAX_DEG:
            out.append("at_bound")
        else:
            out.append("ok")
    return out


def regenerate(design: Design, control: np.ndarray, edit_flags: Iterable[str] = (),
               **changes: Any) -> Design:
    """Paper 5.3: new control points; data points re-sampled from the curve (the residual
    layer, if kept, rides on the moved model)."""
    angles = np.asarray(design.angles_deg, dtype=float)
    lab = np.asarray(evaluate(angles[:, None], control[:, 0], control[:, 1], control[:, 2]))
    residual = changes.get("residual", design.residual)
    if residual is not None:
        lab = residual.apply(angles, lab)
    return rebuild(
        design, lab=lab, control=control, status=curve_status(control), edit_flags=edit_flags,
        **changes,
    )


def clamp_lab(lab: np.ndarray) -> tuple[np.ndarray, bool]:
    lo = np.array([0.0, -AB_LIMIT, -AB_LIMIT])
    hi = np.array([L_MAX, AB_LIMIT, AB_LIMIT])
    clamped = np.clip(lab, lo, hi)
    return clamped, bool(np.any(clamped != lab))


def clamped_control(control: np.ndarray) -> tuple[np.ndarray, set[str]]:
    """Control points inside the editable ranges, and the flags saying what was clamped."""
    flags: set[str] = set()
    c = np.array(control, dtype=float)
    bad = ~np.isfinite(c)
    if np.any(bad):
        c[bad] = 0.0
        flags.add("lab_clamped")
    for k in range(3):
        lo, hi = limits(k)
        for j in (0, 1):
            v = clamp(c[k, j], lo, hi)
            if v != c[k, j]:
                flags.add("lab_clamped")
                c[k, j] = v
        tc = clamp(c[k, 2], TRAVEL_MIN_DEG, TRAVEL_MAX_DEG)
        if tc != c[k, 2]:
            flags.add("travel_clamped")
            c[k, 2] = tc
    return c, flags


def design_from_control(
    name: str,
    control: np.ndarray,
    angles_deg: Sequence[float] = MANUFACTURE_ANGLES_DEG,
    gloss_gu: float = DEFAULT_GLOSS_GU,
) -> Design:
    """A new design from control points (3, 3); data points sampled at ``angles_deg``."""
    base = Design(name=name, angles_deg=tuple(float(a) for a in angles_deg), lab=(), control=())
    base = dataclasses.replace(base, gloss_gu=clamp(float(gloss_gu), *GLOSS_RANGE_GU))
    control, flags = clamped_control(np.asarray(control, dtype=float))
    return regenerate(base, control, flags)
