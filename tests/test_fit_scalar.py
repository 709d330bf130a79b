"""fit_one's compiled path (gonio_fit.fit._scalar, numba) against the array kernel it
restates (gonio_fit.fit._exact in numpy): the same statuses, each path's explicit RSS
within 1e-12 relative of the other's (plus the round-off floor of ref.miss_mask), on
the hard-case and adversarial families, through ``fit``'s own scaling and layout."""

from __future__ import annotations

import importlib
import os
from pathlib import Path

import numpy as np
import pytest
from test_fit import FAMILIES, family
from test_fit_paths import _same_rss

import gonio_fit
from gonio_fit.fit import _reference as ref
from gonio_fit.model import evaluate

fit_module = importlib.import_module("gonio_fit.fit")  # gonio_fit.fit is also the function


@pytest.fixture(scope="module")
def scalar():
    assert fit_module.load_fit_one()
    return importlib.import_module("gonio_fit.fit._scalar")


def test_the_compiled_path_is_compiled_in_a_child_process_and_cached(scalar):
    """load_fit_one compiled it in a child process (its marker is in the session's
    cache) and loaded the machine code here from numba's cache: no compile in this
    process, whose GIL the viewer's UI thread shares."""
    from gonio_fit.fit import _scalar_cache

    marker = _scalar_cache._marker()
    assert marker is not None and marker.is_file()
    assert marker.parent == Path(os.environ["GONIO_FIT_CACHE"], "numba")
    stats = scalar.fit_one.stats
    assert stats.cache_hits and not stats.cache_misses, stats


def _both_kernels(monkeypatch, scalar, *args, **kwargs):
    """``fit`` on the numpy array kernel, then on the compiled scalar kernel."""
    monkeypatch.setattr(fit_module, "NUMPY_MAX_CURVES", 10**9)
    array_fit = gonio_fit.fit(*args, **kwargs)
    monkeypatch.setattr(fit_module._exact, "fit_per_channel", scalar.fit_per_channel)
    scalar_fit = gonio_fit.fit(*args, **kwargs)
    monkeypatch.undo()
    return array_fit, scalar_fit


@pytest.mark.parametrize("kind", FAMILIES)
def test_scalar_kernel_agrees_on_the_hard_cases(monkeypatch, scalar, kind):
    angles, y = family(kind, 40, seed=70 + FAMILIES.index(kind))
    a, b = _both_kernels(monkeypatch, scalar, angles, y)
    assert (a.status == b.status).all()
    assert _same_rss(angles, y, 1.0, a, b)[2].all()
    x = np.broadcast_to(angles, y.shape)
    curve = lambda r: evaluate(x, r.face[:, None], r.flop[:, None], r.theta_c_deg[:, None])  # noqa: E731
    scale = np.max(np.abs(y), axis=1, keepdims=True)
    assert np.all(np.abs(curve(a) - curve(b)) <= 1e-10 * scale)


def test_scalar_kernel_agrees_on_the_adversarial_families(monkeypatch, scalar):
    """Isolated first readings, near-coincident and zero-weight angles, weights and
    magnitudes over many decades, theta_max from 20 to 500: per curve and per-curve
    angles (``fit``'s own breakpoints), as the JAX twin is held in test_fit_paths."""
    apart, total = 0, 0
    for kind in ref.ADVERSARIAL:
        for x, y, w, tm in ref.adversarial_batches(kind, 40, seed=3):
            a, b = _both_kernels(monkeypatch, scalar, x, y, weights=w, theta_max_deg=tm)
            ra, rb, same = _same_rss(x, y, w, a, b)
            total += len(y)
            apart += int((~same).sum())
            ymax = np.max(np.where(w > 0, np.abs(y), 0.0), axis=1)
            round_off = np.sum(w, axis=1) * (1e-8 * ymax) ** 2
            assert np.all(np.maximum(ra, rb)[~same] <= round_off[~same]), (kind, tm)
            # A status differs only where both fits match the data to round-off: theta_c
            # a hair above a data angle whose term is below round-off ("ok", measured
            # RSS 5e-33 of sum w y^2) against the angle itself ("non_unique", 9e-33).
            other = a.status != b.status
            assert np.all(np.maximum(ra, rb)[other] <= round_off[other]), (kind, tm)
    assert total >= 250
    assert apart <= 0.01 * total, (apart, total)



def test_fit_one_takes_the_compiled_path_once_loaded(monkeypatch, scalar):
    """The same result object as the numpy path, to the round-off of the kernels'
    different libm calls; bad input still names its problem (the array path judges it)."""
    angles, y = family("realistic", 30, seed=5)
    calls = []
    real = scalar.fit_one
    monkeypatch.setattr(fit_module, "_fit_one_compiled",
                        lambda *a: calls.append(1) or real(*a))
    for lab in y.reshape(10, 3, -1):
        fast = gonio_fit.fit_one(angles, lab)
        slow = gonio_fit.fit(angles, lab)
        assert (fast.status == slow.status).all()
        for name in ("face", "flop", "theta_c_deg", "A", "B", "C", "rss"):
            np.testing.assert_allclose(getattr(fast, name), getattr(slow, name),
                                       rtol=1e-10, atol=1e-10)
        assert not fast.face.flags.writeable and fast.clamp == "per-channel"
    assert len(calls) == 10
    # Read-only and non-contiguous inputs take the same compiled function (no new
    # specialisation, which would compile for seconds on the caller's thread).
    lab = np.asfortranarray(y[:3])
    lab.setflags(write=False)
    gonio_fit.fit_one(angles[::-1][::-1], lab)
    assert len(calls) == 11
    with pytest.raises(ValueError, match="distinct angle"):
        gonio_fit.fit_one([15.0, 15.0, 45.0], np.ones((3, 3)))
    with pytest.raises(ValueError, match="NaN"):
        gonio_fit.fit_one(angles, np.where(y[:3] > 50, np.nan, y[:3]))

