"""``gonio bench fit`` smoke test on tiny sizes (not timed), and its scoring rule."""

from __future__ import annotations

import json

import numpy as np
from gonio_fit.cli import bench_fit
from gonio_fit.cli.main import app
from typer.testing import CliRunner

# Tiny sizes (4: the smallest padded batch of gonio_fit.fit, so the batched and
# one-curve paths share a compile), 5-angle families only: one shape per method.
TINY = ["--sizes", "4", "--loop-sizes", "2", "--lm-max-n", "4", "--check-n", "4",
        "--loop-check-n", "2", "--families", "realistic5,flat,apex_before_0,noisy",
        "--adversarial", "0", "--no-latency"]


def test_bench_fit_json_table_and_plot(tmp_path):
    runner = CliRunner()
    plot = tmp_path / "bench.png"
    res = runner.invoke(app, ["bench", "fit", "--quick", "--json", "--plot", str(plot), *TINY])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["schema"] == "gonio-fit.bench-fit" and doc["version"] == 1
    assert doc["quick"] is True
    methods = {m["key"]: m for m in doc["methods"]}
    assert set(methods) == set(bench_fit.METHODS)
    for key, m in methods.items():
        sizes = doc["loop_sizes"] if key in bench_fit.LOOPED else doc["sizes"]
        assert set(m["us_per_curve"]) == {str(n) for n in sizes}
        assert all(v > 0 for v in m["us_per_curve"].values())
        assert set(m["per_family"]) == set(doc["families"])
        assert m["nan_count"] == 0
    # The exact fitter is never beaten by any other clamped-model method.
    assert methods["exact-batched"]["miss_count"] == 0
    assert methods["exact-single"]["miss_count"] == 0
    assert doc["exact_worst_miss"] is None
    assert methods["exact-batched"]["curves_checked"] == 4 * len(doc["families"])
    assert doc["speedup_exact_vs_scipy"]["ratio"] > 0
    npp = doc["numpy_path"]
    assert npp["samples"] == 1000 and npp["batch_s"] > 0 and npp["fit_one_us"] > 0
    assert {t["name"] for t in doc["targets"]} and all("met" in t for t in doc["targets"])
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(tmp_path.glob(".bench*"))  # no temporary left behind

    table = runner.invoke(app, ["bench", "fit", "--quick", *TINY])
    assert table.exit_code == 0, table.output
    for text in ("exact batched", "optx LM vmap", "scipy loop", "polyfit*", "% worse",
                 "apex_before_0", "fit_one", "numpy path (no JAX)"):
        assert text in table.stdout


def test_bad_sizes_and_families_are_usage_errors():
    runner = CliRunner()
    assert runner.invoke(app, ["bench", "fit", "--sizes", "0,abc"]).exit_code == 2
    res = runner.invoke(app, ["bench", "fit", "--families", "wavy"])
    assert res.exit_code == 2
    assert "unknown families" in res.stderr


def test_miss_rule_counts_relative_excess_nan_and_ignores_round_off():
    best = np.array([1.0, 1.0, 1.0, 1e-26, 4.0])
    acc = {
        "fam": dict(
            n_points=4,
            best=best,
            tol=np.full(5, 4 * (1e-8 * 100.0) ** 2),
            sse={
                "m": np.array([1.0005, 1.002, np.nan, 1e-24, 9.0]),
            },
        )
    }
    s = bench_fit._scores(acc, "m")
    # 1.0005 x best is a tie, 1.002 x is a miss, round-off on an exact fit is a tie,
    # 9 vs 4 is a miss; the NaN curve is counted as NaN, not as a miss.
    assert s["miss_count"] == 2
    assert s["nan_count"] == 1
    assert s["miss_pct"] == 40.0
    expected = np.mean(
        np.sqrt(np.array([1.0005, 1.002, 1e-24, 9.0]) / 4)
        - np.sqrt(np.array([1.0, 1.0, 1e-26, 4.0]) / 4)
    )
    assert s["mean_excess_rms"] == expected
