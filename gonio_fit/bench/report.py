"""The engine of ``gonio bench report``: the fit report against today's report.

Side by side in one run, on the same fitted samples (the 14 bundled curves of
``sample_panels_iqc.csv``, 7 panels under 15° and 45° illumination, and a batch
of about ``batch`` samples made of them: other names, each curve and its readings
shifted by a few CIELAB units so that every page has its own axis limits, as a
lab's batch would):

- ``today``: :mod:`gonio_fit.bench.report_baseline`, the fixed-layout matplotlib
  page drawn whole for every sample and saved as PNG, one after another in one
  process (the report as of commit 147316e);
- ``new``: :func:`gonio_fit.io.report.write_report`, one SVG document per sample
  written directly (no plotting library), in one process.

Seconds per page (wall, and CPU seconds of this process, which a loaded machine
distorts less), warm: in this process after one page of each was written (imports,
fonts and the colour path loaded). Cold: a new Python process that loads the
document and writes the pages (interpreter start and imports included). The
baseline is timed on at most ``baseline_pages`` pages. ``main_job``: the README's
``gonio fit --sample-data -o controls.json --report DIR`` and the same without
``--report``, each run twice in a new process (the second is the warm one).
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

__all__ = ["bundled_samples", "run"]

_COLD = """
import sys
from gonio_fit.io import document
samples = document.load(sys.argv[1])
if sys.argv[3] == "today":
    from gonio_fit.bench import report_baseline
    from gonio_fit.io.report import file_names
    report_baseline.write_pages(sys.argv[2], samples, file_names(samples))
else:
    from gonio_fit.io import report
    report.write_report(sys.argv[2], samples)
"""


def _shifted(sample, shift: np.ndarray, name: str):
    channels = {c: dataclasses.replace(ch, face=ch.face + d, flop=ch.flop + d, C=ch.C + d)
                for (c, ch), d in zip(sample.channels.items(), shift, strict=True)}
    lab = np.asarray(sample.lab, float) + shift
    extra = dict(sample.extra)
    if "excluded_lab" in extra:
        extra["excluded_lab"] = (np.asarray(extra["excluded_lab"], float) + shift).tolist()
    return dataclasses.replace(sample, name=name, channels=channels,
                               lab=tuple(map(tuple, lab)), extra=extra)


def bundled_samples(batch: int = 200, seed: int = 13):
    """(the 14 bundled curves, about ``batch`` samples made of them: renamed, each shifted
    by N(0, 4) in L* and N(0, 3) in a* and b*)."""
    from importlib import resources

    from gonio_fit import pipeline

    base = list(pipeline.fit_paths([resources.files("gonio_fit.data")
                                    .joinpath("sample_panels_iqc.csv")]))
    rng = np.random.default_rng(seed)
    copies = max(1, round(batch / len(base)))
    big = [_shifted(s, rng.normal(0.0, (4.0, 3.0, 3.0)), f"{s.name} #{k + 1}")
           for k in range(copies) for s in base]
    return base, big


def _cold(doc: Path, kind: str) -> float:
    with tempfile.TemporaryDirectory() as out:
        t = time.perf_counter()
        subprocess.run([sys.executable, "-c", _COLD, str(doc), out, kind], check=True,
                       capture_output=True)
        return time.perf_counter() - t


def _main_job(work: Path) -> dict:
    """Seconds of the README main job with and without ``--report`` (first, warm)."""
    gonio = [str(Path(sys.executable).with_name("gonio"))]  # the console script a user runs
    out: dict = {}
    for label, extra in (("with_report", ["--report", str(work / "report")]),
                         ("without_report", [])):
        runs = []
        for _ in range(2):
            shutil.rmtree(work / "report", ignore_errors=True)
            t = time.perf_counter()
            subprocess.run([*gonio, "fit", "--sample-data", "-o", str(work / "controls.json"),
                            *extra], check=True, capture_output=True, cwd=work)
            runs.append(time.perf_counter() - t)
        out[f"{label}_first_s"], out[f"{label}_warm_s"] = runs
    out["report_s"] = out["with_report_warm_s"] - out["without_report_warm_s"]
    return out


def run(*, batch: int = 200, baseline_pages: int = 14, cold: bool = True, main_job: bool = True,
        progress=lambda message: None) -> dict:
    """Measure; returns ``{"jobs": [...], "main_job": {...}, ...}`` (seconds per page)."""
    import matplotlib

    matplotlib.use("Agg")
    from gonio_fit.bench import report_baseline
    from gonio_fit.io import document, report

    progress("fitting the bundled curves")
    base, big = bundled_samples(batch)
    jobs = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        # warm-up: one page of each (imports, fonts, the colour path)
        report_baseline.write_pages(tmp / "w0", base[:1], ["w"])
        report.write_report(tmp / "w1", base[:1])
        for label, samples in (("14 bundled curves", base), (f"{len(big)} samples", big)):
            row = {"job": label, "pages": len(samples)}
            names = report.file_names(samples)
            n_base = min(baseline_pages, len(samples))
            progress(f"{label}: today's report, {n_base} pages")
            t, cpu = time.perf_counter(), time.process_time()
            report_baseline.write_pages(tmp / f"b{len(samples)}", samples[:n_base],
                                        names[:n_base])
            row["today_s_per_page"] = (time.perf_counter() - t) / n_base
            row["today_cpu_s_per_page"] = (time.process_time() - cpu) / n_base
            row["today_pages_timed"] = n_base
            progress(f"{label}: new report")
            t, cpu = time.perf_counter(), time.process_time()
            report.write_report(tmp / f"n{len(samples)}", samples)
            row["new_s_per_page"] = (time.perf_counter() - t) / len(samples)
            row["new_cpu_s_per_page"] = (time.process_time() - cpu) / len(samples)
            if cold:
                doc = tmp / f"doc{len(samples)}.json"
                document.save(doc, samples)
                head = tmp / f"head{len(samples)}.json"
                document.save(head, samples[:n_base])
                progress(f"{label}: cold (new process)")
                row["today_cold_s_per_page"] = _cold(head, "today") / n_base
                row["new_cold_s_per_page"] = _cold(doc, "new") / len(samples)
                row["ratio_cold"] = row["today_cold_s_per_page"] / row["new_cold_s_per_page"]
            row["ratio_warm"] = row["today_s_per_page"] / row["new_s_per_page"]
            jobs.append(row)
        result = {"jobs": jobs, "cores": os.cpu_count(), "target_s_per_page": 0.1,
                  "load_average": os.getloadavg()[0]}
        if main_job:
            progress("README main job, with and without --report")
            result["main_job"] = _main_job(tmp)
    return result
