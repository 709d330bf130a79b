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
    rgb, clipped = report.lab_to_srgb(np.array([[100.0, 0, 0], [0.0, 0, 0], [50, 120, 0]]),
                                      "D65", "10")
    np.testing.assert_allclose(rgb[0], 1.0, atol=2e-3)
    np.testing.assert_allclose(rgb[1], 0.0, atol=1e-9)
    assert clipped.tolist() == [False, False, True]


def test_swatch_strip_uses_the_samples_own_illuminant_and_observer():
    import colour as cs
    from colour.colorimetry import SPECTRAL_SHAPE_ASTME308

    (s,) = fitted(1)
    for illuminant, observer in (("D65", "10"), ("A", "2")):
        t = dataclasses.replace(s, illuminant=illuminant, observer=observer)
        page = report.Page()
        page.show(t)
        strip = np.asarray(page.strip_image.get_array())[0]
        theta_end = max(max(t.angles_deg) + 10.0, 90.0)
        lab = t.evaluate(np.linspace(0.0, theta_end, 361))
        # independent: colour-science's Lab -> XYZ -> Bradford -> sRGB (clipped in linear)
        shape = SPECTRAL_SHAPE_ASTME308
        cmfs = cs.MSDS_CMFS[{"2": "CIE 1931 2 Degree Standard Observer",
                             "10": "CIE 1964 10 Degree Standard Observer"}[observer]]
        xy = cs.XYZ_to_xy(cs.sd_to_XYZ(cs.sd_ones(shape), cmfs.copy().align(shape),
                                       cs.SDS_ILLUMINANTS[illuminant].copy().align(shape)))
        linear = cs.XYZ_to_RGB(cs.Lab_to_XYZ(lab, xy), "sRGB", illuminant=xy,
                               chromatic_adaptation_transform="Bradford")
        ref = cs.cctf_encoding(np.clip(linear, 0, 1), function="sRGB")
        np.testing.assert_allclose(strip, ref, atol=2e-3)
        assert f"{illuminant}/{observer}°" in page.strip.get_xlabel()


def test_index_lists_every_sample_worst_first(tmp_path):
    a, b = fitted(2)
    ch = dict(b.channels)
    ch["b"] = dataclasses.replace(ch["b"], status="non_unique")
    bad = dataclasses.replace(b, name="Troubled", channels=ch)
    texture = dataclasses.replace(a, name="Sparkly",
                                  extra={**a.extra, "texture": {"all": {"graininess": 3.5}}})
    samples = [a, texture, bad]
    report.write_report(tmp_path, samples, workers=2)  # pages in two worker processes
    html = (tmp_path / "index.html").read_text()
    rows = html.split("<tr class=")[1:]
    assert len(rows) == 3
    assert rows[0].startswith('"problem"') and "Troubled" in rows[0] and "b* non_unique" in rows[0]
    assert all(r.startswith('"ok"') for r in rows[1:])
    assert "graininess 3.5" in html and "3 sample(s), 1 with fit problems" in html
    names = report.file_names(samples)
    one = tmp_path / "serial"
    report.write_report(one, samples, workers=1)
    for n in names:  # the worker processes drew the same pages
        assert (tmp_path / f"{n}.png").read_bytes() == (one / f"{n}.png").read_bytes()


def test_index_orders_problems_first_then_by_fit_rms(tmp_path):
    a, b = fitted(2)
    ch = dict(a.channels)
    ch["L"] = dataclasses.replace(ch["L"], status="at_bound")
    ch["a"] = dataclasses.replace(ch["a"], status="non_unique")
    ch["b"] = dataclasses.replace(ch["b"], status="ok")
    two = dataclasses.replace(a, name="Two problems", channels=ch)
    ch = {c: dataclasses.replace(x, status="ok") for c, x in a.channels.items()}
    ch["L"] = dataclasses.replace(ch["L"], status="at_bound")
    one = dataclasses.replace(a, name="One problem", channels=ch, fit_rms_delta_e00=9.0)
    fine = {c: dataclasses.replace(ch, status="ok") for c, ch in b.channels.items()}
    low = dataclasses.replace(b, name="Low", channels=fine, fit_rms_delta_e00=0.01)
    high = dataclasses.replace(b, name="High", channels=fine, fit_rms_delta_e00=0.5)
    samples = [low, one, high, two]
    report.write_report(tmp_path, samples, workers=1)
    html = (tmp_path / "index.html").read_text()
    order = [html.index(f"<b>{s.name}</b>") for s in (two, one, high, low)]
    assert order == sorted(order)
    assert "4 sample(s), 2 with fit problems" in html
    assert len(list(tmp_path.glob("*.png"))) == 4
