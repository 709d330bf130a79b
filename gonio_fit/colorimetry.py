"""The one colour path: illuminants, observers, whites, CIELAB, displays, gamuts, ΔE00.

Every colour computation of the toolkit goes through this module (readers, QC,
report, exports, renderer, viewer). colour-science is the reference and does the
work wherever the code does not have to run inside ``jax.jit`` or a shader:

- **Names.** :func:`parse_illuminant` accepts every illuminant with a spectral
  distribution in ``colour.SDS_ILLUMINANTS`` (case-insensitive; the instrument
  spelling ``F2``/``F11`` for the CIE fluorescent ``FL2``/``FL11``);
  :func:`parse_observer` accepts the CIE 1931 2° and CIE 1964 10° observers in
  the spellings instruments and files use. Anything else is refused with a
  ``ValueError`` that names what is known.
- **Whites** (:func:`white_xyz`): the tristimulus values of the perfect
  reflecting diffuser, ``colour.sd_to_XYZ`` (ASTM E308-15 method) of a unit
  reflectance with the illuminant's spectral distribution and the observer's
  colour-matching functions, both on the ASTM E308 shape (360-780 nm, 1 nm) --
  the computation of the readers' spectra -> CIELAB
  (:mod:`gonio_fit.io.readers.spectral`, which keeps its own integrated white). They
  agree with the ASTM E308 table 5 whites to 1e-4. Y of the white is 1. Except for
  CIE D65 (2° and 10°), whose white is the published one (:data:`STANDARD_WHITES`,
  within 1e-5 of the integration): the common condition needs no colour-science.
- **CIELAB <-> XYZ** (CIE 15:2004 eq. 8.10-8.11, CIE 1976 linear segment below
  (6/29)^3), :func:`lab_to_xyz` / :func:`xyz_to_lab`.
- **Chromatic adaptation** (:func:`adaptation_matrix`): the von Kries matrix with
  the Bradford cone space (Lam 1985; CIE 160:2004 "linearised Bradford"), computed
  here as colour-science computes it (tested equal to 1e-12).
- **Displays** (:data:`DISPLAYS`): sRGB (IEC 61966-2-1, its published XYZ->RGB
  matrix) and Display P3 (SMPTE EG 432-1 primaries, D65), made here from the
  standards' constants as ``colour.RGB_COLOURSPACES`` makes them (tested equal).
  :func:`display_matrix` is XYZ (data white) -> linear display RGB: the
  colourspace's matrix times Bradford from the data white to the display white.
- **Gamuts**: :func:`in_display_gamut` (the one display-gamut test),
  :func:`gamut_map` (chroma reduction at constant L* and hue angle), and
  :func:`inside_object_colour_solid` (the Rösch-MacAdam solid of
  ``colour.volume.solid_RoschMacAdam``).
- **Differences**: :func:`delta_e00` (CIEDE2000, CIE 142-2001) and
  :func:`chroma_hue` (CIE 15:2004 eq. 8.12-8.13).

Start-up: ``import colour`` costs a process about 2 s (its package loads
colour.plotting and matplotlib). The standards' defining constants the display path
needs (:data:`STANDARD_WHITES`, the sRGB matrix, the P3 primaries, the D65 display
white, Bradford's cone matrix) are written out once, in the section "standards'
constants" below, so names of the CIE illuminants, the D65 whites, adaptation and
display matrices need no colour-science at all (the viewer's first frame of D65 data
after a fresh install, issue 13). What else the readers, the fit and the checks need
from it -- the names of every other illuminant, their whites, the object-colour
solid, the ASTM E308 weight tables -- is computed by colour-science once and kept in
the user cache per colour-science version (:func:`gonio_fit._cache.stored_array`), so
a run imports colour only to fill the cache; the tests compare the constants and the
cached values with colour-science's own. :func:`delta_e00` is written out in numpy
for the same reason (checked against ``colour.delta_E``).

Hand-written, because they run inside ``jax.jit`` and in the shaders: the CIELAB
<-> XYZ formula, the matrix product, the sRGB transfer curve
(:func:`srgb_encode`, :func:`srgb_decode`), :func:`tone_map` and the bisection of
:func:`gamut_map`. They run in jax.numpy for JAX input (or tracers) and in numpy
otherwise, and are tested against colour-science.
"""

