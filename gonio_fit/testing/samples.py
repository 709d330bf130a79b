"""The bundled sample panels: a deterministic generator of multi-angle measurements.

The project's sample data (``gonio_fit.data``) is made here, not downloaded. Each
panel is a smooth *physical-looking* angular colour curve -- not the clamped
quadratic itself, so fits have honest residuals -- sampled at the instrument
geometries of a 45° multi-angle spectrophotometer (X-Rite MA-T/MA9x style:
45as-15, 45as15, 45as25, 45as45, 45as75, 45as110) with replicate noise.

Curve shape per panel (θ aspecular angle in degrees)::

    L*(θ) = L_flop + (L_face - L_flop) · exp(-(θ / tau_L) ** shape_L)
    C*(θ) = C_flop + (C_face - C_flop) · exp(-θ / tau_C)          (chroma)
    h(θ)  = h_face + (h_flop - h_face) · (1 - exp(-θ / tau_h))    (hue angle, deg)

``L_face`` etc. are the limits at θ = 0 and θ → ∞, so the steep metallic fall-off
(a blue metallic reads L* ≈ 61, 40, 19, 7, 4 at 15, 25, 45, 75, 110°) and the hue
travel of pearlescent and colour-shifting paints are both represented. For
negative aspecular angles (45as-15, on the far side of the specular direction)
the curve is evaluated at |θ| + 10° as a plausible stand-in; the fit leaves
those readings out.

The X-Rite style exports also carry readings at 15° illumination (MA-T12
geometries 15as-45, 15as-30, 15as-15, 15as15, 15as45, 15as80), drawn from the same
curves of the aspecular angle -- a stand-in: real panels differ between
illumination angles -- and, in the .xlsx, a "Spectral Data" sheet of smooth
reflectance spectra (400-700 nm, 10 nm) made for every reading so that their
CIELAB (ASTM E308, D65, CIE 1964 10°) is close to the reported one
(:func:`reading_spectra`).

Replicate noise: independent Gaussian, σ = (0.12, 0.08, 0.08) for (L*, a*, b*),
a typical short-term repeatability of handheld multi-angle instruments, from a
fixed seed (:data:`SEED`). Regenerate the bundled files with
``python -m gonio_fit.testing.samples`` (tests check the files match this generator).
"""

from __future__ import annotations

import dataclasses
import io
import re
from pathlib import Path

import numpy as np

from gonio_fit.uncertainty.noise import DEFAULT_SIGMA_LAB

__all__ = [
    "ANGLES_DEG",
    "GEOMETRIES",
    "PANELS",
    "REPLICATES",
    "SEED",
    "SIGMA_LAB",
    "Panel",
    "Reading",
    "bundled_files",
    "cxf_bytes",
    "cxf_many",
    "iqc_export_bytes",
    "lab_software_csv_text",
    "iqc_csv_bytes",
    "iqc_semicolon_bytes",
    "iqc_xlsx_bytes",
    "long_csv_text",
    "one_panel_export_bytes",
    "qc_job_rows",
    "reading_spectra",
    "readings",
    "readings_15",
    "wide_csv_text",
    "write_bundled",
]

SEED = 20261213
REPLICATES = 3
SIGMA_LAB = DEFAULT_SIGMA_LAB  # the one definition, in the noise model
ILLUMINATION_DEG = 45
ANGLES_DEG = (-15.0, 15.0, 25.0, 45.0, 75.0, 110.0)
GEOMETRIES = tuple(f"{ILLUMINATION_DEG}as{int(a)}" for a in ANGLES_DEG)
ANGLES_15_DEG = (-45.0, -30.0, -15.0, 15.0, 45.0, 80.0)
GEOMETRIES_15 = tuple(f"15as{int(a)}" for a in ANGLES_15_DEG)
WAVELENGTHS_NM = tuple(range(400, 701, 10))
#: X-Rite QC job preamble of the bundled exports
QC_JOB, STANDARD = "Sample panels", "(none)"


