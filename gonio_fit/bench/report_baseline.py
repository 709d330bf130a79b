"""The fit report as ``gonio fit --report`` drew it before this report was written as
SVG (the baseline of ``gonio bench report``).

:class:`Page` is a matplotlib figure laid out once per process (fixed positions) and
every sample updates the artists' data, limits and texts, then matplotlib draws the
whole figure (ticks, tick labels, legends placed "best") and ``savefig`` encodes it
as PNG (zlib level 1), one page after another: the report as of commit 147316e. Kept
only to measure against, side by side in one run (:mod:`gonio_fit.bench.report`).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from gonio_fit.io.document import CHANNELS, Sample
from gonio_fit.io.report import (
    _BAND_ALPHAS,
    _CHANNEL_COLOURS,
    _band_pairs,
    _band_rows,
    _curve,
    _pad,
    _readings,
    lab_to_srgb,
    texture_lines,
)

__all__ = ["Page", "write_pages"]


def _add_plots(page, fig) -> None:
    """The page's fixed layout and its empty data artists, set on ``page``."""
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
            "face": ax.plot([], [], "s", color="k", markersize=6, label="face")[0],
            "clamp": ax.plot([], [], "D", color="#f4a582", markeredgecolor="k",
                             markersize=7, label="clamp point")[0],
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
    """The report page, laid out once; :meth:`show` puts one sample's data on it.

    Fixed positions (no constrained layout), every artist made once and updated:
    the per-sample cost is the artists' data, the axis limits, a few texts, and
    matplotlib's draw and PNG encoding."""

    def __init__(self):
        from matplotlib.figure import Figure

        fig = Figure(figsize=(11.0, 8.5), dpi=100)
        _add_plots(self, fig)  # face and clamp labels set per sample
        fig.colorbar(self.locus_points, ax=self.locus, label="aspecular angle θ (°)")
        self.locus.set_title("a*–b* locus", fontsize=10)
        self.locus.set_aspect("equal", adjustable="datalim")

    def show(self, sample: Sample):
        """Put ``sample`` on the page; returns the Figure."""
        _, lab, excluded, _ = _readings(sample)
        theta_end, theta, curve = _curve(sample)
        x_lo = min(0.0, float(excluded.min()) - 5.0) if len(excluded) else -3.0
        conditions = f"{sample.illuminant}/{sample.observer}°"
        _set_strip(self, lab_to_srgb(curve, sample.illuminant, sample.observer), x_lo,
                   theta_end, conditions)

        channels = _set_channels(self, sample, theta, curve, x_lo, theta_end)
        for ax, c, handles, values, (face, flop, tc) in channels:
            handles[-2].set_label(f"face {face:.2f}")
            handles[-1].set_label(f"clamp point (θc {tc:.1f}°, flop {flop:.2f})")
            ax.set_ylim(*_pad(float(values.min()), float(values.max())))
            ax.set_ylabel(f"{c}* (CIELAB, {conditions})")
            ch = sample.channels[c]
            ax.set_title(f"{c}*  ({ch.status}, RSS {ch.rss:.3g})", fontsize=10)
            ax.legend(handles=handles, fontsize=7, loc="best")

        _set_locus_and_texts(self, sample, curve, theta_end)
        ab = np.concatenate([curve[:, 1:], lab[:, 1:]])
        self.locus.ignore_existing_data_limits = True
        self.locus.update_datalim(ab)
        self.locus.autoscale_view()
        self.locus.legend(handles=[self.locus_curve, self.locus_points, self.locus_face,
                                   self.locus_far], fontsize=7, loc="best")

        return self.fig


def write_pages(directory: str | os.PathLike, samples, names) -> list[Path]:
    """One PNG per sample with one :class:`Page`, serially, as the report did."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    page, written = Page(), []
    for s, n in zip(samples, names, strict=True):
        path = out / f"{n}.png"
        page.show(s).savefig(path, format="png", pil_kwargs={"compress_level": 1})
        written.append(path)
    return written
