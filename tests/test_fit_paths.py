"""The two paths of the one exact kernel (gonio_fit.fit._exact): numpy for small batches
and fit_one (no JAX import), the compiled JAX twin for large ones. Same source, so the
same fits up to the round-off that XLA's fused arithmetic changes; and a small job
never imports JAX."""

from __future__ import annotations

import importlib
import subprocess
import sys

import numpy as np
from test_fit import FAMILIES, family

import gonio_fit
from gonio_fit.fit import _reference as ref
from gonio_fit.model import evaluate

fit_module = importlib.import_module("gonio_fit.fit")  # gonio_fit.fit is also the function


def _both_paths(monkeypatch, *args, **kwargs):
    monkeypatch.setattr(fit_module, "NUMPY_MAX_CURVES", 10**9)
    numpy_fit = gonio_fit.fit(*args, **kwargs)
    monkeypatch.setattr(fit_module, "NUMPY_MAX_CURVES", 0)
    jax_fit = gonio_fit.fit(*args, **kwargs)
    return numpy_fit, jax_fit


def _same_rss(x, y, w, a, b):
    """Each path's explicit RSS within 1e-12 relative of the other's, plus the 64-ulp
    round-off floor of :func:`ref.miss_mask`; per curve."""
    ra = ref.curve_rss(x, y, w, a.face, a.flop, a.theta_c_deg)
    rb = ref.curve_rss(x, y, w, b.face, b.flop, b.theta_c_deg)
    return ra, rb, ~(ref.miss_mask(ra, rb, x, y, w, b.face, b.flop, b.theta_c_deg, rtol=1e-12)
                     | ref.miss_mask(rb, ra, x, y, w, a.face, a.flop, a.theta_c_deg, rtol=1e-12))


def test_small_fits_do_not_import_jax():
    code = (
        "import sys, numpy as np, gonio_fit\n"
        "a = np.array([15.0, 25, 45, 75, 110])\n"
        "lab = np.array([[61.0, 40, 19, 7, 4], [1.0, 2, 3, 4, 5], [-3.0, -2, -1, -1, -1]])\n"
        "gonio_fit.fit_one(a, lab)\n"
        "gonio_fit.fit(a, np.tile(lab, (14, 1, 1)))\n"
        "gonio_fit.fit(a, np.tile(lab, (14, 1, 1)), clamp='shared')\n"
        "print('jax' in sys.modules, 'jaxlib' in sys.modules, 'numba' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    # fit_one's compiled path loads only when asked (gonio_fit.fit.load_fit_one).
    assert out.stdout.split() == ["False", "False", "False"], out.stdout + out.stderr


# Every JAX-path call below has 8 angles (shorter curves padded with weight-0 points,
# which is what the compiled path does anyway) and one batch size per kernel: two
# compiled kernels for the whole file.
ANGLES = 8


def _padded(x, y, w):
    """Curves (B, n) padded to ANGLES angles with weight-0 copies of the last angle."""
    y = np.atleast_2d(y)
    x = np.broadcast_to(x, y.shape)
    w = np.broadcast_to(w, y.shape)
    extra = ANGLES - y.shape[-1]
    pad = lambda a, fill: np.concatenate([a, np.broadcast_to(fill, (*a.shape[:-1], extra))], -1)  # noqa: E731
    return pad(x, x[..., -1:]), pad(y, y[..., -1:]), pad(w, 0.0)


def test_numpy_and_jax_paths_agree_on_the_hard_cases(monkeypatch):
    """Same status, same RSS to 1e-12, and the same fitted curve at the data angles to
    1e-10 of the data's scale (measured: 1e-11 at worst, on a seven-angle curve whose
    RSS valley in theta_c is flat to round-off; 1e-14 elsewhere)."""
    parts = [_padded(*family(kind, 10, seed=40 + k), 1.0) for k, kind in enumerate(FAMILIES)]
    x, y, w = (np.concatenate(p) for p in zip(*parts, strict=True))
    a, b = _both_paths(monkeypatch, x, y, weights=w)
    assert (a.status == b.status).all()
    assert _same_rss(x, y, w, a, b)[2].all()
    scale = np.max(np.abs(y), axis=1, keepdims=True)
    curve = lambda r: evaluate(x, r.face[:, None], r.flop[:, None], r.theta_c_deg[:, None])  # noqa: E731
    scale = np.broadcast_to(scale, y.shape)
    assert np.all(np.abs(curve(a) - curve(b))[w > 0] <= 1e-10 * scale[w > 0])


def test_numpy_and_jax_paths_agree_on_the_shared_clamp(monkeypatch):
    angles = family("realistic", 1, 0)[0]
    y = np.stack([family("realistic", 20, seed=60 + k)[1] for k in range(3)], axis=1)
    x, y, w = _padded(angles, y, 1.0)
    a, b = _both_paths(monkeypatch, x[:, 0], y, weights=w, clamp="shared")
    assert (a.status == b.status).all()
    assert np.all(np.abs(a.rss.sum(-1) - b.rss.sum(-1)) <= 1e-12 * b.rss.sum(-1) + 1e-20)
    assert np.all(np.abs(a.theta_c_deg - b.theta_c_deg) <= 1e-9 * b.theta_c_deg)


def test_numpy_and_jax_paths_agree_on_the_adversarial_families(monkeypatch):
    """Each path's explicit RSS within 1e-12 relative (plus the 64-ulp floor of
    ref.miss_mask) of the other's. XLA fuses multiplies and adds, so a fit whose data
    the model matches exactly can land on a neighbouring float theta_c (measured: under
    1 % of the curves, each with both RSS far below 1e-16 of sum w y^2)."""
    by_theta_max: dict[float, list] = {}
    for kind in ref.ADVERSARIAL:
        for x, y, w, tm in ref.adversarial_batches(kind, 60, seed=2):
            by_theta_max.setdefault(tm, []).append(_padded(x, y, w))
    apart, total = 0, 0
    for tm, parts in by_theta_max.items():
        x, y, w = (np.concatenate(p) for p in zip(*parts, strict=True))
        every_family = np.linspace(0, len(y) - 1, 64).astype(int)  # one batch size
        x, y, w = x[every_family], y[every_family], w[every_family]
        a, b = _both_paths(monkeypatch, x, y, weights=w, theta_max_deg=tm)
        ra, rb, same = _same_rss(x, y, w, a, b)
        total += len(y)
        apart += int((~same).sum())
        ymax = np.max(np.where(w > 0, np.abs(y), 0.0), axis=1)
        round_off = np.sum(w, axis=1) * (1e-8 * ymax) ** 2
        assert np.all(np.maximum(ra, rb)[~same] <= round_off[~same]), tm
    assert total >= 250
    assert apart <= 0.01 * total, (apart, total)
