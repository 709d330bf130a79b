"""The fit report: an SVG page per sample and an HTML index, worst problems first; the
swatch strip against colour-science; ``gonio bench report`` end to end."""

from __future__ import annotations

import dataclasses
import xml.etree.ElementTree as ET
from importlib import resources

import numpy as np

from gonio_fit import pipeline
from gonio_fit.io import report


def fitted(n=2):
    path = resources.files("gonio_fit.data").joinpath("sample_panels_long.csv")
    return pipeline.fit_paths([path])[:n]


def test_report_files(tmp_path):
    samples = fitted()
    written = report.write_report(tmp_path / "rep", samples)
    names = sorted(p.name for p in written)
    assert names == ["blue-metallic_45.svg", "index.html", "silver-metallic_45.svg"]
    for p in written:
        if p.suffix == ".svg":
            root = ET.parse(p).getroot()  # well-formed XML
            assert root.tag == "{http://www.w3.org/2000/svg}svg"
            assert root.get("width") == "1100" and root.get("height") == "850"
    html = (tmp_path / "rep" / "index.html").read_text()
    assert 'src="blue-metallic_45.svg"' in html and "Silver Metallic" in html
    assert not [p for p in (tmp_path / "rep").iterdir() if p.name.startswith(".")]


def test_progress_wraps_the_pages(tmp_path):
    seen = []

    def progress(items, label):
        for item in items:
            seen.append(label)
            yield item

    report.write_report(tmp_path, fitted(), progress=progress)
    assert seen == ["report", "report"]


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


def _strip(svg: str) -> np.ndarray:
    """The swatch strip's 361 colours, read back from the page's gradient stops."""
    root = ET.fromstring(svg)
    (gradient,) = [g for g in root.iter("{http://www.w3.org/2000/svg}linearGradient")
                   if g.get("id") == "swatch"]
    offsets, colours = [], []
    for stop in gradient:
        offsets.append(float(stop.get("offset")))
        colours.append([int(stop.get("stop-color")[i:i + 2], 16) / 255 for i in (1, 3, 5)])
    colours = np.array(colours)
    at = np.linspace(0, 1, 361)
    return np.stack([np.interp(at, offsets, colours[:, k]) for k in range(3)], axis=-1)


def test_swatch_strip_uses_the_samples_own_illuminant_and_observer():
    import colour as cs
    from colour.colorimetry import SPECTRAL_SHAPE_ASTME308

    (s,) = fitted(1)
    for illuminant, observer in (("D65", "10"), ("A", "2")):
        t = dataclasses.replace(s, illuminant=illuminant, observer=observer)
        svg = report.page_svg(t)
        strip = _strip(svg)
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
        np.testing.assert_allclose(strip, ref, atol=0.5 / 255 + 2e-3)  # 8-bit stops
        assert f"(sRGB, {illuminant}/{observer}°)" in svg


def test_index_lists_every_sample_worst_first(tmp_path):
    a, b = fitted(2)
    ch = dict(b.channels)
    ch["b"] = dataclasses.replace(ch["b"], status="non_unique")
    bad = dataclasses.replace(b, name="Troubled", channels=ch)
    texture = dataclasses.replace(a, name="Sparkly",
                                  extra={**a.extra, "texture": {"all": {"graininess": 3.5}}})
    samples = [a, texture, bad]
    report.write_report(tmp_path, samples)
    html = (tmp_path / "index.html").read_text()
    rows = html.split("<tr class=")[1:]
    assert len(rows) == 3
    assert rows[0].startswith('"problem"') and "Troubled" in rows[0] and "b* non_unique" in rows[0]
    assert all(r.startswith('"ok"') for r in rows[1:])
    assert "graininess 3.5" in html and "3 sample(s), 1 with fit problems" in html
    # each row shows and links its own page
    for s, n in zip(samples, report.file_names(samples), strict=True):
        (row,) = [r for r in rows if f"<b>{s.name}</b>" in r]
        assert f'<a href="{n}.svg"><img src="{n}.svg"' in row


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
    report.write_report(tmp_path, samples)
    html = (tmp_path / "index.html").read_text()
    order = [html.index(f"<b>{s.name}</b>") for s in (two, one, high, low)]
    assert order == sorted(order)
    assert "4 sample(s), 2 with fit problems" in html
    assert len(list(tmp_path.glob("*.svg"))) == 4


def test_index_escapes_names(tmp_path):
    (a,) = fitted(1)
    report.write_report(tmp_path, [dataclasses.replace(a, name='<b>"x" & y</b>')])
    html = (tmp_path / "index.html").read_text()
    assert "<b>&lt;b&gt;&quot;x&quot; &amp; y&lt;/b&gt;</b>" in html


def test_bench_report_runs_side_by_side():
    from gonio_fit.bench import report as engine

    result = engine.run(batch=14, baseline_pages=1, cold=False, main_job=False)
    rows = result["jobs"]
    assert [r["pages"] for r in rows] == [14, 14]
    assert all(r["today_s_per_page"] > 0 and r["new_s_per_page"] > 0 for r in rows)
