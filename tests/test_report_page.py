"""The report page as an SVG document: well-formed, its points and curve where the data
and the model put them (read back through the axes' own tick labels), bands and texture
only when present, limits on a round grid, and what a real SVG renderer (Qt) draws."""

from __future__ import annotations

import dataclasses
import re
import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from gonio_fit.io import report
from gonio_fit.io.document import CHANNELS, ChannelFit, Sample

SVG = "{http://www.w3.org/2000/svg}"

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
    s = Sample(name=f"Panel {k} <&>", source=f"/lab/panel_{k}.csv",
               illumination_deg=illumination, illuminant=illuminant, observer=observer,
               angles_deg=angles, lab=(), excluded_angles_deg=excluded, clamp="per-channel",
               channels=channels, fit_rms_delta_e00=0.05 * (k + 1))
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


def _with_bands(s, half_width=2.0):
    angles = np.linspace(0, 120, 7)
    curve = s.evaluate(angles)
    bands = {"levels": [0.05, 0.16, 0.5, 0.84, 0.95], "angles_deg": angles.tolist()}
    steps = half_width * np.array([-1.0, -0.5, 0, 0.5, 1])
    for k, c in enumerate("Lab"):
        bands[c] = (curve[:, k, None] + steps[None]).tolist()
    return dataclasses.replace(s, extra={**s.extra, "bands": bands})


def _page(s) -> ET.Element:
    return ET.fromstring(report.page_svg(s))  # raises on a document that is not well-formed


def _group(root, name):
    """The one element with id ``name``."""
    (g,) = [e for e in root.iter() if e.get("id") == name]
    return g


def _number(text: str) -> float:
    return float(text.replace("\u2212", "-"))


def _axis_maps(panel):
    """(x, y) maps from page units to data, fitted to the panel's tick labels (each label's
    anchor lies on its tick, so the labels give the axes' transform back)."""
    maps = []
    for cls, attr in (("xtick", "x"), ("ytick", "y")):
        labels = [t for t in panel.iter(f"{SVG}text") if t.get("class") == cls]
        pos = np.array([float(t.get(attr)) for t in labels])
        if attr == "y":  # the label's baseline is 0.36 em below its tick
            pos -= 0.36 * np.array([float(t.get("font-size")) for t in labels])
        values = np.array([_number(t.text) for t in labels])
        assert len(values) >= 3
        slope, offset = np.polyfit(pos, values, 1)
        np.testing.assert_allclose(slope * pos + offset, values, atol=1e-3 * np.ptp(values))
        maps.append((slope, offset))
    (sx, ox), (sy, oy) = maps

    def to_x(p):
        return sx * np.asarray(p) + ox

    def to_y(p):
        return sy * np.asarray(p) + oy

    return to_x, to_y, abs(sx), abs(sy)


def _bezier(e, n=21) -> tuple[np.ndarray, int]:
    """Points along the quadratic Bézier path ``e`` ("M x y Q cx cy x y Q ..."), ``n`` per
    piece, and the number of pieces."""
    d = e.get("d")
    assert d.startswith("M") and set(re.sub(r"[-0-9. ]", "", d[1:])) == {"Q"}
    start, *pieces = d[1:].split("Q")
    p0 = np.array(start.split(), float)
    t = np.linspace(0.0, 1.0, n)[:, None]
    out = []
    for piece in pieces:
        p1, p2 = np.array(piece.split(), float).reshape(2, 2)
        out.append((1 - t) ** 2 * p0 + 2 * (1 - t) * t * p1 + t ** 2 * p2)
        p0 = p2
    return np.concatenate(out), len(pieces)


def _polyline(e) -> np.ndarray:
    return np.array([[float(v) for v in p.split(",")] for p in e.get("points").split()])


def _markers(group) -> np.ndarray:
    centres = []
    for e in group.iter():
        if e.tag == f"{SVG}circle":
            centres.append((float(e.get("cx")), float(e.get("cy"))))
        elif e.tag == f"{SVG}rect":
            centres.append((float(e.get("x")) + float(e.get("width")) / 2,
                            float(e.get("y")) + float(e.get("height")) / 2))
    return np.array(centres).reshape(-1, 2)


