"""Spectral input -> CIELAB (colour-science, ASTM E308), agreement with reported Lab."""

from __future__ import annotations

import warnings

import colour
import numpy as np
import pytest

from gonio_fit.io.errors import InputError
from gonio_fit.io.readers import read
from gonio_fit.io.readers.spectral import conditions, spectra_to_lab

WL = np.arange(400.0, 701.0, 10.0)


def smooth(k: int) -> np.ndarray:
    x = (WL - 550) / 150
    return np.exp(-1.5 + 0.6 * np.sin(k + 2 * x) + 0.3 * x * (k % 3 - 1))


def test_white_is_exactly_white_and_matches_colour_science():
    np.testing.assert_allclose(spectra_to_lab(WL, np.ones((1, len(WL)))), [[100, 0, 0]],
                               atol=1e-9)
    refl = np.array([smooth(k) for k in range(4)])
    cmfs, ill = conditions("D65", "10")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", colour.utilities.ColourRuntimeWarning)
        white = colour.sd_to_XYZ(colour.SpectralDistribution(np.ones(len(WL)), WL), cmfs, ill)
    for r, lab in zip(refl, spectra_to_lab(WL, refl), strict=True):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", colour.utilities.ColourRuntimeWarning)
            xyz = colour.sd_to_XYZ(colour.SpectralDistribution(r, WL), cmfs, ill)
        ref = colour.XYZ_to_Lab(xyz / white[1], colour.XYZ_to_xy(white))
        np.testing.assert_allclose(lab, ref, atol=1e-9)
    d50 = spectra_to_lab(WL, refl, "D50", "2")
    assert np.all(np.abs(d50 - spectra_to_lab(WL, refl)).max(axis=1) > 0.01)


def spectral_text(with_lab: bool, shift: float = 0.0) -> str:
    head = ["Name", "Geometry"] + (["L*", "a*", "b*"] if with_lab else []) + [
        f"{w:g} nm" for w in WL]
    lines = [",".join(head)]
    for k, g in enumerate(["45as15", "45as25", "45as45", "45as75"]):
        r = smooth(k)
        lab = spectra_to_lab(WL, r[None])[0] + [shift, 0, 0]
        cells = ["P1", g] + ([f"{v:.6f}" for v in lab] if with_lab else []) + [
            f"{v:.6f}" for v in r]
        lines.append(",".join(cells))
    return "\n".join(lines) + "\n"


def test_spectral_only_file_becomes_lab(tmp_path):
    path = tmp_path / "spectra.csv"
    path.write_text(spectral_text(False))
    (m,) = read(path)
    assert m.metadata["layout"] == "spectral"
    expected = spectra_to_lab(WL, np.round(np.array([smooth(k) for k in range(4)]), 6))
    np.testing.assert_allclose(m.lab, expected, atol=1e-9)


def test_agreement_reported_when_both_present(tmp_path):
    path = tmp_path / "both.csv"
    path.write_text(spectral_text(True))
    (m,) = read(path)
    assert np.max(m.spectral_delta_e00) < 1e-3
    path.write_text(spectral_text(True, shift=1.0))
    (m,) = read(path)
    # A 1-unit L* offset is about 1 CIEDE2000 unit (S_L near 1 for mid-tones).
    assert np.all((m.spectral_delta_e00 > 0.5) & (m.spectral_delta_e00 < 1.5))


def test_bad_spectra(tmp_path):
    path = tmp_path / "s.csv"
    text = spectral_text(False).replace("450 nm", "455 nm")
    path.write_text(text)
    with pytest.raises(InputError) as err:
        read(path)
    assert str(err.value).startswith(f"{path}:1:8: wavelengths are not evenly spaced")
    lines = spectral_text(False).splitlines()
    cells = lines[2].split(",")
    cells[5] = "-0.2"
    lines[2] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError) as err:
        read(path)
    assert str(err.value).startswith(f"{path}:3:6: negative reflectance -0.2")


def test_unknown_illuminant(tmp_path):
    path = tmp_path / "s.csv"
    path.write_text(spectral_text(False))
    with pytest.raises(InputError, match="unknown illuminant 'Z9'"):
        read(path, illuminant="Z9")