from __future__ import annotations

import functools
import re
import warnings
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # jaxtyping's Array is jax.Array: importing it would import JAX
    from jaxtyping import Array, ArrayLike

__all__ = [
    "DISPLAYS",
    "OBSERVERS",
    "STANDARD_ILLUMINANTS",
    "STANDARD_WHITES",
    "TONE_KNEE",
    "adaptation_matrix",
    "chroma_hue",
    "delta_e00",
    "derived",
    "display_matrix",
    "file_key",
    "gamut_map",
    "illuminants",
    "in_display_gamut",
    "inside_object_colour_solid",
    "lab_to_display_linear",
    "lab_to_xyz",
    "linear_to_lab",
    "parse_display",
    "parse_illuminant",
    "parse_observer",
    "spectral_conditions",
    "srgb_decode",
    "srgb_encode",
    "tone_map",
    "white_xyz",
    "xyz_to_lab",
]

#: Observer key -> colour-science colour-matching functions.
OBSERVERS: dict[str, str] = {
    "2": "CIE 1931 2 Degree Standard Observer",
    "10": "CIE 1964 10 Degree Standard Observer",
}

#: Display key -> colour-science RGB colourspace (all with the sRGB transfer curve).
DISPLAYS: dict[str, str] = {"srgb": "sRGB", "p3": "Display P3"}

#: Linear RGB tolerance of :func:`in_display_gamut`: the published sRGB matrix is
#: rounded to 4 decimals, so the data white maps to 1 +- 2e-4; 1e-3 is far below
#: one 8-bit step at the top of the range.
GAMUT_TOLERANCE = 1e-3

_EPS = (6.0 / 29.0) ** 3
_KAPPA = (29.0 / 6.0) ** 2 / 3.0  # slope of the linear segment, 841/108


# ------------------------------------------------------- the standards' constants
# The one place for the defining numbers of the standards; tests/test_colorimetry.py
# checks each against colour-science's.

#: Whites (Y = 100) of the perfect reflecting diffuser under CIE D65: ASTM E308-01
#: table 5 (CIE 15:2004 table T.3 gives them to 2 decimals). They round the 1 nm
#: integration of the other whites (:func:`white_xyz`) to the digits given (within
#: 1e-5); D65 with either observer is what instruments report by default.
STANDARD_WHITES: dict[tuple[str, str], tuple[float, float, float]] = {
    ("D65", "2"): (95.047, 100.0, 108.883),
    ("D65", "10"): (94.811, 100.0, 107.304),
}

#: CIE illuminants by their CIE 15:2004 names (section 3, tables T.1 and T.6): parsed
#: without colour-science's list of every illuminant.
STANDARD_ILLUMINANTS = ("A", "C", "D50", "D55", "D65", "D75",
                        *(f"FL{i}" for i in range(1, 13)))

#: D65 chromaticity of the sRGB and Display P3 white (IEC 61966-2-1; SMPTE EG 432-1).
_DISPLAY_WHITE_XY = (0.3127, 0.3290)
#: IEC 61966-2-1:1999 eq. 7: XYZ (D65) -> linear sRGB, as published (4 decimals).
_SRGB_FROM_XYZ = ((3.2406, -1.5372, -0.4986),
                  (-0.9689, 1.8758, 0.0415),
                  (0.0557, -0.2040, 1.0570))
#: SMPTE EG 432-1 (Display P3) primaries x, y: red, green, blue.
_P3_PRIMARIES_XY = ((0.680, 0.320), (0.265, 0.690), (0.150, 0.060))
#: Bradford cone response matrix (Lam 1985; CIE 160:2004).
_BRADFORD = ((0.8951, 0.2664, -0.1614),
             (-0.7502, 1.7135, 0.0367),
             (0.0389, -0.0685, 1.0296))


