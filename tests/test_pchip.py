"""The numpy PCHIP (gonio_fit._pchip) is scipy's PchipInterpolator curve (the reference)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import PchipInterpolator

from gonio_fit._pchip import Pchip, pchip_coefficients


@pytest.mark.parametrize("seed", range(6))
def test_pchip_equals_scipy(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 9))
    x = np.sort(rng.choice(np.arange(0.0, 180.0, 0.5), n, replace=False))
    y = rng.normal(0.0, 10.0, (n, 3))
    if n > 3:
        y[1] = y[2]  # a flat cell: zero slopes there
    ref = PchipInterpolator(x, y, axis=0)
    t = np.linspace(x[0] - 5.0, x[-1] + 5.0, 301)  # the end cells extended too
    ours = Pchip(x, y)
    np.testing.assert_allclose(ours(t), ref(t), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(ours.slopes, ref.derivative()(x), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(pchip_coefficients(x, y[:, 0]), ref.c[..., 0], rtol=1e-12,
                               atol=1e-12)


def test_pchip_is_monotone_where_the_data_are():
    x = np.array([0.0, 1.0, 2.0, 3.0, 10.0])
    y = np.array([0.0, 0.1, 5.0, 5.1, 5.2])
    v = Pchip(x, y)(np.linspace(0.0, 10.0, 2001))
    assert np.all(np.diff(v) >= -1e-12)
