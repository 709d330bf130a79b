"""A virtual ASTM D523 glossmeter for the renderer's first-surface lobe, and the GU <-> lobe maps.

The first surface (clear coat) of the metallic reflection model (Shimizu, Meyer &
Wingard section 2.2 and 5.5, after Westlund & Meyer 2001) is an energy-conserving,
normalised Phong lobe (Lewis 1993) around the mirror direction, weighted by the
Fresnel reflectance of the coat::

    L_spec(w_o) = weight * F(theta_o) * integral L_in(w) D_n(w . r_o) dw,
    D_n(c) = (n + 1) / (2 pi) * max(c, 0)^n            (integral over the sphere = 1)

where r_o is the mirror of the view direction w_o, F the unpolarised Fresnel
reflectance of a dielectric of index :data:`COAT_INDEX` = 1.5 (Born & Wolf) and
``0 <= weight <= 1``. In a white furnace (L_in = 1) the layer therefore adds exactly
weight * F: it never creates energy. The same formula is used by the shaders.

The glossmeter (ASTM D523-14, "Standard Test Method for Specular Gloss") is
simulated by integrating that lobe numerically over the source and receptor
apertures (as Westlund & Meyer 2001 did for their lobe), relative to the primary
standard, polished black glass of index 1.567 = 100 GU at every geometry:

    G = 100 * weight * int_src int_rec F(theta_o) D_n(w_o . r_i) cos(theta_o) dw_o dw_i
              / int_src F_glass(theta_i) cos(theta_i) dw_i

Apertures (full angles; in the plane of measurement x perpendicular to it): source
image 0.75° x 2.5°; receptor 1.8° x 3.6° (20°), 4.4° x 11.7° (60°), 4.0° x 6.0° (85°).
Gauss-Legendre quadrature on both rectangles, with the receptor split into panels
at multiples of the lobe width 1/sqrt(n) around each source ray's mirror direction,
so narrow lobes (n up to 1e6) are resolved.

GU -> lobe (a monotone, energy-conserving map; paper section 5.5):

- ``weight = 1`` and the exponent solving G60(n) = GU for GU between G60(n=1)
  (about 0.44 GU) and :data:`GU_MAX`; G60 increases with n, so this is monotone.
- below G60(n=1): exponent 1 and ``weight = GU / G60(1)`` (G is linear in the
  weight), so 0 GU is no first surface at all.
- above :data:`GU_MAX` (the smooth n = 1.5 coat; G60 peaks at 89.15 GU near
  n ≈ 1.4e4 and the mirror limit reads 89.14 GU): a smoother or higher-index coat
  would be needed, which the model does not have; such values are *clamped* to the
  peak lobe and reported as clamped (``clamped=True``); they are not extrapolated
  with weight > 1, which would break energy conservation.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

__all__ = [
    "APERTURES_DEG",
    "COAT_INDEX",
    "EXPONENT_MIN",
    "GLASS_INDEX",
    "GU_MAX",
    "exponent_max",
    "Lobe",
    "fresnel",
    "gloss_table",
    "gu_max",
    "lobe_from_gu",
    "measure",
]

COAT_INDEX = 1.5
GLASS_INDEX = 1.567
EXPONENT_MIN = 1.0

#: geometry (deg) -> (source in-plane, source perpendicular, receptor in-plane,
#: receptor perpendicular), full angular widths in degrees (ASTM D523 table 1).
APERTURES_DEG: dict[int, tuple[float, float, float, float]] = {
    20: (0.75, 2.5, 1.8, 3.6),
    60: (0.75, 2.5, 4.4, 11.7),
    85: (0.75, 2.5, 4.0, 6.0),
}

# Quadrature sizes: 4 x 4 source rays, 4-point panels; against a 10 x 10 / 10-point
# reference the readings agree to 1e-4 GU for exponents 1..1e6.
_SOURCE_NODES = 4
_PANEL_NODES = 4
_WIDTH_STEPS = np.array([0.7, 1.5, 2.5, 4.0, 6.0, 10.0, 16.0, 28.0, 45.0])


def fresnel(cos_theta: np.ndarray | float, index: float = COAT_INDEX) -> np.ndarray:
    """Unpolarised Fresnel reflectance of a dielectric from air (Born & Wolf eq. 1.5.21)."""
    c = np.clip(np.asarray(cos_theta, dtype=float), 0.0, 1.0)
    s2 = 1.0 - c * c
    ct = np.sqrt(np.maximum(1.0 - s2 / (index * index), 0.0))
    rs = (c - index * ct) / (c + index * ct)
    rp = (ct - index * c) / (ct + index * c)
    return 0.5 * (rs * rs + rp * rp)


def _direction(theta: np.ndarray, perp: np.ndarray, side: float) -> np.ndarray:
    """Unit vector at in-plane angle theta from the normal (z), elevation perp out of plane."""
    theta, perp = np.broadcast_arrays(theta, perp)
    cb = np.cos(perp)
    return np.stack([side * np.sin(theta) * cb, np.sin(perp), np.cos(theta) * cb], axis=-1)


def _panels(
    lo: float, hi: float, centre: np.ndarray, width: float
) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on [lo, hi] for each centre (m,), split at
    centre +- k * width; (m, p) each. Cuts outside [lo, hi] collapse to empty panels."""
    steps = width * _WIDTH_STEPS
    cuts = np.concatenate(
        [
            np.full((centre.size, 1), lo),
            centre[:, None] - steps[None, ::-1],
            centre[:, None] + steps[None, :],
            np.full((centre.size, 1), hi),
        ],
        axis=1,
    )
    cuts = np.clip(cuts, lo, hi)
    x, w = np.polynomial.legendre.leggauss(_PANEL_NODES)
    a, b = cuts[:, :-1, None], cuts[:, 1:, None]
    nodes = 0.5 * (a + b) + 0.5 * (b - a) * x
    weights = 0.5 * (b - a) * w
    return nodes.reshape(centre.size, -1), weights.reshape(centre.size, -1)


