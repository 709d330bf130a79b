"""The bundled sample set is made by the project's generator and matches it."""

from __future__ import annotations

from importlib import resources

import numpy as np

import gonio_fit
from gonio_fit.testing import samples


def test_bundled_files_match_generator():
    data = resources.files("gonio_fit.data")
    for name, content in samples.bundled_files().items():
        assert data.joinpath(name).read_bytes() == content, (
            f"{name} is stale: run python -m gonio_fit.testing.samples"
        )


def test_generator_is_deterministic():
    assert samples.readings() == samples.readings()
    assert samples.readings(seed=1) != samples.readings()


def test_blue_metallic_falls_steeply_like_real_paint():
    blue = next(p for p in samples.PANELS if p.name == "Blue Metallic")
    L = blue.lab(np.array([15.0, 25.0, 45.0, 75.0, 110.0]))[:, 0]
    np.testing.assert_allclose(L, [61, 40, 19, 7, 4], atol=2.0)


def test_effect_paints_travel_in_hue():
    angles = np.array([15.0, 110.0])
    for p in samples.PANELS:
        lab = p.lab(angles)
        hue = np.degrees(np.arctan2(lab[:, 2], lab[:, 1]))
        travel = abs((hue[1] - hue[0] + 180) % 360 - 180)
        if p.kind in ("pearlescent", "colour-shifting"):
            assert travel > 15, p.name


def test_every_panel_fits():
    rows = samples.readings()
    names = sorted({r.name for r in rows})
    assert len(names) >= 6
    for name in names:
        mine = [r for r in rows if r.name == name and r.aspecular_deg > 0]
        angles = np.array([r.aspecular_deg for r in mine])
        lab = np.array([r.lab for r in mine]).T
        res = gonio_fit.fit(angles, lab)
        assert np.isfinite(res.face).all()
