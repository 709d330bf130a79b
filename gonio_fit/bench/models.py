"""Speed against error of the colour-curve models, at angles the fit did not see.

Models (:data:`MODELS`), each fitted to a sample's readings:

``clamped``
    the paper's clamped quadratic, exact fit per channel (:func:`gonio_fit.fit.fit`);
``measured``
    the measured curve (:mod:`gonio_fit.measured`: monotone cubic Hermite through
    the readings, ends from the clamped fit, whose time it includes);
``linear``
    piecewise-linear interpolation of the (replicate-averaged) readings, ends held;
``sexp``
    the stretched exponential with one shared sharpness, global fit
    (:mod:`gonio_fit.fit.stretched`).

Protocols:

``leave-one-out``
    for every sample and every interior distinct angle of its fit set (all its
    angles, or the five standard ones 15/25/45/75/110° where the sample has those
    and more), fit the other angles' readings and predict the left-out one
    (against its replicate mean);
``sweep``
    fit the fit set and predict the angles between: on the generator's panels
    (:mod:`gonio_fit.testing.samples`) against the noise-free true curve on a 5°
    sweep of 15..110°; on a file, against its readings at the other angles within
    the fit set's range.

Error: CIEDE2000 per predicted angle, median / p90 / mean per protocol, group and
model. Groups: ``effect`` and ``solid`` -- the panels' own kind; for files, by the
flop index of the readings (X-Rite, FI = 2.69 (L*15 - L*110)^1.11 / L*45^0.86)
below :data:`SOLID_FLOP_INDEX` -- and ``all``. Fit time: seconds per sample for
the whole batch of a protocol in one call (the best of a few repeats),
measured side by side in one run.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import numpy as np

__all__ = [
    "MODELS",
    "PROTOCOLS",
    "STANDARD_ANGLES_DEG",
    "Case",
    "Problem",
    "Row",
    "bundled_cases",
    "cases_from_measurements",
    "leave_one_out",
    "run",
    "sweep",
]

MODELS = ("clamped", "measured", "linear", "sexp")
PROTOCOLS = ("leave-one-out", "sweep")
STANDARD_ANGLES_DEG = (15.0, 25.0, 45.0, 75.0, 110.0)
SWEEP_STEP_DEG = 5.0
#: Below this flop index a file's sample counts as a solid colour.
SOLID_FLOP_INDEX = 2.0


@dataclasses.dataclass(frozen=True, eq=False)
class Case:
    """One sample's readings: ``angles_deg`` (n,) > 0, ``lab`` (n, 3), ``weights`` (n,);
    ``truth`` (θ (m,) -> (m, 3)) where the true curve is known."""

    name: str
    group: str
    angles_deg: np.ndarray
    lab: np.ndarray
    weights: np.ndarray
    truth: Callable[[np.ndarray], np.ndarray] | None = None


@dataclasses.dataclass(frozen=True, eq=False)
class Problem:
    """Fit ``angles_deg``/``lab``/``weights``; predict at ``target_deg`` (k,),
    compare with ``target_lab`` (k, 3)."""

    case: str
    group: str
    angles_deg: np.ndarray
    lab: np.ndarray
    weights: np.ndarray
    target_deg: np.ndarray
    target_lab: np.ndarray


@dataclasses.dataclass(frozen=True)
class Row:
    protocol: str
    group: str
    model: str
    samples: int
    points: int
    median: float
    p90: float
    mean: float
    fit_s_per_sample: float
    #: Fits (one per problem) of the group, and those proven globally optimal where
    #: the model's fit certifies itself (sexp; None otherwise).
    fits: int = 0
    proven: int | None = None

    def to_json(self) -> dict:
        return dataclasses.asdict(self)


def _combined(case: Case, m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    from gonio_fit.measured import combine_replicates

    return combine_replicates(case.angles_deg[m], case.lab[m], case.weights[m])


def _fit_set(angles: np.ndarray) -> np.ndarray:
    distinct = np.unique(angles)
    std = np.array(STANDARD_ANGLES_DEG)
    if np.isin(std, distinct).all() and distinct.size > std.size:
        return std
    return distinct


def leave_one_out(cases: Sequence[Case]) -> list[Problem]:
    out = []
    for c in cases:
        fit_set = _fit_set(c.angles_deg)
        if fit_set.size < 4:
            continue
        for a in fit_set[1:-1]:
            train = np.isin(c.angles_deg, fit_set) & (c.angles_deg != a)
            target = _combined(c, c.angles_deg == a)[1]
            out.append(Problem(c.name, c.group, c.angles_deg[train], c.lab[train],
                               c.weights[train], np.array([a]), target))
    return out


def sweep(cases: Sequence[Case]) -> list[Problem]:
    out = []
    for c in cases:
        fit_set = _fit_set(c.angles_deg)
        lo, hi = fit_set[0], fit_set[-1]
        train = np.isin(c.angles_deg, fit_set)
        if c.truth is not None:
            grid = np.arange(lo, hi + 1e-9, SWEEP_STEP_DEG)
            target = grid[~np.isin(grid, fit_set)]
            target_lab = np.asarray(c.truth(target), float)
        else:
            t = c.angles_deg
            target, target_lab = _combined(c, ~np.isin(t, fit_set) & (t > lo) & (t < hi))
        if fit_set.size < 3 or target.size == 0:
            continue
        out.append(Problem(c.name, c.group, c.angles_deg[train], c.lab[train],
                           c.weights[train], target, target_lab))
    return out


# ------------------------------------------------------------------ the models


def _padded(problems: Sequence[Problem]):
    # Padded (weight 0) to a multiple of 8 readings: few shapes for the compiled fitter.
    n = -(-max(p.angles_deg.size for p in problems) // 8) * 8
    theta = np.empty((len(problems), n))
    lab = np.zeros((len(problems), n, 3))
    w = np.zeros((len(problems), n))
    for i, p in enumerate(problems):
        k = p.angles_deg.size
        theta[i, :k], lab[i, :k], w[i, :k] = p.angles_deg, p.lab, p.weights
        theta[i, k:] = p.angles_deg[0]
    return theta, lab, w


def _clamped_fit(problems):
    from gonio_fit.fit import fit

    theta, lab, w = _padded(problems)
    values = np.moveaxis(lab, -1, 1)  # (P, 3, n)
    return fit(theta[:, None, :], values, weights=np.broadcast_to(w[:, None, :], values.shape))


def _evaluate():
    """The clamped curve: gonio_fit.model.evaluate, in numpy float64 for numpy input."""
    from gonio_fit.model import evaluate

    return evaluate


def _clamped_eval(result, i, angles):
    r = result[i]
    return np.asarray(_evaluate()(angles[:, None], r.face, r.flop, r.theta_c_deg))


def _fit_clamped(problems):
    result = _clamped_fit(problems)
    return lambda i, angles: _clamped_eval(result, i, angles)


def _fit_measured(problems):
    from gonio_fit.measured import MeasuredCurve

    r = _clamped_fit(problems)
    # The clamped curves at 0° and 180°, all problems in one call: (P, 2, 3).
    ends = np.asarray(_evaluate()(np.array([0.0, 180.0])[None, :, None], r.face[:, None],
                               r.flop[:, None], r.theta_c_deg[:, None]))
    curves = [MeasuredCurve.from_readings(p.angles_deg, p.lab, weights=p.weights,
                                          ends_lab=ends[i])
              for i, p in enumerate(problems)]
    return lambda i, angles: curves[i](angles)


def _fit_linear(problems):
    from gonio_fit.measured import combine_replicates

    nodes = [combine_replicates(p.angles_deg, p.lab, p.weights) for p in problems]

    def predict(i, angles):
        a, y = nodes[i]
        return np.stack([np.interp(angles, a, y[:, k]) for k in range(3)], axis=-1)

    return predict


def _fit_sexp(problems):
    from gonio_fit.fit import stretched

    theta, lab, w = _padded(problems)
    result = stretched.fit(theta, lab, weights=w)

    def predict(i, angles):
        return result[i](angles)

    predict.proven = np.isin(result.status, ("ok", "at_bound"))  # per problem
    return predict


_FITTERS = {"clamped": _fit_clamped, "measured": _fit_measured, "linear": _fit_linear,
            "sexp": _fit_sexp}


def _timed(fn, problems, repeat: int):
    import time

    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn(problems)
        best = min(best, time.perf_counter() - t0)
    return out, best


def run(cases_by_protocol: dict[str, Sequence[Case]], models: Sequence[str] = MODELS,
        repeat: int = 3, progress: Callable[[str], None] | None = None) -> list[Row]:
    """Every protocol x group x model: ΔE00 statistics and fit seconds per sample."""
    from gonio_fit.pipeline import delta_e00

    rows = []
    for protocol, cases in cases_by_protocol.items():
        problems = (leave_one_out if protocol == "leave-one-out" else sweep)(cases)
        if not problems:
            continue
        groups = np.array([p.group for p in problems])
        for model in models:
            if progress is not None:
                progress(f"{protocol}: {model} on {len(problems)} fits")
            # The compiled clamped kernel is warm after the first repeat.
            predict, seconds = _timed(_FITTERS[model], problems, repeat)
            errors = [delta_e00(predict(i, p.target_deg), p.target_lab)
                      for i, p in enumerate(problems)]
            for group in ("effect", "solid", "all"):
                pick = [i for i in range(len(problems)) if group == "all" or groups[i] == group]
                if not pick:
                    continue
                de = np.concatenate([errors[i] for i in pick])
                proven = getattr(predict, "proven", None)
                rows.append(Row(protocol, group, model, len({problems[i].case for i in pick}),
                                int(de.size), float(np.median(de)),
                                float(np.percentile(de, 90)), float(de.mean()),
                                seconds / len(problems), len(pick),
                                None if proven is None else int(proven[pick].sum())))
    return rows


# ------------------------------------------------------------------- the inputs


def bundled_cases() -> list[Case]:
    """The generator's panels: their noisy replicate readings at the non-negative
    instrument angles, and the true curve."""
    from gonio_fit.testing import samples

    by_name: dict[str, list] = {}
    for r in samples.readings():
        if r.aspecular_deg > 0:
            by_name.setdefault(r.name, []).append(r)
    out = []
    for panel in samples.PANELS:
        rs = by_name[panel.name]
        out.append(Case(
            panel.name, "solid" if panel.kind == "solid" else "effect",
            np.array([r.aspecular_deg for r in rs]), np.array([r.lab for r in rs]),
            np.ones(len(rs)), truth=panel.lab))
    return out


def _group(angles, lab) -> str:
    from gonio_fit.measured import combine_replicates
    from gonio_fit.qc import flop_index

    a, y = combine_replicates(angles, lab)
    L = [np.interp(t, a, y[:, 0]) for t in (15.0, 45.0, 110.0)]
    fi, _ = flop_index(*L)
    return "solid" if not (np.abs(fi) >= SOLID_FLOP_INDEX) else "effect"


def cases_from_measurements(measurements) -> list[Case]:
    """Cases from :class:`gonio_fit.io.readers.Measurement` s (angles > 0 only)."""
    out = []
    for m in measurements:
        keep = m.aspecular_deg > 0
        angles, lab = m.aspecular_deg[keep], m.lab[keep]
        if np.unique(angles).size < 3:
            continue
        ill = "" if m.illumination_deg is None else f" @{m.illumination_deg:g}"
        out.append(Case(f"{m.name}{ill}", _group(angles, lab), angles, lab,
                        np.ones(angles.size)))
    return out