def test_points_curve_and_clamp_point_read_back_through_the_axes(samples):
    for s in (samples[0], samples[3], _with_bands(samples[5])):
        root = _page(s)
        theta_end = max(max(s.angles_deg) + 10.0, 90.0)
        cp = s.control_points()
        for k, c in enumerate(CHANNELS):
            panel = _group(root, f"panel-{c}")
            to_x, to_y, x_scale, y_scale = _axis_maps(panel)
            curve, pieces = _bezier(_group(root, f"curve-{c}"))
            assert pieces == (2 if cp[k, 2] < theta_end else 1)  # the parabola, then flat
            theta, value = to_x(curve[:, 0]), to_y(curve[:, 1])
            assert theta[0] == pytest.approx(0.0, abs=0.01 * x_scale)
            assert theta[-1] == pytest.approx(theta_end, abs=0.01 * x_scale)
            # the drawn curve is the model everywhere along it, to the written precision
            # (0.005 units), through the scales
            slope = 2 * abs(cp[k, 0] - cp[k, 1]) / cp[k, 2]  # the steepest, at θ = 0
            np.testing.assert_allclose(value, s.evaluate(theta)[:, k],
                                       atol=0.01 * (y_scale + slope * x_scale))
            readings = _markers(_group(root, f"readings-{c}"))
            assert len(readings) == len(s.angles_deg)  # replicates are separate points
            np.testing.assert_allclose(to_x(readings[:, 0]), s.angles_deg, atol=0.01 * x_scale)
            np.testing.assert_allclose(to_y(readings[:, 1]), np.asarray(s.lab)[:, k],
                                       atol=0.01 * y_scale)
            excluded = _group(root, f"excluded-{c}")
            assert excluded.get("fill") == "none"  # hollow
            assert len(_markers(excluded)) == len(s.excluded_angles_deg)
            if s.excluded_angles_deg:
                np.testing.assert_allclose(to_x(_markers(excluded)[:, 0]), s.excluded_angles_deg,
                                           atol=0.01 * x_scale)
            (face,) = _markers(_group(root, f"face-{c}"))
            np.testing.assert_allclose([to_x(face[0]), to_y(face[1])], [0.0, cp[k, 0]],
                                       atol=0.01 * max(x_scale, y_scale))
            (diamond,) = _group(root, f"clamp-{c}").iter(f"{SVG}path")
            corners = np.array(diamond.get("d").replace("M", " ").replace("L", " ")
                               .rstrip("Z").split(), float).reshape(-1, 2)
            centre = corners.mean(axis=0)
            np.testing.assert_allclose([to_x(centre[0]), to_y(centre[1])], [cp[k, 2], cp[k, 1]],
                                       atol=0.01 * max(x_scale, y_scale))
            title = next(t.text for t in panel.iter(f"{SVG}text") if t.get("class") == "title")
            assert title == (f"{c}*  ok, RSS {s.channels[c].rss:.3g} · face {cp[k, 0]:.2f} · "
                             f"θc {cp[k, 2]:.1f}°, flop {cp[k, 1]:.2f}")


def test_locus_points_and_curve(samples):
    s = samples[5]
    root = _page(s)
    panel = _group(root, "panel-locus")
    to_x, to_y, x_scale, y_scale = _axis_maps(panel)
    assert x_scale == pytest.approx(y_scale, rel=1e-3)  # one scale on both axes
    # pieces between θc of a* and of b*: each a parabola in θ, so a quadratic Bézier
    curve, pieces = _bezier(_group(root, "curve-locus"), n=401)
    assert pieces == 3
    theta = np.linspace(0, max(max(s.angles_deg) + 10.0, 90.0), 4001)
    drawn = np.column_stack([to_x(curve[:, 0]), to_y(curve[:, 1])])
    model = s.evaluate(theta)[:, 1:]
    # every drawn point lies on the model's locus and every model point on the drawing
    gaps = np.linalg.norm(drawn[:, None] - model[None], axis=-1)
    def spacing(points):
        return np.linalg.norm(np.diff(points, axis=0), axis=1).max()

    assert gaps.min(axis=1).max() < spacing(model) / 2 + 0.01 * x_scale
    assert gaps.min(axis=0).max() < spacing(drawn) / 2 + 0.01 * x_scale
    dots = _markers(_group(root, "readings-locus"))
    np.testing.assert_allclose(to_x(dots[:, 0]), np.asarray(s.lab)[:, 1], atol=0.01 * x_scale)
    colours = [g.get("fill") for g in _group(root, "readings-locus")]
    assert colours[0] == "#440154" and colours[-1] == "#fde725"  # viridis ends: 15° and 110°