def _xp(*arrays):
    """jax.numpy when any input is a JAX array (or tracer, inside jit), else numpy.

    The same code then runs jitted through JAX and, for plain numpy input (the
    renderer's LUT and strip, QC, the report), without JAX's per-shape compilation
    (and without importing JAX at all)."""
    import sys

    jax = sys.modules.get("jax")
    if jax is not None and any(isinstance(a, jax.Array) for a in arrays):
        import jax.numpy as jnp

        return jnp
    return np


# ----------------------------------------------------------------------- names


_OBSERVER_WORDS = re.compile(r"(cie|standard|observer|degrees?|deg|°|\s)+")


def parse_observer(text) -> str:
    """'2' or '10' for the CIE 1931 2° / CIE 1964 10° observer.

    Accepts "2", "10", "2°", "10 deg", "1931", "1964", "CIE 1964 10 Degree Standard
    Observer" and the like; raises ``ValueError`` naming the known observers."""
    key = _OBSERVER_WORDS.sub(" ", str(text).strip().lower()).split()
    words = set(key)
    if words and words <= {"2", "1931"}:
        return "2"
    if words and words <= {"10", "1964"}:
        return "10"
    raise ValueError(f"unknown observer {text!r}; known: 2 (CIE 1931 2°), 10 (CIE 1964 10°)")


@functools.lru_cache(maxsize=1)
def _colour_version() -> str:
    from importlib.metadata import version

    return version("colour-science")


def derived(name: str, compute) -> np.ndarray:
    """A value computed by colour-science, kept in the user cache per colour-science
    version: ``import colour`` costs about 2.8 s per process (measured; its package
    loads colour.plotting and matplotlib), the cached value a fraction of a millisecond.
    The tests check the cached values against colour-science itself."""
    from gonio_fit._cache import stored_array

    return stored_array(("colour-science", _colour_version()), name, compute)


def _sds_illuminant_names() -> np.ndarray:
    import colour

    return np.array(list(colour.SDS_ILLUMINANTS), dtype=str)


@functools.lru_cache(maxsize=1)
def _illuminant_names() -> dict[str, str]:
    names = {str(k).upper(): str(k) for k in derived("illuminant-names", _sds_illuminant_names)}
    for k in list(names.values()):  # instrument spelling F2, F11 of CIE FL2, FL11
        m = re.fullmatch(r"FL(\d+)", k)
        if m:
            names.setdefault(f"F{m[1]}", k)
    return names


@functools.lru_cache(maxsize=1)
def _standard_names() -> dict[str, str]:
    """:data:`STANDARD_ILLUMINANTS` by upper-case spelling (and F2 for FL2 ...)."""
    names = {k.upper(): k for k in STANDARD_ILLUMINANTS}
    names.update({f"F{k[2:]}": k for k in STANDARD_ILLUMINANTS if k.startswith("FL")})
    return names


def illuminants() -> tuple[str, ...]:
    """Canonical names of every illuminant :func:`parse_illuminant` accepts."""
    return tuple(dict.fromkeys(_illuminant_names().values()))


def parse_illuminant(text) -> str:
    """The colour-science name of an illuminant (``"d65"`` -> ``"D65"``, ``"F11"`` -> ``"FL11"``).

    Any illuminant of ``colour.SDS_ILLUMINANTS`` (those with a spectral
    distribution, so whites and the object-colour solid can be computed); raises
    ``ValueError`` naming the known ones."""
    key = re.sub(r"\s+", " ", str(text).strip()).upper()
    standard = _standard_names().get(key)
    if standard is not None:  # no list of every illuminant needed (no colour-science)
        return standard
    try:
        return _illuminant_names()[key]
    except KeyError:
        raise ValueError(
            f"unknown illuminant {text!r}; known: {', '.join(illuminants())}") from None


def parse_display(display) -> str:
    """'srgb' or 'p3' (also 'sRGB', 'Display P3'); ``ValueError`` otherwise."""
    key = str(display).strip().lower().replace(" ", "").replace("display", "")
    if key in DISPLAYS:
        return key
    raise ValueError(f"unknown display {display!r}; known: {', '.join(DISPLAYS)}")


