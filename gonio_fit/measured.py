"""Colour at the angles nobody measured: the measured curve and the residual layer.

The paper's clamped quadratic (Shimizu, Meyer & Wingard, *Interactive
Goniochromatic Color Design*) is a design model with three handles per channel,
not an interpolator: between the instrument's angles it can miss a measured
paint by more than a straight line through the readings would. This module
keeps the measurement.

Measured curve (:class:`MeasuredCurve`, :func:`measured_curve`)
    For each of L*, a*, b* the monotone piecewise-cubic Hermite interpolant
    (PCHIP; Fritsch & Carlson, SIAM J. Numer. Anal. 17, 1980; scipy's
    ``PchipInterpolator``) through the readings. Replicates at one angle are
    combined by their weights (weighted mean per distinct angle).

    Between two readings the curve is monotone wherever the readings are, never
    overshoots them, and passes exactly through every (combined) reading.

    *Outside the measured range* it blends into the compact model's ends (the
    fitted clamped quadratic of the sample at 0° and at 180°): below the first
    reading a cubic Hermite runs from that reading to the model's value at 0°,
    arriving flat, and above the last reading likewise to the model's value at
    180°. Its slope at the end reading is PCHIP's (a continuous slope), limited
    where needed so that the piece is monotone (Fritsch-Carlson), so it never
    leaves the range between the end reading and the model's end value (no
    extrapolated cubic). The curve between the readings does not depend on
    the ends. Finite on 0–180°, mirrored for negative angles (like the model,
    the curve is even in the aspecular angle) and held beyond 180°.

Residual layer (:class:`ResidualLayer`, :func:`residual_layer`)
    What the three handles cannot hold: the readings minus the compact model at
    the reading angles, interpolated between them by the same monotone Hermite
    construction, and zero at 0° and 180° (so it fades into the bare model at
    the ends). A design draws ``model(θ; handles) + fade · layer(θ)``: with the
    fitted handles and ``fade = 1`` it passes exactly through the readings;
    when a handle moves, the curve moves and the residual shape rides on it
    unchanged (it is stored against the aspecular angle, not the handles);
    ``fade`` in [0, 1] fades it out. It serialises as plain JSON
    (:meth:`ResidualLayer.to_json`) for a saved design's ``extra``; the exported
    control points stay the paper's.

Weights of readings: a sample's ``extra["weights"]`` (one per reading, >= 0) where
present, else all readings count the same. Angles are degrees.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from gonio_fit._arrays import frozen
from gonio_fit._pchip import Pchip
from gonio_fit.io.errors import InputError

if TYPE_CHECKING:  # jaxtyping's ArrayLike imports JAX (seconds)
    from jaxtyping import ArrayLike, Float

__all__ = [
    "MODELS",
    "RESIDUAL_LAYER_KEY",
    "MeasuredCurve",
    "ResidualLayer",
    "combine_replicates",
    "default_model",
    "fit_stretched",
    "has_readings",
    "measured_curve",
    "predict",
    "readings",
    "residual_layer",
]

#: Where a saved design keeps its residual layer: ``Sample.extra[RESIDUAL_LAYER_KEY]``.
RESIDUAL_LAYER_KEY = "residual_layer"
#: The curves are defined on this range of aspecular angles (degrees).
RANGE_DEG = (0.0, 180.0)


def readings(sample) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(angles (n,), lab (n, 3), weights (n,)) of a :class:`~gonio_fit.io.document.Sample`.

    The sample's fitted readings (negative, excluded angles are not among them);
    weights from ``extra["weights"]`` when it holds one number >= 0 per reading."""
    angles = np.asarray(sample.angles_deg, dtype=np.float64)
    lab = np.asarray(sample.lab, dtype=np.float64).reshape(angles.size, 3)
    w = sample.extra.get("weights")
    if isinstance(w, list | tuple) and len(w) == angles.size:
        weights = np.asarray(w, dtype=np.float64)
        if not (np.all(np.isfinite(weights)) and np.all(weights >= 0)):
            raise ValueError(f"sample {sample.name!r}: weights must be finite and >= 0")
    else:
        weights = np.ones(angles.size)
    return angles, lab, weights


