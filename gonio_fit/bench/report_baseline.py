"""The fit report as it was before the fixed layout (the baseline of ``gonio bench report``).

One new matplotlib figure per sample with constrained layout, drawn and saved one
after another in one process, colours always CIELAB D65/2° -> sRGB: the report
``gonio fit --report`` wrote until the page was laid out once
(:mod:`gonio_fit.io.report`). Kept only to measure against, side by side in one run.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from gonio_fit.io.document import CHANNELS, Sample

__all__ = ["sample_figure", "write_pages"]


def lab_to_srgb(lab: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Display sRGB (..., 3) in [0, 1] of CIELAB (D65) and a mask of clipped colours."""
    import colour

    rgb = np.asarray(colour.XYZ_to_sRGB(colour.Lab_to_XYZ(np.asarray(lab, float))))
    clipped = np.any((rgb < -1e-3) | (rgb > 1 + 1e-3), axis=-1)
    return np.clip(rgb, 0.0, 1.0), clipped


_BAND_PAIRS = ((0.05, 0.95), (0.16, 0.84))
_CHANNEL_COLOURS = {"L": "0.15", "a": "#b2182b", "b": "#2166ac"}


def _band_rows(bands: dict, channel: str, lo: float, hi: float):
    levels = np.asarray(bands["levels"], float)
    i, j = int(np.argmin(np.abs(levels - lo))), int(np.argmin(np.abs(levels - hi)))
    if abs(levels[i] - lo) > 1e-9 or abs(levels[j] - hi) > 1e-9:
        return None
    q = np.asarray(bands[channel], float)  # (n_angles, n_levels)
    return q[:, i], q[:, j]


def sample_figure(sample: Sample):
    """Today's report page (before the fixed layout): a new constrained-layout figure."""
    from matplotlib.figure import Figure

    angles = np.asarray(sample.angles_deg, float)
    lab = np.asarray(sample.lab, float).reshape(-1, 3)
    excluded = np.asarray(sample.excluded_angles_deg, float)
    excluded_lab = np.asarray(sample.extra.get("excluded_lab", []), float).reshape(-1, 3)
    cp = sample.control_points()
    theta_end = max(float(angles.max()) + 10.0, 90.0)
    theta = np.linspace(0.0, theta_end, 361)
    curve = sample.evaluate(theta)
    x_lo = min(0.0, float(excluded.min()) - 5.0) if len(excluded) else -3.0

    fig = Figure(figsize=(11.0, 8.5), dpi=100, layout="constrained")
    grid = fig.add_gridspec(3, 2, height_ratios=[0.16, 1, 1])
    strip = fig.add_subplot(grid[0, :])
    rgb, clipped = lab_to_srgb(curve)
    strip.imshow(rgb[None], aspect="auto", extent=(0.0, theta_end, 0, 1), interpolation="bilinear")
    strip.set_yticks([])
    strip.set_xlim(x_lo, theta_end)
    strip.set_xlabel("aspecular angle θ (°) — colour of the fitted curve (sRGB, D65)"
                     + ("; out-of-gamut colours clipped" if clipped.any() else ""), fontsize=9)

    bands = sample.extra.get("bands")
    band_angles = np.asarray(bands["angles_deg"], float) if bands else None
    axes = [fig.add_subplot(grid[1, 0]), fig.add_subplot(grid[1, 1]), fig.add_subplot(grid[2, 0])]
    for k, (ax, c) in enumerate(zip(axes, CHANNELS, strict=True)):
        colour_ = _CHANNEL_COLOURS[c]
        if bands:
            for (lo, hi), alpha in zip(_BAND_PAIRS, (0.18, 0.35), strict=True):
                rows = _band_rows(bands, c, lo, hi)
                if rows is not None:
                    ax.fill_between(band_angles, rows[0], rows[1], color=colour_, alpha=alpha,
                                    linewidth=0,
                                    label=f"{lo * 100:g}–{hi * 100:g} % band")
        ax.plot(theta, curve[:, k], color=colour_, linewidth=1.8, label="fitted clamped quadratic")
        ax.plot(angles, lab[:, k], "o", color=colour_, markersize=4.5, alpha=0.8,
                label="readings (all replicates)")
        if len(excluded):
            ax.plot(excluded, excluded_lab[:, k], "o", markerfacecolor="none", color=colour_,
                    markersize=5, label="excluded (negative aspecular)")
        face, flop, tc = cp[k]
        ax.plot([0.0], [face], "s", color="k", markersize=6, label=f"face {face:.2f}")
        ax.plot([tc], [flop], "D", color="#f4a582", markeredgecolor="k", markersize=7,
                label=f"clamp point (θc {tc:.1f}°, flop {flop:.2f})")
        ax.axvline(tc, color="0.5", linestyle=":", linewidth=1)
        ax.set_xlim(x_lo, theta_end)
        ax.set_xlabel("aspecular angle θ (°)")
        ax.set_ylabel(f"{c}* (CIELAB, {sample.illuminant}/{sample.observer}°)")
        status = sample.channels[c].status
        ax.set_title(f"{c}*  ({status}, RSS {sample.channels[c].rss:.3g})", fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")

    locus = fig.add_subplot(grid[2, 1])
    locus.plot(curve[:, 1], curve[:, 2], color="0.2", linewidth=1.5, label="fit, θ = 0 … "
               f"{theta_end:g}°")
    pts = locus.scatter(lab[:, 1], lab[:, 2], c=angles, cmap="viridis", s=18, zorder=3,
                        label="readings")
    fig.colorbar(pts, ax=locus, label="aspecular angle θ (°)")
    locus.plot(cp[1, 0], cp[2, 0], "s", color="k", label="face (θ = 0)")
    far = sample.evaluate(np.array([theta_end]))[0]
    locus.plot(far[1], far[2], "D", color="#f4a582", markeredgecolor="k", label="flop end")
    locus.set_xlabel("a* (CIELAB)")
    locus.set_ylabel("b* (CIELAB)")
    locus.set_title("a*–b* locus", fontsize=10)
    locus.set_aspect("equal", adjustable="datalim")
    locus.grid(alpha=0.3)
    locus.legend(fontsize=7, loc="best")

    ill = "" if sample.illumination_deg is None else f", {sample.illumination_deg:g}° illumination"
    rms = sample.fit_rms_delta_e00
    fig.suptitle(
        f"{sample.name}{ill}\n{os.path.basename(sample.source)} · clamp {sample.clamp} · fit RMS "
        f"ΔE00 {rms:.3f} over {len(angles)} readings", fontsize=12)
    return fig


def write_pages(directory: str | os.PathLike, samples, names) -> list[Path]:
    """One PNG per sample, serially, as the report did."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for s, n in zip(samples, names, strict=True):
        path = out / f"{n}.png"
        sample_figure(s).savefig(path, format="png")
        written.append(path)
    return written
