"""The fit report: one PNG per sample and an HTML index for the batch (matplotlib).

Each sample's page shows, as a colour scientist would put it in a lab report:

- a swatch strip: the colour of the fitted curve from the specular direction to
  the last measured angle, in the sample's own illuminant and observer
  (:mod:`gonio_fit.colorimetry`: CIELAB -> Bradford to the display white -> sRGB);
  colours outside the sRGB gamut (:func:`~gonio_fit.colorimetry.in_display_gamut`)
  are clipped and the strip says so;
- L*, a*, b* against the aspecular angle: the readings (replicates as separate
  points; excluded negative angles hollow), the fitted clamped quadratic
  (Shimizu, Meyer & Wingard, eqs. 1-3), face (θ = 0) and the clamp point
  (θc, flop) marked, and where the sample carries uncertainty bands
  (``extra["bands"]``) the 5-95 % and 16-84 % posterior bands shaded;
- the a*-b* locus of data and fit;
- the texture values (sparkle, graininess) when the instrument measured them
  (``extra["texture"]``).

Speed (:class:`Page`): the page is laid out once per process at fixed positions.
Axis limits are quantised to round values, so the static part of each axes (ticks,
tick labels, grid, axis labels, drawn by :meth:`Page._draw_rulers` rather than
matplotlib's Axis machinery) is drawn once per limit set into a fixed cell and its
pixels are kept; text is drawn from kept glyph bitmaps (:class:`_TextRuns`);
legends are kept as tiles and placed where ``loc="best"`` would put them; each
page pastes the cells and draws only the sample's artists. PNG: "Up" filter and
zlib level 1 (:func:`png_bytes`), encoded in a thread while the next page draws.
Larger batches are drawn in worker processes. ``index.html`` lists every sample
with its status, worst problems first. ``gonio bench report`` measures this
against today's report (:mod:`gonio_fit.bench.report_baseline`).
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import html
import math
import multiprocessing
import os
import re
import struct
import zlib
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

import numpy as np

from gonio_fit.io.atomic import write_bytes, write_text
from gonio_fit.io.document import CHANNELS, Sample

__all__ = ["Page", "equal_limits", "file_names", "lab_to_srgb", "nice_limits", "png_bytes",
           "problems", "sample_figure", "write_report"]

_BAND_ALPHAS = (0.18, 0.35)  # of the 5-95 % and the 16-84 % band
_CHANNEL_COLOURS = {"L": "0.15", "a": "#b2182b", "b": "#2166ac"}
#: Fit statuses that are problems on the index page (``ok`` and ``flat`` are not).
PROBLEM_STATUSES = ("non_unique", "at_bound")
#: Pages per worker process below which the report is drawn in this process: a
#: worker costs an interpreter start and the imports (about a second), a page
#: about 0.1 s.
MIN_PAGES_PER_WORKER = 24
#: Pixels (left, bottom, right, top) beyond an axes that its static cell takes: the
#: tick labels and axis labels (10 pt) on the left and below, half a tick label
#: at the right and top ends of the axes.
_CELL_MARGINS = (66, 48, 20, 9)
_TEXTURE_NAMES = {"sparkle_grade": "sparkle grade", "sparkle_intensity": "sparkle intensity",
                  "sparkle_area": "sparkle area", "graininess": "graininess"}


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
    illuminant and observer; one conversion per (illuminant, observer) for the batch
    (here, so that report workers need not load the colour path)."""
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
    of the span) around ``[lo, hi]`` with a small margin. Quantised limits make few distinct
    axes, so each is drawn once and its pixels reused (:class:`Page`)."""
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


class _TextRuns:
    """Agg text drawn from kept glyph bitmaps.

    Installed as a renderer's ``draw_text``: the text's origin is snapped to a whole
    pixel (at most half a pixel from where matplotlib puts it), the first drawing of
    each (string, font, angle) is recorded as the glyph bitmaps Agg composites, and
    later drawings composite the same bitmaps, moved by whole pixels -- the same
    pixels as rendering the glyphs again, without FreeType's layout and
    rasterisation (most of a page's cost: tick labels, legends, titles)."""

    LIMIT = 20_000  # kept strings; past it the store starts again

    def __init__(self, renderer):
        self.renderer = renderer
        self.draw_text = renderer.draw_text
        self.runs: dict[tuple, list | None] = {}
        renderer.draw_text = self

    def __call__(self, gc, x, y, s, prop, angle, ismath=False, mtext=None):
        x, y = round(x), round(y)
        if ismath:
            return self.draw_text(gc, x, y, s, prop, angle, ismath, mtext)
        features = (getattr(mtext, "get_fontfeatures", lambda: None)(),
                    getattr(mtext, "get_language", lambda: None)())
        key = (s, hash(prop), angle, gc.get_antialiased(),
               tuple(features[0] or ()), features[1])
        runs = self.runs.get(key)
        agg = self.renderer._renderer
        if runs is None:
            recorder = _Recorder(agg, x, y)
            self.renderer._renderer = recorder
            try:
                self.draw_text(gc, x, y, s, prop, angle, ismath, mtext)
            finally:
                self.renderer._renderer = agg
            if len(self.runs) >= self.LIMIT:
                self.runs.clear()
            if recorder.runs is not None:
                self.runs[key] = recorder.runs
            return None
        for bitmap, dx, dy, a in runs:
            agg.draw_text_image(bitmap, x + dx, y + dy, a, gc)
        return None


class _Recorder:
    """Stands in for the Agg renderer while one text is drawn: forwards every call and
    keeps the glyph bitmaps relative to the text's origin (``runs`` None when the
    text drew anything else, so it is not replayed)."""

    def __init__(self, agg, x: int, y: int):
        self.agg, self.x, self.y = agg, x, y
        self.runs: list | None = []

    def draw_text_image(self, bitmap, px, py, angle, gc):
        if self.runs is not None and isinstance(bitmap, np.ndarray):
            self.runs.append((bitmap.copy(), px - self.x, py - self.y, angle))
        else:
            self.runs = None
        return self.agg.draw_text_image(bitmap, px, py, angle, gc)

    def __getattr__(self, name):
        self.runs = None
        return getattr(self.agg, name)


#: matplotlib's legend location codes 1-10 ("best" tries them in this order) as
#: (x, y) fractions of the free space of the axes (the axes less the border pad).
_LEGEND_ANCHORS = ((1, 1), (0, 1), (0, 0), (1, 0), (1, 0.5), (0, 0.5), (1, 0.5),
                   (0.5, 0), (0.5, 1), (0.5, 0.5))


@dataclasses.dataclass(frozen=True)
class _LegendTile:
    """A legend drawn once on a transparent background (straight-alpha RGBA, rows top
    down) and where its box lies in the tile (pixels from the tile's lower left)."""

    pixels: np.ndarray
    box_x: float
    box_y: float
    width: float
    height: float


def _composite(dst: np.ndarray, src: np.ndarray) -> None:
    """``src`` (straight-alpha RGBA) over the opaque ``dst``, in place."""
    alpha = src[..., 3:4].astype(np.uint16)
    dst[..., :3] = (src[..., :3] * alpha + dst[..., :3] * (255 - alpha) + 127) // 255


def _best_anchor(ax, tile: _LegendTile, pad: float) -> tuple[float, float]:
    """Where matplotlib's ``loc="best"`` puts a legend of the tile's size in ``ax``: the
    first of the ten locations that covers the fewest data vertices, scatter points
    and line crossings (as :meth:`matplotlib.legend.Legend._find_best_position`)."""
    from matplotlib.collections import PathCollection
    from matplotlib.transforms import Bbox

    x0, y0, x1, y1 = ax.bbox.extents
    free_w, free_h = x1 - x0 - 2 * pad - tile.width, y1 - y0 - 2 * pad - tile.height
    paths = [line.get_transform().transform_path(line.get_path()) for line in ax.lines
             if line.get_visible() and len(line.get_xydata())]
    offsets = [c.get_offset_transform().transform(c.get_offsets()) for c in ax.collections
               if isinstance(c, PathCollection) and len(c.get_offsets())]
    points = np.concatenate(offsets) if offsets else np.zeros((0, 2))
    best = None
    for fx, fy in _LEGEND_ANCHORS:
        left, bottom = x0 + pad + fx * free_w, y0 + pad + fy * free_h
        box = Bbox.from_bounds(left, bottom, tile.width, tile.height)
        badness = (sum(box.count_contains(p.vertices) + p.intersects_bbox(box, filled=False)
                       for p in paths) + box.count_contains(points))
        if best is None or badness < best[0]:
            best = (badness, left, bottom)
        if badness == 0:
            break
    return best[1], best[2]


@dataclasses.dataclass(frozen=True)
class _Cell:
    """A fixed pixel rectangle of the page holding the static parts of ``axes``
    (axes patch, grid, ticks, tick labels, axis labels)."""

    name: str
    axes: tuple
    rows: slice
    cols: slice


def _title(ax):
    """A title text of ``ax`` where matplotlib puts the title (6 pt above the top),
    at a fixed place: drawn per page, never laid out again."""
    from matplotlib.transforms import ScaledTranslation

    pad = ScaledTranslation(0.0, 6.0 / 72.0, ax.get_figure().dpi_scale_trans)
    return ax.text(0.5, 1.0, "", transform=ax.transAxes + pad, ha="center", va="baseline",
                   fontsize=10, clip_on=False)


def _add_plots(page, fig, face_label: str, clamp_label: str) -> None:
    """The page's fixed layout and its empty data artists, set on ``page`` (shared with
    the baseline, :mod:`gonio_fit.bench.report_baseline`)."""
    grid = fig.add_gridspec(3, 2, height_ratios=[0.16, 1, 1], left=0.07, right=0.96,
                            top=0.885, bottom=0.065, hspace=0.42, wspace=0.2)
    page.fig = fig
    page.strip = fig.add_subplot(grid[0, :])
    page.strip.set_yticks([])
    page.strip_image = page.strip.imshow(np.zeros((1, 2, 3)), aspect="auto",
                                         extent=(0.0, 1.0, 0, 1), interpolation="bilinear")
    page.channel_axes = [fig.add_subplot(grid[1, 0]), fig.add_subplot(grid[1, 1]),
                         fig.add_subplot(grid[2, 0])]
    page.lines = []
    for ax, c in zip(page.channel_axes, CHANNELS, strict=True):
        colour_ = _CHANNEL_COLOURS[c]
        page.lines.append({
            "curve": ax.plot([], [], color=colour_, linewidth=1.8,
                             label="fitted clamped quadratic")[0],
            "readings": ax.plot([], [], "o", color=colour_, markersize=4.5, alpha=0.8,
                                label="readings (all replicates)")[0],
            "excluded": ax.plot([], [], "o", markerfacecolor="none", color=colour_,
                                markersize=5, label="excluded (negative aspecular)")[0],
            "face": ax.plot([], [], "s", color="k", markersize=6, label=face_label)[0],
            "clamp": ax.plot([], [], "D", color="#f4a582", markeredgecolor="k",
                             markersize=7, label=clamp_label)[0],
            "tc": ax.axvline(0.0, color="0.5", linestyle=":", linewidth=1),
        })
        ax.set_xlabel("aspecular angle θ (°)")
        ax.grid(alpha=0.3)
    page.bands = []
    page.locus = fig.add_subplot(grid[2, 1])
    page.locus_curve = page.locus.plot([], [], color="0.2", linewidth=1.5, label="fit")[0]
    page.locus_points = page.locus.scatter(np.zeros(1), np.zeros(1), c=np.zeros(1),
                                           cmap="viridis", s=18, zorder=3, label="readings")
    page.locus_face = page.locus.plot([], [], "s", color="k", label="face (θ = 0)")[0]
    page.locus_far = page.locus.plot([], [], "D", color="#f4a582", markeredgecolor="k",
                                     label="flop end")[0]
    page.locus.set_xlabel("a* (CIELAB)")
    page.locus.set_ylabel("b* (CIELAB)")
    page.locus.grid(alpha=0.3)
    page.title = fig.suptitle("", fontsize=12)
    page.texture = fig.text(0.5, 0.905, "", ha="center", va="bottom", fontsize=8,
                            color="0.25")


def _readings(sample: Sample) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(angles, CIELAB (n, 3), excluded angles, their CIELAB) of ``sample``."""
    excluded = np.asarray(sample.excluded_angles_deg, float)
    excluded_lab = np.asarray(sample.extra.get("excluded_lab", []), float).reshape(-1, 3)
    if len(excluded_lab) != len(excluded):
        excluded, excluded_lab = np.zeros(0), np.zeros((0, 3))
    return (np.asarray(sample.angles_deg, float), np.asarray(sample.lab, float).reshape(-1, 3),
            excluded, excluded_lab)


def _set_strip(page, strip: tuple, x_lo: float, theta_end: float, conditions: str) -> None:
    """The swatch strip: ``strip`` = (sRGB along the curve, clipped mask)."""
    rgb, clipped = strip
    page.strip_image.set_data(rgb[None])
    page.strip_image.set_extent((0.0, theta_end, 0, 1))
    page.strip.set_xlim(x_lo, theta_end)
    page.strip.set_xlabel(
        f"aspecular angle θ (°) — colour of the fitted curve (sRGB, {conditions})"
        + ("; out-of-gamut colours clipped" if clipped.any() else ""), fontsize=9)


def _set_channels(page, sample: Sample, theta: np.ndarray, curve: np.ndarray,
                  x_lo: float, theta_end: float) -> list[tuple]:
    """Each channel's data on its axes (curve, readings, excluded, face, clamp point,
    bands); per channel (axes, channel, legend handles, the values its range must hold,
    (face, flop, θc))."""
    angles, lab, excluded, excluded_lab = _readings(sample)
    cp = sample.control_points()
    for band in page.bands:
        band.remove()
    page.bands = []
    bands = sample.extra.get("bands")
    out = []
    for k, (ax, c, lines) in enumerate(zip(page.channel_axes, CHANNELS, page.lines,
                                            strict=True)):
        y = [curve[:, k], lab[:, k]]
        handles = []
        if bands:
            y += _shade_bands(page, ax, c, bands, handles)
        lines["curve"].set_data(theta, curve[:, k])
        lines["readings"].set_data(angles, lab[:, k])
        lines["excluded"].set_data(excluded, excluded_lab[:, k])
        face, flop, tc = cp[k]
        lines["face"].set_data([0.0], [face])
        lines["clamp"].set_data([tc], [flop])
        lines["tc"].set_xdata([tc, tc])
        handles += [lines["curve"], lines["readings"]]
        if len(excluded):
            handles.append(lines["excluded"])
            y.append(excluded_lab[:, k])
        handles += [lines["face"], lines["clamp"]]
        ax.set_xlim(x_lo, theta_end)
        values = np.concatenate([np.ravel(v) for v in y] + [[face, flop]])
        out.append((ax, c, handles, values, (face, flop, tc)))
    return out


def _shade_bands(page, ax, channel: str, bands: dict, handles: list) -> list:
    """Shade ``channel``'s 5-95 % and 16-84 % bands on ``ax`` (kept in ``page.bands``,
    appended to ``handles``); returns their rows (for the axis range)."""
    angles = np.asarray(bands["angles_deg"], float)
    out = []
    for (lo, hi), alpha in zip(_band_pairs(), _BAND_ALPHAS, strict=True):
        rows = _band_rows(bands, channel, lo, hi)
        if rows is not None:
            band = ax.fill_between(angles, rows[0], rows[1], color=_CHANNEL_COLOURS[channel],
                                   alpha=alpha, linewidth=0,
                                   label=f"{lo * 100:g}–{hi * 100:g} % band")
            page.bands.append(band)
            handles.append(band)
            out += list(rows)
    return out


def _set_locus_and_texts(page, sample: Sample, curve: np.ndarray, theta_end: float) -> None:
    """The a*-b* locus artists' data, the page title and the texture line."""
    angles = np.asarray(sample.angles_deg, float)
    lab = np.asarray(sample.lab, float).reshape(-1, 3)
    cp = sample.control_points()
    page.locus_curve.set_data(curve[:, 1], curve[:, 2])
    page.locus_curve.set_label(f"fit, θ = 0 … {theta_end:g}°")
    page.locus_points.set_offsets(lab[:, 1:] if len(lab) else np.zeros((0, 2)))
    page.locus_points.set_array(angles)
    if len(angles):
        page.locus_points.set_clim(float(angles.min()), float(angles.max()) + 1e-9)
    page.locus_face.set_data([cp[1, 0]], [cp[2, 0]])
    far = sample.evaluate(np.array([theta_end]))[0]
    page.locus_far.set_data([far[1]], [far[2]])
    ill = ("" if sample.illumination_deg is None
           else f", {sample.illumination_deg:g}° illumination")
    rms = sample.fit_rms_delta_e00
    rms_text = "-" if rms is None else f"{rms:.3f}"
    page.title.set_text(
        f"{sample.name}{ill}\n{os.path.basename(sample.source)} · clamp {sample.clamp} · "
        f"fit RMS ΔE00 {rms_text} over {len(angles)} readings")
    texture = texture_lines(sample)
    page.texture.set_text(("texture — " + "; ".join(texture)) if texture else "")


