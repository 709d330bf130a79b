"""``gonio predict`` through the real process: JSON round trip and bad input."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest

from gonio_fit.io import document
from gonio_fit.measured import measured_curve, predict
from gonio_fit.testing import samples as panels


def _measured(panel) -> document.Sample:
    rs = [r for r in panels.readings() if r.name == panel.name and r.aspecular_deg >= 0]
    face, flop = panel.lab(np.array([0.0, 110.0]))
    channels = {c: document.ChannelFit(face=float(face[k]), flop=float(flop[k]),
                                       theta_c_deg=110.0, A=0.0, B=0.0, C=0.0, rss=0.0,
                                       status="ok")
                for k, c in enumerate(document.CHANNELS)}
    return document.Sample(
        name=panel.name, source="test", illumination_deg=45.0, illuminant="D65", observer="10",
        angles_deg=tuple(r.aspecular_deg for r in rs), lab=tuple(r.lab for r in rs),
        excluded_angles_deg=(), clamp="per-channel", channels=channels, fit_rms_delta_e00=None,
        extra={"kind": "measured"})


@pytest.fixture(scope="module")
def doc(tmp_path_factory):
    measured = [_measured(p) for p in panels.PANELS[:2]]
    design = dataclasses.replace(measured[0], name="A Design", illumination_deg=None,
                                 extra={"kind": "designed"})
    path = tmp_path_factory.mktemp("predict") / "doc.json"
    document.save(path, [*measured, design])
    return path, [*measured, design]


def gonio(*args):
    return subprocess.run([sys.executable, "-m", "gonio_fit.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=300)


def test_json_round_trip(doc):
    path, samples = doc
    out = gonio("predict", path, "--angles", "20,30,35", "--json")
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout)
    assert (got["schema"], got["version"]) == ("gonio-fit.prediction", 1)
    rows = got["samples"]
    assert [r["name"] for r in rows] == [s.name for s in samples]
    assert [r["model"] for r in rows] == ["measured", "measured", "clamped"]
    assert [r["illumination_deg"] for r in rows] == [45.0, 45.0, None]
    angles = np.array([20.0, 30.0, 35.0])
    for r, s in zip(rows, samples, strict=True):
        assert r["angles_deg"] == angles.tolist()
        want = measured_curve(s)(angles) if r["model"] == "measured" else s.evaluate(angles)
        # JSON floats round-trip exactly.
        np.testing.assert_array_equal(np.array(r["lab"]), want)


def test_sexp_model_in_process(doc):
    _, samples = doc
    (m1, lab1), (m2, _) = predict(samples[:2], [20.0, 60.0], "sexp")
    assert (m1, m2) == ("sexp", "sexp")
    assert np.isfinite(lab1).all() and lab1.shape == (2, 3)
    # The stretched exponential is close to a smooth panel curve between the readings.
    truth = panels.PANELS[0].lab(np.array([20.0, 60.0]))
    assert np.abs(lab1 - truth).max() < 3.0


@pytest.mark.parametrize("args, where", [
    (["--angles", "20,abc"], "--angles: cannot read 'abc'"),
    (["--angles", "20", "--model", "measured"], "[samples]: sample 'A Design' is a design"),
])
def test_bad_input_is_one_line_and_exit_2(doc, args, where):
    path, _ = doc
    out = gonio("predict", path, *args)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and where in lines[0], out.stderr
    assert "Traceback" not in out.stderr and out.stdout == ""


def test_angles_are_read_in_0_180():
    from gonio_fit.cli.predict import parse_angles

    assert parse_angles("20, 30,35.5") == [20.0, 30.0, 35.5]
    for bad in ("20,190", "-5", "nan", "20,,30", ""):
        with pytest.raises(ValueError, match="--angles"):
            parse_angles(bad)


def test_bad_document_names_file_and_key(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"schema": "gonio-fit.control-points", "version": 1,
                               "samples": [{"name": "x"}]}))
    out = gonio("predict", bad, "--angles", "20")
    assert out.returncode == 2
    assert out.stderr.strip() == f"gonio: error: {bad} [samples[0].source]: missing key 'source'"
