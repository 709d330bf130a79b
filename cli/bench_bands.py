"""``gonio bench bands``: uncertainty bands, speed against error, side by side in one run.

Simulated panels (seeded, :func:`gonio_fit.testing.synthetic.simulated_panels`) in
three families -- interior (theta_c well inside the measured range), near_bound
(theta_c close to theta_max) and flat (no travel) -- at 15/25/45/75/110 degrees
with 3 replicates and known sigma. For each sample a
long emcee chain is the reference; every method's 5 % and 95 % band edges at the
measured angles are compared with it (error in units of the reference 90 % band
width), and its 90 % band is checked against the true curve (coverage).
"""

from __future__ import annotations

import logging
import os
import time

import typer
from gonio_fit.cli._common import envelope, fail, print_json

FAMILIES = ("interior", "near_bound", "flat")


def simulate(family: str, count: int, seed: int):
    """``count`` (truth (3, 3), Sample) pairs of one family, deterministic per seed."""
    from gonio_fit.testing.synthetic import simulated_panels

    return simulated_panels(family, count, seed)


def _edges(bands):
    """The 5 % and 95 % band edges: (3, M, 2)."""
    import numpy as np

    from gonio_fit.uncertainty.levels import BAND_90

    lv = list(np.round(bands.levels, 6))
    return bands.curve[..., [lv.index(BAND_90[0]), lv.index(BAND_90[1])]]


def run_bench(quick: bool, seed: int = 0, *, per_family: int | None = None,
              ref_steps: int | None = None, lengths: tuple[int, ...] | None = None,
              reps: int | None = None) -> dict:
    """The benchmark; the keyword sizes override the --quick / full defaults."""
    import numpy as np

    import gonio_fit
    from gonio_fit.testing.synthetic import ANGLES_5
    from gonio_fit.uncertainty import DEFAULT_SIGMA_LAB as SIGMA
    from gonio_fit.uncertainty import bands_for_sample, laplace_batch
    from gonio_fit.uncertainty.levels import BAND_90, MEDIAN

    per_family = per_family or (4 if quick else 12)
    ref_steps = ref_steps or (800 if quick else 4000)
    lengths = lengths or ((60, 120) if quick else (40, 80, 160, 320))
    reps = reps or (25 if quick else 100)
    band_angles = np.array(ANGLES_5)
    levels = (BAND_90[0], MEDIAN, BAND_90[1])
    data = {f: simulate(f, per_family, seed + k) for k, f in enumerate(FAMILIES)}

    def truth_curve(truth):
        return np.asarray(gonio_fit.data_points(band_angles, truth[:, 0], truth[:, 1], truth[:, 2]))

    # Warm-up (JIT compiles) outside the timings.
    t = time.perf_counter()
    warm = data["interior"][0][1]
    bands_for_sample(warm, method="laplace", sigma=SIGMA, band_angles_deg=band_angles,
                     levels=levels)
    bands_for_sample(warm, method="emcee", sigma=SIGMA, band_angles_deg=band_angles,
                     levels=levels, log_prob="jax", min_steps=20, max_steps=20)
    compile_s = time.perf_counter() - t

    refs = {}
    for fam, items in data.items():
        refs[fam] = [
            _edges(bands_for_sample(s, method="emcee", sigma=SIGMA, band_angles_deg=band_angles,
                                    levels=levels, seed=seed + 1000, n_walkers=64,
                                    min_steps=ref_steps, max_steps=ref_steps))
            for _, s in items
        ]

    configs = [(f"emcee {n} steps", dict(method="emcee", min_steps=n, max_steps=n, ess_target=0))
               for n in lengths]
    configs.append(("emcee default (adaptive)", dict(method="emcee")))
    configs.append(("emcee default, jax log-prob", dict(method="emcee", log_prob="jax")))
    configs.append(("laplace (+ emcee fallback)", dict(method="laplace")))
    rows = []
    for name, kw in configs:
        row = {"method": name, "families": {}}
        times, esss = [], []
        for fam, items in data.items():
            errs, cover = [], []
            for (truth, s), ref in zip(items, refs[fam], strict=True):
                t0 = time.perf_counter()
                b = bands_for_sample(s, sigma=SIGMA, band_angles_deg=band_angles, levels=levels,
                                     seed=seed, **kw)
                times.append(time.perf_counter() - t0)
                ch = b.diagnostics["channels"].values()
                esss += [d["ess"] for d in ch if "ess" in d]
                e = _edges(b)
                width = np.maximum(ref[..., 1] - ref[..., 0], 1e-12)
                errs.append(np.max(np.abs(e - ref) / width[..., None]))
                tcurve = truth_curve(truth)
                cover.append(np.mean((e[..., 0] <= tcurve) & (tcurve <= e[..., 1])))
            row["families"][fam] = {
                "band_error_max": float(np.max(errs)),
                "band_error_median": float(np.median(errs)),
                "coverage90": float(np.mean(cover)),
            }
        row["s_per_sample_median"] = float(np.median(times))
        row["s_per_sample_max"] = float(np.max(times))
        row["ess_median"] = float(np.median(esss)) if esss else None
        rows.append(row)

    # Laplace, batched over many samples (time per sample), errors against the refs.
    allitems = [(fam, truth, s) for fam, items in data.items() for truth, s in items]
    lab = np.stack([np.asarray(s.lab) for _, _, s in allitems] * reps)
    angles = np.asarray(allitems[0][2].angles_deg)
    laplace_batch(angles, lab, sigma=SIGMA, levels=levels, band_angles_deg=band_angles)
    t0 = time.perf_counter()
    lb = laplace_batch(angles, lab, sigma=SIGMA, levels=levels, band_angles_deg=band_angles)
    batch_s = (time.perf_counter() - t0) / len(lab)
    row = {"method": f"laplace batched (N={len(lab)}, flags only)", "families": {}}
    reliable = lb.reliable()
    for fam in FAMILIES:
        errs, cover, frac = [], [], []
        for i, (f, truth, _) in enumerate(allitems):
            if f != fam:
                continue
            ref = refs[fam][[k for k, a in enumerate(allitems) if a[0] == fam].index(i)]
            e = lb.curve[i][..., [0, 2]]
            width = np.maximum(ref[..., 1] - ref[..., 0], 1e-12)
            errs.append(np.max(np.abs(e - ref) / width[..., None]))
            tcurve = truth_curve(truth)
            cover.append(np.mean((e[..., 0] <= tcurve) & (tcurve <= e[..., 1])))
            frac.append(np.mean(reliable[i]))
        row["families"][fam] = {
            "band_error_max": float(np.max(errs)),
            "band_error_median": float(np.median(errs)),
            "coverage90": float(np.mean(cover)),
            "reliable_fraction": float(np.mean(frac)),
        }
    row["s_per_sample_median"] = batch_s
    row["s_per_sample_max"] = batch_s
    row["ess_median"] = None
    rows.append(row)
    return {
        "quick": quick,
        "samples_per_family": per_family,
        "reference": f"emcee, 64 walkers x {ref_steps} steps",
        "sigma": list(SIGMA),
        "angles_deg": list(ANGLES_5),
        "compile_s": compile_s,
        "rows": rows,
        "targets": {"emcee_s_per_sample": 0.5, "emcee_ess": 1000, "laplace_batched_s": 1e-3},
    }