# ----------------------------------------------------------------------- whites


@functools.lru_cache(maxsize=64)
def _spectral_conditions(illuminant: str, observer: str):
    import colour
    from colour.colorimetry import SPECTRAL_SHAPE_ASTME308

    cmfs = colour.MSDS_CMFS[OBSERVERS[observer]].copy().align(SPECTRAL_SHAPE_ASTME308)
    sd = colour.SDS_ILLUMINANTS[illuminant].copy().align(SPECTRAL_SHAPE_ASTME308)
    return cmfs, sd


def spectral_conditions(illuminant, observer):
    """(CMFs, illuminant SPD) of colour-science on the ASTM E308 shape (360-780 nm, 1 nm)."""
    return _spectral_conditions(parse_illuminant(illuminant), parse_observer(observer))


def _white_of_colour_science(illuminant: str, observer: str) -> np.ndarray:
    import colour
    from colour.colorimetry import SPECTRAL_SHAPE_ASTME308

    cmfs, sd = _spectral_conditions(illuminant, observer)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", colour.utilities.ColourRuntimeWarning)
        xyz = np.asarray(colour.sd_to_XYZ(colour.sd_ones(SPECTRAL_SHAPE_ASTME308), cmfs, sd))
    return xyz / xyz[1]


@functools.lru_cache(maxsize=64)
def _white(illuminant: str, observer: str) -> np.ndarray:
    standard = STANDARD_WHITES.get((illuminant, observer))
    if standard is not None:
        white = np.array(standard) / 100.0
        white.setflags(write=False)
        return white
    return derived(f"white-{file_key(illuminant)}-{observer}",
                    lambda: _white_of_colour_science(illuminant, observer))


def file_key(name: str) -> str:
    """A file-name-safe key of an illuminant name ("ISO 7589 Studio Tungsten")."""
    return re.sub(r"[^A-Za-z0-9.+-]", "_", name)


def white_xyz(illuminant="D65", observer="10") -> np.ndarray:
    """Reference white XYZ (Y = 1) of an illuminant/observer pair (ASTM E308 integration;
    for D65 the published white, :data:`STANDARD_WHITES`)."""
    return np.array(_white(parse_illuminant(illuminant), parse_observer(observer)))


# ------------------------------------------------------------------ CIELAB, XYZ


def lab_to_xyz(lab: ArrayLike, white: ArrayLike) -> Array:
    """CIELAB -> XYZ relative to ``white`` (CIE 15:2004 section 8.2.1, inverse)."""
    xp = _xp(lab, white)
    lab = xp.asarray(lab, dtype=float)
    L, a, b = lab[..., 0], lab[..., 1], lab[..., 2]
    fy = (L + 16.0) / 116.0
    f = xp.stack([fy + a / 500.0, fy, fy - b / 200.0], axis=-1)
    t = xp.where(f > 6.0 / 29.0, f**3, (f - 4.0 / 29.0) / _KAPPA)
    return t * xp.asarray(white, dtype=float)


def xyz_to_lab(xyz: ArrayLike, white: ArrayLike) -> Array:
    """XYZ -> CIELAB relative to ``white`` (CIE 15:2004 eq. 8.10-8.11)."""
    xp = _xp(xyz, white)
    t = xp.asarray(xyz, dtype=float) / xp.asarray(white, dtype=float)
    f = xp.where(t > _EPS, xp.cbrt(xp.maximum(t, _EPS)), _KAPPA * t + 4.0 / 29.0)
    return xp.stack([116.0 * f[..., 1] - 16.0, 500.0 * (f[..., 0] - f[..., 1]),
                     200.0 * (f[..., 1] - f[..., 2])], axis=-1)


