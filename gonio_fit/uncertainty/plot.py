"""The corner plot of a sample's control-point draws (``gonio fit --corner``)."""

from __future__ import annotations

import numpy as np

__all__ = ["corner_figure"]

_LABELS = ("face", "flop", "θc (°)")


def corner_figure(bands, title: str = ""):
    """Corner plots (``corner``, Foreman-Mackey 2016) of the control-point draws of
    :class:`~gonio_fit.uncertainty.Bands`: one 3 x 3 corner of (face, flop, θc) per
    channel, side by side, with the 16/50/84 % quantiles marked.

    Returns a :class:`matplotlib.figure.Figure` (made with matplotlib's object API,
    no pyplot state).
    """
    import corner
    from matplotlib.figure import Figure

    draws = np.asarray(bands.draws).reshape(-1, 3, 3)
    fig = Figure(figsize=(13.5, 4.8))
    for sub, c, name in zip(fig.subfigures(1, 3), range(3), ("L*", "a*", "b*"), strict=True):
        x = draws[:, c, :]
        # A coordinate without spread (a flat channel's theta_c at its bound) gets a
        # small range so that its histogram has bins.
        span = np.ptp(x, axis=0)
        centre = np.median(x, axis=0)
        ranges = [(m - 0.5, m + 0.5) if s == 0 else (float(x[:, j].min()), float(x[:, j].max()))
                  for j, (m, s) in enumerate(zip(centre, span, strict=True))]
        corner.corner(x, fig=sub, labels=[f"{name} {label}" for label in _LABELS],
                      range=ranges, quantiles=(0.16, 0.5, 0.84), plot_contours=False,
                      plot_density=False, data_kwargs={"alpha": 0.2, "ms": 1.0},
                      label_kwargs={"fontsize": 8}, max_n_ticks=3)
        for ax in sub.axes:
            ax.tick_params(labelsize=6)
    if title:
        fig.suptitle(f"{title} ({bands.method})", fontsize=10)
    return fig
