"""``gonio fit DIR``: recursive folders, name patterns, parallel reading, skipped files
with reasons, JSON and Parquet that round-trip exactly, console output that scales."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pyarrow.parquet as pq

from gonio_fit import pipeline
from gonio_fit.io import document, parquet
from gonio_fit.testing import samples


def archive(tmp_path, n_files=18):
    """Nested folders of long CSV exports (one panel each), a stray file and a hidden one."""
    rows = samples.readings()
    root = tmp_path / "archive"
    for k in range(n_files):
        panel = samples.PANELS[k % len(samples.PANELS)].name
        mine = [r for r in rows if r.name == panel]
        folder = root / f"{2020 + k % 3}" / f"batch{k % 2}"
        folder.mkdir(parents=True, exist_ok=True)
        text = samples.long_csv_text(mine).replace(panel, f"{panel} #{k}")
        (folder / f"panel{k:02d}.csv").write_text(text)
    (root / "notes.md").write_text("not an export")
    (root / ".hidden.csv").write_text("sample,geometry,L*,a*,b*\n")
    (root / "2020" / "~$open.xlsx").write_bytes(b"lock")
    return root


def test_recursive_parallel_read_equals_serial_read(tmp_path):
    root = archive(tmp_path)
    files = pipeline.expand_paths([root])
    assert len(files) == 18 and files == sorted(files)
    assert all(f.suffix == ".csv" and not f.name.startswith((".", "~$")) for f in files)
    parallel = pipeline.read_paths([root], workers=2)
    serial = pipeline.read_paths([root], workers=1)
    assert [m.name for m in parallel] == [m.name for m in serial]
    for a, b in zip(parallel, serial, strict=True):
        np.testing.assert_array_equal(a.lab, b.lab)
        assert a.source_rows == b.source_rows and a.source == b.source
    only = pipeline.expand_paths([root], patterns=["panel0?.csv"])
    assert sorted(f.name for f in only) == sorted(f"panel{k:02d}.csv" for k in range(10))


def test_errors_and_skips_in_file_order_from_worker_processes(tmp_path):
    root = archive(tmp_path, n_files=16)
    bad = root / "2021" / "batch1" / "panel01.csv"
    bad.write_text("sample,geometry,L*,a*,b*\nP,45as15,1,x,3\n")
    skipped = []
    ms = pipeline.read_paths([root], workers=2, keep_going=True, on_skip=skipped.append)
    assert skipped == [f"skipped sample 'P': {bad}:2:4: non-numeric value 'x' in column 'a*'"]
    assert len(ms) == 15
    try:
        pipeline.read_paths([root], workers=2)
    except Exception as exc:  # noqa: BLE001
        assert str(exc).startswith(f"{bad}:2:4: non-numeric")
    else:
        raise AssertionError("no error")


def test_cli_folder_to_json_and_parquet_round_trip_exactly(tmp_path):
    root = archive(tmp_path, n_files=24)
    (root / "2022" / "broken.csv").write_text("sample,geometry,L*,a*,b*\n")
    out_json, out_pq = tmp_path / "controls.json", tmp_path / "controls.parquet"
    cmd = [sys.executable, "-m", "gonio_fit.cli", "fit", str(root), "--glob", "*.csv",
           "--keep-going"]
    done = subprocess.run([*cmd, "-o", str(out_json)], capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 1, done.stderr  # one file skipped
    assert done.stderr.strip() == (f"gonio: skipped file: {root / '2022' / 'broken.csv'}:1:1: "
                                   "no data rows below the header")
    lines = done.stdout.splitlines()
    assert len(lines) < 40 and lines[0].startswith("24 samples fitted")
    assert any(ln.startswith("by status: ") for ln in lines)
    assert lines[-1] == f"document: {out_json}"
    from_json = document.load(out_json)
    parquet.save(out_pq, from_json)
    table = pq.read_table(out_pq)
    assert table.num_rows == 3 * 24
    assert table.column("channel").to_pylist()[:3] == ["L", "a", "b"]
    assert table.schema.metadata[b"schema"] == b"gonio-fit.control-points"
    back = parquet.load(out_pq)
    assert document.dumps(back) == document.dumps(from_json)
    assert json.loads(out_json.read_text())["samples"][0]["name"] == from_json[0].name


def test_a_parquet_document_is_read_wherever_a_json_one_is(tmp_path):
    """Through the real ``gonio`` process: ``fit -o NAME.parquet`` writes the document
    ``-o NAME.json`` does, ``check`` gives the same report from either, and a damaged
    Parquet file is one located line, exit 2."""
    export = tmp_path / "panel.xlsx"
    export.write_bytes(samples.one_panel_export_bytes())
    gonio = [sys.executable, "-m", "gonio_fit.cli"]

    def run(*args):
        return subprocess.run([*gonio, *map(str, args)], capture_output=True, text=True,
                              timeout=600, cwd=tmp_path)

    for name in ("controls.json", "controls.parquet"):
        done = run("fit", export.name, "-o", name, "-q")
        assert done.returncode == 0, done.stderr
    assert (document.dumps(document.load(tmp_path / "controls.parquet"))
            == (tmp_path / "controls.json").read_text(encoding="utf-8"))
    reports = [run("check", name, "--json") for name in ("controls.json", "controls.parquet")]
    assert [r.returncode for r in reports] == [0, 0], reports[1].stderr
    from_json, from_parquet = (json.loads(r.stdout) for r in reports)
    assert from_parquet.pop("file") == "controls.parquet"
    from_json.pop("file")
    assert from_parquet == from_json and from_json["samples"]
    damaged = tmp_path / "damaged.parquet"
    damaged.write_bytes((tmp_path / "controls.parquet").read_bytes()[:600])
    done = run("check", damaged.name)
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.startswith("gonio: error: damaged.parquet: not a readable Parquet file")
    assert len(done.stderr.splitlines()) == 1 and "Traceback" not in done.stderr