def adaptation_matrix(source_white, target_white, transform: str = "Bradford") -> np.ndarray:
    """Von Kries adaptation XYZ(source white) -> XYZ(target white).

    Bradford (the default) is computed here, in colour-science's order of operations
    (``matrix_chromatic_adaptation_VonKries``: M^-1 diag(M w_t / M w_s) M); any other
    transform is colour-science's."""
    source, target = np.asarray(source_white, float), np.asarray(target_white, float)
    if transform != "Bradford":
        from colour.adaptation import matrix_chromatic_adaptation_VonKries

        return np.asarray(matrix_chromatic_adaptation_VonKries(source, target,
                                                               transform=transform))
    m = np.array(_BRADFORD)
    gain = np.diag((m @ target) / (m @ source))
    return np.matmul(np.matmul(np.linalg.inv(m), gain), m)


def _xy_to_xyz(xy) -> np.ndarray:
    x, y = xy
    return np.array([x / y, 1.0, (1.0 - x - y) / y])


@functools.lru_cache(maxsize=4)
def _display_from_xyz(display: str) -> np.ndarray:
    """XYZ (display white) -> linear display RGB: sRGB's published matrix; P3's from its
    primaries and white (the normalised primary matrix, SMPTE RP 177), inverted."""
    if display == "srgb":
        return np.array(_SRGB_FROM_XYZ)
    xy = np.array(_P3_PRIMARIES_XY)
    primaries = np.column_stack([xy, 1.0 - xy[:, 0] - xy[:, 1]]).T
    scale = np.dot(np.linalg.inv(primaries), _xy_to_xyz(_DISPLAY_WHITE_XY))
    return np.linalg.inv(np.dot(primaries, np.diagflat(scale)))


@functools.lru_cache(maxsize=128)
def _display_matrix(illuminant: str, observer: str, display: str) -> np.ndarray:
    m = _display_from_xyz(display) @ adaptation_matrix(_white(illuminant, observer),
                                                       _xy_to_xyz(_DISPLAY_WHITE_XY))
    m.setflags(write=False)
    return m


def display_matrix(illuminant="D65", observer="10", display="srgb") -> np.ndarray:
    """XYZ (data white, Y = 1) -> linear display RGB (3, 3): the display's matrix times Bradford."""
    return np.array(_display_matrix(parse_illuminant(illuminant), parse_observer(observer),
                                    parse_display(display)))


def lab_to_display_linear(lab: ArrayLike, illuminant="D65", observer="10",
                          display="srgb") -> Array:
    """CIELAB (data white) -> linear display RGB, unclipped (white L* = 100 -> (1, 1, 1)).

    Metallic faces above L* = 100 give RGB > 1 and out-of-gamut colours negative
    components; clipping happens only in the display encoding."""
    m = display_matrix(illuminant, observer, display)
    xyz = lab_to_xyz(lab, white_xyz(illuminant, observer))
    return xyz @ _xp(xyz).asarray(m.T)


def linear_to_lab(rgb: ArrayLike, illuminant="D65", observer="10", display="srgb") -> Array:
    """Inverse of :func:`lab_to_display_linear` (for error measurements)."""
    xp = _xp(rgb)
    m_inv = xp.asarray(np.linalg.inv(display_matrix(illuminant, observer, display)))
    return xyz_to_lab(xp.asarray(rgb, dtype=float) @ m_inv.T, white_xyz(illuminant, observer))


def srgb_encode(linear: ArrayLike) -> Array:
    """IEC 61966-2-1 sRGB transfer curve (also Display P3's); input clipped to [0, 1] first."""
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


# ----------------------------------------------------------------------- gamuts


def in_display_gamut(lab: ArrayLike, illuminant="D65", observer="10", display="srgb",
                     tolerance: float = GAMUT_TOLERANCE) -> Array:
    """Whether each colour is displayable: linear display RGB within [0, 1] (bool, (...)).

    The one display-gamut test of the toolkit (viewer, QC, report, exports);
    ``tolerance`` is :data:`GAMUT_TOLERANCE` by default."""
    rgb = lab_to_display_linear(lab, illuminant, observer, display)
    xp = _xp(rgb)
    return xp.all((rgb >= -tolerance) & (rgb <= 1.0 + tolerance), axis=-1)


