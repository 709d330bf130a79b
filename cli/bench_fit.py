"""``gonio bench fit``: speed against error of the exact fitter and the usual tools.

Side by side in one run, on the fixed-seed synthetic families of
:mod:`gonio_fit.synthetic` (float64 throughout):

- ``exact-batched``: :func:`gonio_fit.fit` on the whole batch;
- ``exact-single``: :func:`gonio_fit.fit` called once per curve (a Python loop);
- ``optimistix-lm``: optimistix Levenberg-Marquardt, jit + vmap over the batch;
- ``scipy-lsq``: ``scipy.optimize.least_squares`` (trf), one curve per call;
- ``polyfit``: ``numpy.polyfit`` of an unclamped quadratic (the wrong model).

Speed: microseconds per curve on ``realistic5`` curves at each batch size N
(the Python loops only at the small "loop" sizes, LM up to ``lm_max_n``), after a
warm-up call: the lowest median over blocks of 20 repeated calls, for N >= 10,000
the best of up to three calls (a shared machine's noise only ever adds time); JIT
compile time (first call minus a warm call, or XLA's ahead-of-time compile for
LM) is reported separately. ``fit_one`` -- one L*, a*, b* refit, warm -- is timed
on its own.

Error, per curve, against the best SSE of the independent dense-grid reference
(:mod:`gonio_fit.fit._reference`, which shares no code with the exact kernel), LM and
scipy -- never the exact fitter itself, so that its own misses show -- all searching
the same set, 0 < theta_c <= 180°: a curve is a *miss* when its SSE > 1.001 x best + tol, with
tol = n (1e-8 max(1, max |y|))^2 so that round-off on exact fits (three angles,
SSE ~ 1e-26) is a tie. Mean excess RMS = mean of sqrt(SSE/n) - sqrt(best/n).
polyfit's SSE is that of the unclamped quadratic against the data as-is: it may be
*below* the clamped optimum (its excess can be negative); it is the wrong model.

Exactness (issue 11): the exact fitter on the adversarial families of
:mod:`gonio_fit.fit._reference` (isolated first readings, near-coincident angles, zero
weights anywhere, weights 1e-6..1e6, magnitudes 1e-8..1e8, theta_max 20..500, ...)
against the reference with the 1e-9 relative rule of :func:`~gonio_fit.fit._reference.miss_mask`.

Targets (issue 2) are reported, never enforced: <= 0.3 µs per curve at N = 100,000,
>= 2000x faster than scipy in the same run, 0 misses, fit_one <= 100 µs.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer
from gonio_fit.cli._common import envelope, fail, print_json, stderr_is_terminal

SCHEMA = "gonio-fit.bench-fit"
VERSION = 1

FULL = dict(sizes=(1, 1000, 100_000), loop_sizes=(1, 200), lm_max_n=20_000, check_n=5000,
            loop_check_n=200, adversarial_n=2000, numpy_samples=10_000)
QUICK = dict(sizes=(1, 1000, 20_000), loop_sizes=(1, 50), lm_max_n=1000, check_n=1000,
             loop_check_n=40, adversarial_n=100, numpy_samples=1000)
#: LM's accuracy runs go through one compiled batch size (its compile is slow).
LM_CHUNK = 1000

MISS_RTOL = 1e-3
MISS_ATOL_REL = 1e-8

METHODS = {
    "exact-batched": ("exact, batched (gonio_fit.fit)", "clamped"),
    "exact-single": ("exact, one curve per call", "clamped"),
    "optimistix-lm": ("optimistix LM (jit+vmap)", "clamped"),
    "scipy-lsq": ("scipy least_squares (loop)", "clamped"),
    "polyfit": ("numpy.polyfit", "unclamped"),
}
LOOPED = ("exact-single", "scipy-lsq")
JITTED = ("exact-batched", "exact-single", "optimistix-lm")


_T0 = time.perf_counter()


def _progress(message: str) -> None:
    if stderr_is_terminal():
        import sys

        sys.stderr.write(f"gonio bench fit [{time.perf_counter() - _T0:6.1f} s]: {message}\n")
        sys.stderr.flush()


def _per_call_seconds(fn, *, budget_s: float, max_calls: int, min_calls: int = 3,
                      best: bool = False) -> float:
    """Wall time per call of ``fn`` (already warm): the lowest median of blocks of 20
    consecutive calls, or the best single call (``best``, for large batches)."""
    import statistics

    times = []
    start = time.perf_counter()
    while len(times) < max_calls and (
        len(times) < min_calls or time.perf_counter() - start < budget_s
    ):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    if best:
        return min(times)
    # The quietest stretch of a shared machine: best median of blocks of 20 calls.
    blocks = [times[i:i + 20] for i in range(0, len(times) - 19, 20)] or [times]
    return min(statistics.median(b) for b in blocks)


# --- the fitters, as (angles, values) -> (face, flop, tc) or polyfit coefficients ---------


def _exact_batched(angles, values):
    import gonio_fit

    r = gonio_fit.fit(angles, values)
    return r.face, r.flop, r.theta_c_deg


def _exact_single(angles, values):
    import numpy as np

    import gonio_fit

    out = np.empty((3, values.shape[0]))
    for i, y in enumerate(values):
        r = gonio_fit.fit(angles, y)
        out[:, i] = (r.face, r.flop, r.theta_c_deg)
    return out[0], out[1], out[2]


def _lm(angles, values):
    """LM on the whole batch up to LM_CHUNK curves; larger batches in chunks of
    LM_CHUNK (the last one padded), so accuracy runs compile once per n."""
    import numpy as np

    from gonio_fit.bench import baselines as _baselines

    m = values.shape[0]
    if m <= LM_CHUNK:
        r = _baselines.fit_lm(angles, values)
        return r.face, r.flop, r.theta_c_deg
    out = np.empty((3, m))
    for start in range(0, m, LM_CHUNK):
        part = values[start:start + LM_CHUNK]
        k = part.shape[0]
        if k < LM_CHUNK:
            part = np.concatenate([part, np.repeat(part[:1], LM_CHUNK - k, axis=0)])
        r = _baselines.fit_lm(angles, part)
        out[:, start:start + k] = np.stack([r.face, r.flop, r.theta_c_deg])[:, :k]
    return out[0], out[1], out[2]


def _scipy(angles, values):
    from gonio_fit.bench import baselines as _baselines

    r = _baselines.fit_scipy(angles, values)
    return r.face, r.flop, r.theta_c_deg


def _polyfit(angles, values):
    from gonio_fit.bench import baselines as _baselines

    return _baselines.fit_polyfit(angles, values)


FITTERS = {
    "exact-batched": _exact_batched,
    "exact-single": _exact_single,
    "optimistix-lm": _lm,
    "scipy-lsq": _scipy,
    "polyfit": _polyfit,
}


# --- timing ------------------------------------------------------------------------


def _time_method(key, angles, values, sizes, budget_s):
    """µs per curve at each size (warm), and compile seconds (first call minus warm)."""
    us, compile_s = {}, {}
    for n in sizes:
        batch = values[:n]
        run = lambda b=batch: FITTERS[key](angles, b)  # noqa: E731
        t0 = time.perf_counter()
        run()
        first = time.perf_counter() - t0
        if n >= 10_000:
            # Best of up to 3 calls within a few seconds (one call if it is slow).
            per_call = _per_call_seconds(
                run, budget_s=min(first, 10 * budget_s), max_calls=3, min_calls=1, best=True
            )
        else:
            per_call = _per_call_seconds(run, budget_s=budget_s, max_calls=2000)
        if key in JITTED:
            compile_s[n] = max(0.0, first - per_call)
        us[n] = per_call / n * 1e6
    return us, compile_s


def _time_fit_one(budget_s):
    """fit_one on its compiled path: (µs per call, seconds to load the path, which
    includes numba's compile when its cache is cold)."""
    import numpy as np

    import gonio_fit
    from gonio_fit.fit import load_fit_one
    from gonio_fit.testing import synthetic

    t0 = time.perf_counter()
    load_fit_one()
    load_s = time.perf_counter() - t0
    cs = synthetic.family("realistic5", 3)
    lab = np.asarray(cs.values)  # (3, 5): three channels of one colour
    gonio_fit.fit_one(cs.angles_deg, lab)
    return _per_call_seconds(
        lambda: gonio_fit.fit_one(cs.angles_deg, lab), budget_s=budget_s, max_calls=2000
    ) * 1e6, load_s


def _time_numpy_path(budget_s, samples):
    """The numpy path of the kernel (no JAX): fit_one steady (on the numpy path, as
    before :func:`gonio_fit.fit.load_fit_one`), and the fit of a job of ``samples``
    samples (10,000: the 10,000-sample job's 30,000 curves, L*, a*, b* with per-sample
    angles), wall and CPU seconds (best of 3)."""
    import importlib

    fit_module = importlib.import_module("gonio_fit.fit")
    compiled, fit_module._fit_one_compiled = fit_module._fit_one_compiled, None
    try:
        return _numpy_path(budget_s, samples)
    finally:
        fit_module._fit_one_compiled = compiled


def _numpy_path(budget_s, samples):
    import numpy as np

    import gonio_fit
    from gonio_fit.testing import synthetic

    cs = synthetic.family("realistic5", 3)
    lab = np.asarray(cs.values)
    gonio_fit.fit_one(cs.angles_deg, lab)
    cpu = []

    def one():
        c0 = time.process_time()
        gonio_fit.fit_one(cs.angles_deg, lab)
        cpu.append(time.process_time() - c0)

    wall = _per_call_seconds(one, budget_s=budget_s, max_calls=2000)
    big = synthetic.family("realistic5", 3 * samples)
    vals = np.asarray(big.values).reshape(samples, 3, -1)
    angles = np.broadcast_to(np.asarray(big.angles_deg), (samples, 1, vals.shape[-1]))
    gonio_fit.fit(angles, vals)
    walls, cpus = [], []
    for _ in range(3):
        t0, c0 = time.perf_counter(), time.process_time()
        gonio_fit.fit(angles, vals)
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return dict(fit_one_us=wall * 1e6, fit_one_cpu_us=float(np.median(cpu)) * 1e6,
                samples=samples, batch_s=min(walls), batch_cpu_s=min(cpus))


# --- accuracy ----------------------------------------------------------------------


def _accuracy(families, check_n, loop_check_n):
    """Per family: SSE of each method per curve, the best clamped SSE, tolerances."""
    import numpy as np

    from gonio_fit.bench import baselines as _baselines
    from gonio_fit.fit import _reference
    from gonio_fit.testing import synthetic

    out = {}
    for fam in families:
        _progress(f"accuracy on {fam}")
        cs = synthetic.family(fam, check_n)
        ang, y = cs.angles_deg, np.asarray(cs.values)
        sse = {}
        for key in METHODS:
            sub = y[:loop_check_n] if key in LOOPED else y
            with np.errstate(all="ignore"):
                fitted = FITTERS[key](ang, sub)
                if key == "polyfit":
                    sse[key] = _baselines.polyfit_sse(ang, sub, fitted)
                    finite = np.all(np.isfinite(fitted), axis=-1)
                else:
                    sse[key] = _baselines.clamped_sse(ang, sub, *fitted)
                    finite = np.all(np.isfinite(np.stack(fitted)), axis=0)
            sse[key] = np.where(finite & np.isfinite(sse[key]), sse[key], np.nan)
        reference = _reference.reference_fit(ang, y, np.ones_like(y), 180.0)[0]
        best = np.fmin(reference, sse["optimistix-lm"])
        best[:loop_check_n] = np.fmin(best[:loop_check_n], sse["scipy-lsq"])
        tol = y.shape[1] * (MISS_ATOL_REL * np.maximum(1.0, np.max(np.abs(y), axis=1))) ** 2
        out[fam] = dict(n_points=y.shape[1], sse=sse, best=best, tol=tol)
    return out


def _scores(acc, key):
    import numpy as np

    per_family = {}
    miss_all, excess_all, nan_all = [], [], 0
    for fam, a in acc.items():
        s = a["sse"][key]
        m = s.shape[0]
        best, tol, n = a["best"][:m], a["tol"][:m], a["n_points"]
        nan = ~np.isfinite(s)
        ok = ~nan
        miss = ok & (s > (1.0 + MISS_RTOL) * best + tol)
        excess = np.sqrt(np.maximum(s[ok], 0) / n) - np.sqrt(best[ok] / n)
        per_family[fam] = dict(
            n=int(m),
            miss_pct=float(100.0 * miss.sum() / m),
            mean_excess_rms=float(excess.mean()) if excess.size else None,
            nan_count=int(nan.sum()),
        )
        miss_all.append(miss)
        excess_all.append(excess)
        nan_all += int(nan.sum())
    miss_cat = np.concatenate(miss_all)
    excess_cat = np.concatenate(excess_all)
    return dict(
        curves_checked=int(miss_cat.size),
        miss_pct=float(100.0 * miss_cat.mean()),
        miss_count=int(miss_cat.sum()),
        mean_excess_rms=float(excess_cat.mean()) if excess_cat.size else None,
        nan_count=nan_all,
        per_family=per_family,
    )


def _worst_exact_miss(acc):
    """Reproducer for an exact-fitter miss, if any (family, index, SSEs)."""
    import numpy as np

    worst = None
    for fam, a in acc.items():
        s, best, tol = a["sse"]["exact-batched"], a["best"], a["tol"]
        gap = s - ((1.0 + MISS_RTOL) * best + tol)
        if np.any(gap > 0):
            i = int(np.nanargmax(gap))
            if worst is None or gap[i] > worst["gap"]:
                winner = min(
                    (k for k in a["sse"] if k not in ("polyfit",) and i < a["sse"][k].shape[0]),
                    key=lambda k: np.nan_to_num(a["sse"][k][i], nan=np.inf),
                )
                worst = dict(family=fam, index=i, sse_exact=float(s[i]),
                             sse_best=float(best[i]), best_by=winner, gap=float(gap[i]))
    return worst


def _adversarial(per_family: int) -> dict:
    """Exact-fitter misses on the adversarial families against the independent reference."""
    import numpy as np

    import gonio_fit
    from gonio_fit.fit import _reference

    out = {}
    for kind in _reference.ADVERSARIAL:
        _progress(f"adversarial family {kind}")
        misses = curves = 0
        worst = None
        for x, y, w, tm in _reference.adversarial_batches(kind, per_family):
            r = gonio_fit.fit(x, y, weights=w, theta_max_deg=tm)
            ref_rss, face, flop, tc = _reference.reference_fit(x, y, w, tm)
            mine = _reference.curve_rss(x, y, w, r.face, r.flop, r.theta_c_deg)
            miss = _reference.miss_mask(mine, ref_rss, x, y, w, face, flop, tc)
            misses += int(miss.sum())
            curves += len(y)
            with np.errstate(all="ignore"):
                ratio = np.where(miss, mine / np.maximum(ref_rss, 1e-300), 0.0)
            if miss.any():
                i = int(np.argmax(ratio))
                if worst is None or ratio[i] > worst["ratio"]:
                    worst = dict(angles=x[i].tolist(), values=y[i].tolist(),
                                 weights=w[i].tolist(), theta_max=tm, rss_fit=float(mine[i]),
                                 rss_reference=float(ref_rss[i]), ratio=float(ratio[i]))
        out[kind] = dict(curves=curves, misses=misses, worst=worst)
    return out


# The caller's imports, then the first call (what the target measures: the call,
# the modules it loads included), then a new angle count and a new batch size.
_FIRST_FIT = """
import time
t0 = time.perf_counter()
import numpy as np
import gonio_fit
angles = np.array([15.0, 25.0, 45.0, 75.0, 110.0])
t1 = time.perf_counter()
gonio_fit.fit(angles, [61.0, 40.0, 19.0, 7.0, 4.0])
t2 = time.perf_counter()
gonio_fit.fit(np.append(angles, 60.0), [61.0, 40.0, 19.0, 7.0, 4.0, 12.0])
t3 = time.perf_counter()
gonio_fit.fit(angles, np.tile([61.0, 40.0, 19.0, 7.0, 4.0], (37, 1)))
t4 = time.perf_counter()
print(t1 - t0, t2 - t1, t3 - t2, t4 - t3)
"""


def _latency() -> dict:
    """First fit in a fresh process, cold (empty cache directory) and warm (filled), and a
    new angle count / batch size in the same process: each in a subprocess."""
    import os
    import subprocess
    import sys
    import tempfile

    from gonio_fit.bench.timing import time_call

    out = {}
    with tempfile.TemporaryDirectory(prefix="gonio-bench-cache-") as cache:
        env = {**os.environ, "GONIO_FIT_CACHE": cache}
        runs = []

        def once():
            done = subprocess.run([sys.executable, "-c", _FIRST_FIT], env=env, check=True,
                                  capture_output=True, text=True)
            runs.append([float(v) for v in done.stdout.split()])

        cold = time_call(once, repeat=1, number=1)
        warm = time_call(once, repeat=3, number=1)
        out["process_cold_s"] = cold.best_s
        out["process_warm_s"] = warm.best_s
        out["imports_warm_s"] = min(r[0] for r in runs[1:])  # import numpy, gonio_fit
        out["first_fit_cold_s"] = runs[0][1]
        out["first_fit_warm_s"] = min(r[1] for r in runs[1:])
        out["new_angle_count_s"] = min(r[2] for r in runs[1:])
        out["new_batch_size_s"] = min(r[3] for r in runs[1:])
    return out


# --- the run -----------------------------------------------------------------------


def run_bench(
    *, sizes, loop_sizes, lm_max_n, check_n, loop_check_n, families=None, budget_s=0.3,
    adversarial_n=0, latency=False, numpy_samples=10_000,
) -> dict:
    """Run everything; return the JSON payload (without the envelope)."""
    import os
    import platform

    import jax
    import numpy as np

    from gonio_fit.testing import synthetic

    sizes = tuple(sorted(set(int(s) for s in sizes)))
    loop_sizes = tuple(sorted(set(int(s) for s in loop_sizes)))
    lm_sizes = {n for n in sizes if n <= lm_max_n}
    lm_sizes = tuple(sorted(lm_sizes | ({int(lm_max_n)} if max(sizes) > lm_max_n else set())))
    timing = synthetic.family("realistic5", max(sizes + loop_sizes + lm_sizes))
    ang, vals = timing.angles_deg, np.asarray(timing.values)
    per_method_sizes = {k: sizes for k in METHODS}
    per_method_sizes.update({k: loop_sizes for k in LOOPED})
    per_method_sizes["optimistix-lm"] = lm_sizes

    methods = {
        key: dict(key=key, label=label, model=model, us_per_curve={}, compile_s={})
        for key, (label, model) in METHODS.items()
    }
    # Small batches first: right after a large XLA run, small calls are slower for
    # a while on this 2-core machine (measured: up to 3x for fit_one).
    for big in (False, True):
        for key in METHODS:
            chosen = [n for n in per_method_sizes[key] if (n >= 10_000) == big]
            if not chosen:
                continue
            _progress(f"timing {key} at N = {chosen}")
            us, comp = _time_method(key, ang, vals, chosen, budget_s)
            methods[key]["us_per_curve"].update({str(n): v for n, v in us.items()})
            methods[key]["compile_s"].update({str(n): v for n, v in comp.items()})
        if not big:
            _progress("timing fit_one and the numpy path")
            numpy_path = _time_numpy_path(budget_s, numpy_samples)
            fit_one_us, fit_one_load_s = _time_fit_one(budget_s)

    families = tuple(families or synthetic.FAMILIES)
    acc = _accuracy(families, int(check_n), int(min(loop_check_n, check_n)))
    for key in METHODS:
        methods[key].update(_scores(acc, key))

    adversarial = _adversarial(int(adversarial_n)) if adversarial_n else {}
    if latency:
        _progress("first-fit latency in fresh processes (cold and warm cache)")
    lat = _latency() if latency else {}
    adv_misses = sum(v["misses"] for v in adversarial.values())

    largest = str(max(sizes))
    largest_loop = str(max(loop_sizes))
    exact_us = methods["exact-batched"]["us_per_curve"][largest]
    scipy_us = methods["scipy-lsq"]["us_per_curve"][largest_loop]
    ratio = scipy_us / exact_us
    targets = [
        dict(name=f"exact batched µs/curve at N={largest}", target="<= 0.3",
             measured=exact_us, met=exact_us <= 0.3),
        dict(name="speed-up vs scipy least_squares (same run)", target=">= 2000",
             measured=ratio, met=ratio >= 2000),
        dict(name="exact misses (all families)", target="0",
             measured=methods["exact-batched"]["miss_count"],
             met=methods["exact-batched"]["miss_count"] == 0),
        dict(name="exact misses > 1e-9 rel. on adversarial families", target="0",
             measured=adv_misses, met=adv_misses == 0),
        dict(name="fit_one L*,a*,b* refit µs", target="<= 100",
             measured=fit_one_us, met=fit_one_us <= 100),
        dict(name=f"fit of {numpy_samples:,} samples x 3 channels (numpy path) s",
             target="< 1" if numpy_samples >= 10_000 else "—",
             measured=numpy_path["batch_s"], met=numpy_path["batch_s"] < 1),
    ]
    if lat:
        targets += [
            dict(name="first fit() call in a new process, warm cache s", target="<= 0.15",
                 measured=lat["first_fit_warm_s"], met=lat["first_fit_warm_s"] <= 0.15),
            dict(name="first fit() call in a new process, cold cache s", target="<= 3",
                 measured=lat["first_fit_cold_s"], met=lat["first_fit_cold_s"] <= 3),
        ]
    return dict(
        machine=dict(platform=platform.platform(), cpu_count=os.cpu_count(),
                     jax=jax.__version__, backend=jax.default_backend(),
                     x64=bool(jax.config.jax_enable_x64)),
        sizes=list(sizes),
        loop_sizes=list(loop_sizes),
        lm_sizes=list(lm_sizes),
        loop_methods=list(LOOPED),
        timing_family="realistic5",
        families=list(families),
        seed=synthetic.SEED,
        check=dict(per_family=int(check_n), loop_per_family=int(min(loop_check_n, check_n)),
                   miss_rule=f"SSE > (1 + {MISS_RTOL}) * best + n * ({MISS_ATOL_REL} * "
                             "max(1, max|y|))^2"),
        methods=list(methods.values()),
        fit_one_lab_us=fit_one_us,
        fit_one_load_s=fit_one_load_s,
        numpy_path=numpy_path,
        speedup_exact_vs_scipy=dict(ratio=ratio, exact_n=int(largest), scipy_n=int(largest_loop),
                                    exact_us_per_curve=exact_us, scipy_us_per_curve=scipy_us),
        exact_worst_miss=_worst_exact_miss(acc),
        adversarial=adversarial,
        latency=lat,
        targets=targets,
    )


# --- output ------------------------------------------------------------------------


def _fmt(v, digits=3):
    if v is None:
        return "—"
    if isinstance(v, int):
        return str(v)
    if v == 0:
        return "0"
    a = abs(v)
    if a >= 100:
        return f"{v:,.0f}"
    if a >= 0.01:
        return f"{v:.{digits}g}"
    return f"{v:.2e}"


SHORT = {
    "exact-batched": "exact batched",
    "exact-single": "exact 1/call",
    "optimistix-lm": "optx LM vmap",
    "scipy-lsq": "scipy loop",
    "polyfit": "polyfit*",
}


def _size(n: int) -> str:
    return f"{n // 1000}k" if n >= 1000 and n % 1000 == 0 else str(n)


def print_table(result: dict) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console(width=None if stderr_is_terminal() else 120)
    all_sizes = sorted(
        set(result["sizes"]) | set(result["loop_sizes"]) | set(result["lm_sizes"])
    )
    table = Table(title="gonio bench fit: µs per curve and error (float64, one run)")
    table.add_column("method")
    for n in all_sizes:
        table.add_column(f"N={_size(n)}", justify="right")
    table.add_column("compile s", justify="right")
    table.add_column("% worse", justify="right")
    table.add_column("excess RMS", justify="right")
    table.add_column("NaN", justify="right")
    table.add_column("checked", justify="right")
    for m in result["methods"]:
        cells = [m["us_per_curve"].get(str(n)) for n in all_sizes]
        comp = m["compile_s"]
        comp_v = max(comp.values()) if comp else None
        table.add_row(
            SHORT[m["key"]], *(_fmt(c) for c in cells), _fmt(comp_v),
            _fmt(m["miss_pct"]), _fmt(m["mean_excess_rms"]), str(m["nan_count"]),
            str(m["curves_checked"]),
        )
    console.print(table)

    fam = Table(title="% of curves worse than the best clamped fit, per family")
    fam.add_column("family")
    for m in result["methods"]:
        fam.add_column(SHORT[m["key"]], justify="right")
    for f in result["families"]:
        fam.add_row(f, *(_fmt(m["per_family"][f]["miss_pct"]) for m in result["methods"]))
    console.print(fam)

    sp = result["speedup_exact_vs_scipy"]
    chk = result["check"]
    lines = [
        "µs/curve: realistic5 curves, warm; '—' = not timed at that N. Loops (exact 1/call, "
        f"scipy) timed at N = {', '.join(map(str, result['loop_sizes']))} only, optimistix LM "
        f"at N = {', '.join(map(str, result['lm_sizes']))} only (slow).",
        f"compile s: largest first-call overhead over the sizes (JIT). Accuracy: "
        f"{chk['per_family']} curves per family x {len(result['families'])} families "
        f"({chk['loop_per_family']} for the loops); miss = {chk['miss_rule']}.",
        "* polyfit fits an unclamped quadratic (the wrong model): its SSE is against the data "
        "as-is and may be below the clamped optimum (negative excess).",
        f"exact batched (N={sp['exact_n']:,}) vs scipy least_squares (N={sp['scipy_n']}), "
        f"same run: {_fmt(sp['ratio'])}x faster. fit_one (one L*, a*, b* refit, warm, "
        f"compiled path): {_fmt(result['fit_one_lab_us'])} µs per call (loading the path: "
        f"{_fmt(result['fit_one_load_s'])} s, numba's compile included when its cache is "
        "cold).",
    ]
    npp = result.get("numpy_path") or {}
    if npp:
        lines.append(
            f"numpy path (no JAX): fit_one before its compiled path is loaded "
            f"{_fmt(npp['fit_one_us'])} µs wall "
            f"({_fmt(npp['fit_one_cpu_us'])} µs CPU); {3 * npp['samples']:,} curves x 5 angles "
            f"({npp['samples']:,} samples) {_fmt(npp['batch_s'])} s wall "
            f"({_fmt(npp['batch_cpu_s'])} s CPU)")
    lat = result.get("latency") or {}
    if lat:
        lines.append(
            "first fit() call in a new process, after `import numpy, gonio_fit` "
            f"({_fmt(lat['imports_warm_s'])} s): cold (empty cache) "
            f"{_fmt(lat['first_fit_cold_s'])} s, warm {_fmt(lat['first_fit_warm_s'])} s; "
            f"whole process {_fmt(lat['process_cold_s'])} s cold / "
            f"{_fmt(lat['process_warm_s'])} s warm; "
            f"new angle count {_fmt(lat['new_angle_count_s'] * 1e3)} ms, new batch size "
            f"{_fmt(lat['new_batch_size_s'] * 1e3)} ms (same process, warm cache)")
    adv = result.get("adversarial") or {}
    if adv:
        lines.append("exact misses > 1e-9 relative vs the independent reference, adversarial: "
                     + ", ".join(f"{k} {v['misses']}/{v['curves']}" for k, v in adv.items()))
    worst = result["exact_worst_miss"]
    if worst:
        lines.append(f"exact fitter miss (reproducer): {worst}")
    for t in result["targets"]:
        mark = "met" if t["met"] else "NOT met"
        lines.append(f"target: {t['name']} {t['target']}: {_fmt(t['measured'])} ({mark})")
    for line in lines:
        console.print(line, highlight=False)


def write_plot(result: dict, path: Path) -> None:
    """Time against error on log axes (two panels: excess RMS, % worse than best).

    Values <= the floor (zero error; polyfit's negative excess) are drawn on the
    floor with a hollow marker; the legend gives the numbers."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from gonio_fit.io.atomic import atomic_path

    floors = {"mean_excess_rms": 1e-12, "miss_pct": 1e-2}
    titles = {"mean_excess_rms": "mean excess RMS over the best fit",
              "miss_pct": "% of curves worse than the best fit"}
    fig, axes = plt.subplots(1, 2, figsize=(11, 5), dpi=110)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, metric in zip(axes, floors, strict=True):
        floor = floors[metric]
        for i, m in enumerate(result["methods"]):
            us = m["us_per_curve"]
            n = max(us, key=int)
            v = m[metric]
            on_floor = v is None or v <= floor
            marker = "o" if m["model"] == "clamped" else "s"
            ax.scatter(
                [us[n]], [floor if on_floor else v], s=60, marker=marker,
                facecolors="none" if on_floor else colours[i % len(colours)],
                edgecolors=colours[i % len(colours)],
                label=f"{SHORT[m['key']]} (N={int(n):,}): {_fmt(v)}",
            )
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("µs per curve (largest N timed)")
        ax.set_ylabel(f"{titles[metric]} (≤ {floor:g} drawn at {floor:g}, hollow)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    fig.suptitle("gonio bench fit: speed against error (* polyfit is the unclamped model)")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)


def _parse_sizes(text: str | None, default):
    if text is None:
        return default
    try:
        vals = tuple(int(s) for s in text.split(",") if s.strip())
    except ValueError:
        vals = ()
    if not vals or min(vals) < 1:
        raise typer.BadParameter(f"expected comma-separated positive integers, got {text!r}")
    return vals


def register(bench_app: typer.Typer) -> None:
    @bench_app.command("fit")
    def bench_fit(
        quick: Annotated[bool, typer.Option(
            "--quick", help="Smaller N (1, 1000, 20000; LM to 1000; loops 1, 50).")] = False,
        json_out: Annotated[bool, typer.Option(
            "--json", help="Write the JSON envelope to stdout (no table).")] = False,
        plot: Annotated[Path | None, typer.Option(
            "--plot", help="Write a PNG: time against error, log axes.")] = None,
        sizes: Annotated[str | None, typer.Option(
            help="Batch sizes, e.g. 1,1000,100000.")] = None,
        loop_sizes: Annotated[str | None, typer.Option(
            help="Sizes for the one-curve-per-call loops.")] = None,
        lm_max_n: Annotated[int | None, typer.Option(
            min=1, help="Largest N timed for optimistix LM.")] = None,
        check_n: Annotated[int | None, typer.Option(
            min=1, help="Accuracy curves per family.")] = None,
        loop_check_n: Annotated[int | None, typer.Option(
            min=1, help="Accuracy curves per family for the loops.")] = None,
        families: Annotated[str | None, typer.Option(
            help="Comma-separated synthetic families (default: all).")] = None,
        latency: Annotated[bool, typer.Option(
            help="Time the first fit in fresh processes, cold and warm cache.")] = True,
        adversarial: Annotated[int | None, typer.Option(
            min=0, help="Adversarial curves per family for the exactness count (0: skip).")
        ] = None,
    ) -> None:
        """Exact fitter against optimistix LM, scipy least_squares and numpy.polyfit."""
        from gonio_fit._x64 import x64
        from gonio_fit.testing import synthetic

        base = QUICK if quick else FULL
        chosen = None
        if families is not None:
            chosen = tuple(f.strip() for f in families.split(",") if f.strip())
            unknown = [f for f in chosen if f not in synthetic.FAMILIES]
            if unknown or not chosen:
                raise fail(f"unknown families {unknown}; known: {', '.join(synthetic.FAMILIES)}")
        with x64():  # every method in float64, the baselines too
            result = run_bench(
                sizes=_parse_sizes(sizes, base["sizes"]),
                loop_sizes=_parse_sizes(loop_sizes, base["loop_sizes"]),
                lm_max_n=lm_max_n or base["lm_max_n"],
                check_n=check_n or base["check_n"],
                loop_check_n=loop_check_n or base["loop_check_n"],
                families=chosen,
                budget_s=0.3 if quick else 1.0,
                adversarial_n=base["adversarial_n"] if adversarial is None else adversarial,
                latency=latency,
                numpy_samples=base["numpy_samples"],
            )
        result["quick"] = bool(quick)
        if plot is not None:
            write_plot(result, plot)
        if json_out:
            print_json(envelope(SCHEMA, VERSION, **result))
        else:
            print_table(result)