@dataclasses.dataclass(frozen=True)
class Panel:
    """Parameters of one sample panel's angular colour curve (see module docstring)."""

    name: str
    kind: str  # "metallic", "pearlescent", "colour-shifting", "solid"
    L_face: float
    L_flop: float
    tau_L: float
    shape_L: float
    C_face: float
    C_flop: float
    tau_C: float
    h_face: float
    h_flop: float
    tau_h: float

    def lab(self, theta_deg: np.ndarray) -> np.ndarray:
        """Noise-free L*, a*, b* at aspecular angles; shape (..., 3)."""
        t = np.abs(np.asarray(theta_deg, dtype=float))
        t = np.where(np.asarray(theta_deg) < 0, t + 10.0, t)
        L = self.L_flop + (self.L_face - self.L_flop) * np.exp(-((t / self.tau_L) ** self.shape_L))
        C = self.C_flop + (self.C_face - self.C_flop) * np.exp(-t / self.tau_C)
        h = np.deg2rad(self.h_face + (self.h_flop - self.h_face) * (1 - np.exp(-t / self.tau_h)))
        return np.stack([L, C * np.cos(h), C * np.sin(h)], axis=-1)


PANELS: tuple[Panel, ...] = (
    # L* 61, 40, 19, 7, 4 at 15..110 deg: the blue metallic. Metallic chroma
    # falls with lightness towards the flop, as it must for a real paint: a dark flop
    # with the face's chroma would lie outside the object-colour solid.
    Panel("Blue Metallic", "metallic", 98.0, 3.6, 26.8, 1.2, 34.0, 9.0, 30.0, 262.0, 268.0, 60.0),
    Panel("Silver Metallic", "metallic",
          150.0, 31.0, 24.0, 0.9, 1.5, 1.2, 30.0, 250.0, 260.0, 40.0),
    Panel("Red Metallic", "metallic", 70.0, 9.0, 28.0, 1.0, 62.0, 18.0, 35.0, 28.0, 38.0, 50.0),
    Panel("White Pearl", "pearlescent", 97.0, 83.0, 35.0, 1.2, 5.0, 2.5, 30.0, 95.0, 250.0, 35.0),
    Panel("Green-Purple Shift", "colour-shifting",
          62.0, 18.0, 32.0, 1.1, 48.0, 30.0, 50.0, 150.0, 320.0, 40.0),
    Panel("Copper Pearl", "pearlescent", 78.0, 35.0, 40.0, 1.0, 38.0, 26.0, 60.0, 55.0, 30.0, 45.0),
    # Nearly flat: a solid (non-effect) black, a hard case for the fitter.
    Panel("Jet Black Solid", "solid", 25.6, 25.2, 30.0, 1.0, 0.6, 0.5, 30.0, 250.0, 255.0, 30.0),
)


@dataclasses.dataclass(frozen=True)
class Reading:
    """One instrument reading: a panel at one geometry, one replicate."""

    name: str
    replicate: int
    geometry: str
    illumination_deg: float
    aspecular_deg: float
    lab: tuple[float, float, float]


def _readings(panels, seed, angles, geometries, illumination) -> list[Reading]:
    rng = np.random.default_rng(seed)
    out = []
    for panel in panels:
        truth = panel.lab(np.array(angles))
        for rep in range(1, REPLICATES + 1):
            noisy = truth + rng.normal(0.0, SIGMA_LAB, size=truth.shape)
            for geo, ang, lab in zip(geometries, angles, noisy, strict=True):
                vals = tuple(float(round(v, 2)) for v in lab)
                out.append(Reading(panel.name, rep, geo, illumination, ang, vals))
    return out


def readings(panels: tuple[Panel, ...] = PANELS, seed: int = SEED) -> list[Reading]:
    """All readings, deterministic for a given seed (panel, replicate, geometry order)."""
    return _readings(panels, seed, ANGLES_DEG, GEOMETRIES, ILLUMINATION_DEG)


