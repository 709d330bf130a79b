"""A standard to compare against, and the light the design is seen in (issue 12, item 5).

- :func:`compare_to_standard`: per-angle ΔE00 and ΔL*, ΔC*, ΔH* of the design's curve
  against a standard's, the QC module's numbers (:func:`gonio_fit.qc.compare`, at the
  standard's measured angles, with the default tolerance table).
- :func:`under_illuminant`: the design as seen under another illuminant (D65, A,
  F11 ...) with the data's observer. A control-point document holds CIELAB, not
  spectra, so the colours under the new light are the corresponding colours of a
  linear Bradford adaptation (CIE 160:2004) from the data's white to the new one;
  metamerism (two paints matching in one light and not in another) needs the
  spectra and is not modelled. The report design holds CIELAB relative to the new
  illuminant's white (what a spectrophotometer set to it would report); the render
  design holds the same colours relative to the display's D65 white, so the view
  shows the shift of the light (warm under A) instead of adapting it away.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
from gonio_fit.viewer.design.state import Design, refit

from gonio_fit.measured import ResidualLayer

__all__ = ["VIEW_ILLUMINANTS", "compare_to_standard", "prepare_illuminants", "under_illuminant"]

#: The illuminants the viewer offers (CIE daylight, incandescent, narrow-band fluorescent).
VIEW_ILLUMINANTS = ("D65", "A", "F11")


def compare_to_standard(design: Design, standard: Design):
    """:class:`gonio_fit.qc.Comparison` of ``design`` (trial) against ``standard``.

    Raises ValueError when the two are in different CIELAB spaces (illuminant or
    observer); :func:`under_illuminant` both first to compare in one light.
    """
    from gonio_fit.viewer.design.library import design_to_sample

    from gonio_fit import qc

    std = design_to_sample(standard)
    return qc.compare(design_to_sample(design), std, angles_deg=qc.instrument_angles(std))


@functools.lru_cache(maxsize=32)
def _adaptation(source: str, target: str, observer: str) -> np.ndarray:
    """The Bradford matrix between the two whites (the whites may come from
    colour-science, :func:`gonio_fit.colorimetry.white_xyz`; the matrix is computed)."""
    from gonio_fit.colorimetry import adaptation_matrix, parse_illuminant, parse_observer, white_xyz

    src, tgt, obs = parse_illuminant(source), parse_illuminant(target), parse_observer(observer)
    return adaptation_matrix(white_xyz(src, obs), white_xyz(tgt, obs))


def prepare_illuminants(observers=("10",), sources=("D65",)) -> None:
    """Compute (and cache) what an illuminant switch between ``sources`` and
    :data:`VIEW_ILLUMINANTS` needs: white points, adaptation matrices and the display
    matrices of the gamut test (the viewer's warm-up runs it off the UI thread: with an
    empty value cache the whites other than D65's import colour-science, seconds)."""
    from gonio_fit.colorimetry import DISPLAYS, display_matrix, white_xyz

    for observer in observers:
        for source in sources:
            for target in VIEW_ILLUMINANTS:
                white_xyz(target, observer)
                _adaptation(source, target, observer)
                for display in DISPLAYS:
                    display_matrix(target, observer, display)


def _relabel(design: Design, adapt, white_name: str, **changes) -> Design:
    """``design`` with its colours mapped by ``adapt`` (CIELAB (n, 3) -> XYZ) and read
    against ``white_name``'s white, refitted."""
    from gonio_fit.colorimetry import white_xyz, xyz_to_lab

    white = white_xyz(white_name, design.observer)
    lab = np.asarray(xyz_to_lab(adapt(design.lab_array()), white))
    kept = design.flags & {"travel_clamped", "lab_clamped", "gloss_clamped"}
    if design.residual is None:
        out = refit(design, lab, kept, **changes)
    else:
        # The layer is CIELAB under the data's light: refit the adapted points bare and
        # keep what that model misses of the adapted full curve (model + unfaded layer).
        bare = refit(design, lab, kept, residual=None, **changes)
        angles = np.asarray(design.residual.angles_deg)
        full = design.model_curve(angles) + design.residual.with_fade(1.0)(angles)
        full = np.asarray(xyz_to_lab(adapt(full), white))
        layer = ResidualLayer(angles, full - bare.model_curve(angles), design.residual.fade)
        out = refit(bare, lab, kept, residual=layer)
    return dataclasses.replace(out, kind=design.kind, bands=None)


def under_illuminant(design: Design, illuminant: str) -> tuple[Design, Design]:
    """(report design, render design) of ``design`` seen under ``illuminant``.

    Under the data's own illuminant both are ``design`` itself. Raises ValueError
    for an illuminant/observer pair the colour path does not know.
    """
    from gonio_fit.colorimetry import lab_to_xyz, white_xyz

    if str(illuminant).upper() == str(design.illuminant).upper():
        return design, design
    m = _adaptation(design.illuminant, illuminant, design.observer)
    source_white = white_xyz(design.illuminant, design.observer)

    def adapt(lab: np.ndarray) -> np.ndarray:
        return np.asarray(lab_to_xyz(lab, source_white)) @ m.T

    report = _relabel(design, adapt, illuminant, illuminant=illuminant)
    render = _relabel(design, adapt, "D65", illuminant="D65")
    return report, render
