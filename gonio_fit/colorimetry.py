"""Jittable colour conversions: CIELAB -> XYZ -> Bradford adaptation -> linear display RGB.

The renderer's colour path (issue 6; Shimizu, Meyer & Wingard section 4: "noting the
reference white point, the Lab values are converted into XYZ space. Noting the
monitor's white point, phosphor chromaticity, and gamma, the XYZ values are
converted to RGB"):

1. CIELAB relative to the data's reference white (e.g. D65/10°) -> CIE XYZ
   (CIE 15:2004 eq. 8.10-8.11, with the CIE 1976 linear segment below
   (6/29)^3). Y of the reference white is 1.
2. Chromatic adaptation from the data's white to the display white with the
   linear Bradford transform (Lam 1985; CIE 160:2004 / ICC.1 Annex E "linearised
   Bradford", a von Kries scaling in the Bradford cone space). The display white
   is D65 as the sRGB and Display P3 standards define it (x, y = 0.3127, 0.3290,
   CIE 1931 2°); so data at D65/10° are adapted to D65/2°, which is a small but
   real change (the 10° white is bluer in XYZ terms).
3. XYZ -> linear display RGB with the normalised primary matrix of the display
   (SMPTE RP 177 derivation from the primaries and white chromaticities; for
   sRGB the matrix as published, rounded, in IEC 61966-2-1, BT.709 primaries)
   or Display P3 (SMPTE EG 432-1
   primaries with the D65 white, Apple's Display P3).

Values are kept linear and unclipped: metallic faces above L* = 100 give RGB > 1
and out-of-gamut colours give negative components; clipping happens only in the
display encoding (:func:`srgb_encode` after a tone map). The reverse path
(linear RGB -> CIELAB) is provided for error measurements.

Reference whites are the ASTM E308-01 table 5 tristimulus values of the CIE
illuminants for the 1931 2° and 1964 10° observers (Y = 100 there, 1 here).
colour-science is the reference these functions are tested against. Every
function is jittable: with JAX arrays (or inside ``jax.jit``) it runs in
jax.numpy; with numpy input it runs in numpy (no per-shape compilation).
"""

from __future__ import annotations

import functools

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike

__all__ = [
    "BRADFORD",
    "DISPLAYS",
    "SRGB_XYZ_TO_RGB",
    "TONE_KNEE",
    "WHITES_XYZ",
    "bradford_matrix",
    "display_matrix",
    "lab_to_display_linear",
    "lab_to_xyz",
    "linear_to_lab",
    "normalised_primary_matrix",
    "srgb_decode",
    "srgb_encode",
    "tone_map",
    "white_xyz",
    "xyz_to_lab",
]

#: ASTM E308-01 table 5 white points, scaled to Y = 1, keyed (illuminant, observer).
WHITES_XYZ: dict[tuple[str, str], tuple[float, float, float]] = {
    ("A", "2"): (1.09850, 1.0, 0.35585),
    ("A", "10"): (1.11144, 1.0, 0.35200),
    ("C", "2"): (0.98074, 1.0, 1.18232),
    ("C", "10"): (0.97285, 1.0, 1.16145),
    ("D50", "2"): (0.96422, 1.0, 0.82521),
    ("D50", "10"): (0.96720, 1.0, 0.81427),
    ("D55", "2"): (0.95682, 1.0, 0.92149),
    ("D55", "10"): (0.95799, 1.0, 0.90926),
    ("D65", "2"): (0.95047, 1.0, 1.08883),
    ("D65", "10"): (0.94811, 1.0, 1.07304),
    ("D75", "2"): (0.94972, 1.0, 1.22638),
    ("D75", "10"): (0.94416, 1.0, 1.20641),
    ("F2", "2"): (0.99187, 1.0, 0.67395),
    ("F2", "10"): (1.03280, 1.0, 0.69026),
    ("F7", "2"): (0.95044, 1.0, 1.08755),
    ("F7", "10"): (0.95792, 1.0, 1.07687),
    ("F11", "2"): (1.00966, 1.0, 0.64370),
    ("F11", "10"): (1.03866, 1.0, 0.65627),
}

#: Display primaries (xy of R, G, B) and white (xy), all with the sRGB transfer curve.
DISPLAYS: dict[str, tuple[tuple[tuple[float, float], ...], tuple[float, float]]] = {
    "srgb": (((0.640, 0.330), (0.300, 0.600), (0.150, 0.060)), (0.3127, 0.3290)),
    "p3": (((0.680, 0.320), (0.265, 0.690), (0.150, 0.060)), (0.3127, 0.3290)),
}

