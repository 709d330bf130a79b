"""The fit report as ``gonio fit --report`` drew it before the cached backgrounds
(the baseline of ``gonio bench report``).

:class:`Page` is laid out once per process (fixed positions) and every sample
updates the artists' data, limits and texts, then matplotlib draws the whole
figure (ticks, tick labels, legends placed "best") and ``savefig`` encodes it
(zlib level 1), one page after another: the report as of commit 147316e. Kept
only to measure against, side by side in one run (:mod:`gonio_fit.bench.report`).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from gonio_fit.io.document import Sample
from gonio_fit.io.report import (
    _add_plots,
    _curve,
    _pad,
    _readings,
    _set_channels,
    _set_locus_and_texts,
    _set_strip,
    lab_to_srgb,
)

__all__ = ["Page", "write_pages"]


class Page:
    """The report page, laid out once; :meth:`show` puts one sample's data on it.

    Fixed positions (no constrained layout), every artist made once and updated:
    the per-sample cost is the artists' data, the axis limits, a few texts, and
    matplotlib's draw and PNG encoding."""

    def __init__(self):
        from matplotlib.figure import Figure

        fig = Figure(figsize=(11.0, 8.5), dpi=100)
        _add_plots(self, fig, "face", "clamp point")  # labels set per sample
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