def _table(result: dict) -> str:
    head = f"{'method':<40} {'s/sample':>10} {'ESS':>7} "
    head += " ".join(f"{f + ' err/cov':>22}" for f in FAMILIES)
    lines = [head, "-" * len(head)]
    for r in result["rows"]:
        ess = "-" if r["ess_median"] is None else f"{r['ess_median']:.0f}"
        cells = " ".join(
            f"{r['families'][f]['band_error_max']:>10.3f} / {r['families'][f]['coverage90']:>8.2f}"
            .rjust(22)
            for f in FAMILIES
        )
        lines.append(f"{r['method']:<40} {r['s_per_sample_median']:>10.2e} {ess:>7} {cells}")
    lines.append(
        f"err = max |5%/95% edge - reference| / reference 90% width; cov = 90% band "
        f"coverage of the true curve; reference: {result['reference']}; "
        f"{result['samples_per_family']} samples per family; JIT warm-up "
        f"{result['compile_s']:.1f} s (not in the timings)."
    )
    return "\n".join(lines)


def _timed_bands(sample, *, seed: int, **options):
    """:func:`bands_for_sample` with, in ``diagnostics``: ``cpu_s``, the CPU seconds of
    the thread that computed it (a worker's own event loop and this process's other
    threads are not in it), ``t_start`` / ``t_end`` (``time.time()``) and ``pid``."""
    import dataclasses

    from gonio_fit.uncertainty import bands_for_sample

    t, w = time.thread_time(), time.time()
    b = bands_for_sample(sample, seed=seed, **options)
    return dataclasses.replace(b, diagnostics={
        **b.diagnostics, "cpu_s": time.thread_time() - t, "t_start": w, "t_end": time.time(),
        "pid": os.getpid()})