def gamut_map(lab: ArrayLike, illuminant="D65", observer="10", display="srgb",
              iterations: int = 40) -> Array:
    """Colours brought into the display gamut by reducing chroma at constant L* and hue.

    Each colour is scaled towards the neutral axis, (L*, s a*, s b*), with the
    largest s in [0, 1] that is inside :func:`in_display_gamut` (bisection, 40
    halvings: s to 1e-12). In-gamut colours are returned unchanged. Neutrals with
    L* in [0, 100] are always inside; above L* = 100 (metallic faces) or below 0
    no chroma is displayable, and the colour becomes the neutral of its L*
    (kept, for the display's tone map or clipping to handle)."""
    xp = _xp(lab)
    lab = xp.asarray(lab, dtype=float)
    ab = lab[..., 1:]
    lo = xp.zeros(lab.shape[:-1])
    hi = xp.ones(lab.shape[:-1])

    def inside(s):
        trial = xp.concatenate([lab[..., :1], ab * s[..., None]], axis=-1)
        return in_display_gamut(trial, illuminant, observer, display)

    ok = inside(hi)
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        good = inside(mid)
        lo = xp.where(good, mid, lo)
        hi = xp.where(good, hi, mid)
    s = xp.where(ok, 1.0, lo)
    return xp.concatenate([lab[..., :1], ab * s[..., None]], axis=-1)


@functools.lru_cache(maxsize=16)
def _solid_halfspaces(illuminant: str, observer: str) -> np.ndarray:
    """(m, 4) half-spaces n.x + d <= 0 of the object-colour solid (XYZ, white Y = 1)."""
    return derived(f"solid-{file_key(illuminant)}-{observer}",
                    lambda: _solid_of_colour_science(illuminant, observer))


def _solid_of_colour_science(illuminant: str, observer: str) -> np.ndarray:
    import colour
    from colour.volume import solid_RoschMacAdam
    from colour.volume.spectrum import SPECTRAL_SHAPE_OUTER_SURFACE_XYZ
    from scipy.spatial import ConvexHull

    shape = SPECTRAL_SHAPE_OUTER_SURFACE_XYZ
    cmfs = colour.MSDS_CMFS[OBSERVERS[observer]].copy().align(shape)
    sd = colour.SDS_ILLUMINANTS[illuminant].copy().align(shape)
    vertices = np.asarray(solid_RoschMacAdam(cmfs, sd), float)
    # The solid is integrated at 5 nm; its white (reflectance 1 everywhere) differs
    # from the 1 nm ASTM E308 white of the CIELAB conversion in the 4th decimal.
    # Scale per axis so the white vertex is exactly the CIELAB white (a von Kries
    # scaling, negligible elsewhere) -- otherwise L* = 100 neutral would read as
    # "outside".
    integrated_white = vertices[np.argmax(vertices[:, 1])]
    vertices = vertices * (_white(illuminant, observer) / integrated_white)
    return ConvexHull(vertices).equations


def inside_object_colour_solid(lab: ArrayLike, illuminant="D65", observer="10",
                               tolerance: float = 1e-7) -> np.ndarray:
    """Whether each CIELAB colour lies inside the object-colour (Rösch-MacAdam) solid.

    The solid is colour-science's ``solid_RoschMacAdam`` (the optimal "pulse wave"
    stimuli at 5 nm, 360-780 nm) for the illuminant's spectral distribution and the
    observer's colour-matching functions, tested with its convex hull's
    half-spaces. (``colour.is_within_macadam_limits`` covers only the 2° observer,
    illuminants A, C, D65 and Y = 0.1 .. 0.95, which leaves out the dark flop of
    every metallic; the tests check both agree where that table applies.)"""
    ill, obs = parse_illuminant(illuminant), parse_observer(observer)
    xyz = np.asarray(lab_to_xyz(np.asarray(lab, float), _white(ill, obs)))
    eq = _solid_halfspaces(ill, obs)
    flat = xyz.reshape(-1, 3)
    inside = np.all(flat @ eq[:, :3].T + eq[:, 3] <= tolerance, axis=1)
    return inside.reshape(xyz.shape[:-1])


