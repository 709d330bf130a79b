"""The lab pipeline: instrument exports -> fitted control-point samples, in one batch.

``fit_paths(paths)`` reads every file (:mod:`gonio_fit.readers`), prepares one
curve set per sample and illumination angle, and fits all of them with a single
batched call of :func:`gonio_fit.fit` (ragged samples padded with weight 0, which
leaves every exact least-squares fit unchanged). Replicate readings are fitted
together as repeated angles and kept as replicates in the output
(``extra["replicate"]``), so the uncertainty code can estimate noise from them.

Negative aspecular angles (beyond the specular direction, e.g. ``45as-15``)
cannot be fitted by the clamped model, which starts at the specular direction.
``negative="exclude"`` (default) keeps them out of the fit and lists them in
``excluded_angles_deg`` (their readings in ``extra["excluded_lab"]``);
``negative="fold"`` fits them at |θ| (the curve is assumed symmetric about the
specular direction) and keeps the signed angles in ``extra["measured_angles_deg"]``.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

import numpy as np

from gonio_fit.io.document import ChannelFit, Sample
from gonio_fit.io.errors import InputError
from gonio_fit.io.readers import Measurement, read

__all__ = ["EXPORT_SUFFIXES", "delta_e00", "expand_paths", "fit_measurements", "fit_paths"]

EXPORT_SUFFIXES = (".csv", ".txt", ".tsv", ".xlsx")
MIN_ANGLES = 3


def expand_paths(paths: Iterable[str | os.PathLike]) -> list[Path]:
    """Files as given; folders contribute their export files (sorted, not recursive)."""
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            found = sorted(q for q in p.iterdir()
                           if q.is_file() and q.suffix.lower() in EXPORT_SUFFIXES
                           and not q.name.startswith("."))
            if not found:
                raise InputError(f"folder holds no export files ({', '.join(EXPORT_SUFFIXES)})",
                                 file=str(p))
            out.extend(found)
        else:
            out.append(p)
    return out


def fit_paths(
    paths: Sequence[str | os.PathLike],
    *,
    format: str | None = None,
    clamp: str = "per-channel",
    negative: str = "exclude",
    keep_going: bool = False,
    on_skip: Callable[[str], None] | None = None,
    illuminant: str | None = None,
    observer: str | None = None,
    theta_max_deg: float = 180.0,
) -> list[Sample]:
    """Read and fit every sample of every file (folders: their export files).

    Raises :class:`InputError` (file, line, column / sheet cell) on bad input.
    With ``keep_going`` bad samples (and unreadable files) are skipped and
    reported through ``on_skip(message)``.
    """
    measurements = read_paths(paths, format=format, keep_going=keep_going, on_skip=on_skip,
                              illuminant=illuminant, observer=observer)
    return fit_measurements(measurements, clamp=clamp, negative=negative, keep_going=keep_going,
                            on_skip=on_skip, theta_max_deg=theta_max_deg)


def read_paths(paths, *, format=None, keep_going=False, on_skip=None, illuminant=None,
               observer=None) -> list[Measurement]:
    skip = on_skip or (lambda message: None)
    files = expand_paths(paths)
    measurements: list[Measurement] = []
    for path in files:
        try:
            measurements.extend(read(path, format, illuminant=illuminant, observer=observer,
                                     keep_going=keep_going, on_skip=skip))
        except InputError as exc:
            if not keep_going:
                raise
            skip(f"skipped file: {exc}")
    return measurements


def fit_measurements(
    measurements: Sequence[Measurement],
    *,
    clamp: str = "per-channel",
    negative: str = "exclude",
    keep_going: bool = False,
    on_skip: Callable[[str], None] | None = None,
    theta_max_deg: float = 180.0,
) -> list[Sample]:
    """Fit measurements with one batched :func:`gonio_fit.fit` call."""
    from gonio_fit.fit import fit
    from gonio_fit.model import evaluate

    if clamp not in ("per-channel", "shared"):
        raise ValueError(f"clamp must be 'per-channel' or 'shared', got {clamp!r}")
    if negative not in ("exclude", "fold"):
        raise ValueError(f"negative must be 'exclude' or 'fold', got {negative!r}")
    prepared = []
    for m in measurements:
        asp = m.aspecular_deg
        used = None if negative == "fold" or asp.min() >= 0 else asp >= 0
        angles = np.abs(asp) if used is None else asp[used]
        distinct = sorted(set(angles.tolist()))
        if len(distinct) < MIN_ANGLES:
            left_out = " after leaving out negative aspecular angles" if used is not None else ""
            ill = "" if m.illumination_deg is None else f" at {m.illumination_deg:g}° illumination"
            err = m.error(
                f"sample {m.name!r}{ill} has {len(distinct)} usable distinct angle(s)"
                f"{left_out} ({', '.join(f'{a:g}' for a in distinct) or 'none'}); the clamped "
                f"quadratic needs at least {MIN_ANGLES}"
                + (" (try --negative fold)" if used is not None else ""))
            if not keep_going:
                raise err
            if on_skip is not None:
                on_skip(f"skipped sample {m.name!r}: {err}")
            continue
        prepared.append((m, used, angles))
    if not prepared:
        return []
    n_max = max(len(a) for _, _, a in prepared)
    S = len(prepared)
    theta = np.empty((S, n_max))
    lab = np.empty((S, n_max, 3))
    weight = np.zeros((S, n_max))
    for s, (m, used, angles) in enumerate(prepared):
        k = len(angles)
        theta[s, :k] = angles
        theta[s, k:] = angles[0]
        lab[s, :k] = m.lab if used is None else m.lab[used]
        lab[s, k:] = lab[s, 0]
        weight[s, :k] = 1.0
    lab_t = np.moveaxis(lab, 1, 2)  # (S, 3, n)
    w3 = np.broadcast_to(weight[:, None, :], lab_t.shape)
    if clamp == "shared":
        result = fit(theta, lab_t, weights=w3, clamp="shared", theta_max_deg=theta_max_deg)
    else:
        result = fit(theta[:, None, :], lab_t, weights=w3, theta_max_deg=theta_max_deg)
    # (S, 3) arrays; the fitted curves at the fitted angles, all samples in one call.
    fitted = np.asarray(evaluate(theta[:, :, None], result.face[:, None, :],
                                 result.flop[:, None, :], result.theta_c_deg[:, None, :]))
    de = delta_e00(lab, fitted)
    rms = np.sqrt(np.sum(de**2 * weight, axis=1) / np.sum(weight, axis=1))
    keys = ("face", "flop", "theta_c_deg", "A", "B", "C", "rss", "status")
    per_sample = list(zip(*(np.asarray(getattr(result, k)).tolist() for k in keys), strict=True))
    theta_l, lab_l, rms_l = theta.tolist(), lab.tolist(), rms.tolist()
    out = []
    for s, (m, used, angles) in enumerate(prepared):
        values = per_sample[s]  # 8 lists of 3
        channels = {c: ChannelFit(*(v[j] for v in values)) for j, c in enumerate(("L", "a", "b"))}
        k = len(angles)
        out.append(_sample(m, used, theta_l[s][:k], lab_l[s][:k], channels, rms_l[s], clamp,
                           negative))
    return out


def _sample(m: Measurement, used: np.ndarray | None, angles: list, lab: list, channels,
            rms: float, clamp: str, negative: str) -> Sample:
    """A Sample of one measurement; ``used`` None: every reading was fitted."""
    if used is None:
        stamps = [t or None for t in m.timestamps]
        extra = {"kind": "measured", "replicate": m.replicate.tolist(), "timestamps": stamps,
                 "source_rows": list(m.source_rows), "negative": negative}
        excluded = ()
        if negative == "fold" and m.aspecular_deg.min() < 0:
            extra["measured_angles_deg"] = m.aspecular_deg.tolist()
    else:
        idx = np.flatnonzero(used).tolist()
        out_idx = np.flatnonzero(~used).tolist()
        extra = {
            "kind": "measured",
            "replicate": m.replicate[used].tolist(),
            "timestamps": [m.timestamps[i] or None for i in idx],
            "source_rows": [m.source_rows[i] for i in idx],
            "negative": negative,
            "excluded_lab": m.lab[~used].tolist(),
            "excluded_replicate": m.replicate[~used].tolist(),
            "excluded_source_rows": [m.source_rows[i] for i in out_idx],
        }
        excluded = tuple(m.aspecular_deg[~used].tolist())
    for key in ("qc_job", "standard"):
        if key in m.metadata:
            extra[key] = m.metadata[key]
    if m.spectral_delta_e00 is not None:
        de = m.spectral_delta_e00
        have = np.isfinite(de)
        extra["spectral_check"] = {
            "conditions": m.metadata.get("spectral_conditions", ""),
            "method": "ASTM E308 (colour.sd_to_XYZ)",
            "readings": int(have.sum()),
            "delta_e00_mean": float(de[have].mean()) if have.any() else None,
            "delta_e00_max": float(de[have].max()) if have.any() else None,
        }
    return Sample(
        name=m.name, source=m.source, illumination_deg=m.illumination_deg,
        illuminant=m.illuminant, observer=m.observer, angles_deg=tuple(angles),
        lab=tuple(map(tuple, lab)), excluded_angles_deg=excluded,
        clamp=clamp, channels=channels, fit_rms_delta_e00=rms, extra=extra,
    )


def delta_e00(lab1: np.ndarray, lab2: np.ndarray) -> np.ndarray:
    """CIEDE2000 colour difference (CIE 142-2001; the formulation and test data of
    Sharma, Wu & Dalal, Color Res. Appl. 30, 2005), kL = kC = kH = 1, vectorised
    over (..., 3). Agrees with ``colour.delta_E(..., method="CIE 2000")`` (tested);
    numpy here so that batch fitting does not pay for importing colour-science."""
    L1, a1, b1 = np.moveaxis(np.asarray(lab1, float), -1, 0)
    L2, a2, b2 = np.moveaxis(np.asarray(lab2, float), -1, 0)
    C1 = np.hypot(a1, b1)
    C2 = np.hypot(a2, b2)
    Cbar7 = ((C1 + C2) / 2) ** 7
    G = 0.5 * (1 - np.sqrt(Cbar7 / (Cbar7 + 25.0**7)))
    a1p, a2p = (1 + G) * a1, (1 + G) * a2
    C1p, C2p = np.hypot(a1p, b1), np.hypot(a2p, b2)
    h1p = np.where((a1p == 0) & (b1 == 0), 0.0, np.degrees(np.arctan2(b1, a1p)) % 360)
    h2p = np.where((a2p == 0) & (b2 == 0), 0.0, np.degrees(np.arctan2(b2, a2p)) % 360)
    dLp = L2 - L1
    dCp = C2p - C1p
    prod = C1p * C2p
    dh = h2p - h1p
    dh = np.where(dh > 180, dh - 360, np.where(dh < -180, dh + 360, dh))
    dh = np.where(prod == 0, 0.0, dh)
    dHp = 2 * np.sqrt(prod) * np.sin(np.radians(dh / 2))
    Lbar = (L1 + L2) / 2
    Cbarp = (C1p + C2p) / 2
    hsum = h1p + h2p
    hbar = np.where(
        np.abs(h1p - h2p) <= 180, hsum / 2, np.where(hsum < 360, (hsum + 360) / 2, (hsum - 360) / 2)
    )
    hbar = np.where(prod == 0, hsum, hbar)
    T = (1 - 0.17 * np.cos(np.radians(hbar - 30)) + 0.24 * np.cos(np.radians(2 * hbar))
         + 0.32 * np.cos(np.radians(3 * hbar + 6)) - 0.20 * np.cos(np.radians(4 * hbar - 63)))
    d_theta = 30 * np.exp(-(((hbar - 275) / 25) ** 2))
    Cbarp7 = Cbarp**7
    RC = 2 * np.sqrt(Cbarp7 / (Cbarp7 + 25.0**7))
    SL = 1 + 0.015 * (Lbar - 50) ** 2 / np.sqrt(20 + (Lbar - 50) ** 2)
    SC = 1 + 0.045 * Cbarp
    SH = 1 + 0.015 * Cbarp * T
    RT = -np.sin(np.radians(2 * d_theta)) * RC
    return np.sqrt((dLp / SL) ** 2 + (dCp / SC) ** 2 + (dHp / SH) ** 2
                   + RT * (dCp / SC) * (dHp / SH))