def long_csv_text(rows: list[Reading] | None = None) -> str:
    """The generic long CSV: one row per sample x replicate x geometry."""
    rows = readings() if rows is None else rows
    buf = io.StringIO()
    buf.write("sample,replicate,geometry,aspecular_deg,L*,a*,b*\n")
    for r in rows:
        buf.write(
            f"{r.name},{r.replicate},{r.geometry},{r.aspecular_deg:g},"
            f"{r.lab[0]:.2f},{r.lab[1]:.2f},{r.lab[2]:.2f}\n"
        )
    return buf.getvalue()


def readings_15(panels: tuple[Panel, ...] = PANELS, seed: int = SEED + 15) -> list[Reading]:
    """Readings at 15° illumination (MA-T12 geometries), same curves, own noise stream."""
    return _readings(panels, seed, ANGLES_15_DEG, GEOMETRIES_15, 15.0)


def _timestamp(panel_index: int, replicate: int) -> str:
    """Deterministic measurement time: one instrument reading per panel x replicate
    (all geometries of an MA-T12 reading share it)."""
    minutes = 9 * 60 + 5 * (panel_index * REPLICATES + replicate - 1)
    return f"2026-03-02 {minutes // 60:02d}:{minutes % 60:02d}:00"


def qc_job_rows() -> list[tuple[str, str, str, float, float, float]]:
    """(Name, Date/Time, Geometry, L*, a*, b*) of the X-Rite style exports: per
    panel and replicate the 45° geometries, then the 15° ones."""
    index = {p.name: i for i, p in enumerate(PANELS)}
    by_key: dict[tuple[str, int], list[Reading]] = {}
    for r in readings() + readings_15():
        by_key.setdefault((r.name, r.replicate), []).append(r)
    rows = []
    for (name, rep), group in by_key.items():
        stamp = _timestamp(index[name], rep)
        rows.extend((name, stamp, r.geometry, *r.lab) for r in group)
    return rows


def _qc_job_text(delimiter: str, decimal: str) -> str:
    def num(x: float) -> str:
        return f"{x:.2f}".replace(".", decimal)

    d = delimiter
    lines = [f"QC JOB:{d}{QC_JOB}", f"STANDARD:{d}{STANDARD}", f"ILLUMINANT/OBSERVER:{d}D65/10", "",
             d.join(["Name", "Date/Time", "Geometry", "L* (D65/10)", "a* (D65/10)",
                     "b* (D65/10)"])]
    for name, stamp, geo, L, a, b in qc_job_rows():
        lines.append(d.join([name, stamp, geo, num(L), num(a), num(b)]))
    # Instrument software on Windows writes CRLF line ends.
    return "\r\n".join(lines) + "\r\n"


def iqc_csv_bytes() -> bytes:
    """X-Rite Color iQC QC job export as text: comma-delimited, UTF-8 with BOM, CRLF."""
    return b"\xef\xbb\xbf" + _qc_job_text(",", ".").encode("utf-8")


def iqc_semicolon_bytes() -> bytes:
    """The same export from a decimal-comma locale: semicolons, decimal commas, UTF-16 LE
    with BOM (as Windows software writes "Unicode text")."""
    return b"\xff\xfe" + _qc_job_text(";", ",").encode("utf-16-le")


def wide_csv_text(rows: list[Reading] | None = None) -> str:
    """Generic wide CSV: one row per panel x replicate, columns L*-15, a*-15, b*-15, L*15 ..."""
    rows = readings() if rows is None else rows
    head = ["sample", "replicate"] + [f"{c}*{a:g}" for a in ANGLES_DEG for c in "Lab"]
    by_key: dict[tuple[str, int], dict[float, tuple]] = {}
    for r in rows:
        by_key.setdefault((r.name, r.replicate), {})[r.aspecular_deg] = r.lab
    lines = [",".join(head)]
    for (name, rep), labs in by_key.items():
        cells = [f"{v:.2f}" for a in ANGLES_DEG for v in labs[a]]
        lines.append(",".join([name, str(rep), *cells]))
    return "\n".join(lines) + "\n"


