"""Fixed-seed synthetic curve families for benchmarks and tests.

Each family is a batch of independent single-channel curves (think one of L*,
a*, b*) at one set of aspecular angles, drawn from a fixed seed so that every
run of ``gonio bench fit`` and every test sees the same numbers. The families
are the cases on which general-purpose local least-squares solvers are known to
go wrong on the clamped quadratic (Shimizu, Meyer & Wingard, *Interactive
Goniochromatic Color Design*, eqs. 1-3):

``realistic5``
    Clamped quadratics at the 45° instrument angles 15, 25, 45, 75, 110° with the
    ranges of real paints: L*-like curves falling steeply (face 40..130 -- the
    extrapolated value at 0° -- flop 2..40, theta_c 50..140°) mixed with a*/b*-like
    curves of either sign and smaller travel; replicate-level noise σ = 0.15.
``seven``
    The same curves at 15, 25, 35, 45, 60, 75, 110°.
``three``
    The same curves at 15, 45, 110° only (three points, three parameters: often
    an exact fit).
``flat``
    Constant channels (face = flop) plus noise σ = 0.15: any clamp point fits the
    noise.
``apex_before_0``
    An ordinary quadratic whose apex lies before 0° (-60..-5°), plus noise: on
    θ >= 0 it is monotone with the "wrong" curvature, so the clamped model can
    only approximate it. Truth is the quadratic (``A``, ``B``, ``C``), not a
    clamped curve.
``apex_beyond``
    Clamped quadratics whose apex lies beyond the last angle (theta_c 130..400°):
    the clamp is not visible in the data; theta_c above 180° is not admissible,
    so the best fit often sits at the bound.
``noisy``
    ``realistic5`` curves with noise σ = 3 (a badly measured panel).

:func:`family` returns a :class:`CurveSet`; :data:`FAMILIES` lists the names.

Simulated panels (:func:`simulated_panels`): whole L*, a*, b* samples of known
truth for the uncertainty bands (``gonio bench bands`` and the calibration tests),
in three families -- ``interior`` (theta_c 40..95°, well inside the measured
range), ``near_bound`` (theta_c 160..180°, close to theta_max) and ``flat`` (no
travel) -- at 15/25/45/75/110° with 3 replicates and the default instrument
noise :data:`gonio_fit.uncertainty.DEFAULT_SIGMA_LAB`, fitted with
:func:`gonio_fit.fit`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from gonio_fit._arrays import frozen
from gonio_fit._x64 import uses_x64
from gonio_fit.model import evaluate

__all__ = [
    "ANGLES_3",
    "ANGLES_5",
    "ANGLES_7",
    "FAMILIES",
    "PANEL_FAMILIES",
    "SEED",
    "CurveSet",
    "family",
    "simulated_panels",
]

SEED = 20260427

ANGLES_5 = (15.0, 25.0, 45.0, 75.0, 110.0)
ANGLES_7 = (15.0, 25.0, 35.0, 45.0, 60.0, 75.0, 110.0)
ANGLES_3 = (15.0, 45.0, 110.0)

_SIGMA = 0.15
_SIGMA_NOISY = 3.0


@dataclass(frozen=True)
class CurveSet:
    """A batch of synthetic curves: ``values`` (N, n) at ``angles_deg`` (n,).

    ``face``, ``flop``, ``theta_c_deg`` (N,) are the noise-free clamped curve the
    values were drawn from, or ``None`` where the truth is not a clamped curve
    (``apex_before_0``, whose truth is the quadratic ``truth_abc`` (3, N)).
    """

    name: str
    angles_deg: np.ndarray
    values: np.ndarray
    noise_sigma: float
    face: np.ndarray | None = None
    flop: np.ndarray | None = None
    theta_c_deg: np.ndarray | None = None
    truth_abc: np.ndarray | None = None

    @property
    def n(self) -> int:
        return int(self.values.shape[0])

    def clean(self) -> np.ndarray:
        """Noise-free values (N, n) of the truth at ``angles_deg``."""
        t = self.angles_deg[None, :]
        if self.truth_abc is not None:
            A, B, C = (c[:, None] for c in self.truth_abc)
            return A * t * t + B * t + C
        return evaluate(t, self.face[:, None], self.flop[:, None], self.theta_c_deg[:, None])


def _paint_curves(rng: np.random.Generator, n: int, tc_range=(50.0, 140.0)):
    """face, flop, theta_c of L*-like (60 %) and a*/b*-like (40 %) channels."""
    lightness = rng.random(n) < 0.6
    face_l = rng.uniform(40.0, 130.0, n)
    flop_l = rng.uniform(2.0, 40.0, n)
    # a*/b*: a value at the flop of either sign and a travel of either sign.
    flop_c = rng.uniform(-30.0, 30.0, n)
    face_c = flop_c + rng.choice([-1.0, 1.0], n) * rng.uniform(0.5, 25.0, n)
    face = np.where(lightness, face_l, face_c)
    flop = np.where(lightness, flop_l, flop_c)
    tc = rng.uniform(*tc_range, n)
    return face, flop, tc


def _clamped_family(name, angles, sigma, tc_range=(50.0, 140.0)):
    def make(n: int, rng: np.random.Generator) -> CurveSet:
        ang = np.asarray(angles, dtype=np.float64)
        face, flop, tc = _paint_curves(rng, n, tc_range)
        values = evaluate(ang[None], face[:, None], flop[:, None], tc[:, None])
        values = values + rng.normal(0.0, sigma, values.shape)
        return CurveSet(name, *map(frozen, (ang, values)), sigma, *map(frozen, (face, flop, tc)))

    return make


def _flat(n: int, rng: np.random.Generator) -> CurveSet:
    ang = np.asarray(ANGLES_5)
    level = rng.uniform(-40.0, 90.0, n)
    values = level[:, None] + rng.normal(0.0, _SIGMA, (n, ang.size))
    ang, values, level, tc = map(frozen, (ang, values, level, np.zeros(n)))
    return CurveSet("flat", ang, values, _SIGMA, level, level, tc)


def _apex_before_0(n: int, rng: np.random.Generator) -> CurveSet:
    ang = np.asarray(ANGLES_5)
    apex = rng.uniform(-60.0, -5.0, n)
    # Total change over 0..110° of 2..40 units, rising or falling.
    change = rng.choice([-1.0, 1.0], n) * rng.uniform(2.0, 40.0, n)
    A = change / ((110.0 - apex) ** 2 - apex**2)
    C0 = rng.uniform(-20.0, 60.0, n)
    B = -2.0 * A * apex
    abc = np.stack([A, B, C0])
    t = ang[None]
    values = A[:, None] * t * t + B[:, None] * t + C0[:, None]
    values = values + rng.normal(0.0, _SIGMA, values.shape)
    ang, values, abc = map(frozen, (ang, values, abc))
    return CurveSet("apex_before_0", ang, values, _SIGMA, truth_abc=abc)


_MAKERS: dict[str, Callable[[int, np.random.Generator], CurveSet]] = {
    "realistic5": _clamped_family("realistic5", ANGLES_5, _SIGMA),
    "seven": _clamped_family("seven", ANGLES_7, _SIGMA),
    "three": _clamped_family("three", ANGLES_3, _SIGMA),
    "flat": _flat,
    "apex_before_0": _apex_before_0,
    "apex_beyond": _clamped_family("apex_beyond", ANGLES_5, _SIGMA, tc_range=(130.0, 400.0)),
    "noisy": _clamped_family("noisy", ANGLES_5, _SIGMA_NOISY),
}

FAMILIES: tuple[str, ...] = tuple(_MAKERS)


def family(name: str, n: int, seed: int = SEED) -> CurveSet:
    """``n`` curves of family ``name``, the same for the same (name, n, seed)."""
    if name not in _MAKERS:
        raise ValueError(f"unknown family {name!r}; known: {', '.join(FAMILIES)}")
    if n < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    # One stream per family so adding a family does not change the others.
    index = FAMILIES.index(name)
    rng = np.random.default_rng([seed, index])
    return _MAKERS[name](int(n), rng)


PANEL_FAMILIES = ("interior", "near_bound", "flat")
#: theta_c range of the three simulated panel families (flat: where its zero travel sits)
_PANEL_THETA_C = {"interior": (40.0, 95.0), "near_bound": (160.0, 180.0), "flat": (30.0, 150.0)}


@uses_x64
def simulated_panels(family: str, count: int, seed: int, *, angles_deg=ANGLES_5,
                     replicates: int = 3, sigma=None):
    """``count`` pairs (truth, Sample) of one panel family, the same for the same seed.

    ``truth`` (3, 3): (face, flop, theta_c_deg) of L*, a*, b*. The Sample is the exact
    fit of the noisy readings (``replicates`` per angle, noise ``sigma``, default
    :data:`gonio_fit.uncertainty.DEFAULT_SIGMA_LAB`), named ``"<family>-<i>"``.
    """
    from gonio_fit.fit import fit
    from gonio_fit.io.document import sample_from_fit
    from gonio_fit.uncertainty.noise import DEFAULT_SIGMA_LAB

    if family not in PANEL_FAMILIES:
        raise ValueError(f"unknown panel family {family!r}; known: {', '.join(PANEL_FAMILIES)}")
    sigma = DEFAULT_SIGMA_LAB if sigma is None else sigma
    rng = np.random.default_rng(seed)
    angles = np.repeat(np.asarray(angles_deg, float), replicates)
    out = []
    for i in range(count):
        flop = rng.uniform([5.0, -20.0, -30.0], [60.0, 20.0, 30.0])
        if family == "flat":
            travel = np.zeros(3)
        else:
            travel = rng.uniform([20.0, 3.0, 3.0], [60.0, 15.0, 15.0]) * rng.choice([-1, 1], 3)
            travel[0] = abs(travel[0])  # L* falls from face to flop
        tc = rng.uniform(*_PANEL_THETA_C[family], 3)
        face = flop + travel
        lab = evaluate(angles[:, None], face, flop, tc)  # (n, 3)
        lab = lab + rng.normal(0.0, sigma, lab.shape)
        sample = sample_from_fit(name=f"{family}-{i}", angles_deg=angles, lab=lab,
                                 fit_result=fit(angles, lab.T))
        out.append((frozen(np.stack([face, flop, tc], axis=-1)), sample))
    return out
