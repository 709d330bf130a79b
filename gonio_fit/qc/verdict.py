"""All checks of one sample and its verdict (``gonio check``).

``"fail"`` when a per-angle tolerance fails, L* < 0 anywhere, or a colour at
25..110° lies outside the object-colour solid; ``"warn"`` for a reverse or
undefined flop index, a fit status other than ok/flat, a standard given but no
standard curve of the sample's illumination (or no angle in common), or no library
paint within :data:`~gonio_fit.qc.library.REACH_WARN_RMS_DE00`; else ``"pass"``.
Every fail and warn comes with a reason that names the sample's illumination;
notes (near-specular outside the solid, gamut coverage, reachability not checked)
do not change the verdict.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence

import numpy as np

from gonio_fit.io.document import CHANNELS, Sample
from gonio_fit.qc.comparison import Comparison, compare, describe_conditions, standard_curve
from gonio_fit.qc.indices import MetallicIndices, json_float, metallic_indices
from gonio_fit.qc.library import REACH_WARN_RMS_DE00, Library, Neighbour, nearest
from gonio_fit.qc.plausibility import Plausibility, plausibility
from gonio_fit.qc.tolerances import Tolerance

__all__ = ["SampleCheck", "check_document", "check_sample", "texture_difference"]

VERDICT_ORDER = {"fail": 0, "warn": 1, "pass": 2}


def texture_difference(trial: Sample, standard: Sample) -> dict:
    """Texture values (``extra["texture"]``) trial minus standard, per geometry and value,
    where both carry them."""
    t, s = trial.extra.get("texture") or {}, standard.extra.get("texture") or {}
    out = {}
    for geometry in t.keys() & s.keys():
        common = {k: float(t[geometry][k]) - float(s[geometry][k])
                  for k in t[geometry].keys() & s[geometry].keys()}
        if common:
            out[geometry] = dict(sorted(common.items()))
    return dict(sorted(out.items()))


@dataclasses.dataclass(frozen=True)
class SampleCheck:
    sample: Sample
    indices: MetallicIndices
    comparison: Comparison | None
    plausibility: Plausibility
    nearest: list[Neighbour]
    verdict: str  # "pass" | "warn" | "fail"
    reasons: list[str]
    notes: list[str]
    standard: Sample | None = None  # the standard curve compared with (same illumination)

    @property
    def worst_delta_e00(self) -> float:
        c = self.comparison
        return float(np.max(c.delta_e00)) if c is not None and len(c.delta_e00) else 0.0

    def sort_key(self):
        """Worst first: fails, then warnings, then passes; within each the largest ΔE00."""
        return (VERDICT_ORDER[self.verdict], -self.worst_delta_e00, -len(self.reasons))

    def to_json(self) -> dict:
        s = self.sample
        out = {
            "name": s.name,
            "source": s.source,
            "kind": s.kind,
            "illumination_deg": s.illumination_deg,
            "illuminant": s.illuminant,
            "observer": s.observer,
            "flop_index": json_float(self.indices.flop_index),
            "metallic_indices": self.indices.to_json(),
            "standard": None if self.comparison is None else self.comparison.standard,
            "per_angle": [] if self.comparison is None else self.comparison.to_json(),
            "in_object_colour_solid": self.plausibility.to_json(),
            "L_min": self.plausibility.L_min,
            "gamut": self.plausibility.gamut_json(),
            "nearest": [n.to_json() for n in self.nearest],
            "verdict": self.verdict,
            "reasons": list(self.reasons),
            "notes": list(self.notes),
        }
        if s.extra.get("texture"):
            out["texture"] = s.extra["texture"]
            if self.standard is not None:
                out["texture_difference"] = texture_difference(s, self.standard)
        return out


def _angles_text(angles) -> str:
    return ", ".join(f"{a:g}°" for a in angles)


def check_sample(sample: Sample, standard: Sample | Sequence[Sample] | None = None,
                 tolerance: Tolerance | None = None,
                 library: Sequence[Library] | Sequence[Sample] = (),
                 k: int = 3) -> SampleCheck:
    """All checks of one sample and its verdict (see the module docstring).

    ``standard`` is the standard's curve, or all its curves (one per illumination):
    the sample is compared with the one of its own illumination and conditions."""
    fails: list[str] = []
    warns: list[str] = []
    notes: list[str] = []
    where = describe_conditions(sample)
    indices = metallic_indices(sample)
    if indices.flop_index_status == "reverse_flop":
        warns.append(f"reverse flop: L*15 = {indices.L15:.2f} < L*110 = {indices.L110:.2f} "
                     f"(flop index continued with its sign: {indices.flop_index:.2f})")
    elif indices.flop_index_status == "undefined":
        warns.append(f"flop index undefined: L*45 = {indices.L45:.2f} <= 0")
    for c in CHANNELS:
        status = sample.channels[c].status
        if status not in ("ok", "flat"):
            warns.append(f"fit status of {c}* is {status!r}")

    comparison = None
    std = None
    if standard is not None:
        curves = [standard] if isinstance(standard, Sample) else list(standard)
        std, why = standard_curve(sample, curves)
        if std is None:
            warns.append(why)
        else:
            comparison = compare(sample, std, tolerance)
            if not len(comparison.angles_deg):
                warns.append(f"no angle measured in both this sample and the standard "
                             f"{std.name!r} ({where}); not compared")
            bad = ~comparison.passed
            if bad.any():
                detail = ", ".join(
                    f"{a:g}° ΔE00 {e:.2f} > {t:.2f}"
                    for a, e, t in zip(comparison.angles_deg[bad], comparison.delta_e00[bad],
                                       comparison.tolerance[bad], strict=True))
                fails.append(f"out of tolerance against {std.name!r} ({where}): {detail}")

    plaus = plausibility(sample)
    if plaus.solid_status != "ok":
        warns.append(f"object-colour solid not checked: {plaus.solid_status}")
    else:
        if len(plaus.outside_counted):
            fails.append("outside the object-colour solid (no reflectance within [0, 1] gives "
                         f"it) at {_angles_text(plaus.outside_counted)} ({where})")
        if len(plaus.outside_near_specular):
            notes.append("outside the object-colour solid near specular at "
                         f"{_angles_text(plaus.outside_near_specular)} ({where}; legitimate "
                         "for gloss and sparkle; not failed)")
        srgb = float(np.mean(plaus.in_srgb))
        p3 = float(np.mean(plaus.in_display_p3))
        if srgb < 1 or p3 < 1:
            notes.append(f"display gamut coverage over {plaus.angles_deg[0]:g}..."
                         f"{plaus.angles_deg[-1]:g}°: sRGB {srgb:.0%}, Display P3 {p3:.0%}")
    if plaus.L_min < 0:
        fails.append(f"L* goes below 0 (minimum {plaus.L_min:.2f})")
    if any(row[0] < 0 for row in sample.lab):
        fails.append("a measured L* is below 0")

    neighbours = nearest(sample, library, k) if library else []
    labels = sorted({lib.label for lib in library if isinstance(lib, Library)}) or ["library"]
    if not library:
        notes.append("reachability not checked: no library given (--library FILE; "
                     "--demo-library for the bundled demo panels)")
    elif not neighbours:
        warns.append(f"no paint of the {' / '.join(labels)} under {where} to compare "
                     "reachability with")
    elif neighbours[0].difference > REACH_WARN_RMS_DE00:
        n = neighbours[0]
        warns.append(
            f"possibly unreachable: nearest paint of the {n.library} {n.name!r} ({where}) is "
            f"{n.difference:.1f} RMS ΔE00 away (> {REACH_WARN_RMS_DE00:g})")

    verdict = "fail" if fails else "warn" if warns else "pass"
    reasons = [f"fail: {r}" for r in fails] + [f"warn: {r}" for r in warns]
    return SampleCheck(sample, indices, comparison, plaus, neighbours, verdict, reasons, notes,
                       std)


def check_document(samples: Iterable[Sample], **kwargs) -> list[SampleCheck]:
    return [check_sample(s, **kwargs) for s in samples]
