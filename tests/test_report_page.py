"""The report page composed from kept pieces (cached axes, glyph runs, legend tiles):
the same pixels as a page drawn from nothing, close to matplotlib drawing the whole
figure, and its PNG, limits and imports."""

from __future__ import annotations

import dataclasses
import io
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from gonio_fit.io import report
from gonio_fit.io.document import CHANNELS, ChannelFit, Sample

# (L, a, b) x (face, flop, θc): a silver, a blue metallic, a colour shift, a solid
_CONTROL_POINTS = (
    ((95.0, 22.0, 62.0), (-0.8, -0.4, 55.0), (-1.5, 1.8, 70.0)),
    ((62.0, 8.0, 75.0), (-4.2, -0.7, 67.0), (-31.0, -10.7, 80.0)),
    ((48.0, 30.0, 58.0), (22.0, -18.0, 64.0), (-12.0, 26.0, 90.0)),
    ((24.0, 23.5, 40.0), (0.3, 0.2, 30.0), (-0.4, -0.5, 30.0)),
)


def _sample(k: int, illumination: float, illuminant="D65", observer="10") -> Sample:
    """A fitted sample made by hand (no fit: these tests are about drawing): readings on
    the curve plus a fixed wobble, replicates, and excluded negative angles."""
    cp = np.array(_CONTROL_POINTS[k])
    channels = {c: ChannelFit(face=cp[i, 0], flop=cp[i, 1], theta_c_deg=cp[i, 2], A=0.0, B=0.0,
                              C=0.0, rss=0.01 * (i + 1) * (k + 1), status="ok")
                for i, c in enumerate(CHANNELS)}
    angles = (15.0, 15.0, 25.0, 45.0, 75.0, 110.0) if illumination == 45 else (
        15.0, 45.0, 45.0, 80.0)
    excluded = (-15.0, -30.0) if illumination == 15 else ()
    s = Sample(name=f"Panel {k}", source=f"/lab/panel_{k}.csv", illumination_deg=illumination,
               illuminant=illuminant, observer=observer, angles_deg=angles, lab=(),
               excluded_angles_deg=excluded, clamp="per-channel", channels=channels,
               fit_rms_delta_e00=0.05 * (k + 1))
    wobble = 0.3 * np.sin(np.arange(len(angles) * 3)).reshape(-1, 3)
    lab = s.evaluate(np.array(angles)) + wobble
    extra = {}
    if s.excluded_angles_deg:
        offsets = [[3.0, 0.5, -0.5], [6.0, 1.0, -1.0]]
        extra["excluded_lab"] = (s.evaluate(np.zeros(2)) + offsets).tolist()
    return dataclasses.replace(s, lab=tuple(map(tuple, lab)), extra=extra)


@pytest.fixture(scope="module")
def samples():
    return [_sample(k, ill) for k in range(len(_CONTROL_POINTS)) for ill in (15, 45)]


def _with_bands(s):
    angles = np.linspace(0, 120, 7)
    curve = s.evaluate(angles)
    bands = {"levels": [0.05, 0.16, 0.5, 0.84, 0.95], "angles_deg": angles.tolist()}
    for k, c in enumerate("Lab"):
        bands[c] = (curve[:, k, None] + np.array([-2.0, -1, 0, 1, 2])[None]).tolist()
    return dataclasses.replace(s, extra={**s.extra, "bands": bands})


def test_reused_page_equals_a_page_drawn_from_nothing(samples):
    a = dataclasses.replace(samples[0],
                            extra={**samples[0].extra, "texture": {"45as15": {"graininess": 3.5}}})
    b = dataclasses.replace(_with_bands(samples[5]), illuminant="A", observer="2")
    page = report.Page()
    first_a = page.render(a).copy()
    assert "graininess 3.5" in page.texture.get_text()
    for s in samples[2:5]:
        page.render(s)
    for s in (b, a):  # after other samples: kept axes, texts and legends reused
        reused = page.render(s).copy()
        fresh = report.Page().render(s)
        # bound: exact (kept pixels are the pixels drawn; text origins snap alike)
        np.testing.assert_array_equal(reused, fresh)
    assert page.texture.get_text() == "texture — 45as15: graininess 3.5"
    np.testing.assert_array_equal(reused, first_a)
    assert len(page.backgrounds) > 6 and len(page.legend_tiles) >= 5


def test_composed_page_is_close_to_matplotlib_drawing_the_whole_figure(samples):
    for s in (samples[0], _with_bands(samples[5])):
        composed = report.Page().render(s)[..., :3].astype(int)
        buf = io.BytesIO()
        report.sample_figure(s).savefig(buf, format="png")
        whole = np.asarray(Image.open(buf))[..., :3].astype(int)
        diff = np.abs(composed - whole).max(axis=-1)
        # text origins snapped to whole pixels, own tick drawing, bands over the grid:
        # measured mean 1.6 levels and 1.1 % of pixels off by more than 32
        assert diff.mean() < 3.0
        assert (diff > 32).mean() < 0.025


def test_png_bytes_decode_to_the_pixels():
    rng = np.random.default_rng(7)
    pixels = rng.integers(0, 256, (37, 53, 4), dtype=np.uint8)
    pixels[5:20, 10:30] = 255  # flat areas as on a page
    decoded = np.asarray(Image.open(io.BytesIO(report.png_bytes(pixels))))
    assert decoded.shape == (37, 53, 3)
    np.testing.assert_array_equal(decoded, pixels[..., :3])


def test_nice_limits_enclose_the_data_on_a_round_grid():
    rng = np.random.default_rng(3)
    for _ in range(200):
        lo = float(rng.uniform(-120, 100))
        hi = lo + float(10 ** rng.uniform(-2, 2.3))
        a, b = report.nice_limits(lo, hi)
        assert a < lo and b > hi
        step = report._nice_step((hi - lo) * 1.06 / 5)
        assert 2 <= round((b - a) / step) <= 11
        assert abs(a / step - round(a / step)) < 1e-6 and abs(b / step - round(b / step)) < 1e-6
    assert report.nice_limits(93.5, 93.5)[0] < 93.5  # a flat channel still gets a range


def test_equal_limits_have_one_scale_on_both_axes():
    rng = np.random.default_rng(5)
    for _ in range(200):
        x = rng.normal(rng.uniform(-50, 50), 10 ** rng.uniform(-1, 1.5), 9)
        y = rng.normal(rng.uniform(-50, 50), 10 ** rng.uniform(-1, 1.5), 9)
        (x0, x1), (y0, y1) = report.equal_limits(x, y, 356.0, 252.0)
        assert x0 < x.min() and x1 > x.max() and y0 < y.min() and y1 > y.max()
        assert (x1 - x0) / 356.0 == pytest.approx((y1 - y0) / 252.0, rel=1e-7)


def test_the_report_module_loads_no_matplotlib_or_jax():
    code = ("import sys, gonio_fit.io.report, gonio_fit.io.document; "
            "print(sorted(m for m in ('matplotlib', 'jax', 'colour') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"
