"""``gonio bench import``: instrument files as they come, at archive scale, side by side.

In one run, on files made by the project's generator (:mod:`gonio_fit.testing.samples`):

- **xlsx**: N real-size MA-T12 exports (about 2 MB each: "Color Data", "Spectral
  Data", "Texture Data", and "Texture Images" with embedded pictures; one panel, two
  illuminations, so two samples each). The two sheets the fit needs are read by
  today's engines side by side: openpyxl in read-only mode (the previous reader),
  fastexcel and python-calamine (raw cells); then the project's reader (calamine,
  tables parsed, spectra converted and checked) per file; then the whole
  ``gonio fit DIR -o out.json -q`` process, cold and warm (target: 200 files ≤ 10 s).
- **CxF3**: one file of M multi-angle objects (six geometries, CIELAB and spectra):
  the project's reader against colour-cxf's parser on the same file of up to 1,000
  objects (with and without spectra, and the file without its objects: what a hybrid
  would bind), seconds per object side by side; then read + fit (target: 10,000
  objects ≤ 5 s); best and median of ``--repeat`` runs each.
- **long CSV**: S samples x K angles, the whole ``gonio fit FILE -o out.json``
  process (summary table on stdout, captured) cold (empty XLA cache) and warm (median
  of ``--repeat`` runs), and its phases in this process (target: 10,000 samples ≤ 2 s
  warm).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Annotated

import typer
from gonio_fit.cli._common import envelope, print_json


def synthetic_long_csv(path: Path, n_samples: int, n_angles: int, seed: int = 0) -> None:
    """A long CSV of clamped-quadratic-like curves with noise (deterministic)."""
    import numpy as np

    from gonio_fit.model import evaluate
    from gonio_fit.uncertainty.noise import DEFAULT_SIGMA_LAB

    rng = np.random.default_rng(seed)
    angles = np.linspace(15.0, 110.0, n_angles)
    face = rng.uniform([40, -30, -30], [110, 30, 30], (n_samples, 3))
    flop = face * rng.uniform(0.1, 0.9, (n_samples, 3))
    tc = rng.uniform(40, 150, (n_samples, 3))
    lab = np.asarray(evaluate(angles[None, :, None], face[:, None], flop[:, None], tc[:, None]))
    lab = lab + rng.normal(0, DEFAULT_SIGMA_LAB, lab.shape)
    geos = [f"45as{a:g}" for a in angles]
    with open(path, "w", encoding="utf-8", newline="") as fh:
        fh.write("sample,geometry,L*,a*,b*\n")
        fh.writelines(
            f"S{s:06d},{geos[k]},{lab[s, k, 0]:.2f},{lab[s, k, 1]:.2f},{lab[s, k, 2]:.2f}\n"
            for s in range(n_samples) for k in range(n_angles)
        )


def _wall(cmd: list[str], env: dict[str, str]) -> float:
    t0 = time.perf_counter()
    done = subprocess.run(cmd, env=env, capture_output=True, text=True)
    elapsed = time.perf_counter() - t0
    if done.returncode not in (0, 1):
        raise RuntimeError(f"{' '.join(cmd)} failed ({done.returncode}): {done.stderr.strip()}")
    return elapsed


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


SHEETS = ("Color Data", "Spectral Data")


def _openpyxl_sheets(path: Path) -> None:
    """Today's engine: openpyxl, read-only, the two sheets a fit needs."""
    import openpyxl

    wb = openpyxl.load_workbook(path, read_only=True, data_only=True)
    for name in SHEETS:
        list(wb[name].iter_rows(values_only=True))
    wb.close()


def _fastexcel_sheets(path: Path) -> None:
    import fastexcel

    reader = fastexcel.read_excel(str(path))
    for name in SHEETS:
        reader.load_sheet(name, header_row=None).to_arrow()


def _calamine_sheets(path: Path) -> None:
    from python_calamine import CalamineWorkbook

    wb = CalamineWorkbook.from_path(str(path))
    for name in SHEETS:
        wb.get_sheet_by_name(name).to_python(skip_empty_area=False)
    wb.close()


def _engines() -> dict:
    engines = {"openpyxl read-only (previous reader)": _openpyxl_sheets,
               "python-calamine": _calamine_sheets}
    try:
        import fastexcel  # noqa: F401 - optional: measured when installed
    except ImportError:
        return engines
    return {**engines, "fastexcel": _fastexcel_sheets}