#: Configurations ``--clusters`` can name: the LocalCluster ``--scheduler local``
#: starts; the control: the same tasks on a plain process pool of the same size, no
#: Dask (what k busy processes cost this machine by themselves); that cluster with
#: tasks that send the posterior draws back (``gonio fit --corner``); and Dask's
#: defaults (a plain LocalCluster, the "before"). Started in this order.
CLUSTERS = ("gonio", "processes", "draws", "defaults")
#: The 100,000-sample estimate's cluster: single-threaded workers.
CORES_ESTIMATE = 64


def _start_cluster(config: str, k: int):
    from distributed import LocalCluster

    from gonio_fit.uncertainty.cluster import local_cluster

    if config == "defaults":
        return LocalCluster(n_workers=k, threads_per_worker=1, processes=True,
                            dashboard_address=None, silence_logs=logging.ERROR)
    return local_cluster(k)


def _idle_s(results, k: int, t0: float, t1: float) -> float:
    """Worker-seconds of a block before each worker's first sample and after its last
    (filling and draining the pipeline, which a whole run pays once, not per block)."""
    spans: dict[int, list[float]] = {}
    for b in results:
        d = b.diagnostics
        span = spans.setdefault(d["pid"], [d["t_start"], d["t_end"]])
        span[0], span[1] = min(span[0], d["t_start"]), max(span[1], d["t_end"])
    idle = sum(max(0.0, a - t0) + max(0.0, t1 - z) for a, z in spans.values())
    return idle + (k - len(spans)) * (t1 - t0)


class _ClusterArm:
    """A LocalCluster of ``k`` workers, started once, then fed block after block through
    :func:`~gonio_fit.uncertainty.cluster.map_bands` on one client."""

    def __init__(self, config: str, k: int, options: dict, shared=None):
        self.config, self.k, self.options = config, k, options
        self.cluster, self.client = shared or (None, None)

    def start(self, samples, seeds) -> float | None:
        from distributed import Client

        from gonio_fit.uncertainty.cluster import map_bands

        if self.client is not None:
            return None  # a cluster started by another arm
        t0 = time.perf_counter()
        self.cluster = _start_cluster(self.config, self.k)
        self.client = Client(self.cluster, set_as_default=False)
        map_bands(_timed_bands, samples, seeds, scheduler=self.client, **self.options)
        return time.perf_counter() - t0

    def _workers_cpu(self) -> float:
        return sum(self.client.run(time.process_time).values())

    def run(self, samples, seeds) -> tuple[float, float, list]:
        """(wall seconds, CPU seconds of the workers and this process, bands)."""
        from gonio_fit.uncertainty.cluster import map_bands

        done = []
        w0, c0, t0 = self._workers_cpu(), time.process_time(), time.time()
        self.t0 = t0
        out = map_bands(_timed_bands, samples, seeds, scheduler=self.client,
                        progress=lambda k, n: done.append(k), **self.options)
        wall, self.here_cpu = time.time() - t0, time.process_time() - c0
        return wall, self._workers_cpu() - w0 + self.here_cpu, out

    def empty_task_ms(self, n: int = 200) -> float:
        """Worker-milliseconds per task of ``n`` tasks that do nothing: Dask's own cost
        of one task (submit, schedule, run, send back, release)."""
        t0 = time.perf_counter()
        self.client.gather(self.client.map(_nothing, range(n), pure=False))
        return 1000.0 * self.k * (time.perf_counter() - t0) / n

    def close(self) -> None:
        if self.cluster is not None:
            self.client.close()
            self.cluster.close()


def _nothing(i):
    return i


def _pool_task(samples, seeds, options):
    """A task on the plain process pool: (its process's CPU seconds, the bands)."""
    from gonio_fit.uncertainty.cluster import _run_samples

    c = time.process_time()
    out = _run_samples(_timed_bands, samples, seeds, options)
    return time.process_time() - c, out


