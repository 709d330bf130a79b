"""The branch-and-bound certificate of gonio_fit.fit.stretched: the cell bound is a
true upper bound of the profile F (checked against F sampled densely in each cell),
it tightens like the square of the cell, and certified fits need no basin guess."""

from __future__ import annotations

import numpy as np
import pytest

from gonio_fit.fit import stretched
from gonio_fit.testing import samples

ANGLES = np.array([15.0, 25.0, 45.0, 75.0, 110.0])


def _data(kind: str, seed: int):
    rng = np.random.default_rng(seed)
    if kind == "panel":
        panel = samples.PANELS[seed % len(samples.PANELS)]
        a = np.repeat(ANGLES, 2)
        y = panel.lab(a) + rng.normal(0, 0.2, (a.size, 3))
    elif kind == "few":  # four readings, as when one is left out
        a = np.array([15.0, 45.0, 75.0, 110.0])
        y = samples.PANELS[seed % len(samples.PANELS)].lab(a)
    else:  # unstructured: no stretched exponential near it
        a = np.sort(rng.uniform(8.0, 120.0, 7))
        y = rng.normal(0, 10, (a.size, 3))
    w = rng.uniform(0.5, 2.0, a.size)
    return stretched._Data(a[None], y[None], w[None])


def _random_cells(rng, n, size):
    lo = rng.uniform(0, 1 - size, (n, 2)) * np.array([1.0, 1.0])
    hi = lo + size * rng.uniform(0.3, 1.0, (n, 2))
    return np.stack([lo[:, 0], hi[:, 0], lo[:, 1], hi[:, 1]], axis=1)


def _dense_max(d, cells, k=13):
    g = np.linspace(0.0, 1.0, k)
    px = cells[:, None, None, 0] + (cells[:, None, None, 1] - cells[:, None, None, 0]) * g[:, None]
    py = cells[:, None, None, 2] + (cells[:, None, None, 3] - cells[:, None, None, 2]) * g[None]
    pts = np.stack(np.broadcast_arrays(px, py), axis=-1).reshape(1, -1, 2)
    return stretched._F(d, pts).reshape(len(cells), -1).max(axis=1)


@pytest.mark.parametrize("kind", ["panel", "few", "random"])
@pytest.mark.parametrize("size", [0.3, 0.05, 0.005])
def test_cell_bound_is_an_upper_bound(kind, size):
    rng = np.random.default_rng(int(size * 1000) + len(kind))
    for seed in range(3):
        d = _data(kind, seed)
        cells = _random_cells(rng, 40, size)
        terms = stretched._cell_terms(d.take(np.zeros(len(cells), int)), cells)
        ub = stretched._upper_bound(terms)
        fmax = _dense_max(d, cells)
        assert np.all(fmax <= ub * (1 + 1e-12) + 1e-12 * d.syy[0]), (kind, size, seed)
        assert np.all(ub <= d.lam[0])
        # The decision test itself: "cannot exceed γ" must hold for every γ it says so.
        for frac in (0.0, 0.5, 0.999):
            gamma = fmax - frac * (fmax - terms.F) - 1e-9 * d.syy[0]
            assert np.all(stretched._may_exceed(terms, gamma)), (kind, size, seed, frac)


def test_bound_tightens_like_the_square_of_the_cell():
    d = _data("panel", 1)
    x = np.array([0.6, 0.4])
    slack = []
    for h in (0.02, 0.01, 0.005):
        cell = np.array([[x[0] - h, x[0] + h, x[1] - h, x[1] + h]])
        terms = stretched._cell_terms(d, cell)
        slack.append(float(stretched._upper_bound(terms)[0] - _dense_max(d, cell, 21)[0]))
    # Halving the cell cuts the slack by about four (at least by three).
    assert slack[1] < slack[0] / 3 and slack[2] < slack[1] / 3, slack


def test_hard_fits_are_certified_over_the_whole_box():
    # Four readings (one left out) of every panel, plus noisy replicates: the
    # certificate covers the whole box, no gap is left.
    cases = [_data("few", s) for s in range(len(samples.PANELS))]
    cases += [_data("panel", s) for s in range(3)]
    for d in cases:
        a = np.exp(d.logt[0])
        y = d.yc[0] + d.ybar[0]
        r = stretched.fit(a, y, weights=d.w[0])
        assert r.status in ("ok", "at_bound") and r.gap == 0.0


def test_budget_exhausted_reports_a_valid_gap(monkeypatch):
    # With no levels to refine in, the fit reports the bound of the coarse grid:
    # a true bound on how much better the optimum is than what it returns.
    d = _data("panel", 1)
    a, y, w = np.exp(d.logt[0]), d.yc[0] + d.ybar[0], d.w[0]
    best = stretched.fit(a, y, weights=w)
    monkeypatch.setattr(stretched, "_MAX_LEVELS", 0)
    monkeypatch.setattr(stretched, "_GRID", (2, 2))
    rough = stretched.fit(a, y, weights=w)
    assert rough.status == "uncertain" and rough.gap > 0
    assert rough.rss - rough.gap <= best.rss * (1 + 1e-9)


def test_refinement_derivatives_match_finite_differences():
    d = _data("panel", 0).take(np.zeros(6, int))
    x = np.random.default_rng(5).uniform(0.1, 0.9, (6, 2))
    F, g, H = stretched._derivatives(d, x)
    np.testing.assert_allclose(F, stretched._F(d, x[:, None])[:, 0], rtol=1e-12)
    e = 1e-5
    for j in range(2):
        dx = np.zeros(2)
        dx[j] = e
        fd = (stretched._F(d, (x + dx)[:, None])[:, 0] - stretched._F(d, (x - dx)[:, None])[:, 0])
        np.testing.assert_allclose(fd / (2 * e), g[:, j], rtol=1e-6, atol=1e-8 * np.abs(g).max())
        hd = (stretched._derivatives(d, x + dx)[1] - stretched._derivatives(d, x - dx)[1]) / (2 * e)
        np.testing.assert_allclose(hd, H[:, :, j], rtol=1e-5, atol=1e-7 * np.abs(H).max())
