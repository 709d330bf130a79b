"""Bands on a Dask cluster: the serial path's numbers, also when a worker dies mid-run."""

from __future__ import annotations

import numpy as np
from distributed import Client, LocalCluster

from gonio_fit.testing.synthetic import simulated_panels
from gonio_fit.uncertainty import bands_for_sample, bands_for_samples

# Short chains: the test is about where the work runs, not about the posterior.
FAST = {"min_steps": 60, "max_steps": 60, "ess_target": 0, "band_angles_deg": [15.0, 45.0, 110.0]}


def _same(a, b) -> bool:
    return all(np.array_equal(getattr(a, k), getattr(b, k))
               for k in ("curve", "intervals", "draws", "levels", "angles_deg"))


def test_cluster_gives_the_serial_bands_even_when_a_worker_is_killed():
    samples = [s for _, s in simulated_panels("interior", 4, 5)]
    serial = bands_for_samples(samples, seed=3, **FAST)
    # Per-sample seeds: sample i is bands_for_sample with seed 3 + i.
    assert _same(serial[2], bands_for_sample(samples[2], seed=5, **FAST))
    assert not np.array_equal(serial[0].draws, serial[1].draws)

    calls, killed = [], []
    # In-process workers (threads) share this process's imports and compiled kernels,
    # so the test takes seconds; one is shut down abruptly while it computes a sample.
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                      dashboard_address=None) as cluster, Client(cluster) as client:

        def kill_a_busy_worker(done, total):
            calls.append((done, total))
            if killed:
                return
            busy = [w for w, keys in client.processing().items() if keys]
            if busy:
                worker = next(w for w in cluster.workers.values() if w.address == busy[0])
                cluster.sync(worker.close, executor_wait=False, reason="killed by the test")
                killed.append(busy[0])

        out = bands_for_samples(samples, seed=3, scheduler=cluster.scheduler_address,
                                progress=kill_a_busy_worker, **FAST)
        workers_after = len(client.scheduler_info()["workers"])
    assert killed, "no worker was busy after the first result"
    assert workers_after == 1  # the other worker finished its samples
    assert calls == [(k, 4) for k in range(1, 5)]  # each sample reported once
    assert all(_same(a, b) for a, b in zip(serial, out, strict=True))


def test_many_samples_go_in_tasks_of_a_few():
    from gonio_fit.uncertainty.cluster import MAX_SAMPLES_PER_TASK, task_size

    assert task_size(4, 2) == 1  # small jobs: one sample per task
    assert task_size(1000, 2) == MAX_SAMPLES_PER_TASK
    assert task_size(160, 2) == 10
    assert task_size(100_000, 64) == MAX_SAMPLES_PER_TASK


def test_the_last_tasks_are_smaller_and_all_samples_go_once():
    from gonio_fit.uncertainty.cluster import task_bounds

    for n, threads in [(1, 1), (4, 2), (20, 1), (161, 2), (1000, 2), (100_003, 64)]:
        bounds = task_bounds(n, threads)
        assert [a for a, _ in bounds] == [0] + [b for _, b in bounds[:-1]]
        assert bounds[-1][1] == n
    sizes = [b - a for a, b in task_bounds(1000, 2)]
    assert sizes[0] == 16 and sizes[-1] == 4 and sizes == sorted(sizes, reverse=True)
    assert sum(s for s in sizes if s < 16) <= 2 * 16  # about one task per thread, split


def test_tasks_of_several_samples_give_the_serial_bands():
    samples = [s for _, s in simulated_panels("interior", 20, 8)]
    serial = bands_for_samples(samples, seed=1, **FAST)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                      dashboard_address=None) as cluster:
        seen = []
        out = bands_for_samples(samples, seed=1, scheduler=cluster.scheduler_address,
                                progress=lambda done, total: seen.append(done), **FAST)
        with Client(cluster, set_as_default=False) as client:
            # a connected client (the bench's blocks): used, and left open
            again = bands_for_samples(samples[:2], seed=1, scheduler=client, **FAST)
            assert client.status == "running"
    assert seen == list(range(1, 21))
    assert all(_same(a, b) for a, b in zip(serial, out, strict=True))
    assert all(_same(a, b) for a, b in zip(serial[:2], again, strict=True))


def test_the_local_cluster_runs_quiet_worker_processes_with_the_serial_bands():
    import os

    from gonio_fit.uncertainty.cluster import local_cluster

    samples = [s for _, s in simulated_panels("flat", 2, 4)]
    serial = bands_for_samples(samples, seed=2, **FAST)
    with local_cluster(1) as cluster, Client(cluster, set_as_default=False) as client:
        # a real worker process, with the settings that keep Dask's own work off the cores
        (pid,) = client.run(os.getpid).values()
        assert pid != os.getpid()
        (callbacks,) = client.run(lambda dask_worker: list(dask_worker.periodic_callbacks)).values()
        assert "profile" not in callbacks and "heartbeat" in callbacks
        assert "stealing" not in cluster.scheduler.extensions
        # no MALLOC_TRIM_THRESHOLD_ of Dask's (it costs the samples page faults)
        trim = client.run(lambda: os.environ.get("MALLOC_TRIM_THRESHOLD_"))
        assert list(trim.values()) == [os.environ.get("MALLOC_TRIM_THRESHOLD_")]
        out = bands_for_samples(samples, seed=2, scheduler=cluster.scheduler_address, **FAST)
    assert all(_same(a, b) for a, b in zip(serial, out, strict=True))
