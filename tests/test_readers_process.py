"""Every reader's bad-input classes through the real ``gonio`` process: exit 2, one
stderr line naming the file and a location, nothing written, no traceback; and a
seeded fuzz of mutated reader inputs with the same promise.

Processes are few (each start costs seconds on a shared machine): one run per reader
family, and one ``--keep-going`` run over a whole batch of bad files, where each bad
file must be skipped with exactly one line naming it and a location."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import numpy as np
import pytest
from test_readers_xrite import corrupt_workbooks

from gonio_fit.testing import samples

GOOD = "sample,geometry,L*,a*,b*\nP1,45as15,60,1,2\nP1,45as45,30,1,2\nP1,45as110,10,1,2\n"
#: the location part of a message: file:line:column, or file [Sheet!C5 / element path]
LOCATED = r"(:\d+:\d+: |:\d+: | \[[^\n]+?\]: )"

BAD_TEXT = {
    "overflow.csv": GOOD.replace("60,", "1e5000,"),
    "digits.csv": GOOD.replace("60,", "9" * 400 + ","),
    "angle.csv": GOOD.replace("45as15", "45as" + "9" * 400),
    "angle2.csv": "sample,angle,L*,a*,b*\nP1,1e400,1,2,3\nP1,15,1,2,3\nP1,45,1,2,3\n",
    "huge.csv": GOOD.replace("60,", "1e300,"),
    "header_only.csv": "sample,geometry,L*,a*,b*\n",
    "long_field.csv": GOOD + "P1," + "x" * 200_000 + ",1,2,3\n",
    "text.csv": GOOD.replace("30,", "thirty,"),
    "ambiguous.csv": "sample,geometry,L,a,b,B\nP1,45as15,1,2,3,4\n",
    "nul.csv": "sample,geometry\x00",
    "empty.csv": "",
}


def gonio(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "gonio_fit.cli", "fit", *map(str, args)],
                          capture_output=True, text=True, timeout=300, cwd=cwd,
                          env=_env())


def _env():
    import os

    return dict(os.environ)  # the session's private cache (conftest), warm after the first


def bad_corpus(tmp_path) -> list:
    """Paths of bad inputs of every reader (text, xlsx, CxF)."""
    folder = tmp_path / "bad"
    folder.mkdir()
    paths = []
    for name, text in BAD_TEXT.items():
        (folder / name).write_text(text, encoding="utf-8")
        paths.append(folder / name)
    for path, _ in corrupt_workbooks(folder).values():
        paths.append(path)
    cxf = samples.cxf_bytes(spectra=False, illuminations=(45,)).decode()
    # every object bad (a file with one bad object keeps its other samples)
    for k, (old, new) in enumerate([("<ns0:L>", "<ns0:L>1e400"), ("<ns0:L>", "<ns0:L>x"),
                                    ("</ns0:CxF>", "")]):
        assert old in cxf
        (folder / f"bad{k}.cxf").write_text(cxf.replace(old, new), encoding="utf-8")
        paths.append(folder / f"bad{k}.cxf")
    return [p for p in paths if p.name != "good.xlsx"]


def assert_refused(done, path, out):
    assert done.returncode == 2, (path, done.returncode, done.stderr)
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, (path, done.stderr)
    assert re.match(f"gonio: error: {re.escape(str(path))}{LOCATED}", lines[0]), lines[0]
    assert "Traceback" not in done.stderr and done.stdout == ""
    assert not out.exists()


@pytest.mark.parametrize("name", ["overflow.csv", "corrupt0.xlsx", "bad0.cxf"])
def test_one_bad_file_exit_2_one_located_line_nothing_written(tmp_path, name):
    bad = {p.name: p for p in bad_corpus(tmp_path)}[name]
    out = tmp_path / "out.json"
    assert_refused(gonio(bad, "-o", out), bad, out)


def test_every_bad_file_skipped_with_its_location(tmp_path):
    bad = bad_corpus(tmp_path)
    out = tmp_path / "out.json"
    done = gonio(*bad, "--keep-going", "-q", "-o", out)
    assert "Traceback" not in done.stderr, done.stderr
    assert done.returncode == 2 and not out.exists()
    lines = done.stderr.strip().splitlines()
    for path in bad:
        mine = [ln for ln in lines if f"{path}:" in ln or f"{path} [" in ln]
        # one line per file; a CxF file's objects are skipped one sample at a time
        assert len(mine) == (7 if path.name in ("bad0.cxf", "bad1.cxf") else 1), mine
        for line in mine:
            assert re.search(f"{re.escape(str(path))}{LOCATED}", line), line
    assert lines[-1].startswith("gonio: error: ") and "no sample could be fitted" in lines[-1]


def _mutations(rng, data: bytes, n: int) -> list[bytes]:
    """Byte-level mutations: flip, delete, duplicate a span, insert digits or delimiters."""
    out = []
    for _ in range(n):
        b = bytearray(data)
        for _ in range(int(rng.integers(1, 4))):
            i = int(rng.integers(0, len(b)))
            op = int(rng.integers(0, 5))
            if op == 0:
                b[i] = int(rng.integers(32, 127))
            elif op == 1:
                del b[i:i + int(rng.integers(1, 20))]
            elif op == 2:
                j = min(len(b), i + int(rng.integers(1, 40)))
                b[i:i] = b[i:j]
            elif op == 3:
                b[i:i] = rng.choice([b"9" * 400, b"e5000", b",", b";", b"\n", b'"', b"-"])
            else:
                b[i:i] = bytes(rng.integers(0, 256, int(rng.integers(1, 8)), dtype=np.uint8))
        out.append(bytes(b))
    return out


def test_seeded_fuzz_of_reader_inputs(tmp_path):
    """Mutated long CSV, X-Rite text and CxF: each file either reads, or is skipped with
    one line naming it and a location; the run never ends in a traceback, and the
    document it writes is valid."""
    rng = np.random.default_rng(20261216)
    seeds = {
        ".csv": samples.long_csv_text(samples.readings()[:36]).encode(),
        ".txt": samples.iqc_csv_bytes()[:2500],
        ".cxf": samples.cxf_bytes(spectra=False, illuminations=(45,)),
    }
    folder = tmp_path / "fuzz"
    folder.mkdir()
    files = []
    for suffix, data in seeds.items():
        for k, mutated in enumerate(_mutations(rng, data, 12)):
            path = folder / f"m{k:02d}{suffix}"
            path.write_bytes(mutated)
            files.append(path)
    out = tmp_path / "out.json"
    done = gonio(folder, "--keep-going", "-q", "-o", out)
    assert "Traceback" not in done.stderr, done.stderr
    assert done.returncode in (0, 1, 2), done.stderr
    for line in done.stderr.strip().splitlines():
        if line.startswith("gonio: note: "):
            continue
        assert re.match(r"gonio: (skipped (file|sample|row)[^:]*: |error: )", line), line
        if "skipped" in line:
            assert re.search(f"{re.escape(str(folder))}/m\\d\\d\\.\\w+{LOCATED}", line), line
    if done.returncode == 2:
        assert not out.exists()
    else:
        doc = json.loads(out.read_text())
        assert doc["schema"] == "gonio-fit.control-points" and doc["samples"]