class _PoolArm:
    """The control: the cluster's tasks (same bounds) on ``k`` plain worker processes
    (``concurrent.futures``, spawned as Dask's are), no Dask. With ``one_task``: the
    serial path, all of a block's samples in one task of a one-process pool, so that
    it runs in a process of its own, as ``gonio fit --bands emcee`` does, and not here
    beside the clusters' schedulers and nannies (an idle 2-worker cluster of
    :func:`~gonio_fit.uncertainty.cluster.local_cluster` costs the process that holds
    it ~12 CPU ms a second; with Dask's defaults ~80)."""

    config = "processes"

    def __init__(self, k: int, options: dict, one_task: bool = False):
        self.k, self.options, self.one_task, self.pool = k, options, one_task, None

    def start(self, samples, seeds, **options) -> float:
        """Seconds to start and run a first batch (its bands: ``first``)."""
        import concurrent.futures
        import multiprocessing

        t0 = time.perf_counter()
        self.pool = concurrent.futures.ProcessPoolExecutor(
            self.k, mp_context=multiprocessing.get_context("spawn"))
        self.first = self.run(samples, seeds, **options)[2]
        return time.perf_counter() - t0

    def run(self, samples, seeds, **options) -> tuple[float, float, list]:
        """(wall seconds, CPU seconds of the worker processes, bands)."""
        from gonio_fit.uncertainty.cluster import task_bounds

        t0 = self.t0 = time.time()
        bounds = [(0, len(samples))] if self.one_task else task_bounds(len(samples), self.k)
        futures = [self.pool.submit(_pool_task, samples[a:b], seeds[a:b],
                                    {**self.options, **options}) for a, b in bounds]
        done = [f.result() for f in futures]
        return time.time() - t0, sum(c for c, _ in done), [b for _, bs in done for b in bs]

    def close(self) -> None:
        if self.pool is not None:
            self.pool.shutdown()


def _block_ratios(serial: dict, arm: dict, work: tuple[float, float]) -> dict:
    """One block's figures of one arm against the serial arm, in %.

    ``serial``: wall_s, cpu_s (its process), task_cpu (its samples' threads);
    ``arm``: k, wall_s, cpu_s (its worker processes; a cluster's also this process's,
    which holds its scheduler, nannies and client), idle_s (:func:`_idle_s`),
    task_cpu (all the block's samples), task_cpu_sub (those the serial arm ran).
    ``work``: (all the block's samples, the serial arm's) in in-task CPU seconds of the
    other arms, so a serial arm that ran 1 sample in K is scaled by what its samples
    weigh, not by their count. overhead = k x wall / serial - 1 (core-seconds the
    serial path would not spend); beyond_split: the wall time beyond the serial time
    split evenly over the k workers, per serial second (overhead / k: the time a user
    waits beyond a perfect split, the issue's "overhead ≤ 10 % of the serial emcee
    time" read in wall time); steady: without the block's idle_s; cpu: in CPU
    seconds; in_task: the same samples' own threads; own: the CPU outside the tasks,
    less the serial process's own, per serial CPU second."""
    f = work[0] / work[1]
    s_wall, s_cpu = serial["wall_s"] * f, serial["cpu_s"] * f
    k = arm["k"]
    return {
        "wall_pct": 100.0 * (k * arm["wall_s"] / s_wall - 1),
        "beyond_split_pct": 100.0 * (arm["wall_s"] - s_wall / k) / s_wall,
        "steady_pct": 100.0 * ((k * arm["wall_s"] - arm["idle_s"]) / s_wall - 1),
        "cpu_pct": 100.0 * (arm["cpu_s"] / s_cpu - 1),
        "in_task_pct": 100.0 * (arm["task_cpu_sub"] / serial["task_cpu"] - 1),
        "own_cpu_pct": 100.0 * ((arm["cpu_s"] - arm["task_cpu"]) / s_cpu
                                - (serial["cpu_s"] - serial["task_cpu"]) / serial["cpu_s"]),
    }


def _against_pool(arm: dict, pool: dict) -> dict:
    """One block's figures of a Dask arm against the plain pool of its size (the same
    samples in the same tasks), in %, and Dask's cost per task in worker-ms."""
    return {
        "wall_pct": 100.0 * (arm["wall_s"] / pool["wall_s"] - 1),
        "steady_pct": 100.0 * ((arm["k"] * arm["wall_s"] - arm["idle_s"])
                               / (pool["k"] * pool["wall_s"] - pool["idle_s"]) - 1),
        "cpu_pct": 100.0 * (arm["cpu_s"] / pool["cpu_s"] - 1),
        "ms_per_task": 1000.0 * arm["k"] * (arm["wall_s"] - pool["wall_s"]) / arm["tasks"],
    }