def combine_replicates(
    angles_deg: Float[ArrayLike, " n"],
    lab: Float[ArrayLike, "n 3"],
    weights: Float[ArrayLike, " n"] | None = None,
) -> tuple[Float[np.ndarray, " m"], Float[np.ndarray, "m 3"]]:
    """Distinct angles (sorted) and the weighted mean reading at each.

    Angles whose readings all have weight 0 are dropped. Raises ValueError for
    non-finite input or negative angles."""
    angles = np.asarray(angles_deg, dtype=np.float64).ravel()
    lab = np.asarray(lab, dtype=np.float64)
    channels = lab.shape[-1] if lab.ndim > 1 else lab.size // max(angles.size, 1)
    lab = lab.reshape(angles.size, channels)
    w = np.ones(angles.size) if weights is None else np.asarray(weights, np.float64).ravel()
    if w.shape != angles.shape:
        raise ValueError(f"{w.size} weights for {angles.size} readings")
    if not (np.isfinite(angles).all() and np.isfinite(lab).all() and np.isfinite(w).all()):
        raise ValueError("readings contain NaN or inf")
    if np.any(angles < 0) or np.any(w < 0):
        raise ValueError("angles and weights must be >= 0 (leave out or fold negative angles)")
    distinct, group = np.unique(angles, return_inverse=True)
    wsum = np.bincount(group, weights=w, minlength=distinct.size)
    sums = np.stack([np.bincount(group, weights=w * lab[:, k], minlength=distinct.size)
                     for k in range(lab.shape[1])], axis=1)
    keep = wsum > 0
    return distinct[keep], sums[keep] / wsum[keep, None]


def _limited(d: np.ndarray, secant: np.ndarray) -> np.ndarray:
    """A slope kept monotone on a segment of this secant (Fritsch & Carlson: same sign,
    at most three times the secant)."""
    return np.where(d * secant > 0, np.sign(secant) * np.minimum(np.abs(d), 3 * np.abs(secant)),
                    0.0)


def _hermite_segment(t, x0, y0, m0, x1, y1, m1):
    """The cubic Hermite on [x0, x1] with values y and slopes m at its ends; t (k,)."""
    h = x1 - x0
    s = ((t - x0) / h)[:, None]
    s2, s3 = s * s, s * s * s
    return ((2 * s3 - 3 * s2 + 1) * y0 + (s3 - 2 * s2 + s) * h * m0
            + (-2 * s3 + 3 * s2) * y1 + (s3 - s2) * h * m1)


class _EndBlended:
    """PCHIP through (angles, values (m, 3)) inside; outside, a monotone cubic Hermite
    from the end reading to ``ends`` (2, 3) at 0° and 180°, flat there. The slope at the
    end reading is PCHIP's, limited to keep that outer piece monotone."""

    def __init__(self, angles: np.ndarray, values: np.ndarray, ends: np.ndarray):
        self.angles, self.values, self.ends = angles, values, ends
        if angles.size >= 2:
            self.inner = Pchip(angles, values)
            d = self.inner.slopes[[0, -1]]
        else:
            self.inner = None
            d = np.zeros((2, values.shape[1]))
        lo, hi = RANGE_DEG
        self.d_lo = _limited(d[0], (values[0] - ends[0]) / max(angles[0] - lo, 1e-300))
        self.d_hi = _limited(d[1], (ends[1] - values[-1]) / max(hi - angles[-1], 1e-300))

    def __call__(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, np.float64)
        flat = t.ravel()
        a0, a1 = self.angles[0], self.angles[-1]
        if self.inner is None:
            out = np.repeat(self.values[:1], flat.size, axis=0)
        else:
            out = np.asarray(self.inner(np.clip(flat, a0, a1)))
        low, high = flat < a0, flat > a1
        zero = np.zeros_like(self.d_lo)
        if low.any():
            out[low] = _hermite_segment(flat[low], RANGE_DEG[0], self.ends[0], zero, a0,
                                        self.values[0], self.d_lo)
        if high.any():
            out[high] = _hermite_segment(flat[high], a1, self.values[-1], self.d_hi,
                                         RANGE_DEG[1], self.ends[1], zero)
        return out.reshape(*t.shape, self.values.shape[1])


def _domain(angles_deg) -> np.ndarray:
    """Negative angles mirrored, beyond 180° held (the curves live on 0..180°)."""
    return np.clip(np.abs(np.asarray(angles_deg, dtype=np.float64)), *RANGE_DEG)


