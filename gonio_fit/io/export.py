"""Exports of fitted colour curves for renderers (``gonio export``).

Three formats, all sampled from the fitted clamped-quadratic curves
(:meth:`gonio_fit.document.Sample.evaluate`). Linear sRGB is computed with
colour-science: CIELAB relative to the data's white (e.g. D65/10°) -> XYZ ->
Bradford adaptation to the sRGB white (D65, 2°) -> linear sRGB (IEC 61966-2-1
primaries), no transfer function.

``table-csv`` (:func:`table_csv`)
    One row per sample and aspecular angle (default 0..180° in 1° steps)::

        sample,aspecular_deg,L*,a*,b*,r_linear_srgb,g_linear_srgb,b_linear_srgb

    RGB is *unclipped*: faces brighter than the white diffuser (L* > 100) give
    components above 1, colours outside the sRGB gamut negative ones.

``gltf`` (:func:`gltf_document`)
    A glTF 2.0 JSON document (Khronos glTF 2.0 specification) with one material per
    sample. Viewers that know nothing of the curve use the core
    ``pbrMetallicRoughness.baseColorFactor``: linear sRGB at 45° aspecular, clipped
    to [0, 1]. The vendor extension :data:`GLTF_EXTENSION` carries the curve
    (its JSON schema is ``docs/schema/GONIOFIT_materials_aspecular_color.schema.json``)::

        "extensions": {"GONIOFIT_materials_aspecular_color": {
            "aspecularAnglesDeg": [0, 5, ...],       increasing, degrees
            "color": [[r, g, b], ...],               linear sRGB, clipped to [0, 1]
            "lab": [[L, a, b], ...],                 CIELAB, unclipped
            "labWhite": {"illuminant": "D65", "observer": "10"},
            "controlPoints": {"L": {"face", "flop", "thetaCDeg"}, "a": ..., "b": ...},
            "illuminationDeg": 45 | null,
            "interpolation": "LINEAR"}}

    A renderer computes the aspecular angle between the view direction and the
    mirror direction of the light (as in Shimizu, Meyer & Wingard section 4), clamps
    it to the table's range and interpolates ``color`` linearly -- or evaluates the
    control points exactly (``y = flop + (face - flop)(1 - min(t, tc)/tc)^2``).

``mdl`` (:func:`mdl_module`)
    An NVIDIA MDL module (declared ``mdl 1.6``) with one material per sample: a
    Fresnel-weighted glossy clear coat (``df::fresnel_layer``, IOR 1.5) over a white
    diffuse base whose colour is modulated by ``df::measured_curve_factor``. MDL indexes
    that curve by the angle between the light direction and the half vector, theta_d in
    [0°, 90°], with ``N`` values evenly spaced and linearly interpolated (NVIDIA MDL SDK
    ``libbsdf``), and saturates the values to [0, 1]. An aspecular-angle curve cannot be
    expressed exactly in that parameter for every lighting; we map it for the in-plane
    geometry with the instrument's illumination angle (45° when not given): with light
    at ``i`` from the normal and the viewer at aspecular ``t`` towards the normal, the
    angle between light and view is ``2 i - t``, so ``theta_d = |2 i - t| / 2`` and,
    inverted on the near-specular branch, ``t = 2 i - 2 theta_d`` (``t`` clamped to [0,
    180]; theta_d > i folds back to the far side, evaluated at |t|). This is exact for
    the instrument geometry and an approximation elsewhere -- the limit of the format,
    documented in the file.
"""

from __future__ import annotations

import csv
import io
import json
import re
from collections.abc import Sequence

import numpy as np

from gonio_fit._version import __version__
from gonio_fit.io.document import CHANNELS, Sample

__all__ = [
    "ExportError",
    "GLTF_EXTENSION",
    "MDL_CURVE_POINTS",
    "TABLE_ANGLES_DEG",
    "gltf_document",
    "gltf_text",
    "linear_srgb",
    "mdl_aspecular_angles",
    "mdl_identifier",
    "mdl_module",
    "table_csv",
]

GLTF_EXTENSION = "GONIOFIT_materials_aspecular_color"
TABLE_ANGLES_DEG = np.arange(0.0, 181.0, 1.0)
GLTF_ANGLES_DEG = np.arange(0.0, 181.0, 5.0)
MDL_CURVE_POINTS = 46  # theta_d every 2° from 0 to 90
DEFAULT_ILLUMINATION_DEG = 45.0


