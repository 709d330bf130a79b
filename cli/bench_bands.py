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
    """:func:`bands_for_sample` with ``diagnostics["cpu_s"]``: the CPU seconds of the
    thread that computed it (a worker's own event loop and this process's other
    threads are not in it)."""
    import dataclasses

    from gonio_fit.uncertainty import bands_for_sample

    t = time.thread_time()
    b = bands_for_sample(sample, seed=seed, **options)
    return dataclasses.replace(b, diagnostics={**b.diagnostics,
                                               "cpu_s": time.thread_time() - t})


#: Configurations ``--clusters`` can name: Dask's defaults (a plain LocalCluster, the
#: "before"), the one ``--scheduler local`` starts, and the control: the same tasks on
#: a plain process pool of the same size, no Dask (what k busy processes cost this
#: machine by themselves), in the order they run.
CLUSTERS = ("gonio", "processes", "defaults")


def _start_cluster(config: str, k: int):
    from distributed import LocalCluster

    from gonio_fit.uncertainty.cluster import local_cluster

    if config == "gonio":
        return local_cluster(k)
    return LocalCluster(n_workers=k, threads_per_worker=1, processes=True,
                        dashboard_address=None, silence_logs=logging.ERROR)


def _on_cluster(config: str, k: int, samples, seeds) -> dict:
    """One LocalCluster's run: cold (start + 2 samples per worker), then all samples."""
    from distributed import Client

    from gonio_fit.uncertainty.cluster import map_bands

    t0 = time.perf_counter()
    with _start_cluster(config, k) as cluster:
        address = cluster.scheduler_address
        first = map_bands(_timed_bands, samples[:2 * k], seeds[:2 * k], scheduler=address)
        cold_s = time.perf_counter() - t0
        with Client(cluster, set_as_default=False) as client:
            # CPU seconds: the workers' processes and this one (scheduler, nannies and
            # client all live here with a LocalCluster).
            w0, c0 = sum(client.run(time.process_time).values()), time.process_time()
            t0 = time.perf_counter()
            warm = map_bands(_timed_bands, samples, seeds, scheduler=address)
            warm_s = time.perf_counter() - t0
            workers_cpu = sum(client.run(time.process_time).values()) - w0
            here_cpu = time.process_time() - c0
    return {"first": first, "warm": warm, "cold_s": cold_s, "warm_s": warm_s,
            "workers_cpu": workers_cpu, "here_cpu": here_cpu}


def _pool_task(samples, seeds):
    """A task on the plain process pool: (its process's CPU seconds, the bands)."""
    from gonio_fit.uncertainty.cluster import _run_samples

    c = time.process_time()
    out = _run_samples(_timed_bands, samples, seeds, {})
    return time.process_time() - c, out


def _on_processes(k: int, samples, seeds) -> dict:
    """The control: the cluster's tasks (same bounds) on ``k`` plain worker processes
    (``concurrent.futures``, spawned as Dask's are), no Dask."""
    import concurrent.futures
    import multiprocessing

    from gonio_fit.uncertainty.cluster import task_bounds

    def run(pool, n: int):
        futures = [pool.submit(_pool_task, samples[a:b], seeds[a:b])
                   for a, b in task_bounds(n, k)]
        done = [f.result() for f in futures]
        return sum(c for c, _ in done), [b for _, bands in done for b in bands]

    t0 = time.perf_counter()
    with concurrent.futures.ProcessPoolExecutor(
            k, mp_context=multiprocessing.get_context("spawn")) as pool:
        _, first = run(pool, 2 * k)
        cold_s = time.perf_counter() - t0
        t0, c0 = time.perf_counter(), time.process_time()
        workers_cpu, warm = run(pool, len(samples))
        warm_s = time.perf_counter() - t0
        here_cpu = time.process_time() - c0
    return {"first": first, "warm": warm, "cold_s": cold_s, "warm_s": warm_s,
            "workers_cpu": workers_cpu, "here_cpu": here_cpu}


