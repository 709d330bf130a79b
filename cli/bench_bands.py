"""``gonio bench bands``: uncertainty bands, speed against error, side by side in one run.

Simulated panels (seeded) in three families -- interior (theta_c well inside the
measured range), near_bound (theta_c close to theta_max) and flat (no travel) --
at 15/25/45/75/110 degrees with 3 replicates and known sigma. For each sample a
long emcee chain is the reference; every method's 5 % and 95 % band edges at the
measured angles are compared with it (error in units of the reference 90 % band
width), and its 90 % band is checked against the true curve (coverage).
"""

from __future__ import annotations

import time

import typer
from gonio_fit.cli._common import envelope, print_json

SIGMA = (0.12, 0.08, 0.08)
ANGLES = (15.0, 25.0, 45.0, 75.0, 110.0)
FAMILIES = ("interior", "near_bound", "flat")


def simulate(family: str, count: int, seed: int):
    """``count`` (truth (3, 3), Sample) pairs of one family, deterministic per seed."""
    import numpy as np

    import gonio_fit
    from gonio_fit.io.document import sample_from_fit

    rng = np.random.default_rng(seed)
    angles = np.repeat(np.array(ANGLES), 3)
    out = []
    for i in range(count):
        flop = rng.uniform([5.0, -20.0, -30.0], [60.0, 20.0, 30.0])
        if family == "flat":
            travel = np.zeros(3)
            tc = rng.uniform(30.0, 150.0, 3)
        else:
            travel = rng.uniform([20.0, 3.0, 3.0], [60.0, 15.0, 15.0]) * rng.choice([-1, 1], 3)
            travel[0] = abs(travel[0])
            lo, hi = (40.0, 95.0) if family == "interior" else (160.0, 180.0)
            tc = rng.uniform(lo, hi, 3)
        face = flop + travel
        truth = np.stack([face, flop, tc], axis=-1)
        clean = np.asarray(gonio_fit.sample(angles, face, flop, tc))  # (3, n)
        lab = clean.T + rng.normal(0.0, SIGMA, (len(angles), 3))
        res = gonio_fit.fit(angles, lab.T)
        out.append((truth, sample_from_fit(name=f"{family}-{i}", angles_deg=angles, lab=lab,
                                           fit_result=res)))
    return out


def _edges(bands):
    """The 5 % and 95 % band edges: (3, M, 2)."""
    import numpy as np

    lv = list(np.round(bands.levels, 6))
    return bands.curve[..., [lv.index(0.05), lv.index(0.95)]]


def run_bench(quick: bool, seed: int = 0, *, per_family: int | None = None,
              ref_steps: int | None = None, lengths: tuple[int, ...] | None = None,
              reps: int | None = None) -> dict:
    """The benchmark; the keyword sizes override the --quick / full defaults."""
    import numpy as np

    import gonio_fit
    from gonio_fit.uncertainty import bands_for_sample, laplace_batch

    per_family = per_family or (4 if quick else 12)
    ref_steps = ref_steps or (800 if quick else 4000)
    lengths = lengths or ((60, 120) if quick else (40, 80, 160, 320))
    reps = reps or (25 if quick else 100)
    band_angles = np.array(ANGLES)
    levels = (0.05, 0.5, 0.95)
    data = {f: simulate(f, per_family, seed + k) for k, f in enumerate(FAMILIES)}

    def truth_curve(truth):
        return np.asarray(gonio_fit.sample(band_angles, truth[:, 0], truth[:, 1], truth[:, 2]))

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
        "angles_deg": list(ANGLES),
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


def register(bench_app: typer.Typer) -> None:
    @bench_app.command("bands")
    def bands(
        quick: bool = typer.Option(False, "--quick", help="Few samples, short reference chain."),
        json_out: bool = typer.Option(False, "--json", help="Print a JSON envelope instead."),
        seed: int = typer.Option(0, "--seed", help="Seed of the simulated panels and chains."),
    ) -> None:
        """Uncertainty bands: emcee at several chain lengths and Laplace vs a long chain."""
        result = run_bench(quick, seed)
        if json_out:
            print_json(envelope("gonio-fit.bench-bands", 1, **result))
        else:
            typer.echo(_table(result))