def linear_srgb(sample: Sample, lab) -> np.ndarray:
    """Linear sRGB (unclipped) of CIELAB values in the sample's colour space."""
    from gonio_fit.colorimetry import lab_to_display_linear

    return np.asarray(lab_to_display_linear(lab, sample.illuminant, sample.observer, "srgb"))


def _linear_srgb(samples: Sequence[Sample], index: int, lab) -> np.ndarray:
    """:func:`linear_srgb`, an unknown illuminant or observer as :class:`ExportError`."""
    s = samples[index]
    try:
        with np.errstate(over="ignore", invalid="ignore"):  # overflow is refused below
            rgb = linear_srgb(s, lab)
        return _finite(rgb, samples, index)
    except ExportError:
        raise
    except ValueError as exc:
        key = "observer" if str(exc).lower().startswith("unknown observer") else "illuminant"
        raise ExportError(f"sample {s.name!r}: {exc}", index, key) from None


def _num(x: float) -> str:
    return f"{float(x):.6f}"


class ExportError(ValueError):
    """A sample whose curve cannot be exported (``index``: its place in the input)."""

    def __init__(self, message: str, index: int, key: str | None = None):
        super().__init__(message)
        self.index = index
        self.key = key


def _finite(values: np.ndarray, samples: Sequence[Sample], index: int) -> np.ndarray:
    if not np.all(np.isfinite(values)):
        raise ExportError(f"sample {samples[index].name!r}: the curve evaluates to a "
                          "non-finite colour", index)
    return values


def table_csv(samples: Sequence[Sample], angles_deg=TABLE_ANGLES_DEG) -> str:
    """The sampled colour table (see the module docstring), written by :mod:`csv`."""
    angles = np.asarray(angles_deg, float)
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(["sample", "aspecular_deg", "L*", "a*", "b*", "r_linear_srgb",
                     "g_linear_srgb", "b_linear_srgb"])
    for i, s in enumerate(samples):
        lab = _finite(s.evaluate(angles), samples, i)
        rgb = _linear_srgb(samples, i, lab)
        writer.writerows([s.name, f"{a:g}", *map(_num, row), *map(_num, col)]
                         for a, row, col in zip(angles, lab, rgb, strict=True))
    return out.getvalue()


def gltf_document(samples: Sequence[Sample], angles_deg=GLTF_ANGLES_DEG,
                  roughness: float = 0.3) -> dict:
    """A glTF 2.0 document with one material per sample (see the module docstring)."""
    angles = np.asarray(angles_deg, float)
    materials = []
    for i, s in enumerate(samples):
        lab = _finite(s.evaluate(angles), samples, i)
        rgb = np.clip(_linear_srgb(samples, i, lab), 0.0, 1.0)
        base = np.clip(_linear_srgb(samples, i, s.evaluate(np.array([45.0])))[0], 0.0, 1.0)
        ext = {
            "aspecularAnglesDeg": [float(a) for a in angles],
            "color": [[round(float(v), 6) for v in row] for row in rgb],
            "lab": [[round(float(v), 6) for v in row] for row in lab],
            "labWhite": {"illuminant": s.illuminant, "observer": s.observer},
            "controlPoints": {
                c: {"face": s.channels[c].face, "flop": s.channels[c].flop,
                    "thetaCDeg": s.channels[c].theta_c_deg}
                for c in CHANNELS
            },
            "illuminationDeg": s.illumination_deg,
            "interpolation": "LINEAR",
        }
        materials.append({
            "name": s.name,
            "pbrMetallicRoughness": {
                "baseColorFactor": [round(float(v), 6) for v in base] + [1.0],
                "metallicFactor": 0.0,
                "roughnessFactor": float(roughness),
            },
            "extensions": {GLTF_EXTENSION: ext},
        })
    return {
        "asset": {"version": "2.0", "generator": f"gonio-fit {__version__}"},
        "extensionsUsed": [GLTF_EXTENSION],
        "materials": materials,
    }


def gltf_text(samples: Sequence[Sample], **kwargs) -> str:
    return json.dumps(gltf_document(samples, **kwargs), indent=2, allow_nan=False) + "\n"


def mdl_identifier(name: str) -> str:
    """An MDL identifier from a sample name (letters, digits, underscores; no leading
    digit or underscore, no double underscore, not a reserved word)."""
    ident = re.sub(r"[^A-Za-z0-9]+", "_", name).strip("_").lower() or "paint"
    ident = re.sub(r"_+", "_", ident)
    if ident[0].isdigit():
        ident = "m_" + ident
    if ident in _MDL_RESERVED:
        ident += "_material"
    return ident