def _astm_weights() -> np.ndarray:
    """(n_wavelengths, 3) ASTM E308 weights, D65 / CIE 1964 10°: XYZ = R @ W."""
    from gonio_fit.io.readers.spectral import astm_e308_weights

    return astm_e308_weights(tuple(float(w) for w in WAVELENGTHS_NM), "D65", "10")


def reading_spectra(labs: np.ndarray) -> np.ndarray:
    """Smooth reflectance spectra (n, 31) at :data:`WAVELENGTHS_NM` whose CIELAB
    (ASTM E308, D65, 10°) matches ``labs`` (n, 3) as closely as a smooth curve can.

    log R(λ) is a quartic in x = (λ - 550 nm) / 150 nm, fitted by nonlinear least
    squares (scipy) with a weak penalty on the cubic and quartic terms; rounded to
    4 decimals (the readers then report how far the two agree).
    """
    from scipy.optimize import least_squares

    from gonio_fit.colorimetry import xyz_to_lab

    W = _astm_weights()
    white = W.sum(axis=0)
    x = (np.array(WAVELENGTHS_NM, float) - 550.0) / 150.0
    basis = np.stack([np.ones_like(x), x, x**2, x**3, x**4], axis=1)

    def residual(c, target):
        return np.concatenate([xyz_to_lab(np.exp(basis @ c) @ W, white) - target, 0.05 * c[3:]])

    out = []
    for target in np.asarray(labs, float):
        y = ((target[0] + 16) / 116) ** 3
        c0 = np.array([np.log(max(y, 1e-4)), 0.0, 0.0, 0.0, 0.0])
        res = least_squares(residual, c0, args=(target,), method="lm", xtol=1e-12, ftol=1e-12)
        out.append(np.exp(basis @ res.x))
    return np.round(np.array(out), 4)


def iqc_xlsx_bytes() -> bytes:
    """X-Rite QC job workbook: "Color Data" (preamble + Lab) and "Spectral Data".

    Deterministic bytes for a given openpyxl and zlib: fixed document times and zip
    entry times (tests compare the unzipped members with the bundled file)."""
    import datetime as dt
    import zipfile

    import openpyxl

    rows = qc_job_rows()
    spectra = reading_spectra(np.array([r[3:] for r in rows]))
    wb = openpyxl.Workbook()
    fixed = dt.datetime(2026, 3, 2, 12, 0, 0)
    wb.properties.created = fixed
    wb.properties.modified = fixed
    wb.properties.creator = "gonio-fit sample generator"
    color = wb.active
    color.title = "Color Data"
    color.append(["QC JOB:", QC_JOB])
    color.append(["STANDARD:", STANDARD])
    color.append(["ILLUMINANT/OBSERVER:", "D65/10"])
    color.append([])
    color.append(["Name", "Date/Time", "Geometry", "L* (D65/10)", "a* (D65/10)", "b* (D65/10)"])
    for name, stamp, geo, L, a, b in rows:
        color.append([name, dt.datetime.fromisoformat(stamp), geo, L, a, b])
    spectral = wb.create_sheet("Spectral Data")
    spectral.append(["Name", "Date/Time", "Geometry", *WAVELENGTHS_NM])
    for (name, stamp, geo, *_), refl in zip(rows, spectra, strict=True):
        spectral.append([name, dt.datetime.fromisoformat(stamp), geo, *refl.tolist()])
    raw = io.BytesIO()
    wb.save(raw)
    out = io.BytesIO()
    with zipfile.ZipFile(raw) as src, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            entry = zipfile.ZipInfo(info.filename, date_time=(2026, 3, 2, 12, 0, 0))
            entry.compress_type = zipfile.ZIP_DEFLATED
            content = src.read(info.filename)
            if info.filename == "docProps/core.xml":
                # openpyxl stamps the save time into "modified"; pin it.
                content = re.sub(rb"(<dcterms:modified[^>]*>)[^<]*", rb"\g<1>2026-03-02T12:00:00Z",
                                 content)
            dst.writestr(entry, content)
    return out.getvalue()


