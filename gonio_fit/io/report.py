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

Speed: the page is laid out once per process (fixed positions, no constrained
layout) and reused -- each sample only updates the artists' data, limits and
texts (:class:`Page`); pages are rendered in parallel worker processes for larger
batches. ``index.html`` lists every sample with its status, worst problems first.
``gonio bench report`` measures this against the report as it was
(:mod:`gonio_fit.bench.report_baseline`).
"""

from __future__ import annotations

import concurrent.futures
import html
import multiprocessing
import os
import re
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

import numpy as np

from gonio_fit.io.atomic import atomic_path, write_text
from gonio_fit.io.document import CHANNELS, Sample
from gonio_fit.uncertainty.levels import BAND_68, BAND_90

__all__ = ["Page", "file_names", "lab_to_srgb", "problems", "sample_figure", "write_report"]

_BAND_PAIRS = (BAND_90, BAND_68)
_BAND_ALPHAS = (0.18, 0.35)
_CHANNEL_COLOURS = {"L": "0.15", "a": "#b2182b", "b": "#2166ac"}
#: Fit statuses that are problems on the index page (``ok`` and ``flat`` are not).
PROBLEM_STATUSES = ("non_unique", "at_bound")
#: Pages per worker process below which the report is drawn in this process: a
#: worker costs an interpreter start and the imports (about a second), a page
#: about 0.1 s.
MIN_PAGES_PER_WORKER = 24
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


def _band_rows(bands: dict, channel: str, lo: float, hi: float):
    levels = np.asarray(bands["levels"], float)
    i, j = int(np.argmin(np.abs(levels - lo))), int(np.argmin(np.abs(levels - hi)))
    if abs(levels[i] - lo) > 1e-9 or abs(levels[j] - hi) > 1e-9:
        return None
    q = np.asarray(bands[channel], float)  # (n_angles, n_levels)
    return q[:, i], q[:, j]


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


class Page:
    """The report page, laid out once; :meth:`show` puts one sample's data on it.

    Fixed positions (no constrained layout), every artist made once and updated:
    the per-sample cost is the artists' data, the axis limits, a few texts, and
    matplotlib's draw and PNG encoding."""

    def __init__(self):
        from matplotlib.figure import Figure

        fig = Figure(figsize=(11.0, 8.5), dpi=100)
        grid = fig.add_gridspec(3, 2, height_ratios=[0.16, 1, 1], left=0.07, right=0.96,
                                top=0.885, bottom=0.065, hspace=0.42, wspace=0.2)
        self.fig = fig
        self.strip = fig.add_subplot(grid[0, :])
        self.strip.set_yticks([])
        self.strip_image = self.strip.imshow(np.zeros((1, 2, 3)), aspect="auto",
                                             extent=(0.0, 1.0, 0, 1), interpolation="bilinear")
        self.channel_axes = [fig.add_subplot(grid[1, 0]), fig.add_subplot(grid[1, 1]),
                             fig.add_subplot(grid[2, 0])]
        self.lines = []
        for ax, c in zip(self.channel_axes, CHANNELS, strict=True):
            colour_ = _CHANNEL_COLOURS[c]
            lines = {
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
            }
            ax.set_xlabel("aspecular angle θ (°)")
            ax.grid(alpha=0.3)
            self.lines.append(lines)
        self.bands: list = []
        self.locus = fig.add_subplot(grid[2, 1])
        self.locus_curve = self.locus.plot([], [], color="0.2", linewidth=1.5, label="fit")[0]
        self.locus_points = self.locus.scatter(np.zeros(1), np.zeros(1), c=np.zeros(1),
                                               cmap="viridis", s=18, zorder=3, label="readings")
        fig.colorbar(self.locus_points, ax=self.locus, label="aspecular angle θ (°)")
        self.locus_face = self.locus.plot([], [], "s", color="k", label="face (θ = 0)")[0]
        self.locus_far = self.locus.plot([], [], "D", color="#f4a582", markeredgecolor="k",
                                         label="flop end")[0]
        self.locus.set_xlabel("a* (CIELAB)")
        self.locus.set_ylabel("b* (CIELAB)")
        self.locus.set_title("a*–b* locus", fontsize=10)
        self.locus.set_aspect("equal", adjustable="datalim")
        self.locus.grid(alpha=0.3)
        self.title = fig.suptitle("", fontsize=12)
        self.texture = fig.text(0.5, 0.905, "", ha="center", va="bottom", fontsize=8,
                                color="0.25")

    def show(self, sample: Sample):
        """Put ``sample`` on the page; returns the Figure."""
        angles = np.asarray(sample.angles_deg, float)
        lab = np.asarray(sample.lab, float).reshape(-1, 3)
        excluded = np.asarray(sample.excluded_angles_deg, float)
        excluded_lab = np.asarray(sample.extra.get("excluded_lab", []), float).reshape(-1, 3)
        if len(excluded_lab) != len(excluded):
            excluded, excluded_lab = np.zeros(0), np.zeros((0, 3))
        cp = sample.control_points()
        theta_end = max(float(angles.max()) + 10.0 if len(angles) else 0.0, 90.0)
        theta = np.linspace(0.0, theta_end, 361)
        curve = sample.evaluate(theta)
        x_lo = min(0.0, float(excluded.min()) - 5.0) if len(excluded) else -3.0
        conditions = f"{sample.illuminant}/{sample.observer}°"

        rgb, clipped = lab_to_srgb(curve, sample.illuminant, sample.observer)
        self.strip_image.set_data(rgb[None])
        self.strip_image.set_extent((0.0, theta_end, 0, 1))
        self.strip.set_xlim(x_lo, theta_end)
        self.strip.set_xlabel(
            f"aspecular angle θ (°) — colour of the fitted curve (sRGB, {conditions})"
            + ("; out-of-gamut colours clipped" if clipped.any() else ""), fontsize=9)

        for band in self.bands:
            band.remove()
        self.bands = []
        bands = sample.extra.get("bands")
        band_angles = np.asarray(bands["angles_deg"], float) if bands else None
        for k, (ax, c, lines) in enumerate(zip(self.channel_axes, CHANNELS, self.lines,
                                                strict=True)):
            colour_ = _CHANNEL_COLOURS[c]
            y = [curve[:, k], lab[:, k]]
            handles = []
            if bands:
                for (lo, hi), alpha in zip(_BAND_PAIRS, _BAND_ALPHAS, strict=True):
                    rows = _band_rows(bands, c, lo, hi)
                    if rows is not None:
                        band = ax.fill_between(band_angles, rows[0], rows[1], color=colour_,
                                               alpha=alpha, linewidth=0,
                                               label=f"{lo * 100:g}–{hi * 100:g} % band")
                        self.bands.append(band)
                        handles.append(band)
                        y += list(rows)
            lines["curve"].set_data(theta, curve[:, k])
            lines["readings"].set_data(angles, lab[:, k])
            lines["excluded"].set_data(excluded, excluded_lab[:, k])
            face, flop, tc = cp[k]
            lines["face"].set_data([0.0], [face])
            lines["face"].set_label(f"face {face:.2f}")
            lines["clamp"].set_data([tc], [flop])
            lines["clamp"].set_label(f"clamp point (θc {tc:.1f}°, flop {flop:.2f})")
            lines["tc"].set_xdata([tc, tc])
            handles += [lines["curve"], lines["readings"]]
            if len(excluded):
                handles.append(lines["excluded"])
                y.append(excluded_lab[:, k])
            handles += [lines["face"], lines["clamp"]]
            values = np.concatenate([np.ravel(v) for v in y] + [[face, flop]])
            ax.set_xlim(x_lo, theta_end)
            ax.set_ylim(*_pad(float(values.min()), float(values.max())))
            ax.set_ylabel(f"{c}* (CIELAB, {conditions})")
            ch = sample.channels[c]
            ax.set_title(f"{c}*  ({ch.status}, RSS {ch.rss:.3g})", fontsize=10)
            ax.legend(handles=handles, fontsize=7, loc="best")

        self.locus_curve.set_data(curve[:, 1], curve[:, 2])
        self.locus_curve.set_label(f"fit, θ = 0 … {theta_end:g}°")
        self.locus_points.set_offsets(lab[:, 1:] if len(lab) else np.zeros((0, 2)))
        self.locus_points.set_array(angles)
        if len(angles):
            self.locus_points.set_clim(float(angles.min()), float(angles.max()) + 1e-9)
        self.locus_face.set_data([cp[1, 0]], [cp[2, 0]])
        far = sample.evaluate(np.array([theta_end]))[0]
        self.locus_far.set_data([far[1]], [far[2]])
        ab = np.concatenate([curve[:, 1:], lab[:, 1:]])
        self.locus.ignore_existing_data_limits = True
        self.locus.update_datalim(ab)
        self.locus.autoscale_view()
        self.locus.legend(handles=[self.locus_curve, self.locus_points, self.locus_face,
                                   self.locus_far], fontsize=7, loc="best")

        ill = ("" if sample.illumination_deg is None
               else f", {sample.illumination_deg:g}° illumination")
        rms = sample.fit_rms_delta_e00
        rms_text = "-" if rms is None else f"{rms:.3f}"
        self.title.set_text(
            f"{sample.name}{ill}\n{os.path.basename(sample.source)} · clamp {sample.clamp} · "
            f"fit RMS ΔE00 {rms_text} over {len(angles)} readings")
        texture = texture_lines(sample)
        self.texture.set_text(("texture — " + "; ".join(texture)) if texture else "")
        return self.fig


def sample_figure(sample: Sample):
    """The report page of one sample (a matplotlib Figure of its own :class:`Page`)."""
    return Page().show(sample)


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


def _render(directory: str, items: Sequence[tuple[Sample, str]]) -> list[str]:
    """Draw and save pages with this process's one :class:`Page`."""
    global _PAGE
    if _PAGE is None:
        _PAGE = Page()
    out = []
    for sample, name in items:
        fig = _PAGE.show(sample)
        path = Path(directory) / f"{name}.png"
        with atomic_path(path) as tmp:
            # zlib level 1: the same pixels, files as large within 1 % (measured on
            # the bundled pages), less than half the encoding time of level 6
            fig.savefig(tmp, format="png", pil_kwargs={"compress_level": 1})
        out.append(str(path))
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
    items = list(zip(samples, names, strict=True))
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
