"""``gonio bench bands --dask``: the plain-process control beside the clusters."""

from __future__ import annotations

import json

from typer.testing import CliRunner


def test_the_plain_process_control_gives_the_serial_bands():
    from gonio_fit.cli.main import app

    res = CliRunner().invoke(app, ["bench", "bands", "--dask", "1", "--workers", "1",
                                   "--clusters", "processes", "--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.output)
    (plain,) = doc["rows"]
    assert plain["config"] == "processes" and plain["identical_to_serial"]
    assert plain["workers_cpu_s"] > 0  # the tasks' CPU seconds, counted in the worker
    assert "vs_processes" not in plain and doc["estimate_64_cores_100k_dask_only_h"] is None


def test_a_cluster_is_compared_with_the_pool_of_its_own_size():
    from gonio_fit.cli.bench_bands import _against_processes

    keys = ("overhead_pct", "overhead_cpu_pct", "in_task_slowdown_pct", "dask_cpu_pct")

    def row(config, k, v):
        return {"config": config, "workers": k, **dict.fromkeys(keys, v)}

    rows = [row("gonio", 1, 5.0), row("gonio", 2, 30.0), row("processes", 2, 25.0),
            row("defaults", 2, 40.0)]
    _against_processes(rows)
    assert "vs_processes" not in rows[0] and "vs_processes" not in rows[2]
    assert rows[1]["vs_processes"] == dict.fromkeys(keys, 5.0)
    assert rows[3]["vs_processes"] == dict.fromkeys(keys, 15.0)


def test_the_dask_bench_refuses_an_unknown_configuration():
    from gonio_fit.cli.main import app

    res = CliRunner().invoke(app, ["bench", "bands", "--dask", "2", "--clusters", "threads"])
    assert res.exit_code == 2 and "--clusters" in res.output