def _spread(values) -> dict:
    """Median of the block figures with its spread (quartiles, extremes)."""
    import numpy as np

    v = np.asarray(list(values), float)
    q = np.percentile(v, [0, 25, 50, 75, 100])
    return {"median": float(q[2]), "p25": float(q[1]), "p75": float(q[3]),
            "min": float(q[0]), "max": float(q[4]), "blocks": len(v)}


def _summaries(per_block: list[dict]) -> dict:
    """{figure: _spread} over blocks of dicts of figures."""
    return {key: _spread(b[key] for b in per_block) for key in per_block[0]}


def _same(a, b) -> bool:
    import numpy as np

    return all(np.array_equal(getattr(a, key), getattr(b, key))
               for key in ("curve", "intervals", "levels", "angles_deg"))


def _hours_100k(per_sample_s: float, overhead_pct: float, cores: int = CORES_ESTIMATE) -> float:
    """Hours for 100,000 samples on ``cores`` single-threaded workers at ``per_sample_s``
    a sample and ``overhead_pct`` (none below 0)."""
    return 1e5 * per_sample_s * (1 + max(overhead_pct, 0) / 100) / cores / 3600.0


def run_dask_bench(n_samples: int, seed: int = 0, workers: tuple[int, ...] = (2,),
                   serial_every: int = 1, clusters: tuple[str, ...] = ("gonio", "processes"),
                   block: int | None = None) -> dict:
    """emcee bands of ``n_samples`` simulated panels: serial in this process against a
    LocalCluster of each size in ``workers`` (single-threaded worker processes) and each
    configuration in ``clusters`` (:data:`CLUSTERS`), interleaved.

    Every arm is started first (``cold_s``: start to the end of a first batch of two
    samples per worker: worker start, imports, JIT compiles). Then the samples go in
    blocks of ``block`` (default 8 x ``serial_every``) that take turns: each block
    through the serial path (in a process of its own, :class:`_PoolArm`; only every
    ``serial_every``-th sample: a serial run of 1,000 samples is ten minutes of one
    core) and through every arm, the arms' order
    rotating from block to block, so a change in the host's speed hits every arm
    alike and each block's ratios compare arms under the same conditions. Each figure
    is the median of the block ratios (:func:`_block_ratios`, :func:`_against_pool`)
    with its quartiles. Results are compared with the serial path's (same seeds) on
    every sample it ran, and across the arms on all samples. Tasks return no draws
    (as ``gonio fit --bands``), except in the ``draws`` arm.
    """
    import dataclasses
    import pickle
    import statistics

    import numpy as np

    from gonio_fit.uncertainty.cluster import task_bounds, task_size

    counts = [len(range(k, n_samples, len(FAMILIES))) for k in range(len(FAMILIES))]
    samples = [s for k, f in enumerate(FAMILIES) for _, s in simulate(f, counts[k], seed + k)]
    seeds = [seed + i for i in range(n_samples)]  # as bands_for_samples gives them
    block = block or 8 * serial_every
    plain = {"keep_draws": False}
    serial_arm = _PoolArm(1, plain, one_task=True)
    arms: dict[tuple[str, int], object] = {}
    cold: dict[tuple[str, int], float | None] = {}
    try:
        serial_cold = serial_arm.start(samples[:1], seeds[:1], keep_draws=True)
        (with_draws,) = serial_arm.first
        payload = {
            "task_args_samples": len(samples[:MAX_TASK]),
            "task_args_bytes": len(pickle.dumps((samples[:MAX_TASK], seeds[:MAX_TASK],
                                                 plain))),
            "result_bytes_per_sample": len(pickle.dumps(
                dataclasses.replace(with_draws, draws=np.empty((0, 9))))),
            "result_with_draws_bytes_per_sample": len(pickle.dumps(with_draws)),
        }
        for config in sorted(set(clusters), key=CLUSTERS.index):
            for k in workers:
                if config == "processes":
                    arm = _PoolArm(k, plain)
                elif config == "draws":
                    base = arms.get(("gonio", k))
                    arm = _ClusterArm("gonio", k, {"keep_draws": True},
                                      shared=(None, base.client) if base else None)
                else:
                    arm = _ClusterArm(config, k, plain)
                arms[config, k] = arm
                cold[config, k] = arm.start(samples[:2 * k], seeds[:2 * k])
        names = ["serial", *arms]
        blocks: list[dict] = []
        results: dict = {name: [None] * n_samples for name in names}
        for n_block, a in enumerate(range(0, n_samples, block)):
            z = min(n_samples, a + block)
            sub = [i for i in range(a, z) if i % serial_every == 0]
            rec = {}
            for name in names[n_block % len(names):] + names[:n_block % len(names)]:
                if name == "serial":
                    wall, cpu, out = serial_arm.run([samples[i] for i in sub],
                                                    [seeds[i] for i in sub])
                    rec[name] = {"wall_s": wall, "cpu_s": cpu,
                                 "task_cpu": sum(b.diagnostics["cpu_s"] for b in out)}
                    for i, b in zip(sub, out, strict=True):
                        results[name][i] = b
                    continue
                arm = arms[name]
                wall, cpu, out = arm.run(samples[a:z], seeds[a:z])
                results[name][a:z] = out
                rec[name] = {"k": arm.k, "wall_s": wall, "cpu_s": cpu,
                             "here_cpu": getattr(arm, "here_cpu", 0.0),
                             "idle_s": _idle_s(out, arm.k, arm.t0, arm.t0 + wall),
                             "tasks": len(task_bounds(z - a, arm.k)),
                             "task_cpu": sum(b.diagnostics["cpu_s"] for b in out),
                             "task_cpu_sub": sum(out[i - a].diagnostics["cpu_s"] for i in sub)}
            work_all = sum(rec[n]["task_cpu"] for n in arms)
            work_sub = sum(rec[n]["task_cpu_sub"] for n in arms)
            rec["serial"]["work"] = (work_all, work_sub)
            blocks.append(rec)
        empty_ms = {k: arm.empty_task_ms() for (c, k), arm in arms.items() if c == "gonio"}
    finally:
        for arm in (serial_arm, *arms.values()):
            arm.close()

    serial_blocks = [b["serial"] for b in blocks]
    scaled = [s["wall_s"] * s["work"][0] / s["work"][1] for s in serial_blocks]
    serial_s = sum(scaled)
    timed = sum(1 for b in results["serial"] if b is not None)
    per_sample = serial_s / n_samples
    serial_cpu_per_sample = sum(s["cpu_s"] * s["work"][0] / s["work"][1]
                                for s in serial_blocks) / n_samples
    rows = []
    for config, k in arms:
        name = (config, k)
        recs = [b[name] for b in blocks]
        wall = sum(r["wall_s"] for r in recs)
        out = results[name]
        row = {
            "config": config,
            "workers": k,
            "samples_per_task": task_size(n_samples, k),
            "samples_per_task_in_blocks": task_size(min(block, n_samples), k),
            "cold_s": cold[name],
            "wall_s": wall,
            "samples_per_s": n_samples / wall,
            "samples_per_s_per_worker": n_samples / wall / k,
            "tasks_per_s_per_worker": sum(r["tasks"] for r in recs) / wall / k,
            "idle_s_per_block": statistics.median(r["idle_s"] for r in recs),
            "vs_serial": _summaries([_block_ratios(b["serial"], b[name], b["serial"]["work"])
                                     for b in blocks]),
            "identical_to_serial": all(_same(s, out[i]) for i, s in
                                       enumerate(results["serial"]) if s is not None),
            "identical_across_arms": all(_same(a, b) for a, b in
                                         zip(results[names[1]], out, strict=True)),
        }
        # A whole run's tasks (samples_per_task each), and the CPU outside the tasks
        # (Dask's, for a cluster) per sample: what scales to a larger cluster.
        row["tasks_per_s_per_worker_whole_run"] = (row["samples_per_s_per_worker"]
                                                   / row["samples_per_task"])
        # ... and per second of the run: in the workers (outside the tasks) and here.
        here = sum(r["here_cpu"] for r in recs)
        row["own_cpu_ms_per_s"] = {
            "workers": 1000.0 * (sum(r["cpu_s"] - r["task_cpu"] for r in recs) - here) / wall,
            "this_process": 1000.0 * here / wall}
        row["own_cpu_ms_per_sample"] = (10.0 * row["vs_serial"]["own_cpu_pct"]["median"]
                                        * serial_cpu_per_sample)
        if config != "processes" and ("processes", k) in arms:
            row["vs_processes"] = _summaries([_against_pool(b[name], b["processes", k])
                                              for b in blocks])
        rows.append(row)
    dask_rows = [r for r in rows if r["config"] != "processes"]
    best = min(dask_rows or rows, key=lambda r: r["vs_serial"]["steady_pct"]["median"],
               default=None)
    result = {
        "samples": n_samples,
        "cores": os.cpu_count(),
        "serial_every": serial_every,
        "block": block,
        "blocks": len(blocks),
        "serial_samples_timed": timed,
        "serial_cold_s": serial_cold,
        "serial_s": serial_s,
        "serial_s_per_sample": per_sample,
        "serial_samples_per_s": n_samples / serial_s,
        "serial_cpu_s_per_sample": serial_cpu_per_sample,
        "payload": payload,
        "empty_task_ms": empty_ms.get(max(empty_ms, default=None)),
        "rows": rows,
        # The cost of running k busy processes on this machine, whoever runs them.
        "two_process_penalty": {str(r["workers"]): {key: r["vs_serial"][key] for key in
                                                    ("wall_pct", "steady_pct", "cpu_pct",
                                                     "in_task_pct")}
                                for r in rows if r["config"] == "processes"},
        "estimate_cores": CORES_ESTIMATE,
        "target_overhead_pct": 10.0,
    }
    if best is not None:
        # 100,000 samples on 64 single-threaded workers at this machine's serial speed
        # per core, with the best cluster's steady overhead here; and with Dask's part
        # of it only (against the plain pool, the larger of wall and CPU).
        result["estimate_100k_h"] = _hours_100k(per_sample,
                                                best["vs_serial"]["steady_pct"]["median"])
        if "vs_processes" in best:
            v = best["vs_processes"]
            result["estimate_100k_dask_only_h"] = _hours_100k(
                per_sample, max(v["steady_pct"]["median"], v["cpu_pct"]["median"]))
    return result