def test_bands_only_with_bands_and_cut_to_the_axes(samples):
    s = samples[5]
    assert not [e for e in _page(s).iter(f"{SVG}polygon")]
    banded = _with_bands(s)
    root = _page(banded)
    for k, c in enumerate(CHANNELS):
        panel = _group(root, f"panel-{c}")
        to_x, to_y, x_scale, y_scale = _axis_maps(panel)
        shaded = [e for e in panel.iter(f"{SVG}polygon") if e.get("class") == "band"]
        assert [e.get("fill-opacity") for e in shaded] == ["0.18", "0.35"]  # 5-95 %, 16-84 %
        outer = _polyline(shaded[0])
        theta = to_x(outer[:, 0])
        assert theta.min() == pytest.approx(0.0, abs=0.01 * x_scale)
        assert theta.max() == pytest.approx(120.0, abs=0.01 * x_scale)  # the x limit
        band_angles = np.array(banded.extra["bands"]["angles_deg"])
        curve = s.evaluate(band_angles)[:, k]
        values = to_y(outer[:, 1])
        assert values.max() == pytest.approx(np.max(curve + 2), abs=0.01 * y_scale)
        assert values.min() == pytest.approx(np.min(curve - 2), abs=0.01 * y_scale)
        labels = [t.text for t in panel.iter(f"{SVG}text")]
        assert "5–95 % band" in labels and "16–84 % band" in labels
    # bands wider than the x range are cut at its end, interpolated there
    wide = dataclasses.replace(banded, extra={**banded.extra, "bands": {
        **banded.extra["bands"], "angles_deg": np.linspace(0, 180, 7).tolist()}})
    panel = _group(_page(wide), "panel-L")
    to_x, _, x_scale, _ = _axis_maps(panel)
    outer = _polyline(next(e for e in panel.iter(f"{SVG}polygon")))
    assert to_x(outer[:, 0]).max() == pytest.approx(120.0, abs=0.01 * x_scale)


def test_title_texture_and_escaping(samples):
    s = dataclasses.replace(samples[0],
                            extra={**samples[0].extra, "texture": {"45as15": {"graininess": 3.5}}})
    text = report.page_svg(s)
    assert "Panel 0 &lt;&amp;&gt;" in text
    root = ET.fromstring(text)
    assert root.find(f"{SVG}title").text == "Panel 0 <&>"
    titles = [t.text for t in root.iter(f"{SVG}text") if t.get("class") == "title"]
    assert titles[:2] == ["Panel 0 <&>, 15° illumination",
                          "panel_0.csv · clamp per-channel · fit RMS ΔE00 0.050 over 4 readings"]
    (texture,) = [t.text for t in root.iter(f"{SVG}text") if t.get("class") == "texture"]
    assert texture == "texture — 45as15: graininess 3.5"
    assert not [t for t in _page(samples[0]).iter(f"{SVG}text") if t.get("class") == "texture"]


def test_strip_says_when_colours_are_clipped(samples):
    def label(s):
        strip = _group(_page(s), "strip")
        return [t.text for t in strip.iter(f"{SVG}text") if t.get("class") is None][0]

    assert label(samples[1]) == ("aspecular angle θ (°) — colour of the fitted curve "
                                 "(sRGB, D65/10°)")
    cp = dict(samples[1].channels)
    cp["a"] = dataclasses.replace(cp["a"], face=90.0, flop=80.0)  # far outside sRGB
    assert label(dataclasses.replace(samples[1], channels=cp)).endswith(
        "; out-of-gamut colours clipped")