@functools.lru_cache(maxsize=4096)
def _measure_unit(exponent: float, geometry: int) -> float:
    """G (GU) of the lobe with weight 1 and the given exponent at one geometry."""
    if geometry not in APERTURES_DEG:
        raise ValueError(f"geometry must be one of {sorted(APERTURES_DEG)}, not {geometry}")
    n = float(exponent)
    src_a, src_b, rec_a, rec_b = (math.radians(v) / 2.0 for v in APERTURES_DEG[geometry])
    theta0 = math.radians(geometry)
    x, w = np.polynomial.legendre.leggauss(_SOURCE_NODES)
    da = np.repeat(src_a * x, _SOURCE_NODES)  # (m,) source ray offsets, in plane
    db = np.tile(src_b * x, _SOURCE_NODES)  # (m,) perpendicular
    w_src = src_a * src_b * np.outer(w, w).ravel() * np.cos(db)
    to_source = _direction(theta0 + da, db, -1.0)
    cos_i = to_source[:, 2]
    denominator = np.sum(w_src * fresnel(cos_i, GLASS_INDEX) * cos_i)
    # Each ray's mirror direction: in-plane angle theta0 + da, elevation -db.
    mirror = _direction(theta0 + da, -db, 1.0)  # (m, 3)
    width = 1.0 / math.sqrt(n + 1.0)
    ua, wa = _panels(-rec_a, rec_a, da, width)  # (m, p)
    ub, wb = _panels(-rec_b, rec_b, -db, width)
    out = _direction(theta0 + ua[:, :, None], ub[:, None, :], 1.0)  # (m, p, q, 3)
    c = np.clip(np.einsum("mpqk,mk->mpq", out, mirror), 1e-300, 1.0)
    cos_o = out[..., 2]
    lobe = (n + 1.0) / (2.0 * math.pi) * np.exp(n * np.log(c))
    integrand = fresnel(cos_o) * lobe * cos_o * np.cos(ub)[:, None, :]
    per_ray = np.einsum("mp,mpq,mq->m", wa, integrand, wb)
    return float(100.0 * np.sum(w_src * per_ray) / denominator)


def measure(exponent: float, weight: float = 1.0, geometry: int = 60) -> float:
    """Virtual glossmeter reading (GU) of the lobe (exponent, weight) at 20, 60 or 85°."""
    if not (exponent >= 0 and math.isfinite(exponent)):
        raise ValueError(f"exponent must be finite and >= 0, not {exponent}")
    if not (0.0 <= weight <= 1.0):
        raise ValueError(f"weight must be in [0, 1] (energy conservation), not {weight}")
    return float(weight) * _measure_unit(float(exponent), int(geometry))


