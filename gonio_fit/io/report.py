"""The fit report: one SVG page per sample and an HTML index for the batch.

Each sample's page shows, as a colour scientist would put it in a lab report:

- a swatch strip: the colour of the fitted curve from the specular direction to
  the last measured angle, in the sample's own illuminant and observer
  (:mod:`gonio_fit.colorimetry`: CIELAB -> Bradford to the display white -> sRGB);
  colours outside the sRGB gamut (:func:`~gonio_fit.colorimetry.in_display_gamut`)
  are clipped and the strip says so;
- L*, a*, b* against the aspecular angle: the readings (replicates as separate
  points; excluded negative angles hollow), the fitted clamped quadratic
  (Shimizu, Meyer & Wingard, eqs. 1-3), face (θ = 0) and the clamp point
  (θc, flop) marked and their values in each panel's title, and where the sample
  carries uncertainty bands (``extra["bands"]``) the 5-95 % and 16-84 % posterior
  bands shaded;
- the a*-b* locus of data and fit, the readings coloured by angle;
- the texture values (sparkle, graininess) when the instrument measured them
  (``extra["texture"]``).

A page is a standalone SVG 1.1 document (W3C Scalable Vector Graphics 1.1) written
here as text: vector, so it prints and zooms crisply; text is SVG ``<text>`` in the
generic ``sans-serif`` family, so text widths are estimated (:func:`_text_width`)
where the layout needs them (legends, the y labels' offset). The layout is fixed:
11 × 8.5 in at 100 user units per inch, the positions of the matplotlib page this
replaced. Axis limits are round (:func:`nice_limits`, :func:`equal_limits`) and
enclose everything drawn (bands are cut at the x range, a θc past it is left out),
so nothing needs clipping;
ticks are on matplotlib's default steps (1, 2, 2.5, 5 × 10^k); every number is
written with a fixed format, so a page is a function of its sample. A page costs a
few milliseconds and no plotting library is imported. ``index.html`` lists every
sample with its status, worst problems first, and shows its page. ``gonio bench
report`` measures this against the matplotlib report
(:mod:`gonio_fit.bench.report_baseline`).
"""

from __future__ import annotations

import dataclasses
import functools
import html
import math
import os
import re
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

import numpy as np

from gonio_fit.io.atomic import write_text
from gonio_fit.io.document import CHANNELS, Sample

__all__ = ["equal_limits", "file_names", "lab_to_srgb", "nice_limits", "page_svg", "problems",
           "strip_colours", "texture_lines", "write_report"]

_BAND_ALPHAS = (0.18, 0.35)  # of the 5-95 % and the 16-84 % band
_CHANNEL_COLOURS = {"L": "#262626", "a": "#b2182b", "b": "#2166ac"}
#: Fit statuses that are problems on the index page (``ok`` and ``flat`` are not).
PROBLEM_STATUSES = ("non_unique", "at_bound")
_TEXTURE_NAMES = {"sparkle_grade": "sparkle grade", "sparkle_intensity": "sparkle intensity",
                  "sparkle_area": "sparkle area", "graininess": "graininess"}

_WIDTH, _HEIGHT = 1100, 850  # user units: 1/100 in
_PT = 100 / 72  # user units per typographic point
#: Plot boxes (left, top, right, bottom) in user units: the matplotlib page's gridspec
#: (3 × 2, height ratios 0.16 : 1 : 1, left 0.07, right 0.96, top 0.885, bottom 0.065,
#: hspace 0.42, wspace 0.2) with the colour bar taking 20 % of the locus cell.
_STRIP_BOX = (77.0, 97.75, 1056.0, 138.09)
_CHANNEL_BOXES = ((77.0, 214.32, 522.0, 466.42), (611.0, 214.32, 1056.0, 466.42),
                  (77.0, 543.35, 522.0, 794.75))
_LOCUS_BOX = (611.0, 543.35, 967.0, 794.75)
_COLORBAR_BOX = (989.25, 543.35, 1001.82, 794.75)
_TICK = 3.5 * _PT  # tick length and the gap to its label
_LABEL_PAD = 4 * _PT  # tick labels to axis label
_LINE = 0.8 * _PT  # spines, ticks, grid
#: viridis (matplotlib's default map, which the locus used) at 0, 1/8, ..., 1; colours
#: between are interpolated in sRGB
_VIRIDIS = np.array([(0x44, 0x01, 0x54), (0x47, 0x2D, 0x7B), (0x3B, 0x52, 0x8B),
                     (0x2C, 0x72, 0x8E), (0x21, 0x90, 0x8C), (0x27, 0xAD, 0x81),
                     (0x5D, 0xC8, 0x63), (0xAA, 0xDC, 0x32), (0xFD, 0xE7, 0x25)], float)
_FACE_COLOUR, _CLAMP_COLOUR = "#000000", "#f4a582"
#: legend locations in the order matplotlib's ``loc="best"`` tries them, as (x, y)
#: fractions of the free space in the axes (from the left, from the bottom)
_LEGEND_ANCHORS = ((1, 1), (0, 1), (0, 0), (1, 0), (1, 0.5), (0, 0.5), (1, 0.5),
                   (0.5, 0), (0.5, 1), (0.5, 0.5))


