"""Generic long and wide CSV: header synonyms, grouping, replicates, every bad-input class."""

from __future__ import annotations

import numpy as np
import pytest

from gonio_fit.io.errors import InputError
from gonio_fit.io.readers import read


def write(tmp_path, text: str, name: str = "x.csv"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def fails(tmp_path, text: str) -> str:
    path = write(tmp_path, text)
    with pytest.raises(InputError) as err:
        read(path)
    msg = str(err.value)
    assert "\n" not in msg
    return msg.replace(str(path), "F")


def test_long_synonyms_and_free_column_order(tmp_path):
    text = ("b*,Angle,L,name,a\n"
            "-27,15,61,P1,-3\n-28,45,19,P1,-2\n-29,110,4,P1,-1\n1,15,50,P2,2\n2,45,40,P2,3\n"
            "3,75,30,P2,4\n")
    a, b = read(write(tmp_path, text))
    assert (a.name, b.name) == ("P1", "P2")
    assert a.illumination_deg is None
    np.testing.assert_array_equal(a.aspecular_deg, [15, 45, 110])
    np.testing.assert_array_equal(a.lab, [[61, -3, -27], [19, -2, -28], [4, -1, -29]])
    assert a.source_rows == ("line 2", "line 3", "line 4")
    assert a.illuminant == "D65" and a.observer == "10"


def test_replicates_by_order_of_appearance_and_by_column(tmp_path):
    rows = "".join(f"P1,45as{a},{50 - a / 10 + r},1,2\n" for r in range(2) for a in (15, 45, 75))
    (m,) = read(write(tmp_path, "name,geometry,L*,a*,b*\n" + rows))
    np.testing.assert_array_equal(m.replicate, [1, 1, 1, 2, 2, 2])
    rows = "".join(f"P1,{r + 1},{a},{50 + r},1,2\n" for r in (2, 0) for a in (15, 45, 75))
    (m,) = read(write(tmp_path, "sample,replicate,aspecular_deg,L*,a*,b*\n" + rows))
    np.testing.assert_array_equal(m.replicate, [3, 3, 3, 1, 1, 1])
    dup = "sample,replicate,aspecular_deg,L*,a*,b*\nP1,1,15,1,1,1\nP1,1,15,2,2,2\n"
    assert fails(tmp_path, dup).startswith("F:3:2: duplicate reading")


def test_several_illuminations_give_separate_measurements(tmp_path):
    rows = "".join(f"P1,{g},{i},1,2\n" for i, g in enumerate(
        ["45as15", "45as45", "45as110", "15as-15", "15as15", "15as45", "15as80"]))
    a, b = read(write(tmp_path, "name,geometry,L*,a*,b*\n" + rows))
    assert (a.illumination_deg, b.illumination_deg) == (45.0, 15.0)
    np.testing.assert_array_equal(b.aspecular_deg, [-15, 15, 45, 80])


def test_wide_layout(tmp_path):
    text = ("sample,L*15,a*15,b*15,L*45,a*45,b*45,L-15,a-15,b-15,L110,a110,b110\n"
            "P1,61,-3,-27,19,-2,-28,41,-3,-27,4,-1,-29\n"
            "P1,62,-3,-27,20,-2,-28,42,-3,-27,5,-1,-29\n")
    (m,) = read(write(tmp_path, text))
    np.testing.assert_array_equal(m.aspecular_deg, [-15, 15, 45, 110] * 2)
    np.testing.assert_array_equal(m.replicate, [1] * 4 + [2] * 4)
    np.testing.assert_array_equal(m.lab[:4, 0], [41, 61, 19, 4])
    assert m.metadata["layout"] == "wide"


def test_wide_with_geometry_in_header(tmp_path):
    text = "name,L*45as15,a*45as15,b*45as15,L*45as45,a*45as45,b*45as45,L*45as75,a*45as75,b*45as75\n"
    (m,) = read(write(tmp_path, text + "P1,1,2,3,4,5,6,7,8,9\n"))
    assert m.illumination_deg == 45.0
    np.testing.assert_array_equal(m.lab, [[1, 2, 3], [4, 5, 6], [7, 8, 9]])


HEADER = "sample,geometry,L*,a*,b*\n"


@pytest.mark.parametrize(("text", "expected"), [
    # missing columns
    ("sample,geometry,L*,a*\nP1,45as15,1,2\n", "F:1:1: missing column: b*"),
    ("geometry,L*,a*,b*\n45as15,1,2,3\n", "F:1:1: missing column: sample name"),
    ("sample,L*,a*,b*\nP1,1,2,3\n", "F:1:1: missing column: geometry"),
    ("sample,L15,a15,b15,L45,a45\nP1,1,2,3,4,5\n", "F:1:1: missing column: b*45"),
    # non-numeric cells, NaN, empty cells
    (HEADER + "P1,45as15,1,2,3\nP1,45as45,1,abc,3\n", "F:3:4: non-numeric value 'abc'"),
    (HEADER + "P1,45as15,NaN,2,3\n", "F:2:3: not a number ('NaN')"),
    (HEADER + "P1,45as15,1,inf,3\n", "F:2:4: not a number ('inf')"),
    (HEADER + "P1,45as15,1,,3\n", "F:2:4: empty cell in column 'a*'"),
    # unknown geometry strings
    (HEADER + "P1,45as15,1,2,3\nP1,d/8,1,2,3\n", "F:3:2: unknown geometry 'd/8'"),
    (HEADER + "P1,45x15,1,2,3\n", "F:2:2: unknown geometry '45x15'"),
    # angles outside [-90, 180]
    (HEADER + "P1,45as15,1,2,3\nP1,45as190,1,2,3\n", "F:3:2: aspecular angle 190° outside"),
    ("sample,angle,L*,a*,b*\nP1,-95,1,2,3\n", "F:2:2: aspecular angle -95° outside"),
    (HEADER + "P1,95as15,1,2,3\n", "F:2:2: illumination angle 95° outside [0, 90]"),
    # short rows
    (HEADER + "P1,45as15,1,2,3\nP1,45as45,1\n", "F:3:4: short row: 3 field(s)"),
    # a second column for one role; two equally explicit headers for one channel
    ("sample,sample,geometry,L*,a*,b*\nP1,P1,45as15,1,2,3\n", "F:1:2: second column for name"),
    ("sample,geometry,L*,a*,b*,L*\nP1,45as15,1,2,3,1\n",
     "F:1:6: two columns could be L*: 'L*' (field 3) and 'L*' (field 6)"),
    ("sample,geometry,L,a,b,R,G,B\nP1,45as15,1,2,3,4,5,6\n",
     "F:1:8: two columns could be b*: 'b' (field 5) and 'B' (field 8)"),
    # numbers that overflow, or are far outside any colour
    (HEADER + "P1,45as15,1e5000,2,3\n", "F:2:3: number '1e5000' in column 'L*' is out of range"),
    (HEADER + "P1,45as15,1," + "9" * 400 + ",3\n", "F:2:4: number '9999"),
    ("sample,angle,L*,a*,b*\nP1,1e400,1,2,3\n", "F:2:2: number '1e400' in column 'angle'"),
    (HEADER + "P1,45as" + "9" * 400 + ",1,2,3\n", "F:2:2: unknown geometry '45as999999"),
    (HEADER + "P1,45as15,1,2,1e20\n", "F:2:5: b* = 1e+20 is outside the CIELAB range"),
    # a header with no rows; an over-long field
    (HEADER, "F:1:1: no data rows below the header"),
    (HEADER + "P1,45as15,1,2,3\nP1," + "x" * 200_000 + ",1,2,3\n",
     "F:3:1: malformed delimited text: field larger than field limit"),
    # inconsistent angle information
    ("sample,geometry,angle,L*,a*,b*\nP1,45as15,25,1,2,3\n", "F:2:3: aspecular angle 25"),
    # other bad cells
    (HEADER + ",45as15,1,2,3\n", "F:2:1: empty sample name"),
    ("sample,rep,angle,L*,a*,b*\nP1,1.5,15,1,2,3\n", "F:2:2: replicate index 1.5"),
    ("sample,geometry,L* (D65/10),a* (D50/2),b*\nP1,45as15,1,2,3\n",
     "F:1:4: illuminant/observer D50/2 disagrees"),
    ("sample,geometry,L* (Z99),a*,b*\nP1,45as15,1,2,3\n", "F:1:3: unknown illuminant/observer"),
])
def test_bad_input_names_file_line_and_field(tmp_path, text, expected):
    assert fails(tmp_path, text).startswith(expected)


def test_extra_columns_are_metadata_and_the_explicit_channel_wins(tmp_path):
    text = ("sample,geometry,L*,a*,b*,R,G,B,dE,Comment,Batch\n"
            + "".join(f"P1,45as{a},{60 - a / 3},1,2,10,20,30,0.4,ok {a},B-7\n"
                      for a in (15, 45, 110)))
    notes = []
    (m,) = read(write(tmp_path, text), on_note=notes.append)
    np.testing.assert_array_equal(m.lab[:, 2], [2, 2, 2])
    assert m.columns["B"] == ("30", "30", "30")
    assert m.columns["Comment"] == ("ok 15", "ok 45", "ok 110")
    assert set(m.columns) == {"R", "G", "B", "dE", "Comment", "Batch"}
    assert len(notes) == 1 and "column 'B' kept as metadata; 'b*' is the b* channel" in notes[0]
    assert notes[0].startswith(str(tmp_path / "x.csv") + ":1:8")


def test_byk_texture_columns(tmp_path):
    text = ("sample,geometry,L*,a*,b*,Si15,Sa15,Si45,Sa45,Si75,Sa75,G\n"
            "P1,45as15,60,1,2,8,20,4,10,2,5,3.5\nP1,45as45,30,1,2,,,,,,,\n"
            "P1,45as110,10,1,2,8.4,21,4,10,2,5,3.7\n")
    (m,) = read(write(tmp_path, text))
    assert m.texture["15"] == {"sparkle_intensity": 8.2, "sparkle_area": 20.5}
    assert m.texture["75"] == {"sparkle_intensity": 2.0, "sparkle_area": 5.0}
    assert m.texture["all"] == {"graininess": 3.6}
    assert m.columns == {}


def test_first_error_in_file_order_is_reported(tmp_path):
    text = HEADER + "P1,45as15,1,2,3\nP2,45as15,1,x,3\nP1,bad,1,2,3\n"
    assert fails(tmp_path, text).startswith("F:3:4:")


def test_keep_going_skips_only_the_bad_sample(tmp_path):
    text = (HEADER + "".join(f"P1,45as{a},1,2,3\n" for a in (15, 45, 75))
            + "P2,45as15,1,2,3\nP2,45as45,oops,2,3\n"
            + "".join(f"P3,45as{a},1,2,3\n" for a in (15, 45, 75)))
    path = write(tmp_path, text)
    skipped = []
    ms = read(path, keep_going=True, on_skip=skipped.append)
    assert [m.name for m in ms] == ["P1", "P3"]
    assert len(skipped) == 1
    assert skipped[0].startswith(f"skipped sample 'P2': {path}:6:3: non-numeric value 'oops'")


def test_forced_format_mismatch(tmp_path):
    path = write(tmp_path, HEADER + "P1,45as15,1,2,3\n")
    with pytest.raises(InputError, match="--format wide: no columns like L15"):
        read(path, "wide")
    with pytest.raises(InputError, match="unknown format"):
        read(path, "csv")


def test_an_illuminant_the_colour_path_does_not_know_is_refused_at_its_header(tmp_path):
    path = tmp_path / "d93.csv"
    path.write_text("sample,aspecular,L* (D93/10),a* (D93/10),b* (D93/10)\n"
                    "x,15,50,1,2\nx,45,40,1,2\nx,110,30,1,2\n", encoding="utf-8")
    with pytest.raises(InputError, match=r"d93\.csv:1:3: unknown illuminant/observer"):
        read(path)


# ------------------------------------------------- the column-wise path of plain long CSVs

def _both_paths(path):
    """(plain path's measurements or None, table path's) of one text file."""
    from gonio_fit.io.readers import dialect, generic
    from gonio_fit.io.readers.columns import is_header

    text, encoding = dialect.decode(path.read_bytes(), str(path))
    options = generic.Options()
    plain = generic.read_plain_long(text, str(path), options, encoding=encoding)
    table = generic.read_table(dialect.split_table(text, str(path), is_header), options)
    return plain, table


def assert_same_measurements(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        for field in ("name", "source", "illumination_deg", "illuminant", "observer",
                      "timestamps", "source_rows", "location", "metadata", "texture",
                      "columns", "spectral_delta_e00"):
            assert getattr(x, field) == getattr(y, field), field
        for field in ("aspecular_deg", "lab", "replicate"):
            u, v = getattr(x, field), getattr(y, field)
            assert u.dtype == v.dtype and u.shape == v.shape, field
            np.testing.assert_array_equal(u, v)
            np.testing.assert_array_equal(np.signbit(u), np.signbit(v))


def _generated(tmp_path):
    """The bundled long and X-Rite text exports and the benches' generated CSVs."""
    from importlib import resources

    from gonio_fit.bench.latency import big_csv

    data = resources.files("gonio_fit.data")
    paths = []
    for name in ("sample_panels_long.csv", "sample_panels_iqc.csv"):
        paths.append(tmp_path / name)
        paths[-1].write_bytes(data.joinpath(name).read_bytes())
    paths.append(big_csv(tmp_path / "latency.csv", 300))
    # `gonio bench import`'s layout (its generator imports the uncertainty package: JAX)
    rng = np.random.default_rng(5)
    angles = np.linspace(15.0, 110.0, 7)
    paths.append(write(tmp_path, "sample,geometry,L*,a*,b*\n" + "".join(
        f"S{s:06d},45as{a:g},{L:.2f},{A:.2f},{B:.2f}\n" for s in range(300) for a in angles
        for L, A, B in [rng.uniform(-60, 110, 3)]), "import.csv"))
    crlf = tmp_path / "crlf.csv"
    crlf.write_bytes(paths[0].read_bytes().replace(b"\n", b"\r\n"))
    return [*paths, crlf]


def test_plain_path_reads_what_the_table_path_reads(tmp_path):
    for path in _generated(tmp_path):
        plain, table = _both_paths(path)
        assert plain is not None, path
        assert_same_measurements(plain, table)


def test_read_takes_the_plain_path_from_its_size_on(tmp_path, monkeypatch):
    from gonio_fit.bench.latency import big_csv
    from gonio_fit.io.readers import generic

    path = big_csv(tmp_path / "latency.csv", 300)
    taken = []
    real = generic.read_plain_long
    monkeypatch.setattr(generic, "read_plain_long",
                        lambda *a, **k: taken.append(a[1]) or real(*a, **k))
    monkeypatch.setattr(generic, "PLAIN_MIN_BYTES", path.stat().st_size + 1)
    small = read(path)
    assert taken == []
    monkeypatch.setattr(generic, "PLAIN_MIN_BYTES", path.stat().st_size)
    assert_same_measurements(read(path), small)
    assert taken == [str(path)]


PLAIN = "sample,replicate,geometry,aspecular_deg,L*,a*,b*\n" + "".join(
    f"P{s},1,45as{a},{a},{60 - a / 4 + s:.2f},{-3 + a / 50:.2f},{8 - a / 30:.2f}\n"
    for s in range(3) for a in (15, 25, 45, 75, 110))


@pytest.mark.parametrize("change", [
    ("P1,1,45as45,45,", "P1,1,45as45,45,x"),  # a bad cell
    ("P1,1,45as45,45,", "P1,1,45as45,45,NaN"),  # NaN
    ("P2,1,45as75,75,", "P2,1,45as75,75,,"),  # an extra field
    ("P0,1,45as25,25,", "P0,1,45as25,25,1e400"),  # overflow
    ("P0,1,45as25,25,", "P0,1,45as25,25,2000"),  # outside the CIELAB range
    ("P1,1,45as45,45,", "P1,1,45as45,40,"),  # angle and geometry disagree
    ("P1,1,45as45,45,", "P1,1,45as190,190,"),  # an aspecular angle outside the range
    ("P1,1,45as45,45,", "P1,1,d/8,45,"),  # not a geometry
    ("P1,1,45as45,45,", "P1,1.5,45as45,45,"),  # a replicate index
    ("P1,1,45as45,45,", "P1,1,45as15,15,"),  # a duplicate reading
    ("P1,1,45as45,45,", ",1,45as45,45,"),  # an empty name
    ("P2,1,45as15,15,", "\nP2,1,45as15,15,"),  # a blank line
    ("P2,1,45as15,15,", '"P2",1,45as15,15,'),  # quotes
    ("sample,", "sample,comment,"),  # a column that is no colour data (and rows short)
    ("L*,a*,b*", "L* (D65/10),a* (D50/2),b*"),  # conditions that disagree
])
def test_anything_that_needs_a_look_is_read_and_located_as_before(tmp_path, change,
                                                                  monkeypatch):
    from gonio_fit.io.readers import generic

    old, new = change
    assert old in PLAIN
    path = write(tmp_path, PLAIN.replace(old, new, 1))
    outcomes = []
    for size in (1 << 40, 0):  # the table path alone, then the plain path first
        monkeypatch.setattr(generic, "PLAIN_MIN_BYTES", size)
        try:
            outcomes.append(read(path))
        except InputError as exc:
            outcomes.append(str(exc))
    if isinstance(outcomes[0], str):
        assert outcomes[1] == outcomes[0]
    else:
        assert_same_measurements(outcomes[1], outcomes[0])


def test_a_bad_cell_deep_in_a_big_file_is_located_by_the_real_process(tmp_path):
    import subprocess
    import sys

    from gonio_fit.io.readers import generic

    rows = PLAIN.splitlines(keepends=True)
    body = rows[1:] * (generic.PLAIN_MIN_BYTES // len("".join(rows[1:])) + 2)
    line = len(body) - 3  # 1-based line of body[-5] (the header is line 1)
    body[-5] = body[-5].replace(",1,45as", ",1,45az", 1)
    path = write(tmp_path, rows[0] + "".join(body))
    assert path.stat().st_size >= generic.PLAIN_MIN_BYTES
    out = tmp_path / "out.json"
    done = subprocess.run([sys.executable, "-m", "gonio_fit.cli", "fit", str(path), "-o",
                           str(out)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 2, done.stderr
    geometry = body[-5].split(",")[2]
    assert done.stderr.splitlines() == [
        f"gonio: error: {path}:{line}:3: unknown geometry {geometry!r} (expected "
        "<illumination>as<aspecular>, e.g. 45as15 or 15as-45)"]
    assert not out.exists() and done.stdout == ""


def _big_plain(tmp_path, samples: int = 700, name: str = "big.csv", edit=None):
    """A plain long CSV of PLAIN_MIN_BYTES or more (a preamble line, replicate runs of
    varying length; ``edit(rows)`` changes its data rows first)."""
    from gonio_fit.io.readers import generic

    rng = np.random.default_rng(7)
    rows = [f"S{s:05d},45as{a:g},{L:.3f},{A:.3f},{B:.3f}\n" for s in range(samples)
            for _ in range(1 + s % 3) for a in (15, 25, 45, 75, 110)
            for L, A, B in [rng.uniform(-60, 110, 3)]]
    rows = edit(rows) if edit is not None else rows
    path = write(tmp_path, "QC JOB:,big\nsample,geometry,L*,a*,b*\n" + "".join(rows), name)
    assert path.stat().st_size >= generic.PLAIN_MIN_BYTES
    return path


def test_plain_long_parts_read_as_the_whole_file(tmp_path):
    from gonio_fit.io.readers import generic

    path = _big_plain(tmp_path, 3600)
    data, options = path.read_bytes(), generic.Options()
    whole = read(path)
    for shares in ([1.2, 1.0], [1.0, 1.0, 1.0]):
        parts, encoding = generic.plain_long_parts(data, str(path), options, shares)
        assert len(parts) == len(shares)
        got = []
        for text, before in parts:
            assert text.startswith("QC JOB:,big\nsample,geometry,L*,a*,b*\nS")
            got += generic.read_plain_long(text, str(path), options, encoding=encoding,
                                           rows_before=before)
        assert_same_measurements(got, whole)
        sizes = [len(text) for text, _ in parts]
        assert abs(sizes[0] / sum(sizes) - shares[0] / sum(shares)) < 0.01
    # No part where the file is small, not plain, or one sample at the cut runs on.
    small = write(tmp_path, PLAIN)
    assert generic.plain_long_parts(small.read_bytes(), str(small), options, [1, 1]) is None
    assert generic.plain_long_parts(data.replace(b"\n", b"\r\n"), "x", options, [1, 1]) is None
    assert generic.plain_long_parts(data.replace(b"S00001,", b'"S00001",'), "x", options,
                                    [1, 1]) is None
    assert generic.plain_long_parts(data, "x", generic.Options(format="wide"), [1, 1]) is None
    one = _big_plain(tmp_path, 3600, "one.csv", lambda rows: [
        "S0," + r.split(",", 1)[1] for r in rows])
    assert generic.plain_long_parts(one.read_bytes(), "x", options, [1, 1]) is None


def test_first_lines_of_a_big_text_are_its_splitlines():
    """The header search reads the first lines of a big export without splitting all of
    it: the same lines as str.splitlines, every line ending, also across the prefix."""
    import random

    from gonio_fit.io.readers.dialect import _first_lines

    rng = random.Random(0)
    ends = [",", "\n", "\r", "\r\n", "\x0b", "\x0c", "\x1c", "\x85", "\u2028", " "]
    for _ in range(300):
        size = rng.choice([0, 1, 50, 2_000, 7_000, 30_000])
        text = "".join(rng.choice(ends) if rng.random() < 0.3 else "x" * rng.randrange(1, 40)
                       for _ in range(size // 10 + 1))
        for n in (0, 1, 3, 100):
            assert _first_lines(text, n) == text.splitlines()[:n]


def _mixed_plain(preamble: str = "") -> str:
    """A plain long CSV: timestamps, a non-ASCII name, readings beyond the specular
    direction, replicates, two illumination angles, a name again far down."""
    rows = []
    for s in range(40):
        name = "Bleu métallisé" if s == 7 else f"P{s}"
        for k, a in enumerate((-15, 15, 25, 45, 75, 110) if s % 4 == 0 else (15, 45, 110)):
            ill = 15 if s % 5 == 0 else 45
            rows.append(f"{name},{ill}as{a},{50 + a / 7 + s:.2f},{s / 3:.3f},{-k:.1f},"
                        f"2024-05-0{1 + k % 9} 10:{s:02d}\n")
    rows += ["P3,45as25,40,1,2,\n"]
    return preamble + "sample,geometry,L*,a*,b*,timestamp\n" + "".join(rows)


@pytest.mark.parametrize("preamble", ["", "QC JOB:,j1\nSTANDARD:,s1\n"])
def test_plain_long_batch_holds_the_same_measurements(tmp_path, preamble):
    """A batch of the column-wise path: the same measurements as its list, made on
    first access, and its flat readings theirs, sample after sample."""
    from gonio_fit.io.readers import Batch, generic

    path = write(tmp_path, _mixed_plain(preamble))
    text, options = path.read_text(encoding="utf-8"), generic.Options()
    listed = generic.read_plain_long(text, str(path), options, rows_before=3)
    batch = generic.read_plain_long(text, str(path), options, rows_before=3, batch=True)
    assert isinstance(batch, Batch) and not isinstance(listed, Batch)
    assert batch._items.count(None) == len(batch) == len(listed) == 40
    assert_same_measurements(list(batch), listed)
    assert_same_measurements([batch[-1], *batch[2:4]], [listed[-1], *listed[2:4]])
    with pytest.raises(IndexError):
        batch[len(batch)]
    assert batch.names == [m.name for m in listed]
    assert batch.illumination == [m.illumination_deg for m in listed]
    for field, flat in (("aspecular_deg", batch.aspecular), ("lab", batch.lab),
                        ("replicate", batch.replicate)):
        np.testing.assert_array_equal(flat, np.concatenate([getattr(m, field) for m in listed]))
    assert list(batch.timestamps) == [t for m in listed for t in m.timestamps]
    assert list(batch.source_rows) == [r for m in listed for r in m.source_rows]
    assert batch.bounds == np.cumsum([0] + [len(m.lab) for m in listed]).tolist()
