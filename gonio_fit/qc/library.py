"""Paint libraries and reachability: the measured paints a design is compared with.

A library is a labelled collection of fitted samples (:class:`Library`): the files
the user gives (``gonio check --library FILE``) or, only when asked
(``--demo-library``), the bundled demo panels (:func:`bundled_library`, generated
by :mod:`gonio_fit.testing.samples`, *not* real paints).

:func:`nearest` finds the k library paints nearest to a sample by
:func:`curve_difference`, the RMS CIEDE2000 between the two fitted curves at
:data:`REACH_ANGLES_DEG` (15, 25, 45, 75, 110°, the standard instrument
geometries) within the angle range both were measured over, among paints of the
same illumination angle and CIELAB conditions. A design farther than
:data:`REACH_WARN_RMS_DE00` from every library paint warns (the paper's "steer
designers towards reachable colours", Shimizu, Meyer & Wingard section 6).
"""

from __future__ import annotations

import dataclasses
import functools
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from gonio_fit.colorimetry import delta_e00
from gonio_fit.io.document import Sample
from gonio_fit.io.errors import InputError
from gonio_fit.qc.comparison import (
    INSTRUMENT_ANGLES_DEG,
    instrument_angles,
    same_conditions,
    same_illumination,
)

__all__ = ["DEMO_LIBRARY_LABEL", "REACH_ANGLES_DEG", "REACH_WARN_RMS_DE00", "Library",
           "Neighbour", "bundled_library", "curve_difference", "demo_library", "load_library",
           "load_samples", "nearest"]

REACH_ANGLES_DEG = INSTRUMENT_ANGLES_DEG
#: RMS ΔE00 over REACH_ANGLES_DEG beyond which no library paint counts as "near".
REACH_WARN_RMS_DE00 = 5.0
DEMO_LIBRARY_LABEL = "demo library"


@dataclasses.dataclass(frozen=True)
class Library:
    """Paints to compare reachability with, and what they are (shown in every message)."""

    label: str
    samples: tuple[Sample, ...]


def _reach_angles(a: Sample, b: Sample) -> np.ndarray:
    angles = np.asarray(REACH_ANGLES_DEG, float)
    lo, hi = -np.inf, np.inf
    for s in (a, b):
        if s.angles_deg:
            own = instrument_angles(s)
            lo, hi = max(lo, own.min()), min(hi, own.max())
    inside = angles[(angles >= lo - 1e-9) & (angles <= hi + 1e-9)]
    return inside if len(inside) else angles


def curve_difference(a: Sample, b: Sample, angles_deg=None) -> float:
    """RMS CIEDE2000 between two fitted curves at ``angles_deg`` (default: the
    :data:`REACH_ANGLES_DEG` within the range both were measured over)."""
    angles = _reach_angles(a, b) if angles_deg is None else np.asarray(angles_deg, float)
    de = delta_e00(a.evaluate(angles), b.evaluate(angles))
    return float(np.sqrt(np.mean(de**2)))


@dataclasses.dataclass(frozen=True)
class Neighbour:
    name: str
    source: str
    difference: float
    library: str = ""
    illumination_deg: float | None = None

    def to_json(self) -> dict:
        return {"name": self.name, "source": self.source, "difference": self.difference,
                "library": self.library, "illumination_deg": self.illumination_deg}


def nearest(sample: Sample, library: Sequence[Sample] | Library | Sequence[Library],
            k: int = 3) -> list[Neighbour]:
    """The ``k`` library paints nearest to ``sample`` by :func:`curve_difference`.

    Only paints of the same illumination angle and CIELAB conditions count."""
    if isinstance(library, Library):
        libraries = [library]
    else:
        items = list(library)
        libraries = ([x for x in items if isinstance(x, Library)]
                     + ([Library("library", tuple(x for x in items if isinstance(x, Sample)))]
                        if any(isinstance(x, Sample) for x in items) else []))
    found = [
        Neighbour(p.name, p.source, curve_difference(sample, p), lib.label, p.illumination_deg)
        for lib in libraries for p in lib.samples
        if same_conditions(p, sample) and same_illumination(p, sample)
    ]
    found.sort(key=lambda n: n.difference)
    return found[:k]


@functools.lru_cache(maxsize=1)
def bundled_library() -> tuple[Sample, ...]:
    """The bundled demo panels (:mod:`gonio_fit.testing.samples`), fitted: all replicates,
    non-negative angles, each panel under 45° and then under 15° illumination.

    These are generated, not real paints: use them as a library only when asked
    (:func:`demo_library`)."""
    from gonio_fit.fit import fit
    from gonio_fit.io.document import sample_from_fit
    from gonio_fit.testing import samples

    out = []
    for rows, illumination in ((samples.readings(), float(samples.ILLUMINATION_DEG)),
                               (samples.readings_15(), 15.0)):
        by_name: dict[str, list] = {}
        for r in rows:
            by_name.setdefault(r.name, []).append(r)
        names = list(by_name)
        used = {n: [r for r in by_name[n] if r.aspecular_deg >= 0] for n in names}
        # Every panel has the same geometries and replicates: one batched fit call.
        angles = np.array([[r.aspecular_deg for r in used[n]] for n in names])
        lab = np.array([[r.lab for r in used[n]] for n in names])  # (panels, n, 3)
        values = np.moveaxis(lab, -1, 1)  # (panels, 3, n)
        result = fit(np.broadcast_to(angles[:, None, :], values.shape), values)
        for i, name in enumerate(names):
            out.append(sample_from_fit(
                name=name, angles_deg=angles[i], lab=lab[i], fit_result=result[i],
                source="gonio_fit.testing.samples (bundled demo panels)",
                illumination_deg=illumination,
                excluded_angles_deg=[r.aspecular_deg for r in by_name[name]
                                     if r.aspecular_deg < 0],
                kind="measured",
            ))
    return tuple(out)


def demo_library() -> Library:
    """The bundled panels as a library, labelled :data:`DEMO_LIBRARY_LABEL`."""
    return Library(DEMO_LIBRARY_LABEL, bundled_library())


def load_samples(path: str | os.PathLike) -> list[Sample]:
    """Samples from a control-point document (``.json`` or ``.parquet``) or an instrument
    export (anything else: read and fitted by the lab pipeline,
    :func:`gonio_fit.pipeline.fit_paths`)."""
    from gonio_fit.io import document

    p = Path(path)
    if p.suffix.lower() in document.DOCUMENT_SUFFIXES:
        return document.load(p)
    if not p.exists():
        raise InputError("no such file", file=str(p))
    from gonio_fit.pipeline import fit_paths

    return list(fit_paths([p]))


def load_library(paths: Sequence[str | os.PathLike]) -> Library:
    """The user's library: every sample of ``paths``, labelled with the file names."""
    samples = tuple(s for p in paths for s in load_samples(p))
    label = "library " + ", ".join(Path(p).name for p in paths)
    return Library(label, samples)