#: Samples in a task of a large run (the payload figure).
MAX_TASK = 16


def _cell(s: dict) -> str:
    return f"{s['median']:+.1f} [{s['p25']:+.1f},{s['p75']:+.1f}]"


def _dask_table(result: dict) -> str:
    every = result["serial_every"]
    lines = [
        f"emcee bands of {result['samples']} simulated panels in {result['blocks']} "
        f"interleaved blocks of {result['block']}; serial "
        f"{'every sample' if every == 1 else f'1 sample in {every}'} "
        f"({result['serial_samples_timed']} timed): {result['serial_s_per_sample']:.3f} s "
        f"a sample ({result['serial_samples_per_s']:.2f}/s), "
        f"{result['serial_cpu_s_per_sample']:.3f} CPU s; {result['cores']} cores",
        f"{'arm':>9} {'workers':>7} {'cold s':>6} {'samples/s':>9} {'tasks/s/w':>9} "
        f"{'overhead % (wall)':>21} {'steady %':>21} {'CPU %':>21} {'in task %':>21} "
        f"{'own CPU %':>21} {'same':>4}",
    ]
    for r in result["rows"]:
        v = r["vs_serial"]
        cold = "-" if r["cold_s"] is None else f"{r['cold_s']:.1f}"
        same = r["identical_to_serial"] and r["identical_across_arms"]
        lines.append(
            f"{r['config']:>9} {r['workers']:>7} {cold:>6} {r['samples_per_s']:>9.2f} "
            f"{r['tasks_per_s_per_worker']:>9.3f} "
            + " ".join(f"{_cell(v[key]):>21}" for key in
                       ("wall_pct", "steady_pct", "cpu_pct", "in_task_pct", "own_cpu_pct"))
            + f" {'yes' if same else 'NO':>4}")
    for r in result["rows"]:
        if "vs_processes" in r:
            v = r["vs_processes"]
            lines.append(
                f"{r['config']} x {r['workers']} against plain processes x {r['workers']} "
                f"(Dask's own part): wall {_cell(v['wall_pct'])} %, steady "
                f"{_cell(v['steady_pct'])} %, CPU {_cell(v['cpu_pct'])} %, "
                f"{v['ms_per_task']['median']:+.0f} worker-ms a task")
    for r in result["rows"]:
        if r["config"] != "processes":
            lines.append(
                f"{r['config']} x {r['workers']}: {r['samples_per_s_per_worker']:.3f} samples/s "
                f"a worker = {r['tasks_per_s_per_worker_whole_run']:.4f} tasks/s of "
                f"{r['samples_per_task']} (a whole run's); CPU outside the tasks "
                f"{r['own_cpu_ms_per_sample']:.0f} ms a sample, "
                f"{r['own_cpu_ms_per_s']['workers']:.0f} ms/s in the workers, "
                f"{r['own_cpu_ms_per_s']['this_process']:.0f} ms/s here")
            lines.append(
                f"{r['config']} x {r['workers']}: wall beyond the serial time split over "
                f"{r['workers']} worker(s), per serial second: "
                f"{_cell(r['vs_serial']['beyond_split_pct'])} % (in core-seconds: "
                f"{_cell(r['vs_serial']['wall_pct'])} %)")
    for k, v in result["two_process_penalty"].items():
        lines.append(f"{k} busy processes (plain pool) against one: wall "
                     f"{_cell(v['wall_pct'])} %, in task {_cell(v['in_task_pct'])} %")
    p = result["payload"]
    lines.append(
        f"a task of {p['task_args_samples']} samples: {p['task_args_bytes'] / 1e3:.0f} kB "
        f"sent; a result "
        f"{p['result_bytes_per_sample'] / 1e3:.1f} kB back "
        f"({p['result_with_draws_bytes_per_sample'] / 1e3:.0f} kB with draws)"
        + ("" if result["empty_task_ms"] is None
           else f"; an empty task {result['empty_task_ms']:.2f} worker-ms"))
    lines.append(
        "Each figure: median of the block ratios [quartiles]. overhead = workers x wall / "
        "serial - 1 (serial scaled by its samples' weight); steady: less each block's "
        "fill and drain; CPU: workers + this process (scheduler, nannies, client); in task: "
        "the same samples' own threads; own CPU: the rest, less the serial process's, per "
        "serial CPU second. 'processes' is the same tasks on a plain process pool (no Dask); "
        "'draws' the gonio cluster sending the posterior draws back. "
        f"Target <= {result['target_overhead_pct']:g} %.")
    if "estimate_100k_h" in result:
        line = (f"100,000 samples on {result['estimate_cores']} single-threaded workers at "
                f"this speed: {result['estimate_100k_h']:.2f} h")
        if "estimate_100k_dask_only_h" in result:
            line += (f" ({result['estimate_100k_dask_only_h']:.2f} h with only Dask's part "
                     f"of the overhead)")
        lines.append(line)
    return "\n".join(lines)