def test_pages_are_deterministic(samples):
    s = _with_bands(samples[2])
    assert report.page_svg(s) == report.page_svg(s)


def test_tick_labels_and_values():
    assert report._tick_values(-3.0, 120.0, 445.0, 30) == ([0, 20, 40, 60, 80, 100, 120], 20)
    assert [report._tick_label(v, 2.5) for v in (-2.5, 0.0, 5.0)] == ["\u22122.5", "0.0", "5.0"]
    assert report._tick_label(-1e-12, 0.1) == "0.0"


def test_rendered_by_qt_svg(samples, qapp):
    """Qt's SVG renderer draws the page: white paper, the swatch colours in the strip,
    the L* curve where it should be, text in the title block."""
    from PySide6.QtCore import QByteArray
    from PySide6.QtGui import QColor, QImage, QPainter
    from PySide6.QtSvg import QSvgRenderer

    s = samples[1]
    text = report.page_svg(s)
    renderer = QSvgRenderer(QByteArray(text.encode("utf-8")))
    assert renderer.isValid()
    image = QImage(1100, 850, QImage.Format.Format_RGB32)
    image.fill(QColor("black"))
    painter = QPainter(image)
    renderer.render(painter)
    painter.end()
    pixels = np.frombuffer(image.constBits(), np.uint8).reshape(850, 1100, 4)[..., 2::-1]
    assert (pixels[3, 3] == 255).all() and (pixels[840, 1090] == 255).all()
    root = ET.fromstring(text)
    # the strip at θ = 60 has the swatch colour of θ = 60
    strip_x = report._Axes(*report._STRIP_BOX, xlim=(-3.0, 120.0))
    rgb, _ = report.strip_colours([s])[0]
    col = int(round(float(strip_x.x(60.0))))
    expected = np.array([np.interp(60.0, np.linspace(0, 120, 361), rgb[:, i]) for i in range(3)])
    np.testing.assert_allclose(pixels[118, col] / 255.0, expected, atol=4 / 255)
    # the L* curve: the darkest pixels of the column at θ = 30 are on it
    panel = _group(root, "panel-L")
    to_x, to_y, _, y_scale = _axis_maps(panel)
    inverse_x = np.polyfit(to_x(np.array([0.0, 1000.0])), [0.0, 1000.0], 1)
    inverse_y = np.polyfit(to_y(np.array([0.0, 1000.0])), [0.0, 1000.0], 1)
    x = int(round(np.polyval(inverse_x, 30.0)))
    y_curve = np.polyval(inverse_y, s.evaluate(np.array([30.0]))[0, 0])
    top = int(y_curve) - 15
    column = pixels[top:top + 31, x].astype(int).sum(axis=1)
    assert column.min() < 200 and abs(top + int(np.argmin(column)) - y_curve) < 3
    # text was drawn: dark pixels in the title's lines
    assert (pixels[15:55, 300:800].sum(axis=-1) < 300).sum() > 200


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


def test_writing_a_report_loads_no_plotting_library(tmp_path):
    code = ("import sys\nfrom gonio_fit.io import report\n"
            "from gonio_fit.io.document import ChannelFit, Sample\n"
            "ch = {c: ChannelFit(face=50.0, flop=40.0, theta_c_deg=60.0, A=0.0, B=0.0, C=0.0,"
            " rss=0.1, status='ok') for c in 'Lab'}\n"
            "s = Sample(name='x', source='x.csv', illumination_deg=45.0, illuminant='D65',"
            " observer='10', angles_deg=(15.0, 45.0, 110.0), lab=((50.0, 40.0, 40.0),) * 3,"
            " excluded_angles_deg=(), clamp='per-channel', channels=ch,"
            " fit_rms_delta_e00=0.1)\n"
            f"report.write_report({str(tmp_path)!r}, [s])\n"
            "print(sorted(m for m in ('matplotlib', 'jax', 'PIL') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["index.html", "x_45.svg"]