_MDL_RESERVED = {
    "annotation", "bool", "break", "case", "color", "const", "continue", "default", "do",
    "double", "else", "enum", "export", "false", "float", "for", "if", "import", "in", "int",
    "let", "material", "module", "return", "string", "struct", "switch", "true", "typedef",
    "uniform", "using", "varying", "while", "bsdf", "edf", "vdf", "light_profile", "texture_2d",
}


def mdl_aspecular_angles(illumination_deg: float | None, n: int = MDL_CURVE_POINTS):
    """(theta_d, aspecular) in degrees for the ``n`` curve points of MDL's
    ``measured_curve_factor`` (see the module docstring for the mapping)."""
    i = DEFAULT_ILLUMINATION_DEG if illumination_deg is None else float(illumination_deg)
    theta_d = np.linspace(0.0, 90.0, n)
    aspecular = np.clip(np.abs(2.0 * i - 2.0 * theta_d), 0.0, 180.0)
    return theta_d, aspecular


def mdl_module(samples: Sequence[Sample], n: int = MDL_CURVE_POINTS,
               coat_roughness: float = 0.05) -> str:
    """An MDL module with one material per sample (see the module docstring)."""
    lines = [
        "mdl 1.6;",
        "",
        "// Generated by gonio-fit " + __version__ + ": goniochromatic paint colours as",
        "// df::measured_curve_factor curves (linear sRGB, saturated to [0, 1]).",
        "// Curve index k <-> theta_d = 90 * k / (N - 1) degrees, the angle between light",
        "// and half vector; for in-plane light at i degrees from the normal the aspecular",
        "// angle is |2 i - 2 theta_d| (exact for the instrument geometry only).",
        "",
        "import ::anno::*;",
        "import ::df::*;",
        "",
    ]
    used: set[str] = set()
    for i, s in enumerate(samples):
        ident = mdl_identifier(s.name)
        base_ident, k = ident, 2
        while ident in used:
            ident, k = f"{base_ident}_{k}", k + 1
        used.add(ident)
        theta_d, aspecular = mdl_aspecular_angles(s.illumination_deg, n)
        rgb = np.clip(_linear_srgb(samples, i, s.evaluate(aspecular)), 0.0, 1.0)
        ill = DEFAULT_ILLUMINATION_DEG if s.illumination_deg is None else s.illumination_deg
        name = s.name.replace("\\", "\\\\").replace('"', '\\"')
        lines += [
            f"// {s.name}: CIELAB {s.illuminant}/{s.observer}, illumination {ill:g} deg",
            f"export material {ident}()",
            f'[[ anno::display_name("{name}") ]]',
            "= material(",
            "    surface: material_surface(",
            "        scattering: df::fresnel_layer(",
            "            ior: 1.5,",
            f"            layer: df::simple_glossy_bsdf(roughness_u: {coat_roughness:g},",
            "                                          mode: df::scatter_reflect),",
            "            base: df::measured_curve_factor(",
            "                curve_values: color[](",
        ]
        for j, (td, t, c) in enumerate(zip(theta_d, aspecular, rgb, strict=True)):
            sep = "," if j < len(rgb) - 1 else ""
            lines.append(f"                    color({c[0]:.6f}, {c[1]:.6f}, {c[2]:.6f}){sep}"
                         f"  // theta_d {td:g}, aspecular {t:g}")
        lines += [
            "                ),",
            "                base: df::diffuse_reflection_bsdf(tint: color(1.0))",
            "            )",
            "        )",
            "    )",
            ");",
            "",
        ]
    return "\n".join(lines)


EXAMPLE_SAMPLE = "Blue Metallic"


def example_files() -> dict[str, str]:
    """File name -> content of the example exports in ``docs/examples`` (the bundled
    Blue Metallic panel, fitted). Regenerate with ``python -m gonio_fit.io.export``;
    the tests check the files match."""
    from gonio_fit.qc import bundled_library

    sample = next(s for s in bundled_library() if s.name == EXAMPLE_SAMPLE)
    return {
        "blue_metallic.gltf": gltf_text([sample]),
        "blue_metallic.mdl": mdl_module([sample]),
    }


def examples_dir():
    from pathlib import Path

    return Path(__file__).resolve().parents[2] / "docs" / "examples"


if __name__ == "__main__":
    from gonio_fit.io.atomic import write_text

    for file_name, text in example_files().items():
        write_text(examples_dir() / file_name, text)
        print(examples_dir() / file_name)
