"""``gonio bench import``: read + fit a large long CSV; whole process and its phases.

Generates N samples x K angles (default 10,000 x 5) as a long CSV in a temporary
folder, then times, side by side in one run:

- the whole ``gonio fit FILE -o out.json -q`` process (subprocess, wall clock),
  once with an empty XLA compilation cache (cold) and once with it filled (warm);
- the bare interpreter start and ``import gonio_fit.cli.main`` (the fixed cost);
- inside this process: parsing (``gonio_fit.readers.read``), the batched fit
  (``pipeline.fit_measurements``, first call with compilation, then again) and
  writing the document.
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


def register(bench_app: typer.Typer) -> None:
    @bench_app.command("import")
    def bench_import(
        samples: Annotated[int, typer.Option("--samples", min=1,
                                             help="Number of samples.")] = 10_000,
        angles: Annotated[int, typer.Option("--angles", min=3, help="Angles per sample.")] = 5,
        json_out: Annotated[bool, typer.Option("--json", help="JSON on stdout.")] = False,
    ) -> None:
        """Read + fit N samples x K angles from a long CSV: whole `gonio fit` process and phases."""
        from gonio_fit.io import document
        from gonio_fit.io.readers import read
        from gonio_fit.pipeline import fit_measurements

        rows = []
        with tempfile.TemporaryDirectory(prefix="gonio-bench-import-") as tmp:
            tmp_path = Path(tmp)
            csv_path = tmp_path / "long.csv"
            synthetic_long_csv(csv_path, samples, angles)
            size_mb = csv_path.stat().st_size / 1e6
            env = {**os.environ, "GONIO_FIT_JAX_CACHE": str(tmp_path / "jax-cache")}
            env.pop("JAX_COMPILATION_CACHE_DIR", None)
            gonio = [sys.executable, "-c", "from gonio_fit.cli.main import run; run()"]
            fit_cmd = [*gonio, "fit", str(csv_path), "-o", str(tmp_path / "out.json"), "-q"]
            rows.append(("process: python -c pass", _wall([sys.executable, "-c", "pass"], env)))
            rows.append(("process: import gonio_fit.cli.main",
                         _wall([sys.executable, "-c", "import gonio_fit.cli.main"], env)))
            rows.append(("process: gonio fit, cold compilation cache", _wall(fit_cmd, env)))
            rows.append(("process: gonio fit, warm compilation cache", _wall(fit_cmd, env)))

            t0 = time.perf_counter()
            measurements = read(csv_path)
            rows.append(("phase: parse (readers.read)", time.perf_counter() - t0))
            t0 = time.perf_counter()
            fitted = fit_measurements(measurements)
            rows.append(("phase: fit, first call in process", time.perf_counter() - t0))
            t0 = time.perf_counter()
            fitted = fit_measurements(measurements)
            rows.append(("phase: fit, again", time.perf_counter() - t0))
            t0 = time.perf_counter()
            document.save(tmp_path / "again.json", fitted)
            rows.append(("phase: write document (-o)", time.perf_counter() - t0))
        curves = 3 * len(fitted)
        if json_out:
            print_json(envelope(
                "gonio-fit.bench-import", 1, samples=samples, angles=angles, csv_mb=size_mb,
                curves=curves, seconds={name: sec for name, sec in rows}))
            return
        from rich.console import Console
        from rich.table import Table

        table = Table(title=f"gonio bench import: {samples} samples x {angles} angles "
                      f"({size_mb:.1f} MB long CSV, {curves} curves)", title_justify="left")
        table.add_column("what")
        table.add_column("seconds", justify="right")
        for name, sec in rows:
            table.add_row(name, f"{sec:.3f}")
        Console().print(table)