class Page:
    """The report page, laid out once; :meth:`render` draws one sample on it.

    Fixed positions (no constrained layout), every artist made once and updated.
    The static part of each axes -- patch, grid, ticks, tick labels, axis labels,
    the colour bar -- depends only on its limits and labels, which are quantised
    (:func:`nice_limits`, :func:`equal_limits`): it is drawn once per distinct set
    into its fixed cell and the cell's pixels are kept. A page pastes the cells and
    draws only the per-sample artists on them (data, bands, spines, titles,
    legends, figure texts): the blitting of matplotlib's animation guide, with the
    backgrounds kept per limit set."""

    def __init__(self):
        from matplotlib import rcParams
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.cm import ScalarMappable
        from matplotlib.figure import Figure
        from matplotlib.font_manager import FontProperties
        from matplotlib.lines import Line2D

        fig = Figure(figsize=(11.0, 8.5), dpi=100)
        FigureCanvasAgg(fig)
        _add_plots(self, fig, "face (θ = 0)", "clamp point (θc, flop)")
        self.titles = [_title(ax) for ax in self.channel_axes]
        # the legend's marker for the readings: one colour (the scatter's colours change)
        self.locus_readings = Line2D([], [], marker="o", linestyle="", markersize=18 ** 0.5,
                                     color=self.locus_points.get_cmap()(0.5), label="readings")
        # the colour bar has its own mappable: it redraws itself on every change of
        # limits, so it changes only when its cell is drawn (:meth:`_draw_static`)
        self.colorbar = fig.colorbar(ScalarMappable(cmap=self.locus_points.get_cmap()),
                                     ax=self.locus, label="aspecular angle θ (°)")
        _title(self.locus).set_text("a*–b* locus")
        self.renderer = fig.canvas.get_renderer()
        _TextRuns(self.renderer)
        self.tick_font = FontProperties(size=rcParams["xtick.labelsize"])
        self.text_sizes: dict[str, tuple[float, float, float]] = {}
        for ax in (self.strip, *self.channel_axes, self.locus):
            # plain tick labels: the rulers draw no offset text (round limits need none)
            ax.ticklabel_format(useOffset=False)
        self.legend_tiles: dict[tuple, _LegendTile] = {}
        self.legend_entries: list[tuple] = []  # (axes, labels, handles) of the page shown
        self.cells = self._cells()
        self.backgrounds: dict[tuple, np.ndarray] = {}

    def _cells(self) -> list[_Cell]:
        height = int(self.renderer.height)
        width = int(self.renderer.width)

        def cell(name, axes, left, bottom, right, top):
            x0, y0, x1, y1 = axes[0].bbox.extents
            for ax in axes[1:]:
                e = ax.bbox.extents
                x0, y0, x1, y1 = min(x0, e[0]), min(y0, e[1]), max(x1, e[2]), max(y1, e[3])
            c0, c1 = max(0, math.floor(x0 - left)), min(width, math.ceil(x1 + right))
            r0, r1 = max(0, math.floor(height - y1 - top)), min(height,
                                                                  math.ceil(height - y0 + bottom))
            return _Cell(name, tuple(axes), slice(r0, r1), slice(c0, c1))

        cax = self.colorbar.ax
        left, bottom, right, top = _CELL_MARGINS
        # cells reach the page's edges where they can (long tick labels push the axis
        # label out; a tick label at an axis end); the locus stops at the colour bar
        cells = [cell("strip", [self.strip], width, bottom, width, top)]
        cells += [cell(c, [ax], left if c == "a" else width, bottom,
                       width if c == "a" else right, top)
                  for c, ax in zip(CHANNELS, self.channel_axes, strict=True)]
        gap = cax.bbox.x0 - self.locus.bbox.x1
        cells.append(cell("locus", [self.locus], left, bottom, gap - 4, top))
        cells.append(cell("colorbar", [cax], 3, bottom, width, top))
        occupied = np.zeros((height, width), bool)
        for c in cells:  # pasting one cell must never cover another
            assert not occupied[c.rows, c.cols].any(), c.name
            occupied[c.rows, c.cols] = True
        return cells

    def _draw_rulers(self, ax) -> None:
        """``ax``'s ticks, tick labels, grid and axis labels, drawn straight on the
        renderer in matplotlib's default look (ticks 3.5 pt out, labels 3.5 pt beyond,
        axis labels 4 pt beyond those, grid alpha 0.3): Axis.draw's tick machinery
        and text layout cost several times the page's other drawing."""
        from matplotlib.path import Path as MplPath
        from matplotlib.transforms import IdentityTransform

        r = self.renderer
        height = r.height
        tick = pad = r.points_to_pixels(3.5)
        labelpad = r.points_to_pixels(4)
        x0, y0, x1, y1 = ax.bbox.extents
        grid, ticks, lefts, bottoms = [], [], [x0], [y0]
        gc = r.new_gc()
        gc.set_foreground("k")
        for axis, (lo, hi) in ((ax.xaxis, ax.get_xlim()), (ax.yaxis, ax.get_ylim())):
            eps = 1e-9 * (hi - lo)
            locs = [v for v in axis.get_major_locator().tick_values(lo, hi)
                    if lo - eps <= v <= hi + eps]
            if not locs:
                continue
            labels = axis.get_major_formatter().format_ticks(locs)
            if axis is ax.xaxis:
                px = ax.transData.transform(np.column_stack([locs, np.full(len(locs), lo)]))[:, 0]
                for p, s in zip(px, labels, strict=True):
                    grid.append([(p, y0), (p, y1)])
                    ticks.append([(p, y0), (p, y0 - tick)])
                    w, h, d = self._text_size(s)
                    top = y0 - tick - pad
                    r.draw_text(gc, p - w / 2, height - (top - (h - d)), s, self.tick_font, 0)
                    bottoms.append(top - h)
            else:
                py = ax.transData.transform(np.column_stack([np.full(len(locs), lo), locs]))[:, 1]
                for p, s in zip(py, labels, strict=True):
                    grid.append([(x0, p), (x1, p)])
                    ticks.append([(x0, p), (x0 - tick, p)])
                    w, h, d = self._text_size(s)
                    right = x0 - tick - pad
                    r.draw_text(gc, right - w, height - (p - (h - d) / 2), s, self.tick_font, 0)
                    lefts.append(right - w)
        if ax is self.strip:  # the strip has no grid
            grid = []
        for segments, colour, alpha in ((grid, "#b0b0b0", 0.3), (ticks, "k", 1.0)):
            if segments:
                gc.set_foreground(colour)
                gc.set_alpha(alpha)
                gc.set_linewidth(0.8)
                vertices = np.asarray(segments, float).reshape(-1, 2)
                codes = np.tile([MplPath.MOVETO, MplPath.LINETO], len(segments))
                r.draw_path(gc, MplPath(vertices, codes), IdentityTransform())
        gc.restore()
        if ax.get_xlabel():
            ax.xaxis.label.set_position((0.5, min(bottoms) - labelpad))
            ax.xaxis.label.draw(r)
        if ax.get_ylabel():
            ax.yaxis.label.set_position((min(lefts) - labelpad, 0.5))
            ax.yaxis.label.draw(r)

    def _text_size(self, s: str) -> tuple[float, float, float]:
        """(width, line height, line descent) of a tick label, as matplotlib lays out a
        line (at least the height and descent of "lp")."""
        size = self.text_sizes.get(s)
        if size is None:
            r = self.renderer
            w, h, d = r.get_text_width_height_descent(s, self.tick_font, False)
            _, lp_h, lp_d = r.get_text_width_height_descent("lp", self.tick_font, False)
            size = self.text_sizes[s] = (w, max(h, lp_h), max(d, lp_d))
        return size

    def _dynamic(self, ax) -> list:
        """The artists of ``ax`` drawn on every page, in matplotlib's drawing order."""
        if ax is self.colorbar.ax:
            return []
        artists = [*ax.collections, *ax.lines, *ax.images, *ax.spines.values(), *ax.texts]
        return sorted(artists, key=lambda a: a.get_zorder())

    def _key(self, cell: _Cell) -> tuple:
        if cell.name == "colorbar":
            return (cell.name, *self.locus_points.get_clim())
        ax = cell.axes[0]
        return (cell.name, *ax.get_xlim(), *ax.get_ylim(), ax.get_xlabel(), ax.get_ylabel())

    def _draw_static(self, cells: Sequence[_Cell], buffer: np.ndarray) -> None:
        hidden = [a for c in cells for ax in c.axes for a in self._dynamic(ax) if a.get_visible()]
        for a in hidden:
            a.set_visible(False)
        try:
            for c in cells:
                if c.name == "colorbar":
                    self.colorbar.mappable.set_clim(*self.locus_points.get_clim())
                buffer[c.rows, c.cols] = 255
                for ax in c.axes:
                    if ax is self.colorbar.ax:
                        ax.draw(self.renderer)
                    else:
                        ax.patch.draw(self.renderer)
                        self._draw_rulers(ax)
                self.backgrounds[self._key(c)] = buffer[c.rows, c.cols].copy()
        finally:
            for a in hidden:
                a.set_visible(True)

    def render(self, sample: Sample, strip: tuple | None = None) -> np.ndarray:
        """The page of ``sample`` as RGBA pixels (a view of the canvas, valid until the
        next call); ``strip``: its :func:`strip_colours` when already made."""
        self.show(sample, strip)
        buffer = np.asarray(self.renderer.buffer_rgba())
        tiles = [(ax, self._legend_tile(key, handles, buffer))
                 for ax, key, handles in self.legend_entries]
        missing = [c for c in self.cells if self._key(c) not in self.backgrounds]
        if missing:
            self._draw_static(missing, buffer)
        buffer[...] = 255
        for c in self.cells:
            buffer[c.rows, c.cols] = self.backgrounds[self._key(c)]
        for c in self.cells:
            for ax in c.axes:
                for a in self._dynamic(ax):
                    a.draw(self.renderer)
        for text in (self.title, self.texture):
            text.draw(self.renderer)
        pad = 0.5 * self.renderer.points_to_pixels(7)  # matplotlib's borderaxespad
        for ax, tile in tiles:
            left, bottom = _best_anchor(ax, tile, pad)
            c0 = round(left - tile.box_x)
            r1 = buffer.shape[0] - round(bottom - tile.box_y)
            h, w = tile.pixels.shape[:2]
            _composite(buffer[r1 - h:r1, c0:c0 + w], tile.pixels)
        return buffer

    def _legend(self, ax, name: str, handles: list) -> None:
        self.legend_entries.append((ax, (name, *(h.get_label() for h in handles)), handles))

    def _legend_tile(self, key: tuple, handles: list, buffer: np.ndarray) -> _LegendTile:
        """The legend of ``handles`` (fontsize 7, matplotlib's frame), drawn once on a
        transparent patch of the canvas (before the page is composed) and kept."""
        from matplotlib.legend import Legend
        from matplotlib.transforms import IdentityTransform

        tile = self.legend_tiles.get(key)
        if tile is None:
            legend = Legend(self.fig, handles, list(key[1:]), fontsize=7, loc="lower left",
                            bbox_to_anchor=(20, 20), bbox_transform=IdentityTransform(),
                            borderaxespad=0)
            box = legend.get_window_extent(self.renderer)
            height = buffer.shape[0]
            c0, c1 = math.floor(box.x0) - 2, math.ceil(box.x1) + 2
            r0, r1 = height - math.ceil(box.y1) - 2, height - math.floor(box.y0) + 2
            buffer[r0:r1, c0:c1] = 0
            legend.draw(self.renderer)
            tile = self.legend_tiles[key] = _LegendTile(
                buffer[r0:r1, c0:c1].copy(), box.x0 - c0, box.y0 - (height - r1),
                box.width, box.height)
        return tile

    def show(self, sample: Sample, strip: tuple | None = None):
        """Put ``sample`` on the page (data, quantised limits, texts); returns the Figure.
        ``strip``: the sample's :func:`strip_colours` when already made."""
        _, lab, excluded, _ = _readings(sample)
        theta_end, theta, curve = _curve(sample)
        x_lo = min(0.0, float(excluded.min()) - 5.0) if len(excluded) else -3.0
        conditions = f"{sample.illuminant}/{sample.observer}°"
        _set_strip(self, strip if strip is not None else strip_colours([sample])[0], x_lo,
                   theta_end, conditions)

        self.legend_entries = []
        channels = _set_channels(self, sample, theta, curve, x_lo, theta_end)
        for k, (ax, c, handles, values, (face, flop, tc)) in enumerate(channels):
            ax.set_ylim(*nice_limits(float(values.min()), float(values.max())))
            ax.set_ylabel(f"{c}* (CIELAB, {conditions})")
            ch = sample.channels[c]
            self.titles[k].set_text(f"{c}*  {ch.status}, RSS {ch.rss:.3g} · face {face:.2f} · "
                                    f"θc {tc:.1f}°, flop {flop:.2f}")
            self._legend(ax, c, handles)

        _set_locus_and_texts(self, sample, curve, theta_end)
        ab = np.concatenate([curve[:, 1:], lab[:, 1:]])
        box = self.locus.bbox
        xlim, ylim = equal_limits(ab[:, 0], ab[:, 1], box.width, box.height)
        self.locus.set_xlim(*xlim)
        self.locus.set_ylim(*ylim)
        self._legend(self.locus, "locus", [self.locus_curve, self.locus_readings,
                                           self.locus_face, self.locus_far])
        return self.fig