def bench_xlsx(tmp: Path, n_files: int, env: dict, gonio: list[str]) -> list[tuple]:
    from gonio_fit.io.readers import read
    from gonio_fit.testing import samples

    data = samples.one_panel_export_bytes()
    folder = tmp / "exports"
    folder.mkdir()
    for k in range(n_files):
        (folder / f"export{k:03d}.xlsx").write_bytes(data)
    mb = len(data) / 1e6
    out = []
    per_engine = {}
    reps = min(n_files, 20)
    path = folder / "export000.xlsx"
    for name, engine in _engines().items():
        engine(path)  # imports and first-call costs outside the timing
        per_engine[name] = _timed(lambda engine=engine: [engine(path) for _ in range(reps)]) / reps
    base = per_engine["openpyxl read-only (previous reader)"]
    for name, sec in per_engine.items():
        out.append((f"xlsx {mb:.1f} MB: two sheets, {name}", sec, "per file", base / sec))
    read(path)
    sec = _timed(lambda: [read(path) for _ in range(reps)]) / reps
    out.append(("xlsx: gonio reader (tables, spectra -> Lab check, texture)", sec, "per file",
                base / sec))
    from gonio_fit.pipeline import read_paths

    workers = min(os.cpu_count() or 1, n_files)
    out.append((f"xlsx: read_paths, {n_files} files, in this process", _timed(
        lambda: read_paths([folder], workers=1)), "total", None))
    out.append((f"xlsx: read_paths, {n_files} files, {workers} worker processes", _timed(
        lambda: read_paths([folder], workers=workers)), "total", None))
    cmd = [*gonio, "fit", str(folder), "-o", str(tmp / "exports.json"), "-q"]
    out.append((f"xlsx: process gonio fit DIR, {n_files} files, cold XLA cache",
                _wall(cmd, env), "total", None))
    out.append((f"xlsx: process gonio fit DIR, {n_files} files, warm (target 200 ≤ 10 s)",
                _wall(cmd, env), "total", None))
    return out


def bench_cxf(tmp: Path, n_objects: int, repeat: int = 5) -> list[tuple]:
    """The project's reader and colour-cxf's side by side: best and median of
    ``repeat`` runs each, and the seconds per object of both on the same file."""
    import colour_cxf

    from gonio_fit.bench.timing import time_call
    from gonio_fit.io.readers import read
    from gonio_fit.pipeline import fit_measurements
    from gonio_fit.testing import samples

    path = tmp / "objects.cxf"
    data = samples.cxf_many(n_objects)
    path.write_bytes(data)
    n_ref = min(n_objects, 1000)
    ref_path = tmp / "reference.cxf"
    ref = samples.cxf_many(n_ref)
    ref_path.write_bytes(ref)
    lab_only = samples.cxf_many(n_ref, spectra=False)  # xsdata converts spectra token by token
    fit_measurements(read(_small(tmp, samples)))  # imports, spectral weights: not timed
    colour_cxf.read_cxf(_without_objects(lab_only))

    def timed(fn):
        return time_call(fn, repeat=repeat, number=1)

    ours_ref = timed(lambda: read(ref_path))
    theirs = timed(lambda: colour_cxf.read_cxf(ref))
    rows = _spread(f"cxf: colour-cxf read_cxf, {n_ref} objects", theirs, repeat)
    rows += _spread(f"cxf: colour-cxf read_cxf, {n_ref} objects, Lab only (no spectra)",
                    timed(lambda: colour_cxf.read_cxf(lab_only)), repeat)
    rows += _spread("cxf: colour-cxf read_cxf, the same file without its objects (what a "
                    "hybrid would bind)", timed(lambda: colour_cxf.read_cxf(
                        _without_objects(ref))), repeat)
    rows += _spread(f"cxf: gonio reader, the same {n_ref} objects", ours_ref, repeat)
    ours = timed(lambda: read(path)) if n_objects != n_ref else ours_ref
    if n_objects != n_ref:
        rows += _spread(f"cxf: gonio reader, {n_objects} objects ({len(data) / 1e6:.0f} MB)",
                        ours, repeat)
    from gonio_fit.io.readers import cxf

    parts, cxf.PART_MIN_BYTES = cxf.PART_MIN_BYTES, len(data) + 1
    try:  # the same file as one document in this process, not in parts (one per core)
        rows += _spread(f"cxf: gonio reader, {n_objects} objects, read whole in one process",
                        timed(lambda: read(path)), repeat)
    finally:
        cxf.PART_MIN_BYTES = parts
    per_theirs = theirs.best_s / n_ref * 1000
    rows += [(f"cxf: colour-cxf read_cxf, per 1,000 objects ({n_ref} objects)", per_theirs,
              "per 1,000", None)]
    for n, timing in ((n_ref, ours_ref), (n_objects, ours))[:1 + (n_objects != n_ref)]:
        per = timing.best_s / n * 1000
        rows.append((f"cxf: gonio reader, per 1,000 objects ({n} objects)", per, "per 1,000",
                     per_theirs / per))
    rows += _spread(f"cxf: gonio reader + fit, {n_objects} objects (target 10,000 ≤ 5 s)",
                    timed(lambda: fit_measurements(read(path))), repeat)
    return rows


def _spread(name: str, timing, repeat: int) -> list[tuple]:
    return [(f"{name}, best of {repeat}", timing.best_s, "total", None),
            (f"{name}, median of {repeat}", timing.median_s, "total", None)]


def _without_objects(data: bytes) -> bytes:
    """The CxF document with an empty ObjectCollection: its header and specifications."""
    import re

    return re.sub(rb"(<(\w+:)?ObjectCollection>).*(</(\w+:)?ObjectCollection>)", rb"\1\3", data,
                  count=1, flags=re.S)