def lab_to_srgb(lab, illuminant="D65", observer="10") -> tuple[np.ndarray, np.ndarray]:
    """Encoded sRGB (..., 3) in [0, 1] of CIELAB in ``illuminant``/``observer``, and a mask
    of the colours outside the sRGB gamut (clipped)."""
    from gonio_fit.colorimetry import in_display_gamut, lab_to_display_linear, srgb_encode

    linear = lab_to_display_linear(lab, illuminant, observer, "srgb")
    return np.asarray(srgb_encode(linear)), ~np.asarray(
        in_display_gamut(lab, illuminant, observer, "srgb"))


def file_names(samples: Sequence[Sample]) -> list[str]:
    """Unique, file-system-safe base names: '<name>_<illumination>'."""
    names, seen = [], {}
    for s in samples:
        base = re.sub(r"[^A-Za-z0-9]+", "-", s.name).strip("-").lower() or "sample"
        if s.illumination_deg is not None:
            base += f"_{s.illumination_deg:g}"
        seen[base] = seen.get(base, 0) + 1
        names.append(base if seen[base] == 1 else f"{base}-{seen[base]}")
    return names


def _band_pairs():
    """The shaded bands' quantile pairs (imported when a sample has bands: the
    uncertainty package loads JAX)."""
    from gonio_fit.uncertainty.levels import BAND_68, BAND_90

    return BAND_90, BAND_68


def _band_rows(bands: dict, channel: str, lo: float, hi: float):
    levels = np.asarray(bands["levels"], float)
    i, j = int(np.argmin(np.abs(levels - lo))), int(np.argmin(np.abs(levels - hi)))
    if abs(levels[i] - lo) > 1e-9 or abs(levels[j] - hi) > 1e-9:
        return None
    q = np.asarray(bands[channel], float)  # (n_angles, n_levels)
    return q[:, i], q[:, j]


def _curve(sample: Sample) -> tuple[float, np.ndarray, np.ndarray]:
    """(θ end, θ grid, fitted CIELAB on it): the page's curve, 0° to 10° past the last
    reading (at least 90°), 361 points."""
    angles = np.asarray(sample.angles_deg, float)
    theta_end = max(float(angles.max()) + 10.0 if len(angles) else 0.0, 90.0)
    theta = np.linspace(0.0, theta_end, 361)
    return theta_end, theta, sample.evaluate(theta)