def _hours_100k_on_64(per_sample_s: float, overhead_pct: float) -> float:
    """Hours for 100,000 samples on 64 single-threaded workers at ``per_sample_s`` a
    sample and ``overhead_pct`` (none below 0)."""
    return 1e5 * per_sample_s * (1 + max(overhead_pct, 0) / 100) / 64 / 3600.0


def _against_processes(rows: list[dict]) -> None:
    """Each cluster row's ``vs_processes``: its overheads less the plain pool's of the
    same size (when the control was measured)."""
    plain = {r["workers"]: r for r in rows if r["config"] == "processes"}
    for r in rows:
        p = plain.get(r["workers"])
        if p is not None and r is not p:
            r["vs_processes"] = {key: r[key] - p[key] for key in
                                 ("overhead_pct", "overhead_cpu_pct", "in_task_slowdown_pct",
                                  "dask_cpu_pct")}


def run_dask_bench(n_samples: int, seed: int = 0, workers: tuple[int, ...] = (1, 2),
                   serial_every: int = 1, clusters: tuple[str, ...] = ("gonio",)) -> dict:
    """emcee bands of ``n_samples`` simulated panels: serial against a LocalCluster of
    each size in ``workers`` (single-threaded worker processes) and each configuration
    in ``clusters`` (:data:`CLUSTERS`), side by side.

    The serial path runs every ``serial_every``-th sample (every family in proportion)
    and its time is scaled to all of them: a whole serial run of 1,000 samples costs
    ten minutes of one core. Per cluster: ``cold_s`` from starting the cluster to
    the end of a first batch of two samples per worker (worker start, imports and JIT
    compiles); ``warm_s`` all samples on the warmed cluster. ``overhead_pct`` =
    (workers x warm_s - serial_s) / serial_s: the part of the cluster's core-seconds
    not spent as the serial path would; ``overhead_cpu_pct`` the same in CPU seconds
    (the workers' processes plus this one, which holds the scheduler, the nannies and
    the client, against the serial run's process), which load from other programs on
    the machine inflates far less. It splits into ``in_task_slowdown_pct`` (the
    samples' own threads' CPU seconds inside the tasks against the serial path's) and
    ``dask_cpu_pct`` (everything else: the workers' event loops, scheduler, nannies,
    client, transfers), both relative to the serial CPU time; ``dask_cpu_per_s`` is
    that second part per second of the run, which a quiet machine pays per second too.
    With the ``processes`` control measured too, each Dask row's ``vs_processes``
    gives the same figures against the plain pool of its size instead of the serial
    run (still per serial second): what Dask costs beyond what running ``k`` busy
    processes on this machine costs by itself.
    """
    import statistics

    import numpy as np

    from gonio_fit.uncertainty.cluster import task_size

    counts = [len(range(k, n_samples, len(FAMILIES))) for k in range(len(FAMILIES))]
    samples = [s for k, f in enumerate(FAMILIES) for _, s in simulate(f, counts[k], seed + k)]
    seeds = [seed + i for i in range(n_samples)]  # as bands_for_samples gives them
    subset = list(range(0, n_samples, serial_every))
    scale = n_samples / len(subset)
    _timed_bands(samples[0], seed=seed)  # warm-up: JIT compiles in this process
    t0, c0 = time.perf_counter(), time.process_time()
    serial = [_timed_bands(samples[i], seed=seeds[i]) for i in subset]
    serial_s = scale * (time.perf_counter() - t0)
    serial_cpu = scale * (time.process_time() - c0)
    serial_in_task = scale * sum(b.diagnostics["cpu_s"] for b in serial)
    serial_task = statistics.median(b.diagnostics["seconds"] for b in serial)
    rows = []
    # 'gonio' first: a default LocalCluster's nannies leave MALLOC_TRIM_THRESHOLD_ in
    # this process's environment, which later worker processes would inherit.
    for config in sorted(clusters, key=CLUSTERS.index):
        for k in workers:
            run = (_on_processes(k, samples, seeds) if config == "processes"
                   else _on_cluster(config, k, samples, seeds))
            first, warm, warm_s = run["first"], run["warm"], run["warm_s"]
            same = all(np.array_equal(a.curve, warm[i].curve)
                       and np.array_equal(a.draws, warm[i].draws)
                       for a, i in zip(serial, subset, strict=True))
            same = same and all(np.array_equal(a.draws, b.draws)
                                for a, b in zip(first, warm[:len(first)], strict=True))
            in_task = sum(b.diagnostics["cpu_s"] for b in warm)
            cpu = run["workers_cpu"] + run["here_cpu"]
            rows.append({
                "config": config,
                "workers": k,
                "samples_per_task": task_size(n_samples, k),
                "cold_s": run["cold_s"],
                "warm_s": warm_s,
                "tasks_per_s_per_worker": n_samples / warm_s / k,
                "overhead_per_sample_s": (k * warm_s - serial_s) / n_samples,
                "overhead_pct": 100.0 * (k * warm_s - serial_s) / serial_s,
                "workers_cpu_s": run["workers_cpu"],
                "scheduler_client_cpu_s": run["here_cpu"],
                "overhead_cpu_pct": 100.0 * (cpu - serial_cpu) / serial_cpu,
                "in_task_slowdown_pct": 100.0 * (in_task - serial_in_task) / serial_cpu,
                "dask_cpu_pct": 100.0 * (cpu - in_task - (serial_cpu - serial_in_task))
                / serial_cpu,
                "dask_cpu_per_s": (cpu - in_task) / warm_s,
                "speedup": serial_s / warm_s,
                "task_s_median": statistics.median(b.diagnostics["seconds"] for b in warm),
                "identical_to_serial": same,
            })
    _against_processes(rows)
    per_sample = serial_s / n_samples
    dask_rows = [r for r in rows if r["config"] != "processes"] or rows
    best = min(dask_rows, key=lambda r: r["overhead_pct"])
    return {
        "samples": n_samples,
        "cores": os.cpu_count(),
        "serial_every": serial_every,
        "serial_s": serial_s,
        "serial_cpu_s": serial_cpu,
        "serial_s_per_sample": per_sample,
        "serial_task_s_median": serial_task,
        "rows": rows,
        # 100,000 samples on 64 single-threaded workers, at this machine's serial
        # speed per core and the measured overhead of the best cluster here.
        "estimate_64_cores_100k_h": _hours_100k_on_64(per_sample, best["overhead_pct"]),
        # ... and with only Dask's part of it (against the plain pool of the same size,
        # the larger of wall and CPU seconds): what running k busy processes costs is
        # the machine's, not Dask's.
        "estimate_64_cores_100k_dask_only_h": _hours_100k_on_64(
            per_sample, max(best["vs_processes"]["overhead_pct"],
                            best["vs_processes"]["overhead_cpu_pct"]))
        if "vs_processes" in best else None,
        "target_overhead_pct": 10.0,
    }