#: Texture values of the generated exports: per panel kind, (sparkle grade, intensity,
#: area) at the MA-T12 sparkle geometries and a graininess (typical magnitudes)
TEXTURE_GEOMETRIES = ("15as-15", "45as-15", "75as-15")
_TEXTURE = {"metallic": (7.5, 9.0, 22.0, 4.1), "pearlescent": (4.0, 5.0, 12.0, 2.6),
            "colour-shifting": (9.0, 11.0, 26.0, 5.2), "solid": (0.6, 0.5, 1.0, 0.4)}


def texture_rows() -> list[tuple[str, str, str, float, float, float, float]]:
    """(Name, Date/Time, Geometry, Sparkle Grade, Intensity, Area, Graininess) per panel,
    replicate and sparkle geometry; graininess (diffuse illumination) on the first row
    of a reading only. Deterministic."""
    rng = np.random.default_rng(SEED + 7)
    rows = []
    for i, panel in enumerate(PANELS):
        grade, intensity, area, grain = _TEXTURE[panel.kind]
        for rep in range(1, REPLICATES + 1):
            for k, geo in enumerate(TEXTURE_GEOMETRIES):
                f = 1.0 / (1 + k)  # sparkle fades with the illumination angle
                rows.append((panel.name, _timestamp(i, rep), geo,
                             round(grade * f + rng.normal(0, 0.1), 2),
                             round(intensity * f + rng.normal(0, 0.1), 2),
                             round(area * f + rng.normal(0, 0.2), 2),
                             round(grain + rng.normal(0, 0.05), 2) if k == 0 else None))
    return rows


def _noise_png(seed: int, width: int, height: int) -> bytes:
    """A PNG of random pixels (incompressible, like a photo of sparkle)."""
    import matplotlib.image

    rng = np.random.default_rng(seed)
    buf = io.BytesIO()
    matplotlib.image.imsave(buf, rng.integers(0, 256, (height, width, 3), dtype=np.uint8),
                            format="png")
    return buf.getvalue()


def iqc_export_bytes(*, texture: bool = True, texture_values: bool = True, images: int = 3,
                     image_size: tuple[int, int] = (560, 400), spectra: bool = True,
                     empty_spectral: bool = False, rows=None) -> bytes:
    """An .xlsx laid out as a real MA-T12 Color iQC export: "Color Data", "Spectral
    Data" (or the sheet present and empty: colorimetric output only), "Texture Data"
    (preamble, ``Name, Date/Time, Geometry`` and the value columns; with
    ``texture_values=False`` the columns only, as when texture was not measured) and
    "Texture Images" with ``images`` embedded PNG pictures (three of 560x400 make a
    file of about 2 MB, as real exports are). ``rows`` defaults to :func:`qc_job_rows`."""
    import datetime as dt

    import openpyxl
    from openpyxl.drawing.image import Image

    rows = qc_job_rows() if rows is None else rows
    wb = openpyxl.Workbook()
    color = wb.active
    color.title = "Color Data"
    preamble = [["QC JOB:", QC_JOB], ["STANDARD:", STANDARD], ["ILLUMINANT/OBSERVER:", "D65/10"],
                []]
    for r in preamble:
        color.append(r)
    color.append(["Name", "Date/Time", "Geometry", "L* (D65/10)", "a* (D65/10)", "b* (D65/10)"])
    for name, stamp, geo, L, a, b in rows:
        color.append([name, dt.datetime.fromisoformat(stamp), geo, L, a, b])
    spectral = wb.create_sheet("Spectral Data")
    if spectra and not empty_spectral:
        refl = reading_spectra(np.array([r[3:] for r in rows]))
        spectral.append(["Name", "Date/Time", "Geometry", *WAVELENGTHS_NM])
        for (name, stamp, geo, *_), rr in zip(rows, refl, strict=True):
            spectral.append([name, dt.datetime.fromisoformat(stamp), geo, *rr.tolist()])
    if texture:
        tex = wb.create_sheet("Texture Data")
        for r in preamble:
            tex.append(r)
        head = ["Name", "Date/Time", "Geometry"]
        tex.append(head + (["Sparkle Grade", "Sparkle Intensity", "Sparkle Area", "Graininess"]
                           if texture_values else []))
        if texture_values:
            for name, stamp, geo, *values in texture_rows():
                tex.append([name, dt.datetime.fromisoformat(stamp), geo, *values])
        pictures = wb.create_sheet("Texture Images")
        pictures.append(["Name", "Geometry", "Image"])
        for k in range(images):
            name, _, geo, *_ = texture_rows()[k]
            pictures.append([name, geo])
            picture = Image(io.BytesIO(_noise_png(SEED + k, *image_size)))
            pictures.add_image(picture, f"C{k * 22 + 2}")
    out = io.BytesIO()
    wb.save(out)
    return out.getvalue()



