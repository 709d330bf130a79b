"""Many samples' bands on a Dask distributed cluster (``--scheduler``).

Samples are submitted to the cluster's scheduler in tasks of a few samples each
(:func:`task_size`: about eight tasks per worker thread, at most
:data:`MAX_SAMPLES_PER_TASK` samples each, one sample per task for small jobs; the last
ones smaller, :func:`task_bounds`), so the scheduler's per-task cost is paid once per
few samples and the workers finish together; each sample is the
in-process computation itself (:func:`gonio_fit.uncertainty.bands_for_sample`
with the sample's own seed), so the result does not depend on the cluster, the
number of workers, the task size or the order tasks run in. Results are fetched as they finish
(``distributed.as_completed``) and their futures released, so a worker lost
mid-run costs only the tasks it was running or holding unfetched (a few samples
each): the scheduler reruns those on the other workers (and on the one its nanny
restarts). Progress is Dask's completion count, in samples, passed to the caller's
callback; nothing here writes to stderr.

The workers need gonio-fit installed; ``scheduler="local"`` starts a
``distributed.LocalCluster`` (:func:`local_cluster`) with one single-threaded worker
process per core (the emcee path is Python-bound: processes, not threads) and closes
it afterwards. That cluster runs with :data:`LOCAL_CLUSTER_CONFIG`: with Dask's
defaults its own periodic work (the workers' statistical profiler every 10 ms, event
loop ticks every 20 ms, system monitors every 500 ms, work stealing, in every worker
and in this process, which holds the scheduler and the nannies) cost 0.15 CPU s per
second, 28 % of the serial path's CPU time for 40 samples on 2 loaded cores; with it
0.026 CPU s per second, 6 % (``gonio bench bands --dask N --clusters defaults,gonio``
measures both side by side). The rest of a small cluster's overhead against the serial
path is not Dask's: a sample's own CPU time in a worker's task thread is the same as
in a plain process of a process pool (1.01x, 96 samples each on 2 workers, the two
interleaved in one run; no cyclic collections in the tasks, no memory growth, BLAS
helper threads idle), and both are ~9 % above one process alone on this 2-core
machine: two busy processes slow each other whatever runs them
(``gonio bench bands --dask N`` puts the cluster beside such a pool and a serial
process, interleaved in blocks, so the host's drift hits all three alike). Per task
Dask adds little: a task of 16 samples sends 15 kB and gets 10 kB a sample back (the
draws, 288 kB a sample, only for ``keep_draws``); an empty task costs 4-8 worker-ms
against seconds of emcee; an idle 2-worker cluster costs its workers 5 CPU ms a second
each and the process holding the scheduler and nannies 12.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Sequence

__all__ = ["LOCAL_CLUSTER_CONFIG", "MAX_SAMPLES_PER_TASK", "local_cluster", "map_bands",
           "task_bounds", "task_size"]

#: Most samples in one task: a lost worker costs at most this many samples per task
#: it held, and a task of emcee samples still takes seconds, far above the scheduler's
#: per-task cost (milliseconds).
MAX_SAMPLES_PER_TASK = 16
#: Tasks per worker thread aimed at, so the last tasks do not leave workers idle.
TASKS_PER_THREAD = 8

#: Dask settings for the cluster :func:`local_cluster` starts (its scheduler, nannies
#: and worker processes; a cluster at an address keeps its own). Each task is seconds
#: of Python-bound emcee, so what Dask does around it is pure cost: on 2 cores every
#: periodic callback takes CPU (and, in a worker, the GIL) from the samples.
LOCAL_CLUSTER_CONFIG = {
    # The profiler samples the running task's stack every 10 ms, taking the GIL from it.
    "distributed.worker.profile.enabled": False,
    # Tasks are alike and queued on the scheduler; stealing only moves work around.
    "distributed.scheduler.work-stealing": False,
    # Event-loop health checks (every 20 ms by default in every process).
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.tick.cycle": "5s",
    "distributed.admin.tick.limit": "30s",
    # psutil CPU/memory/network/disk samples (every 500 ms by default in every process).
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.admin.system-monitor.disk": False,
    "distributed.admin.system-monitor.gil.enabled": False,
    # Memory limits still enforced (a runaway worker is restarted), checked less often.
    "distributed.worker.memory.monitor-interval": "1s",
    # Dask's default environment without MALLOC_TRIM_THRESHOLD_=65536: setting it fixes
    # glibc's mmap threshold at 128 kB, so every draws-sized numpy array is mapped and
    # unmapped (3.4x the page faults, +5 % CPU per sample, measured in a thread).
    "distributed.nanny.pre-spawn-environ": {"OMP_NUM_THREADS": 1, "MKL_NUM_THREADS": 1},
}


def task_size(n_samples: int, threads: int) -> int:
    """Samples per task for ``n_samples`` on a cluster of ``threads`` worker threads."""
    per = n_samples // max(1, TASKS_PER_THREAD * threads)
    return int(min(MAX_SAMPLES_PER_TASK, max(1, per)))


def task_bounds(n_samples: int, threads: int) -> list[tuple[int, int]]:
    """(start, stop) of each task, in submission order: tasks of :func:`task_size`
    samples, the last ``threads`` tasks' worth split four ways, so that the workers
    finish within a few samples of each other instead of one task (16 samples, ~9 s)."""
    size = task_size(n_samples, threads)
    tail = max(1, size // 4)
    bounds: list[tuple[int, int]] = []
    a = 0
    while a < n_samples:
        stop = min(n_samples, a + (size if n_samples - a > threads * size else tail))
        bounds.append((a, stop))
        a = stop
    return bounds


def _run_samples(compute: Callable, samples: Sequence, seeds: Sequence[int], options: dict):
    """One task: the samples in order, each exactly as the serial path computes it."""
    return [compute(s, seed=int(seed), **options) for s, seed in zip(samples, seeds,
                                                                     strict=True)]


def local_cluster(n_workers: int | None = None):
    """A started ``distributed.LocalCluster`` of ``n_workers`` (default: one per core)
    single-threaded worker processes, with :data:`LOCAL_CLUSTER_CONFIG`."""
    import dask
    from distributed import LocalCluster

    with dask.config.set(LOCAL_CLUSTER_CONFIG):
        # (silence_logs: the nanny's shutdown warnings are not the user's business)
        return LocalCluster(n_workers=n_workers or os.cpu_count() or 1, threads_per_worker=1,
                            processes=True, dashboard_address=None,
                            silence_logs=logging.ERROR)


def _client(scheduler):
    """(client, what to close afterwards) for an address, ``"local"`` or a client."""
    from distributed import Client

    if isinstance(scheduler, Client):
        return scheduler, ()  # the caller's: left open
    if scheduler == "local":
        cluster = local_cluster()
        client = Client(cluster, set_as_default=False)
        return client, (client, cluster)
    client = Client(scheduler, set_as_default=False)
    return client, (client,)


def map_bands(
    compute: Callable,
    samples: Sequence,
    seeds: Sequence[int],
    *,
    scheduler,
    progress: Callable[[int, int], None] | None = None,
    **options,
) -> list:
    """``[compute(s, seed=seed, **options) for s, seed in zip(samples, seeds)]`` on the
    Dask cluster at ``scheduler`` (an address, ``"local"``, or a connected
    ``distributed.Client``, which stays open), in the samples' order."""
    if not samples:
        return []
    from distributed import as_completed

    client, owned = _client(scheduler)
    try:
        bounds = task_bounds(len(samples), sum(client.nthreads().values()) or 1)
        futures = [client.submit(_run_samples, compute, list(samples[a:b]), list(seeds[a:b]),
                                 options, pure=False)
                   for a, b in bounds]
        index = {f.key: a for f, (a, _) in zip(futures, bounds, strict=True)}
        out: list = [None] * len(samples)
        pending = as_completed(futures, loop=client.loop, with_results=True)
        del futures  # as_completed holds them; each is dropped once fetched
        done = 0
        for future, results in pending:
            a = index[future.key]
            out[a:a + len(results)] = results
            future.release()
            for _ in results:
                done += 1
                if progress is not None:
                    progress(done, len(out))
        return out
    finally:
        for thing in owned:
            thing.close()