def _dask_table(result: dict) -> str:
    every = result["serial_every"]
    serial = "serial" if every == 1 else f"serial (1 sample in {every}, scaled)"
    lines = [
        f"emcee bands of {result['samples']} simulated panels, {serial} "
        f"{result['serial_s']:.1f} s ({result['serial_s_per_sample']:.3f} s/sample, in-task "
        f"median {result['serial_task_s_median']:.3f} s), {result['serial_cpu_s']:.1f} CPU s; "
        f"{result['cores']} cores",
        f"{'cluster':>8} {'workers':>7} {'per task':>8} {'cold s':>7} {'warm s':>7} "
        f"{'speed-up':>8} {'tasks/s/worker':>14} {'overhead':>8} {'CPU':>6} {'in task':>7} "
        f"{'dask':>6} {'dask CPU/s':>10} {'same':>4}",
    ]
    for r in result["rows"]:
        lines.append(
            f"{r['config']:>8} {r['workers']:>7} {r['samples_per_task']:>8} "
            f"{r['cold_s']:>7.1f} {r['warm_s']:>7.1f} {r['speedup']:>8.2f} "
            f"{r['tasks_per_s_per_worker']:>14.2f} {r['overhead_pct']:>7.1f}% "
            f"{r['overhead_cpu_pct']:>5.1f}% {r['in_task_slowdown_pct']:>6.1f}% "
            f"{r['dask_cpu_pct']:>5.1f}% {r['dask_cpu_per_s']:>10.3f} "
            f"{'yes' if r['identical_to_serial'] else 'NO':>4}")
    for r in result["rows"]:
        if "vs_processes" in r:
            v = r["vs_processes"]
            lines.append(
                f"{r['config']} x {r['workers']} against plain processes x {r['workers']}: "
                f"overhead {v['overhead_pct']:+.1f}%, CPU {v['overhead_cpu_pct']:+.1f}%, in task "
                f"{v['in_task_slowdown_pct']:+.1f}%, dask {v['dask_cpu_pct']:+.1f}% (of serial)")
    lines.append(
        f"cluster: 'defaults' a plain LocalCluster, 'gonio' the one --scheduler local starts, "
        f"'processes' the same tasks on a plain process pool (no Dask: the control). "
        f"cold: cluster start to a first batch of 2 samples per worker. overhead = (workers "
        f"x warm - serial) / serial in wall seconds; CPU: the same in CPU seconds (workers + "
        f"this process: scheduler, nannies, client); it splits into 'in task' (the samples' "
        f"own threads, against serial) and 'dask' (all the rest), both per serial CPU "
        f"second; dask CPU/s: that rest per second of the run. Target <= "
        f"{result['target_overhead_pct']:g} %; estimate for 100,000 samples on 64 cores: "
        f"{result['estimate_64_cores_100k_h']:.2f} h")
    if result["estimate_64_cores_100k_dask_only_h"] is not None:
        lines.append(f"with Dask's part of the overhead only (against plain processes): "
                     f"{result['estimate_64_cores_100k_dask_only_h']:.2f} h")
    return "\n".join(lines)