def strip_colours(samples: Sequence[Sample]) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per sample, the swatch strip: :func:`lab_to_srgb` of its fitted curve in its own
    illuminant and observer; one conversion per (illuminant, observer) for the batch."""
    curves = [_curve(s)[2] for s in samples]
    out: list = [None] * len(samples)
    groups: dict[tuple, list[int]] = {}
    for i, s in enumerate(samples):
        groups.setdefault((s.illuminant, s.observer), []).append(i)
    for (illuminant, observer), members in groups.items():
        rgb, clipped = lab_to_srgb(np.stack([curves[i] for i in members]), illuminant, observer)
        for k, i in enumerate(members):
            out[i] = (rgb[k], clipped[k])
    return out


def texture_lines(sample: Sample) -> list[str]:
    """'45as15: sparkle grade 4.1, sparkle area 12' per measured geometry (``extra["texture"]``)."""
    texture = sample.extra.get("texture") or {}
    lines = []
    for geometry, values in texture.items():
        items = [f"{_TEXTURE_NAMES.get(k, k)} {float(v):.3g}" for k, v in values.items()]
        if items:
            lines.append(f"{geometry}: " + ", ".join(items))
    return lines


def _pad(lo: float, hi: float, frac: float = 0.06) -> tuple[float, float]:
    span = hi - lo
    margin = frac * span if span > 1e-9 else max(1.0, abs(hi) * 0.05)
    return lo - margin, hi + margin


def _nice_step(span: float) -> float:
    """The smallest of 1, 2, 2.5, 5 × 10^k that is at least ``span``."""
    if not span > 0:
        return 1.0
    decade = 10.0 ** math.floor(math.log10(span))
    return next(m * decade for m in (1, 2, 2.5, 5, 10) if m * decade >= span * (1 - 1e-9))


def nice_limits(lo: float, hi: float) -> tuple[float, float]:
    """Axis limits on a round grid (a step of 1, 2, 2.5 or 5 × 10^k, at least a fifth
    of the span) around ``[lo, hi]`` with a small margin."""
    lo, hi = _pad(lo, hi, 0.03)
    step = _nice_step((hi - lo) / 5)
    return _round(math.floor(lo / step) * step), _round(math.ceil(hi / step) * step)


def equal_limits(x: np.ndarray, y: np.ndarray, width_px: float, height_px: float):
    """(xlim, ylim) with one data unit the same length on both axes of a
    ``width_px`` × ``height_px`` box, a round x span, both ends on a tenth of it,
    enclosing the points with a margin."""
    x_lo, x_hi = _pad(float(np.min(x)), float(np.max(x)), 0.05)
    y_lo, y_hi = _pad(float(np.min(y)), float(np.max(y)), 0.05)
    span = _nice_step(max(x_hi - x_lo, (y_hi - y_lo) * width_px / height_px))
    while True:
        q, span_y = span / 10, span * height_px / width_px
        x0 = math.floor(((x_lo + x_hi - span) / 2) / q + 0.5) * q
        y0 = math.floor(((y_lo + y_hi - span_y) / 2) / q + 0.5) * q
        if x0 <= x_lo and x0 + span >= x_hi and y0 <= y_lo and y0 + span_y >= y_hi:
            return (_round(x0), _round(x0 + span)), (_round(y0), _round(y0 + span_y))
        span = _nice_step(span * 1.001)


def _round(v: float) -> float:
    return round(v, 9) + 0.0  # one key per limit (no -0.0, no float dust)


# --- drawing primitives ------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class _Axes:
    """A plot box in user units (y down) and the data limits it shows."""

    left: float
    top: float
    right: float
    bottom: float
    xlim: tuple[float, float] = (0.0, 1.0)
    ylim: tuple[float, float] = (0.0, 1.0)

    def x(self, v):
        (a, b) = self.xlim
        return self.left + (np.asarray(v, float) - a) * ((self.right - self.left) / (b - a))

    def y(self, v):
        (a, b) = self.ylim
        return self.bottom - (np.asarray(v, float) - a) * ((self.bottom - self.top) / (b - a))


def _n(v: float) -> str:
    """A coordinate or length, two decimals (a hundredth of a user unit)."""
    return f"{v:.2f}"


def _points(x: np.ndarray, y: np.ndarray) -> str:
    return " ".join(map("%.2f,%.2f".__mod__, zip(np.ravel(x).tolist(), np.ravel(y).tolist(),
                                                 strict=True)))


def _quadratic_path(f: Callable[[np.ndarray], np.ndarray], breaks: Sequence[float]) -> str:
    """An SVG path of quadratic Bézier pieces through ``f`` (θ (M,) -> page points
    (M, 2)) between consecutive ``breaks``: exactly the curve where ``f`` is a
    quadratic (or linear) function of θ on each piece, as the clamped quadratic is on
    either side of its θc and any affine image of it (the axes' transforms). A piece's
    control point comes from its ends and middle: P1 = 2 f(mid) - (f(t0) + f(t1)) / 2."""
    t = np.asarray(breaks, float)
    mid = (t[:-1] + t[1:]) / 2
    ends, middles = f(t), f(mid)
    controls = 2 * middles - (ends[:-1] + ends[1:]) / 2
    d = [f"M{_n(ends[0, 0])} {_n(ends[0, 1])}"]
    for (cx, cy), (x, y) in zip(controls.tolist(), ends[1:].tolist(), strict=True):
        d.append(f"Q{_n(cx)} {_n(cy)} {_n(x)} {_n(y)}")
    return "".join(d)


def _breaks(theta_end: float, theta_c: Iterable[float]) -> list[float]:
    """0, every θc inside (0, θ end), θ end: where the curves' pieces meet."""
    inside = {float(tc) for tc in theta_c if 0.0 < tc < theta_end}
    return [0.0, *sorted(inside), theta_end]


_HEX = [f"{v:02x}" for v in range(256)]


def _hexes(rgb) -> list[str]:
    """'#rrggbb' of sRGB (..., 3) in [0, 1] (clipped)."""
    levels = np.rint(np.clip(np.asarray(rgb, float), 0.0, 1.0) * 255).astype(int)
    h = _HEX
    return ["#" + h[r] + h[g] + h[b] for r, g, b in levels.reshape(-1, 3).tolist()]


def _text(x: float, y: float, s: str, size_pt: float, anchor: str = "start",
          fill: str | None = None, rotate: bool = False, cls: str | None = None) -> str:
    """``s`` with its baseline at ``y`` (``rotate``: reading upwards, baseline at x)."""
    attrs = f' x="{_n(x)}" y="{_n(y)}" font-size="{_n(size_pt * _PT)}"'
    if anchor != "start":
        attrs += f' text-anchor="{anchor}"'
    if fill:
        attrs += f' fill="{fill}"'
    if rotate:
        attrs += f' transform="rotate(-90 {_n(x)} {_n(y)})"'
    if cls:
        attrs += f' class="{cls}"'
    if "  " in s:
        attrs += ' xml:space="preserve"'
    return f"<text{attrs}>{html.escape(s)}</text>"


_NARROW = set("ijlrtf.,:;'|!()[]Iı·°")
_WIDE = set("mwMW%")


def _text_width(s: str, size_pt: float) -> float:
    """An estimate (a little generous) of the width of ``s`` in a sans-serif font."""
    em = 0.0
    for ch in s:
        if ch in _NARROW or ch == " ":
            em += 0.34
        elif ch in _WIDE:
            em += 0.9
        elif ch.isupper():
            em += 0.7
        else:
            em += 0.6
    return em * size_pt * _PT


def _tick_values(lo: float, hi: float, length: float, label_pt: float) -> tuple[list, float]:
    """Ticks on [lo, hi] as matplotlib's default locator puts them: at most one per
    ``label_pt`` points of axis length (at most 9 intervals), on the smallest step of
    1, 2, 2.5, 5 × 10^k that needs no more; (values, step)."""
    intervals = max(1, min(9, int(length / _PT / label_pt)))
    step = _nice_step((hi - lo) / intervals)
    first, last = math.ceil(lo / step - 1e-9), math.floor(hi / step + 1e-9)
    return [_round(k * step) for k in range(first, last + 1)], step


def _tick_label(v: float, step: float) -> str:
    """Plain decimal: as many decimals as the step needs, a true minus sign."""
    decimals = 0
    while decimals < 6 and abs(step * 10 ** decimals - round(step * 10 ** decimals)) > 1e-6:
        decimals += 1
    text = f"{v + 0.0:.{decimals}f}"
    if float(text) == 0:
        text = text.lstrip("-")
    return text.replace("-", "\u2212")


@functools.lru_cache(maxsize=4096)
def _rulers(ax: _Axes, xlabel: str | None, ylabel: str | None, *, y_ticks: bool = True,
            grid: bool = True, xlabel_pt: float = 10) -> tuple[str, str]:
    """``ax``'s (grid, drawn under the data; ticks, tick labels and axis labels, drawn
    over it with the spines). Kept per axes and labels: limits are round, so a batch
    has few distinct ones."""
    size = 10 * _PT
    x_values, x_step = _tick_values(*ax.xlim, ax.right - ax.left, 30)
    axes = [("x", x_values, x_step)]
    if y_ticks:
        y_values, y_step = _tick_values(*ax.ylim, ax.bottom - ax.top, 20)
        axes.append(("y", y_values, y_step))
    grid_d, tick_d, labels = [], [], []
    widest = 0.0
    for which, values, step in axes:
        places = (ax.x if which == "x" else ax.y)(np.asarray(values, float)).tolist()
        for v, p in zip(values, places, strict=True):
            s = _tick_label(v, step)
            if which == "x":
                grid_d.append(f"M{_n(p)} {_n(ax.top)}V{_n(ax.bottom)}")
                tick_d.append(f"M{_n(p)} {_n(ax.bottom)}v{_n(_TICK)}")
                labels.append(_text(p, ax.bottom + 2 * _TICK + 0.76 * size, s, 10, "middle",
                                    cls="xtick"))
            else:
                grid_d.append(f"M{_n(ax.left)} {_n(p)}H{_n(ax.right)}")
                tick_d.append(f"M{_n(ax.left)} {_n(p)}h{_n(-_TICK)}")
                labels.append(_text(ax.left - 2 * _TICK, p + 0.36 * size, s, 10, "end",
                                    cls="ytick"))
                widest = max(widest, _text_width(s, 10))
    under = ""
    if grid and grid_d:
        under = (f'<path d="{"".join(grid_d)}" stroke="#b0b0b0" stroke-opacity="0.3" '
                 f'stroke-width="{_n(_LINE)}" fill="none"/>')
    over = [f'<path d="{"".join(tick_d)}" stroke="#000" stroke-width="{_n(_LINE)}" '
            'fill="none"/>', *labels]
    if xlabel:
        y = ax.bottom + 2 * _TICK + 1.17 * size + _LABEL_PAD + 0.76 * xlabel_pt * _PT
        over.append(_text((ax.left + ax.right) / 2, y, xlabel, xlabel_pt, "middle"))
    if ylabel:
        x = ax.left - 2 * _TICK - widest - _LABEL_PAD - 0.24 * size
        over.append(_text(x, (ax.top + ax.bottom) / 2, ylabel, 10, "middle", rotate=True))
    return under, "\n".join(over)


def _spines(ax: _Axes) -> str:
    return (f'<rect x="{_n(ax.left)}" y="{_n(ax.top)}" width="{_n(ax.right - ax.left)}" '
            f'height="{_n(ax.bottom - ax.top)}" fill="none" stroke="#000" '
            f'stroke-width="{_n(_LINE)}"/>')


#: marker sizes in points, as the matplotlib page had them: readings "o" 4.5, excluded
#: hollow "o" 5, face "s" 6, clamp point "D" 7, the locus's readings a scatter of
#: 18 pt² and its flop end "D" 6
_MARKER_PT = {"reading": 4.5, "excluded": 5.0, "dot": 18 ** 0.5, "face": 6.0, "clamp": 7.0,
              "end": 6.0}


def _marker(kind: str, x: float, y: float) -> str:
    """One marker of ``kind`` (:data:`_MARKER_PT`) centred at (x, y)."""
    size = _MARKER_PT[kind] * _PT
    if kind in ("reading", "excluded", "dot"):
        return f'<circle cx="{_n(x)}" cy="{_n(y)}" r="{_n(size / 2)}"/>'
    if kind == "face":
        h = size / 2
        return f'<rect x="{_n(x - h)}" y="{_n(y - h)}" width="{_n(2 * h)}" height="{_n(2 * h)}"/>'
    h = size * 0.5 ** 0.5  # the diamond: a square of side ``size`` turned 45°
    return (f'<path d="M{_n(x)} {_n(y - h)}L{_n(x + h)} {_n(y)}L{_n(x)} {_n(y + h)}'
            f'L{_n(x - h)} {_n(y)}Z"/>')


_MARKER_STYLE = {
    "face": f'fill="{_FACE_COLOUR}" stroke="{_FACE_COLOUR}" stroke-width="{_n(_PT)}"',
    "clamp": f'fill="{_CLAMP_COLOUR}" stroke="#000" stroke-width="{_n(_PT)}"',
}


def _reading_style(colour: str) -> str:
    return (f'fill="{colour}" stroke="{colour}" fill-opacity="0.8" stroke-opacity="0.8" '
            f'stroke-width="{_n(_PT)}"')


def _excluded_style(colour: str) -> str:
    return f'fill="none" stroke="{colour}" stroke-width="{_n(_PT)}"'


def _curve_style(colour: str, width_pt: float) -> str:
    return (f'fill="none" stroke="{colour}" stroke-width="{_n(width_pt * _PT)}" '
            'stroke-linejoin="round" stroke-linecap="round"')


def _legend(ax: _Axes, entries: list[tuple[str, str]], lines: Sequence[np.ndarray],
            points: np.ndarray | None = None, verticals: Sequence[float] = ()) -> str:
    """A legend of ``entries`` (handle SVG drawn in a 1 × 1 em box at the origin,
    label) at 7 pt with matplotlib's spacings, where its ``loc="best"`` would put it:
    the first of the ten locations with the least badness, which is the number of
    vertices of the ``lines`` (each (N, 2), page units) and of the scatter ``points``
    in the box plus one for each line that enters it: one with a vertex in it (the
    curves are dense) or a full-height line at one of the x ``verticals`` through it."""
    fs = 7 * _PT
    pad, row, spacing = 0.4 * fs, 1.1 * fs, 0.5 * fs
    text_x = pad + 2.0 * fs + 0.8 * fs
    width = text_x + max(_text_width(label, 7) for _, label in entries) + pad
    height = 2 * pad + len(entries) * row + (len(entries) - 1) * spacing
    margin = 0.5 * fs
    free_w = ax.right - ax.left - 2 * margin - width
    free_h = ax.bottom - ax.top - 2 * margin - height
    lines = [line for line in lines if len(line)]
    vertices = np.concatenate([*lines, *([] if points is None else [points])])
    starts = np.cumsum([0] + [len(line) for line in lines[:-1]])
    n_line_vertices = sum(len(line) for line in lines)
    best = None
    for fx, fy in _LEGEND_ANCHORS:
        x0 = ax.left + margin + fx * free_w
        y0 = ax.bottom - margin - fy * free_h - height
        x1, y1 = x0 + width, y0 + height
        inside = ((vertices[:, 0] >= x0) & (vertices[:, 0] <= x1)
                  & (vertices[:, 1] >= y0) & (vertices[:, 1] <= y1))
        badness = int(np.count_nonzero(inside))
        if lines:
            badness += int(np.count_nonzero(np.add.reduceat(inside[:n_line_vertices], starts)))
        badness += sum(x0 <= x <= x1 for x in verticals)
        if best is None or badness < best[0]:
            best = (badness, x0, y0)
        if badness == 0:
            break
    _, x0, y0 = best
    parts = [f'<g class="legend" transform="translate({_n(x0)} {_n(y0)})">',
             f'<rect width="{_n(width)}" height="{_n(height)}" rx="{_n(0.2 * fs)}" fill="#fff" '
             'fill-opacity="0.8" stroke="#cccccc" stroke-width="1"/>']
    for k, (handle, label) in enumerate(entries):
        top = pad + k * (row + spacing)
        parts.append(f'<g transform="translate({_n(pad)} {_n(top + 0.5 * row)})">{handle}</g>')
        parts.append(_text(text_x, top + 0.8 * row, label, 7))
    parts.append("</g>")
    return "".join(parts)


def _line_handle(style: str) -> str:
    return f'<path d="M0 0H{_n(2 * 7 * _PT)}" {style}/>'


def _marker_handle(kind: str, style: str) -> str:
    return f"<g {style}>{_marker(kind, 7 * _PT, 0.0)}</g>"


def _band_handle(colour: str, alpha: float) -> str:
    h = 0.35 * 7 * _PT
    return (f'<rect y="{_n(-h)}" width="{_n(2 * 7 * _PT)}" height="{_n(2 * h)}" '
            f'fill="{colour}" fill-opacity="{alpha:g}"/>')


def _cut_x(x: np.ndarray, rows: Sequence[np.ndarray], lo: float, hi: float):
    """``rows`` sampled at ``x`` (increasing), cut to [lo, hi] (interpolated at the ends)."""
    inside = (x > lo) & (x < hi)
    ends = [v for v in (lo, hi) if x[0] <= v <= x[-1]]
    grid = np.unique(np.concatenate([x[inside], ends]))
    return grid, [np.interp(grid, x, r) for r in rows]


# --- the page ------------------------------------------------------------------------


def _readings(sample: Sample) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(angles, CIELAB (n, 3), excluded angles, their CIELAB) of ``sample``."""
    excluded = np.asarray(sample.excluded_angles_deg, float)
    excluded_lab = np.asarray(sample.extra.get("excluded_lab", []), float).reshape(-1, 3)
    if len(excluded_lab) != len(excluded):
        excluded, excluded_lab = np.zeros(0), np.zeros((0, 3))
    return (np.asarray(sample.angles_deg, float), np.asarray(sample.lab, float).reshape(-1, 3),
            excluded, excluded_lab)


def _gradient(name: str, colours: np.ndarray, vertical: bool = False) -> str:
    """A linear gradient through ``colours`` (evenly spaced), only the stops where the
    8-bit colour changes (interpolating the others gives them back)."""
    hexes = _hexes(colours)
    n = len(hexes)
    keep = [i for i in range(n) if i in (0, n - 1) or not hexes[i - 1] == hexes[i] == hexes[i + 1]]
    stops = "".join(f'<stop offset="{i / (n - 1):.4f}" stop-color="{hexes[i]}"/>' for i in keep)
    direction = ' x1="0" y1="1" x2="0" y2="0"' if vertical else ""
    return f'<linearGradient id="{name}"{direction}>{stops}</linearGradient>'


def _viridis(t: np.ndarray) -> np.ndarray:
    t = np.clip(np.asarray(t, float), 0.0, 1.0) * (len(_VIRIDIS) - 1)
    return np.stack([np.interp(t, np.arange(len(_VIRIDIS)), _VIRIDIS[:, k]) for k in range(3)],
                    axis=-1) / 255.0


def _channel_panel(k: int, sample: Sample, theta, curve, x_lo: float, theta_end: float,
                   conditions: str, bands: dict | None) -> list[str]:
    """One channel's panel: grid, bands, curve, θc line, readings, excluded, face,
    clamp point, spines, rulers, title, legend."""
    c = CHANNELS[k]
    colour = _CHANNEL_COLOURS[c]
    angles, lab, excluded, excluded_lab = _readings(sample)
    face, flop, tc = sample.control_points()[k]
    shaded = []
    if bands:
        band_x = np.asarray(bands["angles_deg"], float)
        for (lo, hi), alpha in zip(_band_pairs(), _BAND_ALPHAS, strict=True):
            rows = _band_rows(bands, c, lo, hi)
            if rows is not None and len(band_x) > 1:
                grid, (low, high) = _cut_x(band_x, rows, x_lo, theta_end)
                if len(grid) > 1:
                    shaded.append((f"{lo * 100:g}–{hi * 100:g} % band", alpha, grid, low, high))
    values = np.concatenate([curve[:, k], lab[:, k], excluded_lab[:, k], [face, flop],
                             *[np.concatenate([b[3], b[4]]) for b in shaded]])
    ax = _Axes(*_CHANNEL_BOXES[k], xlim=(x_lo, theta_end),
               ylim=nice_limits(float(values.min()), float(values.max())))
    under, over = _rulers(ax, "aspecular angle θ (°)", f"{c}* (CIELAB, {conditions})")
    out = [f'<g id="panel-{c}">', under]
    legend = []
    for label, alpha, grid, low, high in shaded:
        xs = ax.x(np.concatenate([grid, grid[::-1]]))
        ys = ax.y(np.concatenate([low, high[::-1]]))
        out.append(f'<polygon class="band" points="{_points(xs, ys)}" fill="{colour}" '
                   f'fill-opacity="{alpha:g}"/>')
        legend.append((_band_handle(colour, alpha), label))
    curve_x, curve_y = ax.x(theta), ax.y(curve[:, k])
    lines = [np.column_stack([curve_x, curve_y])]  # what the legend should not cover
    verticals = []
    style = _curve_style(colour, 1.8)
    d = _quadratic_path(lambda t: np.column_stack([ax.x(t), ax.y(sample.evaluate(t)[:, k])]),
                        _breaks(theta_end, [tc]))
    out.append(f'<path id="curve-{c}" d="{d}" {style}/>')
    legend.append((_line_handle(style), "fitted clamped quadratic"))
    show_clamp = x_lo <= tc <= theta_end
    if show_clamp:
        x = float(ax.x(tc))
        out.append(f'<path d="M{_n(x)} {_n(ax.top)}V{_n(ax.bottom)}" stroke="#808080" '
                   f'stroke-width="{_n(_PT)}" stroke-dasharray="{_n(_PT)} {_n(1.65 * _PT)}"/>')
        verticals.append(x)
    for name, kind, xs, ys, style, label in (
            ("readings", "reading", angles, lab[:, k], _reading_style(colour),
             "readings (all replicates)"),
            ("excluded", "excluded", excluded, excluded_lab[:, k], _excluded_style(colour),
             "excluded (negative aspecular)")):
        px, py = ax.x(xs), ax.y(ys)
        lines.append(np.column_stack([px, py]))
        marks = "".join(_marker(kind, x, y) for x, y in zip(px.tolist(), py.tolist(),
                                                            strict=True))
        out.append(f'<g id="{name}-{c}" {style}>{marks}</g>')
        if name == "readings" or len(xs):
            legend.append((_marker_handle(kind, style), label))
    fx, fy = float(ax.x(0.0)), float(ax.y(face))
    out.append(f'<g id="face-{c}" {_MARKER_STYLE["face"]}>{_marker("face", fx, fy)}</g>')
    lines.append(np.array([[fx, fy]]))
    legend.append((_marker_handle("face", _MARKER_STYLE["face"]), "face (θ = 0)"))
    if show_clamp:
        cx, cy = float(ax.x(tc)), float(ax.y(flop))
        out.append(f'<g id="clamp-{c}" {_MARKER_STYLE["clamp"]}>{_marker("clamp", cx, cy)}</g>')
        lines.append(np.array([[cx, cy]]))
    legend.append((_marker_handle("clamp", _MARKER_STYLE["clamp"]), "clamp point (θc, flop)"))
    out.append(_spines(ax))
    out.append(over)
    ch = sample.channels[c]
    out.append(_text((ax.left + ax.right) / 2, ax.top - 6 * _PT,
                     f"{c}*  {ch.status}, RSS {ch.rss:.3g} · face {face:.2f} · θc {tc:.1f}°, "
                     f"flop {flop:.2f}", 10, "middle", cls="title"))
    out.append(_legend(ax, legend, lines, verticals=verticals))
    out.append("</g>")
    return out


def _locus_panel(sample: Sample, curve: np.ndarray, theta_end: float) -> list[str]:
    """The a*-b* locus (equal scales) and its colour bar of the readings' angles."""
    angles, lab, _, _ = _readings(sample)
    ab = np.concatenate([curve[:, 1:], lab[:, 1:]])
    box = _LOCUS_BOX
    xlim, ylim = equal_limits(ab[:, 0], ab[:, 1], box[2] - box[0], box[3] - box[1])
    ax = _Axes(*box, xlim=xlim, ylim=ylim)
    under, over = _rulers(ax, "a* (CIELAB)", "b* (CIELAB)")
    out = ['<g id="panel-locus">', under]
    curve_x, curve_y = ax.x(curve[:, 1]), ax.y(curve[:, 2])
    style = _curve_style("#333333", 1.5)

    def locus(t):
        lab = sample.evaluate(t)
        return np.column_stack([ax.x(lab[:, 1]), ax.y(lab[:, 2])])

    d = _quadratic_path(locus, _breaks(theta_end, sample.control_points()[1:, 2]))
    out.append(f'<path id="curve-locus" d="{d}" {style}/>')
    lo, hi = (float(angles.min()), float(angles.max()) + 1e-9) if len(angles) else (0.0, 1.0)
    if hi - lo < 1e-6:  # one angle: a range around it
        lo, hi = lo - 1.0, hi + 1.0
    colours = _viridis((angles - lo) / (hi - lo))
    px, py = ax.x(lab[:, 1]), ax.y(lab[:, 2])
    face_x, face_y = float(ax.x(curve[0, 1])), float(ax.y(curve[0, 2]))
    far_x, far_y = float(ax.x(curve[-1, 1])), float(ax.y(curve[-1, 2]))
    out.append(f'<g {_MARKER_STYLE["face"]}>{_marker("face", face_x, face_y)}</g>')
    out.append(f'<g {_MARKER_STYLE["clamp"]}>{_marker("end", far_x, far_y)}</g>')
    # the readings over the curve and markers (matplotlib's scatter was at zorder 3)
    dots = "".join(f'<g fill="{fill}" stroke="{fill}">{_marker("dot", x, y)}</g>'
                   for x, y, fill in zip(px.tolist(), py.tolist(), _hexes(colours), strict=True))
    out.append(f'<g id="readings-locus" stroke-width="{_n(_PT)}">{dots}</g>')
    out.append(_spines(ax))
    out.append(over)
    out.append(_text((ax.left + ax.right) / 2, ax.top - 6 * _PT, "a*–b* locus", 10, "middle",
                     cls="title"))
    lines = [np.column_stack([curve_x, curve_y]), np.array([[face_x, face_y]]),
             np.array([[far_x, far_y]])]
    middle = _hexes(_viridis(0.5))[0]
    out.append(_legend(ax, [
        (_line_handle(style), f"fit, θ = 0 … {theta_end:g}°"),
        (_marker_handle("dot", f'fill="{middle}" stroke="{middle}" stroke-width="{_n(_PT)}"'),
         "readings"),
        (_marker_handle("face", _MARKER_STYLE["face"]), "face (θ = 0)"),
        (_marker_handle("end", _MARKER_STYLE["clamp"]), "flop end")], lines,
        np.column_stack([px, py])))
    out.append("</g>")
    # the colour bar: the readings' angle range, ticks and label on the right
    bar = _Axes(*_COLORBAR_BOX, ylim=(lo, hi))
    out.append('<g id="colorbar">')
    out.append(_gradient("viridis", _VIRIDIS / 255.0, vertical=True))
    out.append(f'<rect x="{_n(bar.left)}" y="{_n(bar.top)}" width="{_n(bar.right - bar.left)}" '
               f'height="{_n(bar.bottom - bar.top)}" fill="url(#viridis)"/>')
    values, step = _tick_values(lo, hi, bar.bottom - bar.top, 20)
    ticks, widest = [], 0.0
    for v in values:
        p = float(bar.y(v))
        s = _tick_label(v, step)
        ticks.append(f"M{_n(bar.right)} {_n(p)}h{_n(_TICK)}")
        out.append(_text(bar.right + 2 * _TICK, p + 0.36 * 10 * _PT, s, 10))
        widest = max(widest, _text_width(s, 10))
    out.append(f'<path d="{"".join(ticks)}" stroke="#000" stroke-width="{_n(_LINE)}"/>')
    out.append(_spines(bar))
    out.append(_text(bar.right + 2 * _TICK + widest + _LABEL_PAD + 0.76 * 10 * _PT,
                     (bar.top + bar.bottom) / 2, "aspecular angle θ (°)", 10, "middle",
                     rotate=True))
    out.append("</g>")
    return out


def page_svg(sample: Sample, strip: tuple | None = None) -> str:
    """The report page of ``sample``: a standalone SVG document. ``strip``: its
    :func:`strip_colours` when already made (the batch converts them at once)."""
    rgb, clipped = strip if strip is not None else strip_colours([sample])[0]
    _, _, excluded, _ = _readings(sample)
    theta_end, theta, curve = _curve(sample)
    x_lo = min(0.0, float(excluded.min()) - 5.0) if len(excluded) else -3.0
    conditions = f"{sample.illuminant}/{sample.observer}°"
    e = html.escape
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" version="1.1" width="{_WIDTH}" '
           f'height="{_HEIGHT}" viewBox="0 0 {_WIDTH} {_HEIGHT}" font-family="sans-serif">',
           f"<title>{e(sample.name)}</title>",
           f'<rect width="{_WIDTH}" height="{_HEIGHT}" fill="#fff"/>']
    # the title block
    ill = ("" if sample.illumination_deg is None
           else f", {sample.illumination_deg:g}° illumination")
    rms = "-" if sample.fit_rms_delta_e00 is None else f"{sample.fit_rms_delta_e00:.3f}"
    out.append(_text(_WIDTH / 2, 30.5, f"{sample.name}{ill}", 12, "middle", cls="title"))
    out.append(_text(_WIDTH / 2, 50.5, f"{os.path.basename(sample.source)} · clamp "
                     f"{sample.clamp} · fit RMS ΔE00 {rms} over {len(sample.angles_deg)} "
                     "readings", 12, "middle", cls="title"))
    texture = texture_lines(sample)
    if texture:
        out.append(_text(_WIDTH / 2, 78.0, "texture — " + "; ".join(texture), 8, "middle",
                         "#404040", cls="texture"))
    # the swatch strip
    strip_ax = _Axes(*_STRIP_BOX, xlim=(x_lo, theta_end))
    out.append('<g id="strip">')
    out.append(_gradient("swatch", rgb))
    x0, x1 = float(strip_ax.x(0.0)), float(strip_ax.x(theta_end))
    out.append(f'<rect x="{_n(x0)}" y="{_n(strip_ax.top)}" width="{_n(x1 - x0)}" '
               f'height="{_n(strip_ax.bottom - strip_ax.top)}" fill="url(#swatch)"/>')
    label = (f"aspecular angle θ (°) — colour of the fitted curve (sRGB, {conditions})"
             + ("; out-of-gamut colours clipped" if np.any(clipped) else ""))
    _, over = _rulers(strip_ax, label, None, y_ticks=False, grid=False, xlabel_pt=9)
    out.append(_spines(strip_ax))
    out.append(over)
    out.append("</g>")
    bands = sample.extra.get("bands")
    for k in range(len(CHANNELS)):
        out += _channel_panel(k, sample, theta, curve, x_lo, theta_end, conditions, bands)
    out += _locus_panel(sample, curve, theta_end)
    out.append("</svg>\n")
    return "\n".join(out)