@dataclasses.dataclass(frozen=True, eq=False)
class MeasuredCurve:
    """The measured L*, a*, b* curve of one sample (see the module docstring).

    ``angles_deg`` (m,) the distinct reading angles, ``lab`` (m, 3) the combined
    readings there, ``ends_lab`` (2, 3) the compact model at 0° and 180°.
    Call it with angles of any shape ``(...)`` to get ``(..., 3)``.
    """

    angles_deg: Float[np.ndarray, " m"]
    lab: Float[np.ndarray, "m 3"]
    ends_lab: Float[np.ndarray, "2 3"]

    def __post_init__(self):
        for name in ("angles_deg", "lab", "ends_lab"):
            object.__setattr__(self, name, frozen(np.asarray(getattr(self, name), np.float64)))
        object.__setattr__(self, "_interp", _EndBlended(self.angles_deg, self.lab, self.ends_lab))

    @classmethod
    def from_readings(
        cls,
        angles_deg: Float[ArrayLike, " n"],
        lab: Float[ArrayLike, "n 3"],
        *,
        ends_lab: Float[ArrayLike, "2 3"],
        weights: Float[ArrayLike, " n"] | None = None,
    ) -> MeasuredCurve:
        angles, means = combine_replicates(angles_deg, lab, weights)
        if angles.size == 0:
            raise ValueError("no readings with positive weight")
        ends = np.asarray(ends_lab, dtype=np.float64).reshape(2, 3)
        if not np.isfinite(ends).all():
            raise ValueError("ends_lab must be finite")
        return cls(angles, means, ends)

    @property
    def measured_range_deg(self) -> tuple[float, float]:
        return float(self.angles_deg[0]), float(self.angles_deg[-1])

    def __call__(self, angles_deg: ArrayLike) -> Float[np.ndarray, "... 3"]:
        return np.asarray(self._interp(_domain(angles_deg)))


def measured_curve(sample) -> MeasuredCurve:
    """The measured curve of a :class:`~gonio_fit.io.document.Sample` (its readings,
    and its fitted clamped quadratic at 0° and 180° for the ends)."""
    angles, lab, weights = readings(sample)
    ends = sample.evaluate(np.array(RANGE_DEG))
    return MeasuredCurve.from_readings(angles, lab, ends_lab=ends, weights=weights)


@dataclasses.dataclass(frozen=True, eq=False)
class ResidualLayer:
    """Readings minus the compact model, interpolated; ``fade`` in [0, 1] scales it.

    ``angles_deg`` (m,) distinct reading angles, ``residual_lab`` (m, 3). Call it with
    angles ``(...)`` for the faded residual ``(..., 3)``; :meth:`apply` adds it to a
    compact curve."""

    angles_deg: Float[np.ndarray, " m"]
    residual_lab: Float[np.ndarray, "m 3"]
    fade: float = 1.0

    def __post_init__(self):
        angles = np.asarray(self.angles_deg, np.float64).ravel()
        res = np.asarray(self.residual_lab, np.float64).reshape(angles.size, 3)
        if angles.size == 0:
            raise ValueError("a residual layer needs at least one angle")
        if not (np.isfinite(angles).all() and np.isfinite(res).all()):
            raise ValueError("residual layer values must be finite")
        if np.any(np.diff(angles) <= 0) or angles[0] < RANGE_DEG[0] or angles[-1] > RANGE_DEG[1]:
            raise ValueError("residual layer angles must be increasing, within 0..180°")
        if not (math.isfinite(self.fade) and 0.0 <= self.fade <= 1.0):
            raise ValueError(f"fade must be in 0..1, not {self.fade!r}")
        object.__setattr__(self, "angles_deg", frozen(angles))
        object.__setattr__(self, "residual_lab", frozen(res))
        object.__setattr__(self, "fade", float(self.fade))
        object.__setattr__(self, "_interp", _EndBlended(angles, res, np.zeros((2, 3))))

    def with_fade(self, fade: float) -> ResidualLayer:
        return ResidualLayer(self.angles_deg, self.residual_lab, fade)

    def __call__(self, angles_deg: ArrayLike) -> Float[np.ndarray, "... 3"]:
        return self.fade * np.asarray(self._interp(_domain(angles_deg)))

    def apply(self, angles_deg: ArrayLike, model_lab: ArrayLike) -> Float[np.ndarray, "... 3"]:
        """``model_lab`` (..., 3) -- the compact curve at ``angles_deg`` (...) with the
        current handles -- plus the faded residual."""
        return np.asarray(model_lab, np.float64) + self(angles_deg)

    def to_json(self) -> dict[str, Any]:
        """Plain JSON data for ``Sample.extra[RESIDUAL_LAYER_KEY]``."""
        return {"model": "clamped", "angles_deg": self.angles_deg.tolist(),
                "residual_lab": self.residual_lab.tolist(), "fade": self.fade}

    @classmethod
    def from_json(cls, data: Any, file: str = "<document>",
                  where: str = f"extra.{RESIDUAL_LAYER_KEY}") -> ResidualLayer:
        """Read :meth:`to_json` data; bad data raises InputError naming file and key."""
        if not isinstance(data, Mapping):
            raise InputError("expected an object", file=file, where=where)
        for key in ("angles_deg", "residual_lab", "fade"):
            if key not in data:
                raise InputError(f"missing key {key!r}", file=file, where=f"{where}.{key}")
        if data.get("model", "clamped") != "clamped":
            raise InputError(f"unknown model {data['model']!r} (expected 'clamped')",
                             file=file, where=f"{where}.model")
        try:
            angles = np.asarray(data["angles_deg"], dtype=np.float64)
            res = np.asarray(data["residual_lab"], dtype=np.float64)
            fade = data["fade"]
            if isinstance(fade, bool) or not isinstance(fade, int | float):
                raise ValueError(f"fade must be a number, not {fade!r}")
            if angles.ndim != 1 or res.shape != (angles.size, 3):
                raise ValueError("'residual_lab' must hold one [L, a, b] per angle")
            return cls(angles, res, float(fade))
        except (TypeError, ValueError) as exc:
            raise InputError(str(exc), file=file, where=where) from None