#: XYZ (D65) -> linear sRGB as published in IEC 61966-2-1:1999 equation (F.7).
SRGB_XYZ_TO_RGB = np.array(
    [
        [3.2406, -1.5372, -0.4986],
        [-0.9689, 1.8758, 0.0415],
        [0.0557, -0.2040, 1.0570],
    ]
)

#: Bradford cone-response matrix (Lam 1985), rows = (rho, gamma, beta).
BRADFORD = np.array(
    [
        [0.8951, 0.2664, -0.1614],
        [-0.7502, 1.7135, 0.0367],
        [0.0389, -0.0685, 1.0296],
    ]
)

_EPS = (6.0 / 29.0) ** 3
_KAPPA = (29.0 / 6.0) ** 2 / 3.0  # slope of the linear segment, 841/108


def _xp(*arrays):
    """jax.numpy when any input is a JAX array (or tracer, inside jit), else numpy.

    The same code then runs jitted on the GPU/CPU through JAX and, for plain numpy
    input (the renderer's LUT and strip), without JAX's per-shape compilation.
    """
    import jax

    return jnp if any(isinstance(a, jax.Array) for a in arrays) else np


def _observer_key(observer: str) -> str:
    o = str(observer).strip().rstrip("°").lower().replace("deg", "")
    return {"2": "2", "1931": "2", "10": "10", "1964": "10"}.get(o, o)


def white_xyz(illuminant: str = "D65", observer: str = "10") -> np.ndarray:
    """Reference white XYZ (Y = 1) of an illuminant/observer pair (ASTM E308 table 5).

    ``observer`` is "2" or "10" (also "2°", "10°", "1931", "1964"). Raises
    ``ValueError`` for an unknown pair.
    """
    key = (str(illuminant).strip().upper(), _observer_key(observer))
    try:
        return np.array(WHITES_XYZ[key])
    except KeyError:
        known = ", ".join(f"{i}/{o}" for i, o in WHITES_XYZ)
        raise ValueError(
            f"unknown illuminant/observer {illuminant}/{observer}; known: {known}"
        ) from None


def _xy_to_xyz(xy) -> np.ndarray:
    x, y = xy
    return np.array([x / y, 1.0, (1.0 - x - y) / y])


def normalised_primary_matrix(primaries_xy, white_xy) -> np.ndarray:
    """RGB -> XYZ matrix of an additive display (SMPTE RP 177-1993 section 3.3)."""
    P = np.stack([_xy_to_xyz(p) for p in primaries_xy], axis=1)
    S = np.linalg.solve(P, _xy_to_xyz(white_xy))
    return P * S[None, :]


def bradford_matrix(source_white, target_white) -> np.ndarray:
    """Linear Bradford adaptation XYZ(source white) -> XYZ(target white) (CIE 160:2004)."""
    src = BRADFORD @ np.asarray(source_white, dtype=float)
    dst = BRADFORD @ np.asarray(target_white, dtype=float)
    return np.linalg.solve(BRADFORD, np.diag(dst / src) @ BRADFORD)


@functools.lru_cache(maxsize=64)
def _display_matrix_cached(illuminant: str, observer: str, display: str) -> np.ndarray:
    if display not in DISPLAYS:
        raise ValueError(f"unknown display {display!r}; known: {', '.join(DISPLAYS)}")
    primaries, white_xy = DISPLAYS[display]
    adapt = bradford_matrix(white_xyz(illuminant, observer), _xy_to_xyz(white_xy))
    if display == "srgb":
        # IEC 61966-2-1:1999 publishes this matrix rounded to 4 decimals; it is the
        # normative one (and colour-science's), 2e-4 from the RP 177 derivation.
        m = SRGB_XYZ_TO_RGB @ adapt
    else:
        m = np.linalg.solve(normalised_primary_matrix(primaries, white_xy), adapt)
    m.setflags(write=False)
    return m


def display_matrix(
    illuminant: str = "D65", observer: str = "10", display: str = "srgb"
) -> np.ndarray:
    """XYZ (data white, Y = 1) -> linear display RGB: inverse NPM times Bradford (3, 3)."""
    key = (str(illuminant).strip().upper(), _observer_key(observer), display)
    return np.array(_display_matrix_cached(*key))


