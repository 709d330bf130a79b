"""The batched pipeline: one fit call, replicates, negative angles, errors, CIEDE2000."""

from __future__ import annotations

import importlib
from importlib import resources

import colour
import numpy as np
import pytest

import gonio_fit
from gonio_fit import pipeline
from gonio_fit.io.errors import InputError

IQC = resources.files("gonio_fit.data").joinpath("sample_panels_iqc.csv")
LONG = resources.files("gonio_fit.data").joinpath("sample_panels_long.csv")


def test_delta_e00_matches_colour_science():
    rng = np.random.default_rng(7)
    a = rng.uniform([0, -90, -90], [140, 90, 90], (5000, 3))
    b = a + rng.normal(0, 4, a.shape)
    b[:50] = a[:50]
    a[50:100, 1:] = 0.0
    np.testing.assert_allclose(pipeline.delta_e00(a, b), colour.delta_E(a, b, method="CIE 2000"),
                               rtol=1e-12, atol=1e-12)


def test_one_batched_fit_call_equals_per_sample_fits(monkeypatch):
    calls = []
    fit_module = importlib.import_module("gonio_fit.fit")
    real = fit_module.fit

    def counting(*args, **kwargs):
        calls.append(np.shape(args[1]))
        return real(*args, **kwargs)

    monkeypatch.setattr(fit_module, "fit", counting)
    samples = pipeline.fit_paths([IQC, LONG])
    assert len(calls) == 1 and calls[0][0] == len(samples) == 21
    grid = np.linspace(0, 120, 25)
    for s in samples[::3]:
        one = real(np.array(s.angles_deg), np.array(s.lab).T)
        np.testing.assert_allclose([s.channels[c].rss for c in "Lab"], one.rss, rtol=1e-9)
        # In flat RSS valleys theta_c is determined to ~1e-7 only; the curves agree.
        single = np.stack([np.asarray(gonio_fit.evaluate(grid, one.face[k], one.flop[k],
                                                         one.theta_c_deg[k])) for k in range(3)],
                          axis=-1)
        np.testing.assert_allclose(s.evaluate(grid), single, atol=1e-6)
        for k, c in enumerate("Lab"):
            tc = s.channels[c].theta_c_deg
            at_data_angle = np.min(np.abs(np.array(s.angles_deg) - tc)) < 1e-9
            # (a clamp exactly at the second data angle may read ok or non_unique)
            assert s.channels[c].status == one.status[k] or at_data_angle
        de = colour.delta_E(np.array(s.lab), s.evaluate(np.array(s.angles_deg)),
                            method="CIE 2000")
        assert s.fit_rms_delta_e00 == pytest.approx(np.sqrt(np.mean(de**2)), rel=1e-10)


def test_replicates_negative_angles_and_metadata():
    samples = {(s.name, s.illumination_deg): s for s in pipeline.fit_paths([IQC])}
    s = samples[("Blue Metallic", 45.0)]
    assert s.angles_deg == (15.0, 25.0, 45.0, 75.0, 110.0) * 3
    assert s.excluded_angles_deg == (-15.0, -15.0, -15.0)
    assert len(s.extra["excluded_lab"]) == 3
    assert s.extra["replicate"] == [1] * 5 + [2] * 5 + [3] * 5
    assert s.extra["timestamps"][0] == "2026-03-02 09:00:00"
    assert s.extra["source_rows"][0] == "line 7"  # line 6 is 45as-15
    assert s.extra["kind"] == "measured" and s.extra["qc_job"] == "Sample panels"
    assert (s.illuminant, s.observer) == ("D65", "10")
    s15 = samples[("Blue Metallic", 15.0)]
    assert sorted(set(s15.angles_deg)) == [15.0, 45.0, 80.0]
    assert sorted(set(s15.excluded_angles_deg)) == [-45.0, -30.0, -15.0]


def test_fold_fits_negative_angles_at_their_magnitude():
    samples = pipeline.fit_paths([LONG], negative="fold")
    s = samples[0]
    assert s.excluded_angles_deg == ()
    assert s.angles_deg[:6] == (15.0, 15.0, 25.0, 45.0, 75.0, 110.0)
    assert s.extra["measured_angles_deg"][:2] == [-15.0, 15.0]


def test_shared_clamp():
    s = pipeline.fit_paths([LONG], clamp="shared")[0]
    assert s.clamp == "shared"
    assert len({s.channels[c].theta_c_deg for c in "Lab"}) == 1


def test_too_few_usable_angles(tmp_path):
    path = tmp_path / "few.csv"
    path.write_text("sample,geometry,L*,a*,b*\nP1,45as-25,1,2,3\nP1,45as15,1,2,3\n"
                    "P1,45as45,1,2,3\nP2,45as15,1,2,3\nP2,45as45,2,2,3\nP2,45as75,3,2,3\n")
    with pytest.raises(InputError) as err:
        pipeline.fit_paths([path])
    assert str(err.value).startswith(
        f"{path}:2:2: sample 'P1' at 45° illumination has 2 usable distinct angle(s) after "
        "leaving out negative aspecular angles (15, 45)")
    skipped = []
    (s,) = pipeline.fit_paths([path], keep_going=True, on_skip=skipped.append)
    assert s.name == "P2" and len(skipped) == 1 and "'P1'" in skipped[0]
    folded = pipeline.fit_paths([path], negative="fold")
    assert [x.name for x in folded] == ["P1", "P2"]


def test_keep_going_over_files_and_folders(tmp_path):
    (tmp_path / "a.csv").write_bytes(LONG.read_bytes())
    (tmp_path / "b.csv").write_bytes(b"\x00\x01garbage")
    with pytest.raises(InputError, match="binary data"):
        pipeline.fit_paths([tmp_path])
    skipped = []
    samples = pipeline.fit_paths([tmp_path], keep_going=True, on_skip=skipped.append)
    assert len(samples) == 7
    assert skipped == [f"skipped file: {tmp_path / 'b.csv'}:1:1: binary data (NUL byte), not a "
                       "text export; UTF-16 text needs a byte-order mark"]
    with pytest.raises(InputError, match="no export files"):
        pipeline.fit_paths([tmp_path / "a.csv", _empty_dir(tmp_path)])


def _empty_dir(tmp_path):
    d = tmp_path / "empty"
    d.mkdir()
    return d


@pytest.mark.parametrize("preamble", ["", "QC JOB:,j1\nSTANDARD:,s1\n"])
def test_a_batch_fits_and_writes_as_its_measurements(tmp_path, preamble):
    """A reader's batch (flat readings, no measurement made) gives the same samples,
    briefs and document text as its list of measurements, every option."""
    from test_readers_generic import _mixed_plain

    from gonio_fit.io import document
    from gonio_fit.io.readers import generic

    path = tmp_path / "x.csv"
    path.write_text(_mixed_plain(preamble), encoding="utf-8")
    text, options = path.read_text(encoding="utf-8"), generic.Options()
    for fit_options in ({}, {"negative": "fold"}, {"clamp": "shared"}):
        listed = generic.read_plain_long(text, str(path), options)
        batch = generic.read_plain_long(text, str(path), options, batch=True)
        samples, doc = pipeline.fit_document(listed, **fit_options)
        got, got_doc = pipeline.fit_document(batch, **fit_options)
        assert got_doc == doc == document.dumps(samples)
        assert pipeline.briefs(got) == pipeline.briefs(samples)
        batch = generic.read_plain_long(text, str(path), options, batch=True)
        assert pipeline.fit_measurements(batch, **fit_options) == list(samples)
