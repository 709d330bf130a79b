"""X-Rite Color iQC / MA-T QC job exports: text, UTF-16 semicolon variant, .xlsx."""

from __future__ import annotations

import datetime as dt
import re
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


# --- real-layout exports (made by the generator) and corrupt workbook internals -------------

#: two panels keep the spectra fit of the generator quick; the pictures make the file ~2 MB
FEW_ROWS = [r for r in samples.qc_job_rows() if r[0] in ("Blue Metallic", "White Pearl")]


def test_real_size_export_with_texture_and_images(tmp_path):
    path = tmp_path / "export.xlsx"
    path.write_bytes(samples.iqc_export_bytes(rows=FEW_ROWS))
    assert path.stat().st_size > 1.5e6  # the embedded pictures, as in real exports
    notes = []
    ms = by_key(read(path, on_note=notes.append))
    assert notes == []
    m = ms[("Blue Metallic", 45.0)]
    assert np.median(m.spectral_delta_e00) < 0.1
    expected = [r for r in samples.texture_rows() if r[0] == "Blue Metallic"]
    grades = [r[3] for r in expected if r[2] == "45as-15"]
    assert m.texture["45as-15"]["sparkle_grade"] == pytest.approx(np.mean(grades), abs=1e-12)
    assert set(m.texture["15as-15"]) == {"sparkle_grade", "sparkle_intensity", "sparkle_area",
                                         "graininess"}
    assert "graininess" not in m.texture["75as-15"]
    assert ms[("Blue Metallic", 15.0)].texture == m.texture


def test_empty_spectral_sheet_and_unmeasured_texture_are_not_errors(tmp_path):
    path = tmp_path / "colorimetric.xlsx"
    path.write_bytes(samples.iqc_export_bytes(rows=FEW_ROWS, empty_spectral=True,
                                              texture_values=False, images=1,
                                              image_size=(40, 30)))
    notes = []
    ms = read(path, on_note=notes.append)
    assert len(ms) == 4 and all(m.spectral_delta_e00 is None and m.texture == {} for m in ms)
    assert notes == [f"{path} [Spectral Data!A1]: sheet is empty; no spectra found, the reported "
                     "colour data is fitted"]
    with pytest.raises(InputError, match=r"\[Spectral Data!A1\]: no spectra"):
        read(path, "spectral")


def _zip_edit(data: bytes, member: str, edit) -> bytes:
    import io
    import zipfile

    out = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(data)) as src, zipfile.ZipFile(out, "w") as dst:
        for info in src.infolist():
            content = src.read(info.filename)
            dst.writestr(info.filename, edit(content) if info.filename == member else content)
    return out.getvalue()


SHEET, BOOK, STYLES = "xl/worksheets/sheet1.xml", "xl/workbook.xml", "xl/styles.xml"
CORRUPT = {
    "garbage sheet XML": (SHEET, lambda c: b"\x00garbage<<", "[Color Data]: corrupt"),
    "truncated sheet XML": (SHEET, lambda c: c[: len(c) // 2], "[Color Data]: corrupt"),
    "garbage workbook XML": (BOOK, lambda c: b"<workbook><sheets><sheet", "[workbook]: not a"),
    "garbage styles XML": (STYLES, lambda c: b"not xml <", "[workbook]: not a readable"),
    "bad cell reference": (SHEET, lambda c: c.replace(b'r="D5"', b'r="5D!"', 1),
                           "[Color Data]: corrupt"),
    "text in a numeric cell": (SHEET, lambda c: re.sub(rb'(<c r="D5"[^>]*>)<v>[^<]*</v>',
                                                       rb"\1<v>abc</v>", c, count=1),
                               "[Color Data]: corrupt .xlsx workbook (Parse float error"),
    "shared string index out of range": (
        SHEET, lambda c: re.sub(rb'<c r="A5" t="inlineStr"><is><t>P1</t></is></c>',
                                rb'<c r="A5" t="s"><v>99999</v></c>', c),
        "[Color Data]: corrupt .xlsx workbook (Cell string index not found"),
}


def corrupt_workbooks(tmp_path) -> dict[str, tuple]:
    """name -> (path, expected message part) of every corrupt-internals class."""
    good = make_workbook(tmp_path / "good.xlsx", good_rows()).read_bytes()
    out = {}
    for k, (name, (member, edit, expected)) in enumerate(CORRUPT.items()):
        path = tmp_path / f"corrupt{k}.xlsx"
        data = _zip_edit(good, member, edit)
        assert data != good, name
        path.write_bytes(data)
        out[name] = (path, expected)
    path = tmp_path / "truncated.xlsx"
    path.write_bytes(good[: len(good) // 2])
    out["truncated zip"] = (path, "[workbook]: not a readable .xlsx workbook")
    return out


def test_corrupt_workbook_internals_are_input_errors(tmp_path):
    for name, (path, expected) in corrupt_workbooks(tmp_path).items():
        with pytest.raises(InputError) as err:
            read(path)
        assert str(err.value).startswith(f"{path} {expected}"), (name, str(err.value))
