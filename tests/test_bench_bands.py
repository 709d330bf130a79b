"""``gonio bench bands --dask``: the arms interleaved in blocks, figures from block ratios."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner


def test_the_interleaved_arms_give_the_serial_bands_and_block_figures():
    from gonio_fit.cli.main import app

    # The serial path runs in a one-process pool (the 'processes' arm's code), the
    # cluster in a worker process of its own.
    res = CliRunner().invoke(app, ["bench", "bands", "--dask", "2", "--workers", "1",
                                   "--block", "1", "--clusters", "gonio", "--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.output)
    assert doc["version"] == 3 and doc["blocks"] == 2 and doc["serial_samples_timed"] == 2
    (gonio,) = doc["rows"]
    assert gonio["config"] == "gonio" and gonio["workers"] == 1
    assert gonio["identical_to_serial"] and gonio["identical_across_arms"]
    assert gonio["vs_serial"]["cpu_pct"]["blocks"] == 2 and "vs_processes" not in gonio
    from gonio_fit.cli.bench_bands import _dask_table

    text = _dask_table(doc)
    assert "gonio x 1: wall beyond the serial time split over 1 worker(s)" in text
    assert gonio["tasks_per_s_per_worker"] > 0 and gonio["cold_s"] > 0
    assert doc["two_process_penalty"] == {} and "estimate_100k_dask_only_h" not in doc
    assert doc["payload"]["result_with_draws_bytes_per_sample"] > 200_000  # the draws
    assert doc["payload"]["result_bytes_per_sample"] < 50_000  # what tasks send back
    assert doc["empty_task_ms"] > 0 and doc["estimate_100k_h"] > 0


def test_block_ratios_weigh_the_serial_subset_and_split_the_cpu():
    from gonio_fit.cli.bench_bands import _against_pool, _block_ratios, _idle_s

    # The serial arm ran 1 sample of 4 that weighs a fifth of the block: 2 s wall, 2 CPU
    # s (1.8 in the sample's thread), so 10 s and 10 CPU s for the whole block.
    serial = {"wall_s": 2.0, "cpu_s": 2.0, "task_cpu": 1.8}
    arm = {"k": 2, "wall_s": 5.5, "cpu_s": 11.5, "idle_s": 0.5, "tasks": 4,
           "task_cpu": 10.0, "task_cpu_sub": 1.98}
    r = _block_ratios(serial, arm, (5.0, 1.0))
    assert r["wall_pct"] == pytest.approx(10.0) and r["steady_pct"] == pytest.approx(5.0)
    assert r["beyond_split_pct"] == pytest.approx(100 * (5.5 - 10 / 2) / 10)
    assert r["cpu_pct"] == pytest.approx(15.0) and r["in_task_pct"] == pytest.approx(10.0)
    assert r["own_cpu_pct"] == pytest.approx(100 * (1.5 / 10 - 0.2 / 2))
    pool = {**arm, "wall_s": 5.0, "cpu_s": 10.0, "idle_s": 0.0}
    v = _against_pool(arm, pool)
    assert v["wall_pct"] == pytest.approx(10.0) and v["cpu_pct"] == pytest.approx(15.0)
    assert v["steady_pct"] == pytest.approx(100 * (10.5 / 10 - 1))
    assert v["ms_per_task"] == pytest.approx(250.0)

    class B:  # a result's timestamps: worker 7 busy 1-4 s, worker 8 2-3 s, in 0-5 s
        def __init__(self, pid, t0, t1):
            self.diagnostics = {"pid": pid, "t_start": t0, "t_end": t1}

    assert _idle_s([B(7, 1, 2), B(7, 2, 4), B(8, 2, 3)], 2, 0.0, 5.0) == pytest.approx(6.0)
    assert _idle_s([B(7, 0, 5)], 2, 0.0, 5.0) == pytest.approx(5.0)  # one worker unused


def test_the_dask_bench_refuses_an_unknown_configuration():
    from gonio_fit.cli.main import app

    res = CliRunner().invoke(app, ["bench", "bands", "--dask", "2", "--clusters", "threads"])
    assert res.exit_code == 2 and "--clusters" in res.output