def register(bench_app: typer.Typer) -> None:
    @bench_app.command("bands")
    def bands(
        quick: bool = typer.Option(False, "--quick", help="Few samples, short reference chain."),
        json_out: bool = typer.Option(False, "--json", help="Print a JSON envelope instead."),
        seed: int = typer.Option(0, "--seed", help="Seed of the simulated panels and chains."),
        dask: int = typer.Option(0, "--dask", metavar="N", help="Instead: emcee bands of N "
                                 "samples, serial against Dask LocalClusters and a plain "
                                 "process pool, interleaved in blocks."),
        workers: str = typer.Option("2", "--workers", metavar="K,...", help="With --dask: "
                                    "the cluster sizes measured."),
        serial_every: int = typer.Option(1, "--serial-every", metavar="K", min=1,
                                         help="With --dask: the serial path runs every "
                                         "K-th sample of each block, scaled."),
        block: int = typer.Option(0, "--block", metavar="B", min=0, help="With --dask: "
                                  "samples per interleaved block (0: 8 x --serial-every)."),
        clusters: str = typer.Option("gonio,processes", "--clusters", metavar="C,...",
                                     help="With --dask: 'gonio' (the LocalCluster "
                                     "--scheduler local starts), 'processes' (a plain process "
                                     "pool: the control), 'draws' (gonio, tasks sending the "
                                     "draws back), 'defaults' (Dask's own settings)."),
    ) -> None:
        """Uncertainty bands: emcee at several chain lengths and Laplace vs a long chain."""
        if dask:
            try:
                sizes = tuple(int(k) for k in workers.split(","))
            except ValueError:
                sizes = ()
            if not sizes or min(sizes) < 1:
                raise fail(f"--workers: expected positive whole numbers K,..., got {workers!r}")
            configs = tuple(clusters.split(","))
            if not configs or not set(configs) <= set(CLUSTERS):
                raise fail(f"--clusters: expected some of {','.join(CLUSTERS)}, got {clusters!r}")
            result = run_dask_bench(dask, seed, sizes, serial_every, configs, block or None)
            if json_out:
                print_json(envelope("gonio-fit.bench-bands-dask", 3, **result))
            else:
                typer.echo(_dask_table(result))
            return
        result = run_bench(quick, seed)
        if json_out:
            print_json(envelope("gonio-fit.bench-bands", 1, **result))
        else:
            typer.echo(_table(result))