@functools.lru_cache(maxsize=1)
def gloss_table() -> tuple[np.ndarray, np.ndarray]:
    """Our own table: exponents 2^(k/2), k = 0..32, and their 60° readings (weight 1)."""
    exponents = 2.0 ** (np.arange(0, 33) / 2.0)
    readings = np.array([_measure_unit(float(e), 60) for e in exponents])
    return exponents, readings


@functools.lru_cache(maxsize=1)
def exponent_max() -> float:
    """The exponent of the highest 60° reading (G60 peaks near n ≈ 1.4e4, then falls
    by 0.01 GU towards the mirror limit, because F(theta_o) cos(theta_o) is not
    linear across the receptor); found by golden-section search on log2 n."""
    exponents, readings = gloss_table()
    k = int(np.argmax(readings))
    lo = math.log2(exponents[max(k - 1, 0)])
    hi = math.log2(exponents[min(k + 1, len(exponents) - 1)])
    ratio = (math.sqrt(5.0) - 1.0) / 2.0
    for _ in range(14):
        a = hi - ratio * (hi - lo)
        b = lo + ratio * (hi - lo)
        if _measure_unit(2.0**a, 60) >= _measure_unit(2.0**b, 60):
            hi = b
        else:
            lo = a
    return 2.0 ** (0.5 * (lo + hi))


def gu_max() -> float:
    """The highest reachable 60° reading (weight 1, :func:`exponent_max`): ≈ 89.15 GU."""
    return _measure_unit(exponent_max(), 60)


GU_MAX = 89.15  # documented rounded value of gu_max()


@dataclasses.dataclass(frozen=True)
class Lobe:
    """Phong exponent and weight for a 60° gloss value, with its three readings."""

    exponent: float
    weight: float
    gloss_20: float
    gloss_60: float
    gloss_85: float
    requested_gu: float
    clamped: bool


def _solve_exponent(target: float) -> float:
    """log2 n with G60(n) = target, by table bracketing then bisection on log2 n."""
    exponents, readings = gloss_table()
    peak = int(np.argmax(readings))
    k = int(np.searchsorted(readings[: peak + 1], target))
    lo = math.log2(exponents[max(k - 1, 0)])
    hi = math.log2(exponents[k]) if k <= peak else math.log2(exponent_max())
    g_lo = _measure_unit(2.0**lo, 60)
    g_hi = _measure_unit(2.0**hi, 60)
    for _ in range(40):
        if hi - lo < 1e-7 or g_hi - g_lo < 1e-6:
            break
        # Regula falsi in log n, safeguarded by bisection.
        t = min(max((target - g_lo) / (g_hi - g_lo), 0.1), 0.9)
        mid = lo + t * (hi - lo)
        g_mid = _measure_unit(2.0**mid, 60)
        if abs(g_mid - target) < 1e-4:
            return 2.0**mid
        if g_mid < target:
            lo, g_lo = mid, g_mid
        else:
            hi, g_hi = mid, g_mid
    return 2.0 ** (0.5 * (lo + hi))


@functools.lru_cache(maxsize=1024)
def lobe_from_gu(gu: float) -> Lobe:
    """The lobe that reads ``gu`` at 60° (module docstring: monotone, clamped above GU max)."""
    gu = float(gu)
    if not math.isfinite(gu) or gu < 0:
        raise ValueError(f"gloss must be a finite value >= 0 GU, not {gu}")
    g_knee = _measure_unit(EXPONENT_MIN, 60)
    top = gu_max()
    clamped = gu > top
    if gu >= top:
        exponent, weight = exponent_max(), 1.0
    elif gu <= g_knee:
        exponent, weight = EXPONENT_MIN, float(gu / g_knee)
    else:
        exponent, weight = float(_solve_exponent(gu)), 1.0
    return Lobe(
        exponent=exponent,
        weight=weight,
        gloss_20=measure(exponent, weight, 20),
        gloss_60=measure(exponent, weight, 60),
        gloss_85=measure(exponent, weight, 85),
        requested_gu=gu,
        clamped=bool(clamped),
    )