def _small(tmp: Path, samples) -> Path:
    path = tmp / "small.cxf"
    path.write_bytes(samples.cxf_many(3))
    return path


def bench_long_csv(tmp: Path, n_samples: int, n_angles: int, env: dict,
                   gonio: list[str], repeat: int = 5) -> list[tuple]:
    import statistics

    from gonio_fit.cli.fit import _print_summary

    from gonio_fit.io import atomic
    from gonio_fit.io.readers import read
    from gonio_fit.pipeline import fit_document, fit_measurements

    csv_path = tmp / "long.csv"
    synthetic_long_csv(csv_path, n_samples, n_angles)
    # As a lab runs it: the document written, the summary table on stdout (captured).
    fit_cmd = [*gonio, "fit", str(csv_path), "-o", str(tmp / "out.json")]
    rows = [("process: python -c pass", _wall([sys.executable, "-c", "pass"], env), "", None),
            ("process: import gonio_fit.cli.main",
             _wall([sys.executable, "-c", "import gonio_fit.cli.main"], env), "", None),
            (f"csv: process gonio fit FILE -o, {n_samples} samples, cold XLA cache",
             _wall(fit_cmd, env), "total", None)]
    warm = statistics.median(_wall(fit_cmd, env) for _ in range(repeat))
    rows.append((f"csv: process gonio fit FILE -o, {n_samples} samples, warm, median of "
                 f"{repeat} (target 10,000 ≤ 2 s)", warm, "total", None))
    measurements: list = []
    rows.append(("csv phase: parse (readers.read)",
                 _timed(lambda: measurements.extend(read(csv_path))), "", None))
    # As the command does it: the samples and their document text from the same processes.
    fitted: list = []
    rows.append(("csv phase: fit + document text (pipeline.fit_document), first call",
                 _timed(lambda: fitted.append(fit_document(measurements))), "", None))
    rows.append(("csv phase: fit + document text, again",
                 _timed(lambda: fit_document(measurements)), "", None))
    rows.append(("csv phase: fit alone (pipeline.fit_measurements), again",
                 _timed(lambda: fit_measurements(measurements)), "", None))
    (fitted, text), = fitted
    rows.append(("csv phase: write document (-o)",
                 _timed(lambda: atomic.write_text(tmp / "again.json", text)), "", None))
    with open(os.devnull, "w", encoding="utf-8") as sink:
        rows.append(("csv phase: summary table (stdout)", _timed(
            lambda: _print_summary(fitted, "document: again.json", sink)), "", None))
    return rows


def register(bench_app: typer.Typer) -> None:
    @bench_app.command("import")
    def bench_import(
        samples: Annotated[int, typer.Option("--samples", min=1,
                                             help="Samples of the long CSV.")] = 10_000,
        angles: Annotated[int, typer.Option("--angles", min=3, help="Angles per sample.")] = 5,
        exports: Annotated[int, typer.Option(
            "--exports", min=0, help="Real-size xlsx exports (0: skip).")] = 200,
        objects: Annotated[int, typer.Option(
            "--objects", min=0, help="CxF3 objects (0: skip).")] = 10_000,
        repeat: Annotated[int, typer.Option(
            "--repeat", min=1, help="Warm runs of the long-CSV process (median), and runs of "
            "each CxF timing (best and median).")] = 5,
        json_out: Annotated[bool, typer.Option("--json", help="JSON on stdout.")] = False,
    ) -> None:
        """Read + fit instrument files at archive scale (xlsx, CxF3, long CSV), side by side
        with today's engines."""
        rows: list[tuple] = []
        with tempfile.TemporaryDirectory(prefix="gonio-bench-import-") as tmp:
            tmp_path = Path(tmp)
            env = {**os.environ, "GONIO_FIT_CACHE": str(tmp_path / "cache")}
            env.pop("JAX_COMPILATION_CACHE_DIR", None)
            gonio = [sys.executable, "-m", "gonio_fit.cli"]
            rows += bench_long_csv(tmp_path, samples, angles, env, gonio, repeat)
            if exports:
                rows += bench_xlsx(tmp_path, exports, env, gonio)
            if objects:
                rows += bench_cxf(tmp_path, objects, repeat)
        if json_out:
            print_json(envelope(
                "gonio-fit.bench-import", 2, samples=samples, angles=angles, curves=3 * samples,
                exports=exports, objects=objects,
                seconds={name: sec for name, sec, _, _ in rows},
                speedup={name: ratio for name, _, _, ratio in rows if ratio is not None}))
            return
        from rich.console import Console
        from rich.table import Table

        table = Table(title=f"gonio bench import: {samples} samples x {angles} angles long CSV, "
                      f"{exports} xlsx exports, {objects} CxF3 objects", title_justify="left")
        for col in ("what", "seconds", "", "× previous"):
            table.add_column(col, justify="left" if col in ("what", "") else "right")
        for name, sec, unit, ratio in rows:
            table.add_row(name, f"{sec:.4f}", unit, "" if ratio is None else f"{ratio:.1f}")
        Console().print(table)