def one_panel_export_bytes() -> bytes:
    """A real-size export (:func:`iqc_export_bytes`) of 2 samples: the first panel under
    15° and 45° illumination, the file of the archive-scale benchmarks."""
    return iqc_export_bytes(rows=[r for r in qc_job_rows() if r[0] == PANELS[0].name])

def lab_software_csv_text(rows: list[Reading] | None = None) -> str:
    """A long CSV as lab software writes it: L*, a*, b* beside device RGB (R, G, B: the
    'B' could be read as b*), a ΔE to the standard, a comment and a batch code."""
    rows = readings() if rows is None else rows
    buf = io.StringIO()
    buf.write("Sample,Batch,Geometry,L*,a*,b*,R,G,B,dE,Comment\n")
    for k, r in enumerate(rows):
        rgb = [int(np.clip(2.55 * r.lab[0] + 0.8 * d, 0, 255)) for d in (r.lab[1], 0, r.lab[2])]
        buf.write(f"{r.name},B-{2026 + r.replicate},{r.geometry},{r.lab[0]:.2f},{r.lab[1]:.2f},"
                  f"{r.lab[2]:.2f},{rgb[0]},{rgb[1]},{rgb[2]},{abs(r.lab[1]) / 40:.2f},"
                  f"\"rep {r.replicate}, check {k % 3}\"\n")
    return buf.getvalue()


def _cxf_document(objects, geometries, *, spectra: bool):
    """A CxF3 document (colour-cxf's data classes) of ``objects`` [(name, id, {geometry:
    (lab, spectrum or None)})] at ``geometries`` [(illumination, aspecular)]."""
    from colour_cxf import cxf3

    def spec_id(ill, asp):
        return f"CS_{ill:g}as{asp:g}"

    specs = [cxf3.ColorSpecification(
        id=spec_id(ill, asp),
        tristimulus_spec=cxf3.TristimulusSpec(
            illuminant_or_custom_illuminant=cxf3.Illuminant(value=cxf3.EilluminantType.D65),
            observer=cxf3.Observer(value=cxf3.EobserverType.VALUE_10_DEGREE)),
        measurement_spec=cxf3.MeasurementSpec(
            geometry_choice=cxf3.GeometryChoice(cxf3.MultiAngleType(
                brdfangle=[cxf3.Brdfangle(illumination_angle=ill, aspecular=asp)])),
            wavelength_range=cxf3.WavelengthRange(start_wl=WAVELENGTHS_NM[0],
                                                  increment=WAVELENGTHS_NM[1] - WAVELENGTHS_NM[0]),
            device=cxf3.Device(manufacturer="X-Rite", model="MA-T12")))
        for ill, asp in geometries]
    objs = []
    for name, ident, values in objects:
        choice = []
        for (ill, asp), (lab, spectrum) in values.items():
            choice.append(cxf3.ColorCielab(l=lab[0], a=lab[1], b=lab[2],
                                           color_specification=spec_id(ill, asp)))
            if spectra and spectrum is not None:
                choice.append(cxf3.ReflectanceSpectrum(
                    value=list(spectrum), start_wl=WAVELENGTHS_NM[0],
                    color_specification=spec_id(ill, asp)))
        objs.append(cxf3.Object(object_type="Target", name=name, id=ident,
                                color_values=cxf3.ColorValues(choice=choice)))
    return cxf3.CxF(
        file_information=cxf3.FileInformation(creator="gonio-fit sample generator",
                                              description=QC_JOB),
        resources=cxf3.Resources(
            object_collection=cxf3.ObjectCollection(object_value=objs),
            color_specification_collection=cxf3.ColorSpecificationCollection(
                color_specification=specs)))