# ------------------------------------------------------------------ differences


def delta_e00(lab1: ArrayLike, lab2: ArrayLike) -> np.ndarray:
    """CIEDE2000 (CIE 142-2001; Sharma, Wu & Dalal 2005), kL = kC = kH = 1, over (..., 3).

    Written out in numpy because every fit reports it and ``import colour`` costs a
    process about 2.8 s (measured); the tests check it against ``colour.delta_E``
    (method "CIE 2000") to 1e-12, Sharma's reference pairs included."""
    lab1 = np.asarray(lab1, dtype=float)
    lab2 = np.asarray(lab2, dtype=float)
    L1, a1, b1 = lab1[..., 0], lab1[..., 1], lab1[..., 2]
    L2, a2, b2 = lab2[..., 0], lab2[..., 1], lab2[..., 2]
    c_mean7 = ((np.hypot(a1, b1) + np.hypot(a2, b2)) / 2) ** 7
    g = 0.5 * (1.0 - np.sqrt(c_mean7 / (c_mean7 + 25.0**7)))
    ap1, ap2 = (1.0 + g) * a1, (1.0 + g) * a2
    cp1, cp2 = np.hypot(ap1, b1), np.hypot(ap2, b2)
    # Hue angles in degrees [0, 360); a neutral (a' = b = 0) has hue 0 (CIE 142 eq. 4).
    hp1 = np.where((ap1 == 0) & (b1 == 0), 0.0, np.degrees(np.arctan2(b1, ap1)) % 360.0)
    hp2 = np.where((ap2 == 0) & (b2 == 0), 0.0, np.degrees(np.arctan2(b2, ap2)) % 360.0)
    cc = cp1 * cp2
    chromatic = cc != 0
    dh = hp2 - hp1
    dh = np.where(dh > 180.0, dh - 360.0, np.where(dh < -180.0, dh + 360.0, dh))
    dh = np.where(chromatic, dh, 0.0)
    d_hue = 2.0 * np.sqrt(cc) * np.sin(np.radians(dh / 2.0))
    h_sum = hp1 + hp2
    h_mean = np.where(np.abs(hp1 - hp2) <= 180.0, h_sum / 2.0,
                      np.where(h_sum < 360.0, (h_sum + 360.0) / 2.0, (h_sum - 360.0) / 2.0))
    h_mean = np.where(chromatic, h_mean, h_sum)
    t = (1.0 - 0.17 * np.cos(np.radians(h_mean - 30.0)) + 0.24 * np.cos(np.radians(2 * h_mean))
         + 0.32 * np.cos(np.radians(3 * h_mean + 6.0))
         - 0.20 * np.cos(np.radians(4 * h_mean - 63.0)))
    l_dev2 = ((L1 + L2) / 2.0 - 50.0) ** 2
    cp_mean = (cp1 + cp2) / 2.0
    s_l = 1.0 + 0.015 * l_dev2 / np.sqrt(20.0 + l_dev2)
    s_c = 1.0 + 0.045 * cp_mean
    s_h = 1.0 + 0.015 * cp_mean * t
    cp_mean7 = cp_mean**7
    rotation = (-2.0 * np.sqrt(cp_mean7 / (cp_mean7 + 25.0**7))
                * np.sin(np.radians(60.0 * np.exp(-(((h_mean - 275.0) / 25.0) ** 2)))))
    dl, dc, dhh = (L2 - L1) / s_l, (cp2 - cp1) / s_c, d_hue / s_h
    return np.sqrt(dl**2 + dc**2 + dhh**2 + rotation * dc * dhh)


def chroma_hue(lab: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """CIE 1976 chroma C*ab and hue angle h_ab in degrees [0, 360) (CIE 15:2004 8.12-8.13)."""
    lab = np.asarray(lab, float)
    C = np.hypot(lab[..., 1], lab[..., 2])
    h = np.degrees(np.arctan2(lab[..., 2], lab[..., 1])) % 360.0
    return C, h
