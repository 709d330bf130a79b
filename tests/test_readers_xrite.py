"""X-Rite Color iQC / MA-T QC job exports: text, UTF-16 semicolon variant, .xlsx."""

from __future__ import annotations

import datetime as dt
from importlib import resources

import numpy as np
import openpyxl
import pytest

from gonio_fit.io.errors import InputError
from gonio_fit.io.readers import read
from gonio_fit.testing import samples


def bundled(name: str):
    return resources.files("gonio_fit.data").joinpath(name)


def by_key(ms):
    return {(m.name, m.illumination_deg): m for m in ms}


def test_text_export_with_preamble_and_two_illuminations():
    ms = read(bundled("sample_panels_iqc.csv"))
    assert len(ms) == 2 * len(samples.PANELS)
    m = by_key(ms)[("Blue Metallic", 15.0)]
    np.testing.assert_array_equal(m.aspecular_deg, list(samples.ANGLES_15_DEG) * 3)
    np.testing.assert_array_equal(m.replicate, [1] * 6 + [2] * 6 + [3] * 6)
    assert m.timestamps[0] == "2026-03-02 09:00:00"
    assert m.metadata["qc_job"] == "Sample panels"
    assert m.metadata["illuminant_observer"] == "D65/10"
    assert (m.illuminant, m.observer) == ("D65", "10")
    expected = [r.lab for r in samples.readings_15() if r.name == "Blue Metallic"]
    np.testing.assert_array_equal(m.lab, expected)


def test_semicolon_decimal_comma_utf16_variant_reads_identically():
    a = read(bundled("sample_panels_iqc.csv"))
    b = read(bundled("sample_panels_iqc_semicolon.csv"))
    for x, y in zip(a, b, strict=True):
        assert (x.name, x.illumination_deg) == (y.name, y.illumination_deg)
        np.testing.assert_array_equal(x.lab, y.lab)
        assert x.source_rows == y.source_rows


def test_xlsx_color_and_spectral_sheets():
    ms = read(bundled("sample_panels_iqc.xlsx"))
    text = by_key(read(bundled("sample_panels_iqc.csv")))
    for m in ms:
        t = text[(m.name, m.illumination_deg)]
        np.testing.assert_array_equal(m.lab, t.lab)
        assert m.timestamps == t.timestamps
        assert m.source_rows[0].startswith("Color Data!row ")
        # Every reading has a spectrum; smooth spectra reproduce the Lab closely.
        assert np.all(np.isfinite(m.spectral_delta_e00))
        assert np.median(m.spectral_delta_e00) < 0.1
        assert m.metadata["spectral_conditions"] == "D65/10"


def test_xlsx_forced_spectral_uses_the_spectra():
    ms = by_key(read(bundled("sample_panels_iqc.xlsx"), "spectral"))
    reported = by_key(read(bundled("sample_panels_iqc.csv")))
    m = ms[("White Pearl", 45.0)]
    diff = np.abs(m.lab - reported[("White Pearl", 45.0)].lab)
    assert 0 < diff.max() < 0.5  # computed from spectra, not copied
    assert m.spectral_delta_e00 is None


def make_workbook(path, rows, sheet="Color Data"):
    wb = openpyxl.Workbook()
    ws = wb.active
    ws.title = sheet
    ws.append(["QC JOB:", "job 7"])
    ws.append(["ILLUMINANT/OBSERVER:", "D65/10"])
    ws.append(["Name", "Date/Time", "Geometry", "L* (D65/10)", "a* (D65/10)", "b* (D65/10)"])
    for r in rows:
        ws.append(r)
    wb.save(path)
    return path


def good_rows(name="P1"):
    when = dt.datetime(2026, 1, 5, 10, 0)
    return [[name, when, g, 50.0 - k, 1.5, -2.0] for k, g in enumerate(["45as15", "45as45",
                                                                          "45as110"])]


@pytest.mark.parametrize(
    ("row", "col", "value", "expected"),
    [
        (1, 4, "n/a", "[Color Data!E5]: not a number ('n/a')"),
        (2, 2, "45as999x", "[Color Data!C6]: unknown geometry '45as999x'"),
        (0, 3, "61,5", "[Color Data!D4]: ambiguous number '61,5'"),
    ],
)
def test_xlsx_bad_cell_is_named_by_sheet_and_cell(tmp_path, row, col, value, expected):
    rows = good_rows()
    rows[row][col] = value
    path = make_workbook(tmp_path / "job.xlsx", rows)
    with pytest.raises(InputError) as err:
        read(path)
    assert str(err.value).startswith(f"{path} {expected}")


def test_xlsx_generic_sheet_and_preamble(tmp_path):
    path = make_workbook(tmp_path / "job.xlsx", good_rows(), sheet="Sheet1")
    (m,) = read(path)
    assert m.metadata["qc_job"] == "job 7"
    assert m.timestamps[0] == "2026-01-05 10:00:00"
    assert m.location == {"file": str(path), "where": "Sheet1!C4"}


def test_forced_xrite_needs_geometry(tmp_path):
    path = tmp_path / "x.csv"
    path.write_text("sample,angle,L*,a*,b*\nP1,15,1,2,3\n")
    with pytest.raises(InputError, match="--format xrite: no Geometry column"):
        read(path, "xrite")
