"""The engine of ``gonio bench report``: the fit report against the report as it was.

Side by side in one run, on the same fitted samples (the 14 bundled curves of
``sample_panels_iqc.csv``, 7 panels under 15° and 45° illumination, and a batch
of about 200 made of them under other names):

- ``today``: :mod:`gonio_fit.bench.report_baseline`, a new constrained-layout
  figure per sample, saved one after another in one process (the report before
  the fixed layout);
- ``fixed-layout``: :func:`gonio_fit.io.report.write_report` in one process
  (``workers=1``): the page laid out once, artists updated;
- ``parallel``: the same with one worker process per core.

Seconds per page: warm (in this process, after one page of each was drawn, so
matplotlib's imports and font cache are loaded) and cold (a new Python process
that loads the document and writes the report: interpreter start, imports and
the worker processes' start included). The baseline is timed on at most
``baseline_pages`` pages, warm and cold (its cost per page does not depend on the
batch).
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

__all__ = ["bundled_samples", "run"]

_COLD = """
import sys, time
t0 = time.perf_counter()
from gonio_fit.io import document
samples = document.load(sys.argv[1])
if sys.argv[3] == "today":
    from gonio_fit.bench import report_baseline
    from gonio_fit.io.report import file_names
    report_baseline.write_pages(sys.argv[2], samples, file_names(samples))
else:
    from gonio_fit.io import report
    report.write_report(sys.argv[2], samples, workers=None if sys.argv[3] == "parallel" else 1)
"""


def bundled_samples(batch: int = 200):
    """(the 14 bundled curves, about ``batch`` samples made of them under other names)."""
    from importlib import resources

    from gonio_fit import pipeline

    base = list(pipeline.fit_paths([resources.files("gonio_fit.data")
                                    .joinpath("sample_panels_iqc.csv")]))
    copies = max(1, round(batch / len(base)))
    big = [dataclasses.replace(s, name=f"{s.name} #{k + 1}") for k in range(copies)
           for s in base]
    return base, big


def _cold(doc: Path, kind: str) -> float:
    with tempfile.TemporaryDirectory() as out:
        t = time.perf_counter()
        subprocess.run([sys.executable, "-c", _COLD, str(doc), out, kind], check=True,
                       capture_output=True)
        return time.perf_counter() - t


def run(*, batch: int = 200, baseline_pages: int = 14, cold: bool = True,
        progress=lambda message: None) -> dict:
    """Measure; returns ``{"jobs": [...], "workers": n, ...}`` (seconds per page)."""
    import matplotlib

    matplotlib.use("Agg")
    from gonio_fit.bench import report_baseline
    from gonio_fit.io import document, report

    progress("fitting the bundled curves")
    base, big = bundled_samples(batch)
    workers = report._workers(len(big), None)
    jobs = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        # warm-up: one page of each (imports, fonts)
        report_baseline.write_pages(tmp / "w0", base[:1], ["w"])
        report.write_report(tmp / "w1", base[:1], workers=1)
        for label, samples in (("14 bundled curves", base), (f"{len(big)} samples", big)):
            row = {"job": label, "pages": len(samples)}
            names = report.file_names(samples)
            n_base = min(baseline_pages, len(samples))
            progress(f"{label}: today's report, {n_base} pages")
            t = time.perf_counter()
            report_baseline.write_pages(tmp / f"b{len(samples)}", samples[:n_base],
                                        names[:n_base])
            row["today_s_per_page"] = (time.perf_counter() - t) / n_base
            row["today_pages_timed"] = n_base
            progress(f"{label}: fixed layout, one process")
            t = time.perf_counter()
            report.write_report(tmp / f"f{len(samples)}", samples, workers=1)
            row["fixed_layout_s_per_page"] = (time.perf_counter() - t) / len(samples)
            progress(f"{label}: fixed layout, {workers} worker processes")
            t = time.perf_counter()
            report.write_report(tmp / f"p{len(samples)}", samples,
                                workers=max(2, workers) if len(samples) > 20 else workers)
            row["parallel_s_per_page"] = (time.perf_counter() - t) / len(samples)
            row["parallel_workers"] = max(2, workers) if len(samples) > 20 else workers
            if cold:
                doc = tmp / f"doc{len(samples)}.json"
                document.save(doc, samples)
                head = tmp / f"head{len(samples)}.json"
                document.save(head, samples[:n_base])
                progress(f"{label}: cold (new process)")
                row["today_cold_s_per_page"] = _cold(head, "today") / n_base
                row["new_cold_s_per_page"] = _cold(doc, "parallel") / len(samples)
            row["ratio_warm"] = row["today_s_per_page"] / min(row["fixed_layout_s_per_page"],
                                                              row["parallel_s_per_page"])
            jobs.append(row)
    return {"jobs": jobs, "cores": os.cpu_count(), "target_s_per_page": 0.1}
