"""QC and manufacturability checks on control-point samples (``gonio check``).

Everything here works on the *fitted curves* of :class:`gonio_fit.io.document.Sample`
(measured or designed) and returns plain immutable results with status values;
nothing raises for a failed check -- only for bad input (:class:`InputError`).
Colour computations are :mod:`gonio_fit.colorimetry`'s.

- :mod:`~gonio_fit.qc.indices`: the X-Rite/DuPont flop index, travel, face/flop C* and h.
- :mod:`~gonio_fit.qc.tolerances`: per-angle ΔE00 tolerances, tolerance files (JSON Schema).
- :mod:`~gonio_fit.qc.comparison`: a sample against the standard's curve of the same
  illumination, at the angles both were measured at.
- :mod:`~gonio_fit.qc.plausibility`: object-colour solid, L* >= 0, display gamuts.
- :mod:`~gonio_fit.qc.library`: paint libraries (the user's; the bundled demo panels
  only when asked) and reachability.
- :mod:`~gonio_fit.qc.verdict`: all checks of a sample and its verdict.
"""

from __future__ import annotations

from gonio_fit.colorimetry import chroma_hue, delta_e00
from gonio_fit.qc.comparison import (
    INSTRUMENT_ANGLES_DEG,
    Comparison,
    common_angles,
    compare,
    describe_conditions,
    instrument_angles,
    lab_differences,
    standard_curve,
)
from gonio_fit.qc.indices import FLOP_ANGLES_DEG, MetallicIndices, flop_index, metallic_indices
from gonio_fit.qc.library import (
    DEMO_LIBRARY_LABEL,
    REACH_ANGLES_DEG,
    REACH_WARN_RMS_DE00,
    Library,
    Neighbour,
    bundled_library,
    curve_difference,
    demo_library,
    load_library,
    load_samples,
    nearest,
)
from gonio_fit.qc.plausibility import (
    CHECK_ANGLE_STEP_DEG,
    PLAUSIBLE_RANGE_DEG,
    Plausibility,
    check_angles,
    plausibility,
)
from gonio_fit.qc.tolerances import DEFAULT_TOLERANCE_DE00, Tolerance, parse_tolerance
from gonio_fit.qc.verdict import SampleCheck, check_document, check_sample, texture_difference

__all__ = [
    "CHECK_ANGLE_STEP_DEG",
    "DEFAULT_TOLERANCE_DE00",
    "DEMO_LIBRARY_LABEL",
    "FLOP_ANGLES_DEG",
    "INSTRUMENT_ANGLES_DEG",
    "PLAUSIBLE_RANGE_DEG",
    "REACH_ANGLES_DEG",
    "REACH_WARN_RMS_DE00",
    "Comparison",
    "Library",
    "MetallicIndices",
    "Neighbour",
    "Plausibility",
    "SampleCheck",
    "Tolerance",
    "bundled_library",
    "check_angles",
    "check_document",
    "check_sample",
    "chroma_hue",
    "common_angles",
    "compare",
    "curve_difference",
    "delta_e00",
    "demo_library",
    "describe_conditions",
    "flop_index",
    "instrument_angles",
    "lab_differences",
    "load_library",
    "load_samples",
    "metallic_indices",
    "nearest",
    "parse_tolerance",
    "plausibility",
    "standard_curve",
    "texture_difference",
]