def cxf_bytes(*, spectra: bool = True, illuminations: tuple[int, ...] = (45, 15)) -> bytes:
    """The sample panels as a CxF3 file written by colour-cxf: one Object per panel and
    replicate, a ColorCIELab (and a ReflectanceSpectrum) per geometry."""
    import colour_cxf

    chosen = [r for r in readings() + readings_15() if int(r.illumination_deg) in illuminations]
    spectrum = (reading_spectra(np.array([r.lab for r in chosen])) if spectra
                else [None] * len(chosen))
    geometries = []
    objects: dict[tuple[str, int], dict] = {}
    for r, sp in zip(chosen, spectrum, strict=True):
        key = (r.illumination_deg, r.aspecular_deg)
        if key not in geometries:
            geometries.append(key)
        objects.setdefault((r.name, r.replicate), {})[key] = (r.lab, sp)
    objs = [(name, f"{name}-{rep}", values) for (name, rep), values in objects.items()]
    return colour_cxf.write_cxf(_cxf_document(objs, geometries, spectra=spectra))


def cxf_many(n_objects: int, *, spectra: bool = True) -> bytes:
    """A CxF3 file of ``n_objects`` objects (panels renamed ``<panel> #k``): the
    objects of :func:`cxf_bytes` (written by colour-cxf) repeated, so that archive-size
    files are quick to make."""
    import copy
    import xml.etree.ElementTree as ET

    base = cxf_bytes(spectra=spectra, illuminations=(45,))
    root = ET.fromstring(base)
    coll = next(el for el in root.iter() if el.tag.endswith("ObjectCollection"))
    templates = list(coll)
    for el in templates:
        coll.remove(el)
    for k in range(n_objects):
        obj = copy.deepcopy(templates[k % len(templates)])
        obj.set("Name", f"{obj.get('Name')} #{k // len(templates)}")
        obj.set("Id", f"O{k}")
        coll.append(obj)
    return ET.tostring(root, xml_declaration=True, encoding="UTF-8")


def data_dir() -> Path:
    """The folder of gonio_fit.data (the bundled exports), wherever the package is installed."""
    import importlib.resources

    return Path(str(importlib.resources.files("gonio_fit.data")))


def bundled_files() -> dict[str, bytes]:
    """File name -> content of every generated file in data/."""
    return {
        "sample_panels_long.csv": long_csv_text().encode("utf-8"),
        "sample_panels_wide.csv": wide_csv_text().encode("utf-8"),
        "sample_panels_iqc.csv": iqc_csv_bytes(),
        "sample_panels_iqc_semicolon.csv": iqc_semicolon_bytes(),
        "sample_panels_iqc.xlsx": iqc_xlsx_bytes(),
    }


def write_bundled(directory: Path | None = None) -> list[Path]:
    from gonio_fit.io.atomic import write_bytes

    directory = data_dir() if directory is None else Path(directory)
    written = []
    for name, content in bundled_files().items():
        write_bytes(directory / name, content)
        # Package data must be readable by everyone (the atomic writer's temp file is 0600).
        (directory / name).chmod(0o644)
        written.append(directory / name)
    return written


if __name__ == "__main__":
    for path in write_bundled():
        print(path)
