"""The fit report: one PNG per sample and an HTML index for the batch (matplotlib).

Each sample's page shows, as a colour scientist would put it in a lab report:

- a swatch strip: the colour of the fitted curve from the specular direction to
  the last measured angle (CIELAB -> sRGB with colour-science, D65; colours
  outside the sRGB gamut are clipped and the strip says so);
- L*, a*, b* against the aspecular angle: the readings (replicates as separate
  points; excluded negative angles hollow), the fitted clamped quadratic
  (Shimizu, Meyer & Wingard, eqs. 1-3), face (θ = 0) and the clamp point
  (θc, flop) marked, and where the sample carries uncertainty bands
  (``extra["bands"]``) the 5-95 % and 16-84 % posterior bands shaded;
- the a*-b* locus of data and fit.

Figures are made with the object-oriented matplotlib API (no pyplot state) and
written atomically.
"""

from __future__ import annotations

import html
import os
import re
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

import numpy as np

from gonio_fit.io.atomic import atomic_path, write_text
from gonio_fit.io.document import CHANNELS, Sample

__all__ = ["file_names", "lab_to_srgb", "sample_figure", "write_report"]

_BAND_PAIRS = ((0.05, 0.95), (0.16, 0.84))
_CHANNEL_COLOURS = {"L": "0.15", "a": "#b2182b", "b": "#2166ac"}


def lab_to_srgb(lab: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Display sRGB (..., 3) in [0, 1] of CIELAB (D65) and a mask of clipped colours."""
    import colour

    rgb = np.asarray(colour.XYZ_to_sRGB(colour.Lab_to_XYZ(np.asarray(lab, float))))
    # (a 1e-3 tolerance: L* = 100 white maps to sRGB 1 within rounding of the matrices)
    clipped = np.any((rgb < -1e-3) | (rgb > 1 + 1e-3), axis=-1)
    return np.clip(rgb, 0.0, 1.0), clipped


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


def _band_rows(bands: dict, channel: str, lo: float, hi: float):
    levels = np.asarray(bands["levels"], float)
    i, j = int(np.argmin(np.abs(levels - lo))), int(np.argmin(np.abs(levels - hi)))
    if abs(levels[i] - lo) > 1e-9 or abs(levels[j] - hi) > 1e-9:
        return None
    q = np.asarray(bands[channel], float)  # (n_angles, n_levels)
    return q[:, i], q[:, j]


def sample_figure(sample: Sample):
    """The report page of one sample (a matplotlib Figure)."""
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


def _index_html(samples: Sequence[Sample], names: Sequence[str]) -> str:
    rows = []
    for s, n in zip(samples, names, strict=True):
        e = html.escape
        statuses = ", ".join(f"{c}* {s.channels[c].status}" for c in CHANNELS)
        cp = s.control_points()
        ill = "" if s.illumination_deg is None else f"{s.illumination_deg:g}°"
        rows.append(
            f'<tr><td><a href="{e(n)}.png"><img src="{e(n)}.png" width="330" alt="{e(s.name)}">'
            f"</a></td><td><b>{e(s.name)}</b><br>{e(ill)} illumination<br>"
            f"<small>{e(s.source)}</small></td><td>{s.fit_rms_delta_e00:.3f}</td>"
            f"<td>{e(statuses)}</td><td>"
            + "<br>".join(f"{c}*: {cp[k, 0]:.2f} → {cp[k, 1]:.2f} at {cp[k, 2]:.1f}°"
                          for k, c in enumerate(CHANNELS))
            + "</td></tr>"
        )
    return (
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>gonio fit report</title>"
        "<style>body{font-family:sans-serif}td{vertical-align:top;padding:6px;"
        "border-bottom:1px solid #ccc}</style></head><body>\n"
        f"<h1>gonio fit report</h1><p>{len(samples)} sample(s). Control points per channel: "
        "face → flop at θc (clamped quadratic, Shimizu, Meyer &amp; Wingard).</p>\n"
        "<table><tr><th>plot</th><th>sample</th><th>fit RMS ΔE00</th><th>status</th>"
        "<th>control points</th></tr>\n" + "\n".join(rows) + "\n</table></body></html>\n"
    )


def write_report(
    directory: str | os.PathLike,
    samples: Sequence[Sample],
    *,
    progress: Callable[[Iterable, str], Iterable] | None = None,
) -> list[Path]:
    """Write ``<name>.png`` per sample and ``index.html``; returns the written paths."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    names = file_names(samples)
    written = []
    items = list(zip(samples, names, strict=True))
    for s, n in (progress(items, "report") if progress else items):
        fig = sample_figure(s)
        path = out / f"{n}.png"
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png")
        written.append(path)
    index = out / "index.html"
    write_text(index, _index_html(samples, names))
    written.append(index)
    return written