def sample_figure(sample: Sample):
    """The report page of one sample as a matplotlib Figure of its own :class:`Page`, for
    matplotlib to draw whole (its legends are attached as ``loc="best"`` legends; the
    report composes the same page from kept pieces, :meth:`Page.render`)."""
    page = Page()
    fig = page.show(sample)
    page.colorbar.mappable.set_clim(*page.locus_points.get_clim())
    for ax, key, handles in page.legend_entries:
        ax.legend(handles, list(key[1:]), fontsize=7, loc="best")
    return fig


def png_bytes(pixels: np.ndarray, level: int = 1) -> bytes:
    """An 8-bit RGB PNG (ISO/IEC 15948) of ``pixels`` (H, W, 3 or 4; alpha dropped:
    the page is opaque): every row filtered "Up", zlib ``level``. The same pixels as
    Pillow's encoder at level 1 and a file within 3 % of its size, in a third of
    its time (Pillow tries every filter on every row)."""
    height, width = pixels.shape[:2]
    # the RGB bytes of each row, gathered in one indexing pass (a strided copy is 5x slower)
    keep = np.arange(width * pixels.shape[2]).reshape(width, -1)[:, :3].ravel()
    rows = pixels.reshape(height, -1)[:, keep]
    raw = np.empty((height, 3 * width + 1), np.uint8)
    raw[:, 0] = 2  # filter type Up: each byte minus the byte above (mod 256)
    raw[0, 1:] = rows[0]
    np.subtract(rows[1:], rows[:-1], out=raw[1:, 1:])

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (struct.pack(">I", len(data)) + kind + data
                + struct.pack(">I", zlib.crc32(kind + data)))

    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header)
            + chunk(b"IDAT", zlib.compress(raw, level)) + chunk(b"IEND", b""))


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
            f'<tr class="{cls}"><td><a href="{e(n)}.png"><img src="{e(n)}.png" width="330" '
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


