"""Many samples' bands on a Dask distributed cluster (``--scheduler``).

One task per sample, submitted to the cluster's scheduler; each task is the
in-process computation itself (:func:`gonio_fit.uncertainty.bands_for_sample`
with the sample's own seed), so the result does not depend on the cluster, the
number of workers or the order tasks run in. Results are fetched as they finish
(``distributed.as_completed``) and their futures released, so a worker lost
mid-run costs only the tasks it was running or holding unfetched: the scheduler
reruns those on the other workers (and on the one its nanny restarts). Progress is
Dask's completion count, passed to the caller's callback; nothing here writes to
stderr.

The workers need gonio-fit installed; ``scheduler="local"`` starts a
``distributed.LocalCluster`` with one single-threaded worker process per core (the
emcee path is Python-bound: processes, not threads) and closes it afterwards.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence

__all__ = ["map_bands"]


def _client(scheduler: str):
    """(client, cluster or None) for an address or ``"local"``."""
    from distributed import Client, LocalCluster

    if scheduler == "local":
        cluster = LocalCluster(n_workers=os.cpu_count() or 1, threads_per_worker=1,
                               processes=True, dashboard_address=None)
        return Client(cluster, set_as_default=False), cluster
    return Client(scheduler, set_as_default=False), None


def map_bands(
    compute: Callable,
    samples: Sequence,
    seeds: Sequence[int],
    *,
    scheduler: str,
    progress: Callable[[int, int], None] | None = None,
    **options,
) -> list:
    """``[compute(s, seed=seed, **options) for s, seed in zip(samples, seeds)]`` on the
    Dask cluster at ``scheduler`` (an address, or ``"local"``), in the samples' order."""
    if not samples:
        return []
    from distributed import as_completed

    client, cluster = _client(scheduler)
    try:
        futures = [client.submit(compute, s, seed=int(seed), pure=False, **options)
                   for s, seed in zip(samples, seeds, strict=True)]
        index = {f.key: i for i, f in enumerate(futures)}
        out: list = [None] * len(futures)
        pending = as_completed(futures, with_results=True)
        del futures  # as_completed holds them; each is dropped once fetched
        for done, (future, result) in enumerate(pending, start=1):
            out[index[future.key]] = result
            future.release()
            if progress is not None:
                progress(done, len(out))
        return out
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
