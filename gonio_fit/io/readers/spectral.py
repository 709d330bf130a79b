"""Reflectance spectra -> CIELAB with colour-science (ASTM E308 weights).

Tristimulus values are ``colour.sd_to_XYZ`` with its default method, ASTM
E308-15 (tables of weights for the measurement interval, with the standard's
handling of the range ends), for the chosen CIE illuminant and observer --
by default D65 and the CIE 1964 10° observer, as multi-angle instruments
report. CIELAB (CIE 015:2018) uses the white point of the perfect reflecting
diffuser computed the same way, so a spectrum of ones is exactly L* = 100,
a* = b* = 0. Reflectance factors are read as given (0-1; above 1 near the
specular direction of effect finishes), never rescaled from percent.
"""

from __future__ import annotations

import functools
import hashlib
import warnings

import numpy as np

from gonio_fit.io.errors import InputError
from gonio_fit.io.readers.columns import Columns
from gonio_fit.io.readers.dialect import Table

__all__ = ["astm_e308_weights", "conditions", "spectra_to_lab", "table_spectra"]


def conditions(illuminant: str, observer: str):
    """(CMFS, illuminant SPD aligned to them) of colour-science for e.g. ("D65", "10")."""
    from gonio_fit import colorimetry

    try:
        return colorimetry.spectral_conditions(illuminant, observer)
    except ValueError as exc:
        raise InputError(str(exc)) from None


@functools.lru_cache(maxsize=16)
def astm_e308_weights(wavelengths_nm: tuple[float, ...], illuminant: str = "D65",
                      observer: str = "10") -> np.ndarray:
    """(n_wavelengths, 3) weights with XYZ = R @ W of ``colour.sd_to_XYZ`` (ASTM E308).

    The ASTM E308 tristimulus computation is linear in the reflectance, so its
    weights are the tristimulus values of unit spectra (one call per wavelength);
    tested against per-spectrum ``sd_to_XYZ`` calls. colour-science computes them once
    per wavelength set and conditions; later processes load them from the user cache
    (:func:`gonio_fit.colorimetry.derived`), without importing colour."""
    from gonio_fit import colorimetry

    try:
        illuminant = colorimetry.parse_illuminant(illuminant)
        observer = colorimetry.parse_observer(observer)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    key = hashlib.sha1(np.asarray(wavelengths_nm, dtype=float).tobytes()).hexdigest()[:16]
    name = f"astm-e308-weights-{colorimetry.file_key(illuminant)}-{observer}-{key}"
    return colorimetry.derived(
        name, lambda: _weights_of_colour_science(wavelengths_nm, illuminant, observer))


def _weights_of_colour_science(wavelengths_nm, illuminant: str, observer: str) -> np.ndarray:
    import colour

    cmfs, illum = conditions(illuminant, observer)
    wl = np.asarray(wavelengths_nm, dtype=float)
    rows = []
    with warnings.catch_warnings():
        # colour-science narrates the standard's own steps (trimming the tables to
        # the measured range, extrapolating its ends) as runtime warnings.
        warnings.simplefilter("ignore", colour.utilities.ColourRuntimeWarning)
        for k in range(len(wl)):
            unit = np.zeros(len(wl))
            unit[k] = 1.0
            rows.append(colour.sd_to_XYZ(colour.SpectralDistribution(unit, wl), cmfs, illum))
    return np.array(rows)


def spectra_to_lab(wavelengths_nm: np.ndarray, reflectance: np.ndarray, illuminant: str = "D65",
                   observer: str = "10") -> np.ndarray:
    """CIELAB of reflectance spectra ``(n, n_wavelengths)`` -> ``(n, 3)``."""
    from gonio_fit.colorimetry import xyz_to_lab

    refl = np.atleast_2d(np.asarray(reflectance, dtype=float))
    if refl.shape[0] == 0:
        return np.zeros((0, 3))
    weights = astm_e308_weights(tuple(np.asarray(wavelengths_nm, float).tolist()), illuminant,
                                observer)
    xyz = refl @ weights
    white = weights.sum(axis=0)  # the perfect reflecting diffuser
    return np.asarray(xyz_to_lab(xyz / white[1], white / white[1]))


def table_spectra(table: Table, cols: Columns, note) -> tuple[np.ndarray, np.ndarray]:
    """Wavelengths (sorted, uniformly spaced) and reflectances (n_rows, n_wl) of a table."""
    if len(cols.wavelengths) < 3:
        raise table.error("no wavelength columns (e.g. 400, 410, ..., 700)", table.header_line, 1)
    items = sorted(cols.wavelengths.items())
    wl = np.array([w for w, _ in items])
    steps = np.diff(wl)
    if not np.allclose(steps, steps[0]):
        k = int(np.argmax(~np.isclose(steps, steps[0]))) + 1
        raise table.error(
            f"wavelengths are not evenly spaced ({wl[k - 1]:g} -> {wl[k]:g} nm, expected a "
            f"{steps[0]:g} nm interval)", table.header_line, items[k][1] + 1)
    values, errs = table.numbers([c for _, c in items])
    for i, e in enumerate(errs):
        if e is not None:
            note(i, e)
    neg = np.argwhere(values < 0)
    for i, j in neg:
        note(int(i), table.error(f"negative reflectance {values[i, j]:g}",
                                 int(table.row_lines[i]), items[j][1] + 1))
    return wl, np.nan_to_num(values)