def lab_to_xyz(lab: ArrayLike, white: ArrayLike) -> Array:
    """CIELAB -> XYZ relative to ``white`` (CIE 15:2004 section 8.2.1, inverse)."""
    xp = _xp(lab, white)
    lab = xp.asarray(lab, dtype=float)
    L, a, b = lab[..., 0], lab[..., 1], lab[..., 2]
    fy = (L + 16.0) / 116.0
    f = xp.stack([fy + a / 500.0, fy, fy - b / 200.0], axis=-1)
    delta = 6.0 / 29.0
    t = xp.where(f > delta, f**3, (f - 4.0 / 29.0) / _KAPPA)
    return t * xp.asarray(white)


def xyz_to_lab(xyz: ArrayLike, white: ArrayLike) -> Array:
    """XYZ -> CIELAB relative to ``white`` (CIE 15:2004 eq. 8.10-8.11)."""
    xp = _xp(xyz, white)
    t = xp.asarray(xyz, dtype=float) / xp.asarray(white)
    safe = xp.maximum(t, _EPS)
    f = xp.where(t > _EPS, xp.cbrt(safe), _KAPPA * t + 4.0 / 29.0)
    L = 116.0 * f[..., 1] - 16.0
    a = 500.0 * (f[..., 0] - f[..., 1])
    b = 200.0 * (f[..., 1] - f[..., 2])
    return xp.stack([L, a, b], axis=-1)


def lab_to_display_linear(
    lab: ArrayLike,
    illuminant: str = "D65",
    observer: str = "10",
    display: str = "srgb",
) -> Array:
    """CIELAB (data white) -> linear display RGB, unclipped (white L*=100 -> (1, 1, 1))."""
    m = display_matrix(illuminant, observer, display)
    xyz = lab_to_xyz(lab, white_xyz(illuminant, observer))
    return xyz @ _xp(xyz).asarray(m.T)


def linear_to_lab(
    rgb: ArrayLike,
    illuminant: str = "D65",
    observer: str = "10",
    display: str = "srgb",
) -> Array:
    """Inverse of :func:`lab_to_display_linear` (for error measurements)."""
    xp = _xp(rgb)
    m_inv = xp.asarray(np.linalg.inv(display_matrix(illuminant, observer, display)))
    return xyz_to_lab(xp.asarray(rgb, dtype=float) @ m_inv.T, white_xyz(illuminant, observer))


def srgb_encode(linear: ArrayLike) -> Array:
    """IEC 61966-2-1 sRGB transfer (also Display P3's); input clipped to [0, 1] first."""
    xp = _xp(linear)
    x = xp.clip(xp.asarray(linear, dtype=float), 0.0, 1.0)
    curve = 1.055 * xp.power(xp.maximum(x, 0.0031308), 1 / 2.4) - 0.055
    return xp.where(x <= 0.0031308, 12.92 * x, curve)


def srgb_decode(encoded: ArrayLike) -> Array:
    """Inverse of :func:`srgb_encode` on [0, 1]."""
    xp = _xp(encoded)
    v = xp.asarray(encoded, dtype=float)
    curve = xp.power((xp.maximum(v, 0.04045) + 0.055) / 1.055, 2.4)
    return xp.where(v <= 0.04045, v / 12.92, curve)


#: Tone-map knee: linear values up to this are displayed unchanged.
TONE_KNEE = 0.8


def tone_map(linear: ArrayLike, exposure: float = 1.0) -> Array:
    """The display tone map of shaded renders (same formula as shaders/display.frag).

    Per channel, after ``exposure`` scaling: identity up to the knee k = 0.8 (so
    ordinary paint colours are shown colorimetrically), then an exponential
    shoulder ``k + (1 - k)(1 - exp(-(x - k)/(1 - k)))`` that is C1 at the knee and
    approaches 1 (highlights and L* > 100 faces roll off instead of clipping).
    Negative (out-of-gamut) components are clipped to 0.
    """
    xp = _xp(linear)
    x = xp.maximum(xp.asarray(linear, dtype=float) * exposure, 0.0)
    k = TONE_KNEE
    shoulder = k + (1.0 - k) * (1.0 - xp.exp(-(x - k) / (1.0 - k)))
    return xp.where(x <= k, x, shoulder)
