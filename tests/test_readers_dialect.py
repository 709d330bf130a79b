"""Text dialects: encodings, delimiters, decimal separators; binary and empty input."""

from __future__ import annotations

import numpy as np
import pytest

from gonio_fit.io.errors import InputError
from gonio_fit.io.readers import read

LONG = [
    "sample,geometry,L*,a*,b*",
    "P1,45as15,61.30,-3.13,-27.14",
    "P1,45as25,40.10,-2.50,-28.00",
    "P1,45as45,19.25,-1.90,-28.90",
    "P1,45as75,7.50,-1.50,-29.50",
]
EXPECTED_LAB = np.array([[61.30, -3.13, -27.14], [40.10, -2.50, -28.00],
                         [19.25, -1.90, -28.90], [7.50, -1.50, -29.50]])


def dialect(lines: list[str], delimiter: str, decimal: str) -> str:
    out = []
    for line in lines:
        cells = line.split(",")
        if decimal == ",":
            cells = [c.replace(".", ",") for c in cells]
        out.append(delimiter.join(cells))
    return "\n".join(out) + "\n"


def write(tmp_path, name: str, data: bytes | str):
    path = tmp_path / name
    path.write_bytes(data.encode("utf-8") if isinstance(data, str) else data)
    return path


# (A comma-delimited file cannot carry decimal commas: tested below as an error.)
@pytest.mark.parametrize(("delimiter", "decimal"),
                         [(",", "."), (";", "."), (";", ","), ("\t", "."), ("\t", ",")])
@pytest.mark.parametrize("encoding", ["utf-8", "utf-8-sig", "utf-16", "utf-16-be-bom"])
def test_every_dialect_reads_the_same_numbers(tmp_path, delimiter, decimal, encoding):
    text = dialect(LONG, delimiter, decimal)
    if encoding == "utf-16-be-bom":
        data = b"\xfe\xff" + text.encode("utf-16-be")
    else:
        data = text.encode(encoding)  # utf-16 writes a BOM; utf-8-sig writes one
    (m,) = read(write(tmp_path, "x.csv", data))
    np.testing.assert_array_equal(m.lab, EXPECTED_LAB)
    np.testing.assert_array_equal(m.aspecular_deg, [15, 25, 45, 75])
    assert m.illumination_deg == 45.0


def test_crlf_and_blank_lines_keep_line_numbers(tmp_path):
    text = "\r\n".join([LONG[0], "", LONG[1], LONG[2], "", LONG[3], "P1,45as75,x,1,1"]) + "\r\n"
    with pytest.raises(InputError) as err:
        read(write(tmp_path, "x.csv", text))
    assert str(err.value).startswith(f"{tmp_path / 'x.csv'}:7:3:")


def test_comma_file_with_quoted_decimal_comma_is_ambiguous(tmp_path):
    lines = LONG[:3] + ['P1,45as45,"19,25",-1.90,-28.90']
    with pytest.raises(InputError) as err:
        read(write(tmp_path, "x.csv", "\n".join(lines)))
    assert str(err.value).startswith(f"{tmp_path / 'x.csv'}:4:3: ambiguous number '19,25'")


def test_mixed_decimal_separators_are_an_error_not_a_guess(tmp_path):
    text = dialect(LONG, ";", ",").replace("7,50", "7.50")
    with pytest.raises(InputError) as err:
        read(write(tmp_path, "x.csv", text))
    msg = str(err.value)
    assert msg.startswith(f"{tmp_path / 'x.csv'}:5:3: ambiguous number '7.50'")
    assert "line 2 field 3" in msg


def test_comma_decimal_mistaken_for_delimiter_is_a_long_row(tmp_path):
    lines = LONG[:2] + ["P1,45as25,40,10,-2.50,-28.00"]
    with pytest.raises(InputError) as err:
        read(write(tmp_path, "x.csv", "\n".join(lines)))
    assert str(err.value).startswith(f"{tmp_path / 'x.csv'}:3:6: row has 6 fields")


def test_ambiguous_delimiter(tmp_path):
    # Reads as a header under both ';' and tab.
    text = "sample;geometry;L*;a*;b*\tsample\tgeometry\tL*\ta*\tb*\nP1;45as15;1;2;3\t\n"
    with pytest.raises(InputError) as err:
        read(write(tmp_path, "x.csv", text))
    assert "ambiguous delimiter" in str(err.value)
    assert str(err.value).startswith(f"{tmp_path / 'x.csv'}:1:1:")


@pytest.mark.parametrize("content", [b"", b"\n\n  \r\n", b"\xef\xbb\xbf", b"\xff\xfe"])
def test_empty_files(tmp_path, content):
    path = write(tmp_path, "empty.csv", content)
    with pytest.raises(InputError) as err:
        read(path)
    assert str(err.value) == f"{path}:1:1: empty file"


def test_binary_garbage_nul(tmp_path):
    path = write(tmp_path, "x.csv", b"sample,geometry\nab\x00cd")
    with pytest.raises(InputError) as err:
        read(path)
    assert str(err.value).startswith(f"{path}:2:3: binary data (NUL byte)")


def test_binary_garbage_not_utf8(tmp_path):
    rng = np.random.default_rng(3)
    junk = bytes(rng.integers(128, 256, 64, dtype=np.uint8))
    path = write(tmp_path, "x.csv", b"sample,geometry,L*,a*,b*\r\n" + junk)
    with pytest.raises(InputError) as err:
        read(path)
    assert str(err.value).startswith(f"{path}:2:1: not UTF-8 text")


def test_binary_control_characters(tmp_path):
    path = write(tmp_path, "x.csv", "sample,geometry\nok,\x07bell\n")
    with pytest.raises(InputError) as err:
        read(path)
    assert str(err.value).startswith(f"{path}:2:4: binary data (control character")


def test_legacy_xls_and_corrupt_xlsx(tmp_path):
    xls = write(tmp_path, "old.xls", b"\xd0\xcf\x11\xe0\xa1\xb1\x1a\xe1" + b"\x00" * 64)
    with pytest.raises(InputError, match="legacy Excel"):
        read(xls)
    bad = write(tmp_path, "bad.xlsx", b"PK\x03\x04" + b"garbage" * 10)
    with pytest.raises(InputError, match="not a readable .xlsx"):
        read(bad)


def test_no_header_found(tmp_path):
    path = write(tmp_path, "x.csv", "just,some,text,here\n1,2,3,4\n")
    with pytest.raises(InputError) as err:
        read(path)
    assert str(err.value).startswith(f"{path}:1:1: no header row")


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(InputError, match="cannot read"):
        read(tmp_path / "nope.csv")
    with pytest.raises(InputError, match="is a directory"):
        read(tmp_path)
