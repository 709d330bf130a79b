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

- ``weight = 1`` and the exponent with G60(n) = GU for GU between G60(n=1)
  (about 0.44 GU) and :data:`GU_MAX`; G60 increases with n, so this is monotone.
- below G60(n=1): exponent 1 and ``weight = GU / G60(1)`` (G is linear in the
  weight), so 0 GU is no first surface at all.
- above :data:`GU_MAX` (the smooth n = 1.5 coat; G60 peaks at 89.15 GU near
  n ≈ 1.4e4 and the mirror limit reads 89.14 GU): a smoother or higher-index coat
  would be needed, which the model does not have; such values are *clamped* to the
  peak lobe and reported as clamped (``clamped=True``); they are not extrapolated
  with weight > 1, which would break energy conservation.

The map is an interpolation in our own table of glossmeter readings, so it costs
microseconds (the viewer's gloss slider calls it on every move): G20, G60 and G85
of the weight-1 lobe at log2 n = k/16, k = 0..256, and the exact G60 peak, made by
:func:`generate_table` with :func:`measure`'s quadrature and bundled as
``gonio_fit/data/gloss_table.json`` (regenerate with ``python -m gonio_fit.gloss``;
a test recomputes rows and compares). Between knots the readings are the monotone
piecewise-cubic Hermite interpolant (PCHIP; Fritsch & Carlson 1980, with the
slopes of Fritsch & Butland 1984: scipy's ``PchipInterpolator``) in log2 n;
GU -> n inverts the G60 interpolant exactly (it is monotone up to the peak), so
``lobe.gloss_60`` equals the request and the round trip through the exact
:func:`measure` is off only by the interpolation error (max 4e-5 GU over 1-89 GU).
:func:`measure` itself stays the exact integral.
"""

from __future__ import annotations

import bisect
import dataclasses
import functools
import importlib.resources
import json
import math
import sys
from pathlib import Path

import numpy as np

__all__ = [
    "APERTURES_DEG",
    "COAT_INDEX",
    "DEFAULT_GLOSS_GU",
    "EXPONENT_MIN",
    "GLASS_INDEX",
    "GU_MAX",
    "exponent_max",
    "Lobe",
    "fresnel",
    "GlossTable",
    "generate_table",
    "gloss_table",
    "gu_max",
    "lobe_from_gu",
    "measure",
    "reading_table",
    "write_table",
]

COAT_INDEX = 1.5
#: The gloss a design gets when it names none (``gonio render``, ``gonio view``): a
#: high-gloss automotive finish, well inside what the simulated n = 1.5 coat reaches.
#: Not 89 GU: G60 peaks at 89.15 GU, and between 88 and 89.15 GU the Phong exponent
#: grows from about 4400 to 14000, so a default there would sit where the slider is
#: most sensitive and on the ceiling of the model; at 85 GU the lobe (n ≈ 2800)
#: reads 40 GU at 20° and 89 GU at 85°.
DEFAULT_GLOSS_GU = 85.0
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


GU_MAX = 89.15  # documented rounded value of gu_max()

# -- the bundled table of readings -----------------------------------------------------

TABLE_SCHEMA = "gonio-fit.gloss-table"
TABLE_VERSION = 1
TABLE_FILE = "gloss_table.json"
#: Table knots: log2 n = k / TABLE_STEPS_PER_OCTAVE for k = 0..TABLE_OCTAVES * steps.
TABLE_STEPS_PER_OCTAVE = 16
TABLE_OCTAVES = 16
GEOMETRIES = (20, 60, 85)


def _table_parameters() -> dict:
    """Everything the readings depend on (a table made with other values is stale)."""
    return {
        "coat_index": COAT_INDEX,
        "glass_index": GLASS_INDEX,
        "apertures_deg": {str(g): list(v) for g, v in APERTURES_DEG.items()},
        "source_nodes": _SOURCE_NODES,
        "panel_nodes": _PANEL_NODES,
        "width_steps": [float(v) for v in _WIDTH_STEPS],
        "steps_per_octave": TABLE_STEPS_PER_OCTAVE,
        "octaves": TABLE_OCTAVES,
    }


def table_grid() -> np.ndarray:
    """The table's knots in log2 n."""
    k = np.arange(TABLE_OCTAVES * TABLE_STEPS_PER_OCTAVE + 1)
    return k / float(TABLE_STEPS_PER_OCTAVE)


def table_row(log2_exponent: float) -> dict[int, float]:
    """Exact readings (GU, weight 1) of the lobe n = 2^log2_exponent at 20, 60, 85°."""
    n = 2.0 ** float(log2_exponent)
    return {g: _measure_unit(n, g) for g in GEOMETRIES}


def _peak_exact(log2_grid: np.ndarray, g60: np.ndarray) -> tuple[float, float]:
    """(log2 n, G60) of the highest 60° reading: a bounded scalar maximisation
    (scipy's ``minimize_scalar``, Brent's method) on log2 n in the grid cell pair around
    the table maximum. G60 peaks near n ≈ 1.4e4, then falls by 0.01 GU towards the
    mirror limit, because F(theta_o) cos(theta_o) is not linear across the receptor."""
    from scipy.optimize import minimize_scalar

    k = int(np.argmax(g60))
    lo, hi = float(log2_grid[max(k - 1, 0)]), float(log2_grid[min(k + 1, len(g60) - 1)])
    best = minimize_scalar(lambda x: -_measure_unit(2.0**x, 60), bounds=(lo, hi),
                           method="bounded", options={"xatol": 1e-9})
    x = float(best.x)
    return x, _measure_unit(2.0**x, 60)


def generate_table(progress: bool = False) -> dict:
    """The table document (exact quadrature; about 800 readings, some seconds)."""
    grid = table_grid()
    rows = []
    for i, x in enumerate(grid):
        rows.append(table_row(float(x)))
        if progress and sys.stderr.isatty():
            sys.stderr.write(f"\rglossmeter table {i + 1}/{len(grid)}")
            sys.stderr.flush()
    if progress and sys.stderr.isatty():
        sys.stderr.write("\n")
    g60 = np.array([r[60] for r in rows])
    peak_x, peak_g = _peak_exact(grid, g60)
    return {
        "schema": TABLE_SCHEMA,
        "version": TABLE_VERSION,
        "description": "Virtual ASTM D523 readings (GU) of the weight-1 normalised Phong lobe "
        "of a n = 1.5 clear coat; made by gonio_fit.gloss.generate_table "
        "(python -m gonio_fit.gloss).",
        "parameters": _table_parameters(),
        "peak": {"log2_exponent": peak_x, "gloss_60": peak_g},
        "log2_exponent": [float(x) for x in grid],
        **{f"gloss_{g}": [float(r[g]) for r in rows] for g in GEOMETRIES},
    }


def bundled_table_path() -> Path:
    return Path(str(importlib.resources.files("gonio_fit.data").joinpath(TABLE_FILE)))


def write_table(path: str | Path | None = None, document: dict | None = None) -> Path:
    """Write the table (default: the bundled file) atomically; returns the path."""
    from gonio_fit.io.atomic import write_text

    path = Path(path) if path is not None else bundled_table_path()
    doc = document if document is not None else generate_table(progress=True)
    write_text(path, json.dumps(doc, indent=1) + "\n")
    return path


# -- monotone cubic interpolation (PCHIP) ------------------------------------------------


@dataclasses.dataclass(frozen=True)
class _Curve:
    """A PCHIP curve y(x) (:mod:`gonio_fit._pchip`, scipy's ``PchipInterpolator`` curve:
    Fritsch & Carlson 1980 with the slopes of Fritsch & Butland 1984), its piecewise
    cubic kept as plain floats so one
    value costs microseconds (the gloss slider calls it on every move; scipy's
    ``__call__`` costs tens of microseconds per scalar)."""

    x: tuple[float, ...]
    y: tuple[float, ...]
    c: tuple[tuple[float, float, float, float], ...]  # per cell, highest power first

    @classmethod
    def make(cls, x: np.ndarray, y: np.ndarray) -> _Curve:
        from gonio_fit._pchip import pchip_coefficients

        c = pchip_coefficients(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        cells = tuple(tuple(map(float, col)) for col in c.T)
        return cls(tuple(map(float, x)), tuple(map(float, y)), cells)

    def _cell(self, keys: tuple[float, ...], v: float) -> int:
        return min(max(bisect.bisect_right(keys, v) - 1, 0), len(keys) - 2)

    def _eval(self, i: int, v: float) -> float:
        c3, c2, c1, c0 = self.c[i]
        d = v - self.x[i]
        return ((c3 * d + c2) * d + c1) * d + c0

    def __call__(self, v: float) -> float:
        return self._eval(self._cell(self.x, v), v)

    def inverse(self, target: float) -> float:
        """x with y(x) = target, for a strictly increasing curve (safeguarded Newton on
        the cell's cubic)."""
        i = self._cell(self.y, target)
        x0, x1, y0, y1 = self.x[i], self.x[i + 1], self.y[i], self.y[i + 1]
        c3, c2, c1, _ = self.c[i]
        lo, hi = x0, x1
        x = x0 + (x1 - x0) * (target - y0) / (y1 - y0)
        for _ in range(60):
            f = self._eval(i, x) - target
            if f > 0:
                hi = x
            else:
                lo = x
            if abs(f) < 1e-12 or hi - lo < 1e-14:
                break
            d = x - x0
            slope = (3.0 * c3 * d + 2.0 * c2) * d + c1
            step = x - f / slope if slope > 0 else 0.5 * (lo + hi)
            x = step if lo < step < hi else 0.5 * (lo + hi)
        return x


@dataclasses.dataclass(frozen=True)
class GlossTable:
    """The loaded table: knots, readings per geometry, the 60° peak, interpolants."""

    log2_exponent: np.ndarray
    readings: dict[int, np.ndarray]
    peak_log2_exponent: float
    peak_gloss_60: float
    parameters: dict
    curves: dict[int, _Curve]
    rising_60: _Curve  # G60 on [0, peak], strictly increasing, ending at the peak

    def reading(self, log2_exponent: float, geometry: int) -> float:
        """Interpolated reading (GU, weight 1) of the lobe n = 2^log2_exponent."""
        if geometry == 60 and log2_exponent <= self.peak_log2_exponent:
            return self.rising_60(log2_exponent)
        return self.curves[geometry](log2_exponent)


def table_from_document(doc: dict) -> GlossTable:
    if doc.get("schema") != TABLE_SCHEMA or doc.get("version") != TABLE_VERSION:
        raise ValueError(f"not a {TABLE_SCHEMA} v{TABLE_VERSION} document")
    x = np.asarray(doc["log2_exponent"], dtype=float)
    readings = {g: np.asarray(doc[f"gloss_{g}"], dtype=float) for g in GEOMETRIES}
    peak_x = float(doc["peak"]["log2_exponent"])
    peak_g = float(doc["peak"]["gloss_60"])
    below = x < peak_x - 1e-9
    rise_x = np.append(x[below], peak_x)
    rise_y = np.append(readings[60][below], peak_g)
    if not np.all(np.diff(rise_y) > 0):
        raise ValueError("gloss table: G60 is not increasing up to its peak")
    return GlossTable(
        log2_exponent=x,
        readings=readings,
        peak_log2_exponent=peak_x,
        peak_gloss_60=peak_g,
        parameters=doc["parameters"],
        curves={g: _Curve.make(x, readings[g]) for g in GEOMETRIES},
        rising_60=_Curve.make(rise_x, rise_y),
    )


@functools.lru_cache(maxsize=1)
def reading_table() -> GlossTable:
    """The bundled table (loaded once; about a millisecond)."""
    doc = json.loads(bundled_table_path().read_text("utf-8"))
    table = table_from_document(doc)
    if table.parameters != _table_parameters():
        raise ValueError(
            f"{bundled_table_path()} was made with other glossmeter parameters; "
            "regenerate it with: python -m gonio_fit.gloss"
        )
    return table


def gloss_table() -> tuple[np.ndarray, np.ndarray]:
    """Our own table: exponents 2^(k/16), k = 0..256, and their 60° readings (weight 1)."""
    t = reading_table()
    return 2.0**t.log2_exponent, t.readings[60]


def exponent_max() -> float:
    """The exponent of the highest 60° reading (≈ 1.4e4; see :func:`_peak_exact`)."""
    return 2.0 ** reading_table().peak_log2_exponent


def gu_max() -> float:
    """The highest reachable 60° reading (weight 1, :func:`exponent_max`): ≈ 89.15 GU."""
    return reading_table().peak_gloss_60


@dataclasses.dataclass(frozen=True)
class Lobe:
    """Phong exponent and weight for a 60° gloss value, with its three readings
    (interpolated in the table; :func:`measure` gives the exact ones)."""

    exponent: float
    weight: float
    gloss_20: float
    gloss_60: float
    gloss_85: float
    requested_gu: float
    clamped: bool


def lobe_from_gu(gu: float) -> Lobe:
    """The lobe that reads ``gu`` at 60° (module docstring: monotone, clamped above GU max)."""
    gu = float(gu)
    if not math.isfinite(gu) or gu < 0:
        raise ValueError(f"gloss must be a finite value >= 0 GU, not {gu}")
    table = reading_table()
    g_knee = float(table.readings[60][0])  # n = 1 = EXPONENT_MIN, the first knot
    top = table.peak_gloss_60
    clamped = gu > top
    if gu >= top:
        x, weight = table.peak_log2_exponent, 1.0
    elif gu <= g_knee:
        x, weight = math.log2(EXPONENT_MIN), gu / g_knee
    else:
        x, weight = table.rising_60.inverse(gu), 1.0
    return Lobe(
        exponent=2.0**x,
        weight=weight,
        gloss_20=weight * table.reading(x, 20),
        gloss_60=weight * table.reading(x, 60),
        gloss_85=weight * table.reading(x, 85),
        requested_gu=gu,
        clamped=bool(clamped),
    )


if __name__ == "__main__":
    written = write_table()
    print(f"wrote {written}")
