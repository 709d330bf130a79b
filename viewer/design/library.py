"""Designs from and to files: control-point documents, instrument exports, the bundled panels.

The viewer never imports the command line: everything ``gonio view`` opens is read
here (:func:`load_designs_any`).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from gonio_fit.viewer.design.state import (
    CHANNELS,
    DEFAULT_GLOSS_GU,
    GLOSS_RANGE_GU,
    MANUFACTURE_ANGLES_DEG,
    Design,
    Stretched,
    clamp,
    rebuild,
    regenerate,
    regenerate_stretched,
)

from gonio_fit.io import document
from gonio_fit.io.document import ChannelFit, Sample
from gonio_fit.io.errors import InputError
from gonio_fit.measured import RESIDUAL_LAYER_KEY, ResidualLayer, has_readings

#: Where a saved design keeps its stretched-exponential model (sample extra).
STRETCHED_KEY = "stretched_model"

__all__ = [
    "STRETCHED_KEY",
    "bundled_designs",
    "design_from_sample",
    "design_to_sample",
    "designs_from_samples",
    "export_for_manufacture",
    "load_designs",
    "load_designs_any",
    "save_designs",
]


def _mean_by_angle(
    angles: Sequence[float], lab: Sequence[Sequence[float]], excluded: Iterable[float]
) -> tuple[np.ndarray, np.ndarray]:
    """Distinct non-negative, non-excluded angles and the mean L*a*b* (replicates) at each."""
    a = np.asarray(angles, dtype=float)
    v = np.asarray(lab, dtype=float).reshape(-1, 3)
    keep = (a >= 0) & ~np.isin(a, np.asarray(list(excluded), dtype=float))
    a, v = a[keep], v[keep]
    uniq = np.unique(a)
    means = np.stack([v[a == u].mean(axis=0) for u in uniq]) if len(uniq) else np.zeros((0, 3))
    return uniq, means


def design_from_sample(sample: Sample, gloss_gu: float | None = None) -> Design:
    """A design from a control-point document sample (measured or designed).

    The data points are the sample's non-excluded, non-negative angles, replicates
    averaged (a least-squares fit to equal-count replicates equals the fit to their
    means); the control points are the document's, unchanged. The residual layer is
    the saved one (``extra[RESIDUAL_LAYER_KEY]``; bad data raises InputError naming the
    key) or, for a measured sample, its readings against its fit
    (:func:`gonio_fit.measured.residual_layer`): the design passes through them.
    """
    angles, lab = _mean_by_angle(sample.angles_deg, sample.lab, sample.excluded_angles_deg)
    if len(angles) < 3:
        raise ValueError(
            f"sample {sample.name!r} has {len(angles)} usable angle(s); a design needs at least 3"
        )
    gu = gloss_gu if gloss_gu is not None else sample.extra.get("gloss_gu", DEFAULT_GLOSS_GU)
    try:
        gu = float(gu)
    except (TypeError, ValueError):
        gu = DEFAULT_GLOSS_GU
    if not math.isfinite(gu):
        gu = DEFAULT_GLOSS_GU
    control = sample.control_points()
    status = [sample.channels[c].status for c in CHANNELS]
    base = Design(
        name=sample.name, angles_deg=tuple(float(a) for a in angles), lab=(), control=(),
        source=sample.source, illuminant=sample.illuminant, observer=sample.observer,
        illumination_deg=sample.illumination_deg,
    )
    edit = {"gloss_clamped"} if not GLOSS_RANGE_GU[0] <= gu <= GLOSS_RANGE_GU[1] else set()
    return rebuild(
        base, lab=lab, control=control, status=status, edit_flags=edit,
        gloss_gu=clamp(gu, *GLOSS_RANGE_GU), kind=sample.kind, bands=sample.extra.get("bands"),
        residual=_residual_of(sample, angles, lab), stretched=_stretched_of(sample),
    )


def _stretched_of(sample: Sample) -> Stretched | None:
    saved = sample.extra.get(STRETCHED_KEY)
    if saved is None:
        return None
    try:
        return Stretched.from_json(saved)
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(str(exc), file=sample.source or "<document>",
                         where=f"{sample.name}.extra.{STRETCHED_KEY}") from None


def _residual_of(sample: Sample, angles: np.ndarray, lab: np.ndarray) -> ResidualLayer | None:
    """The saved layer, else for a measured sample the design's data points (the readings,
    replicates averaged) minus the document's clamped quadratic: the construction of
    :func:`gonio_fit.measured.residual_layer` on the points the design holds."""
    saved = sample.extra.get(RESIDUAL_LAYER_KEY)
    if saved is not None:
        return ResidualLayer.from_json(saved, file=sample.source or "<document>",
                                       where=f"{sample.name}.extra.{RESIDUAL_LAYER_KEY}")
    if not has_readings(sample):
        return None
    return ResidualLayer(angles, lab - sample.evaluate(angles))


def design_to_sample(design: Design) -> Sample:
    """The design as a control-point document sample, ``extra["kind"]`` and ``"gloss_gu"``.

    Channel records carry the design's control points, the coefficients derived
    from them (paper eq. 3), the residual sum of squares of the data points against
    the clamped curve and the status; ``fit_rms_delta_e00`` is the RMS CIEDE2000 between
    data points and the clamped curve (:func:`gonio_fit.qc.delta_e00`): the paper's
    model, what formulation software reads. A kept residual layer is saved in
    ``extra[RESIDUAL_LAYER_KEY]`` (:meth:`~gonio_fit.measured.ResidualLayer.to_json`), a
    stretched-exponential model in ``extra[STRETCHED_KEY]``.
    """
    from gonio_fit.qc import delta_e00

    lab = design.lab_array()
    curve = design.clamped_curve(np.asarray(design.angles_deg))
    coeffs = design.coefficients()
    rss = np.sum((lab - curve) ** 2, axis=0)
    channels = {
        c: ChannelFit(
            face=design.control[k][0], flop=design.control[k][1],
            theta_c_deg=design.control[k][2], A=float(coeffs[k, 0]), B=float(coeffs[k, 1]),
            C=float(coeffs[k, 2]), rss=float(rss[k]), status=design.status[k],
        )
        for k, c in enumerate(CHANNELS)
    }
    de = delta_e00(lab, curve)
    extra: dict[str, Any] = {"kind": design.kind, "gloss_gu": float(design.gloss_gu)}
    if design.bands is not None:
        extra["bands"] = design.bands
    if design.residual is not None:
        extra[RESIDUAL_LAYER_KEY] = design.residual.to_json()
    if design.stretched is not None:
        extra[STRETCHED_KEY] = design.stretched.to_json()
    return Sample(
        name=design.name, source=design.source or "gonio view",
        illumination_deg=design.illumination_deg, illuminant=design.illuminant,
        observer=design.observer, angles_deg=tuple(design.angles_deg), lab=tuple(design.lab),
        excluded_angles_deg=(), clamp="per-channel", channels=channels,
        fit_rms_delta_e00=float(np.sqrt(np.mean(de**2))), extra=extra,
    )


def save_designs(path: str | os.PathLike, designs: Iterable[Design]) -> None:
    """Save designs as a control-point document (atomic write)."""
    document.save(path, [design_to_sample(d) for d in designs])


def load_designs(path: str | os.PathLike) -> list[Design]:
    """Every sample of a control-point document as a design (raises InputError)."""
    return [design_from_sample(s) for s in document.load(path)]


def export_for_manufacture(
    design: Design, angles_deg: Sequence[float] = MANUFACTURE_ANGLES_DEG
) -> Design:
    """The design's curve sampled at the standard instrument geometries (45as15..110).

    What a paint lab matches against: the same control points (the paper's) and gloss,
    data points exactly on the design's curve (with its residual layer, if kept) at the
    angles a multi-angle spectrophotometer measures.
    """
    angles = tuple(float(a) for a in angles_deg)
    moved = dataclasses.replace(design, angles_deg=angles, illumination_deg=45.0)
    kept = design.flags & {"travel_clamped", "lab_clamped", "gloss_clamped"}
    if design.stretched is not None:
        return regenerate_stretched(moved, design.stretched, kept)
    return regenerate(moved, design.control_points(), kept)


def designs_from_samples(samples: Iterable[Sample]) -> list[Design]:
    """Designs for every sample that has at least three usable angles."""
    out = []
    for s in samples:
        try:
            out.append(design_from_sample(s))
        except ValueError:
            continue
    return out


def bundled_designs() -> list[Design]:
    """The bundled sample panels, fitted by the QC layer (:func:`gonio_fit.qc.bundled_library`)."""
    from gonio_fit.qc import bundled_library

    return designs_from_samples(bundled_library())


def _is_document(path: Path) -> bool:
    if path.suffix.lower() in document.DOCUMENT_SUFFIXES:
        return True
    try:
        head = path.read_bytes()[:4096].lstrip()
    except OSError:
        return False
    if not head.startswith(b"{"):
        return False
    try:
        return '"gonio-fit.control-points"' in head.decode("utf-8", "replace") or bool(
            json.loads(path.read_text(encoding="utf-8")).get("schema")
        )
    except (ValueError, OSError, AttributeError):
        return False


def load_designs_any(path: str | os.PathLike | None) -> list[Design]:
    """Designs from a control-point document, a saved design or an instrument export
    (read and fitted by the lab pipeline); ``None`` gives the bundled panels.

    Raises :class:`~gonio_fit.io.errors.InputError` on bad input.
    """
    if path is None:
        designs = bundled_designs()
        where = "the bundled sample set"
    else:
        path = Path(path)
        where = str(path)
        if not path.exists():
            raise InputError("no such file", file=str(path))
        if _is_document(path):
            samples = document.load(path)
        else:
            from gonio_fit import pipeline

            samples = pipeline.fit_paths([path])
        designs = designs_from_samples(samples)
    if not designs:
        raise InputError("no sample with at least three usable angles", file=where)
    return designs