def residual_layer(sample, fade: float = 1.0) -> ResidualLayer:
    """The residual layer of a measured sample against its own fitted clamped quadratic."""
    angles, lab, weights = readings(sample)
    distinct, means = combine_replicates(angles, lab, weights)
    return ResidualLayer(distinct, means - sample.evaluate(distinct), fade)


#: The models :func:`predict` knows: the measured curve, the paper's clamped quadratic,
#: the stretched exponential (:mod:`gonio_fit.fit.stretched`, fitted to the readings).
MODELS = ("measured", "clamped", "sexp")


def has_readings(sample) -> bool:
    """A measured sample (``kind`` "measured") with at least one reading."""
    return sample.kind == "measured" and len(sample.angles_deg) > 0


def default_model(sample) -> str:
    """``"measured"`` for measured samples, ``"clamped"`` for designs."""
    return "measured" if has_readings(sample) else "clamped"


def fit_stretched(samples):
    """The stretched exponential fitted to each sample's readings, in one batched call
    (ragged samples padded with weight 0): a batch of shape (len(samples),)."""
    from gonio_fit.fit import stretched

    data = [readings(s) for s in samples]
    n = max(a.size for a, _, _ in data)
    theta = np.ones((len(data), n))
    lab = np.zeros((len(data), n, 3))
    w = np.zeros((len(data), n))
    for i, (a, y, wi) in enumerate(data):
        theta[i, : a.size], lab[i, : a.size], w[i, : a.size] = a, y, wi
        theta[i, a.size:] = a[0]
    return stretched.fit(theta, lab, weights=w)


def predict(samples, angles_deg, model: str | None = None) -> list[tuple[str, np.ndarray]]:
    """(model used, L*, a*, b* (m, 3) at ``angles_deg`` (m,)) for every sample.

    ``model`` None picks :func:`default_model` per sample. "measured" and "sexp" need
    readings: ValueError naming the sample otherwise."""
    samples = list(samples)
    angles = np.asarray(angles_deg, dtype=np.float64).ravel()
    chosen = [default_model(s) if model is None else model for s in samples]
    for s, m in zip(samples, chosen, strict=True):
        if m not in MODELS:
            raise ValueError(f"unknown model {m!r} (known: {', '.join(MODELS)})")
        if m != "clamped" and not has_readings(s):
            raise ValueError(f"sample {s.name!r} is a design without readings; "
                             f"model {m!r} needs measured readings (use 'clamped')")
    sexp_idx = [i for i, m in enumerate(chosen) if m == "sexp"]
    sexp = fit_stretched([samples[i] for i in sexp_idx]) if sexp_idx else None
    row = {i: k for k, i in enumerate(sexp_idx)}
    out = []
    for i, (s, m) in enumerate(zip(samples, chosen, strict=True)):
        if m == "clamped":
            lab = s.evaluate(angles)
        elif m == "measured":
            lab = measured_curve(s)(angles)
        else:
            lab = sexp[row[i]](angles)
        out.append((m, np.asarray(lab, dtype=np.float64).reshape(angles.size, 3)))
    return out