def register(bench_app: typer.Typer) -> None:
    @bench_app.command("bands")
    def bands(
        quick: bool = typer.Option(False, "--quick", help="Few samples, short reference chain."),
        json_out: bool = typer.Option(False, "--json", help="Print a JSON envelope instead."),
        seed: int = typer.Option(0, "--seed", help="Seed of the simulated panels and chains."),
        dask: int = typer.Option(0, "--dask", metavar="N", help="Instead: emcee bands of N "
                                 "samples serial vs Dask LocalClusters of 1 and 2 workers."),
        workers: str = typer.Option("1,2", "--workers", metavar="K,...", help="With --dask: "
                                    "the cluster sizes measured."),
        serial_every: int = typer.Option(1, "--serial-every", metavar="K", min=1,
                                         help="With --dask: time the serial path on every "
                                         "K-th sample and scale."),
        clusters: str = typer.Option("gonio", "--clusters", metavar="C,...", help="With "
                                     "--dask: 'gonio' (the LocalCluster --scheduler local "
                                     "starts), 'defaults' (Dask's own settings), "
                                     "'processes' (a plain process pool: the control)."),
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
            result = run_dask_bench(dask, seed, sizes, serial_every, configs)
            if json_out:
                print_json(envelope("gonio-fit.bench-bands-dask", 2, **result))
            else:
                typer.echo(_dask_table(result))
            return
        result = run_bench(quick, seed)
        if json_out:
            print_json(envelope("gonio-fit.bench-bands", 1, **result))
        else:
            typer.echo(_table(result))