# --- the index and the batch -------------------------------------------------------


def problems(sample: Sample) -> list[str]:
    """What the index page flags: channels whose fit status is a problem."""
    return [f"{c}* {sample.channels[c].status}" for c in CHANNELS
            if sample.channels[c].status in PROBLEM_STATUSES]


def _index_order(samples: Sequence[Sample]) -> list[int]:
    """Worst first: samples with fit problems (most first), then by fit RMS ΔE00."""
    def key(i):
        s = samples[i]
        rms = s.fit_rms_delta_e00 if s.fit_rms_delta_e00 is not None else 0.0
        return (-len(problems(s)), -rms, i)

    return sorted(range(len(samples)), key=key)


def _index_html(samples: Sequence[Sample], names: Sequence[str]) -> str:
    e = html.escape
    rows = []
    order = _index_order(samples)
    n_problem = sum(bool(problems(s)) for s in samples)
    for i in order:
        s, n = samples[i], names[i]
        found = problems(s)
        status = ("problem: " + ", ".join(found)) if found else "ok"
        cls = "problem" if found else "ok"
        cp = s.control_points()
        ill = "" if s.illumination_deg is None else f"{s.illumination_deg:g}°"
        rms = "-" if s.fit_rms_delta_e00 is None else f"{s.fit_rms_delta_e00:.3f}"
        texture = "<br>".join(e(t) for t in texture_lines(s)) or "-"
        rows.append(
            f'<tr class="{cls}"><td><a href="{e(n)}.svg"><img src="{e(n)}.svg" width="330" '
            f'alt="{e(s.name)}" loading="lazy"></a></td><td><b>{e(s.name)}</b><br>{e(ill)} '
            f"illumination, {e(s.illuminant)}/{e(s.observer)}°<br>"
            f"<small>{e(s.source)}</small></td><td>{e(status)}</td><td>{rms}</td><td>"
            + "<br>".join(f"{c}*: {cp[k, 0]:.2f} → {cp[k, 1]:.2f} at {cp[k, 2]:.1f}° "
                          f"({e(s.channels[c].status)})" for k, c in enumerate(CHANNELS))
            + f"</td><td>{texture}</td></tr>"
        )
    return (
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>gonio fit report</title>"
        "<style>body{font-family:sans-serif}td{vertical-align:top;padding:6px;"
        "border-bottom:1px solid #ccc}tr.problem td:nth-child(3){color:#b2182b;"
        "font-weight:bold}</style></head><body>\n"
        f"<h1>gonio fit report</h1><p>{len(samples)} sample(s), {n_problem} with fit "
        "problems (listed first, then by fit RMS ΔE00, largest first). Control points per "
        "channel: face → flop at θc (clamped quadratic, Shimizu, Meyer &amp; Wingard).</p>\n"
        "<table><tr><th>plot</th><th>sample</th><th>status</th><th>fit RMS ΔE00</th>"
        "<th>control points</th><th>texture</th></tr>\n" + "\n".join(rows)
        + "\n</table></body></html>\n"
    )


def write_report(
    directory: str | os.PathLike,
    samples: Sequence[Sample],
    *,
    progress: Callable[[Iterable, str], Iterable] | None = None,
) -> list[Path]:
    """Write ``<name>.svg`` per sample and ``index.html`` (each atomically); returns the
    written paths. ``progress(items, label)`` wraps the iteration over the pages."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    samples = list(samples)
    names = file_names(samples)
    strips = strip_colours(samples)
    written: list[Path] = []
    pages = range(len(samples))
    for i in (progress(pages, "report") if progress else pages):
        path = out / f"{names[i]}.svg"
        write_text(path, page_svg(samples[i], strips[i]))
        written.append(path)
    index = out / "index.html"
    write_text(index, _index_html(samples, names))
    written.append(index)
    return written