_PAGE: Page | None = None


def _render(directory: str, items: Sequence[tuple[Sample, str, tuple]]) -> list[str]:
    """Draw and save pages with this process's one :class:`Page`; each PNG is encoded
    in a thread (zlib and numpy release the GIL) while the next page is drawn."""
    global _PAGE
    if _PAGE is None:
        _PAGE = Page()
    out, pending = [], None
    with concurrent.futures.ThreadPoolExecutor(1) as encoder:
        for sample, name, strip in items:
            pixels = _PAGE.render(sample, strip).copy()
            encoded = (Path(directory) / f"{name}.png", encoder.submit(png_bytes, pixels))
            if pending is not None:  # files are written here: atomic writes defer signals
                write_bytes(pending[0], pending[1].result())
                out.append(str(pending[0]))
            pending = encoded
        if pending is not None:
            write_bytes(pending[0], pending[1].result())
            out.append(str(pending[0]))
    return out


def _workers(n_pages: int, workers: int | None) -> int:
    if workers is not None:
        return max(1, min(workers, n_pages))
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return max(1, min(cores or 1, n_pages // MIN_PAGES_PER_WORKER))


def write_report(
    directory: str | os.PathLike,
    samples: Sequence[Sample],
    *,
    progress: Callable[[Iterable, str], Iterable] | None = None,
    workers: int | None = None,
) -> list[Path]:
    """Write ``<name>.png`` per sample and ``index.html``; returns the written paths.

    Pages are drawn in ``workers`` processes (default: one per core when the batch
    has at least :data:`MIN_PAGES_PER_WORKER` pages per worker, else this process),
    in chunks, each worker laying out its page once."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    samples = list(samples)
    names = file_names(samples)
    items = list(zip(samples, names, strip_colours(samples), strict=True))
    n_workers = _workers(len(items), workers)
    chunk = max(1, min(16, -(-len(items) // (4 * n_workers))))
    chunks = [items[i:i + chunk] for i in range(0, len(items), chunk)]
    written: list[Path] = []

    def done(results):
        for paths in (progress(results, "report") if progress else results):
            written.extend(Path(p) for p in paths)

    if n_workers == 1:
        done(_render(str(out), c) for c in chunks)
    else:
        # spawn, not fork: the parent may hold JAX's threads.
        context = multiprocessing.get_context("spawn")
        with concurrent.futures.ProcessPoolExecutor(n_workers, mp_context=context) as pool:
            futures = [pool.submit(_render, str(out), c) for c in chunks]
            try:
                done(f.result() for f in futures)
            except BaseException:
                for f in futures:
                    f.cancel()
                raise
    index = out / "index.html"
    write_text(index, _index_html(samples, names))
    written.append(index)
    return written
