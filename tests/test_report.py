"""The fit report: a PNG per sample, an HTML index, bands shaded when present."""

from __future__ import annotations

import dataclasses
from importlib import resources

import numpy as np
from matplotlib.collections import PolyCollection

from gonio_fit import pipeline
from gonio_fit.io import report


def fitted(n=2):
    path = resources.files("gonio_fit.data").joinpath("sample_panels_long.csv")
    return pipeline.fit_paths([path])[:n]


def test_report_files(tmp_path):
    samples = fitted()
    written = report.write_report(tmp_path / "rep", samples)
    names = sorted(p.name for p in written)
    assert names == ["blue-metallic_45.png", "index.html", "silver-metallic_45.png"]
    for p in written:
        if p.suffix == ".png":
            assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    html = (tmp_path / "rep" / "index.html").read_text()
    assert 'src="blue-metallic_45.png"' in html and "Silver Metallic" in html
    assert not [p for p in (tmp_path / "rep").iterdir() if p.name.startswith(".")]


def test_figure_contents_and_bands():
    (s,) = fitted(1)
    fig = report.sample_figure(s)
    axes = fig.axes
    assert axes[1].get_ylabel().startswith("L*") and axes[1].get_xlabel().startswith("aspecular")
    assert not any(isinstance(c, PolyCollection) for c in axes[1].collections)
    angles = np.linspace(0, 120, 7)
    curve = s.evaluate(angles)
    levels = [0.025, 0.05, 0.16, 0.5, 0.84, 0.95, 0.975]
    offsets = np.array([-3, -2, -1, 0, 1, 2, 3], float)
    bands = {"levels": levels, "angles_deg": angles.tolist()}
    for k, c in enumerate("Lab"):
        bands[c] = (curve[:, k, None] + offsets[None]).tolist()
    fig = report.sample_figure(dataclasses.replace(s, extra={**s.extra, "bands": bands}))
    shaded = [c for c in fig.axes[1].collections if isinstance(c, PolyCollection)]
    assert len(shaded) == 2  # 5-95 % and 16-84 %
    outer = shaded[0].get_paths()[0].vertices[:, 1]
    assert outer.max() == np.max(curve[:, 0] + 2) and outer.min() == np.min(curve[:, 0] - 2)


def test_file_names_are_unique_and_safe():
    s = fitted(1)[0]
    names = report.file_names([s, s, dataclasses.replace(s, name="a/b c", illumination_deg=None)])
    assert names == ["blue-metallic_45", "blue-metallic_45-2", "a-b-c"]


def test_swatch_colours():
    rgb, clipped = report.lab_to_srgb(np.array([[100.0, 0, 0], [0.0, 0, 0], [50, 120, 0]]))
    np.testing.assert_allclose(rgb[0], 1.0, atol=2e-3)
    np.testing.assert_allclose(rgb[1], 0.0, atol=1e-9)
    assert clipped.tolist() == [False, False, True]
