"""Renderer exports: colour table CSV, glTF 2.0 with the curve extension (validated
against its JSON schema), NVIDIA MDL with df::measured_curve_factor (gonio_fit.io.export)."""

from __future__ import annotations

import csv
import io
import json
import re
from pathlib import Path

import colour
import jsonschema
import numpy as np
import pytest

from gonio_fit.io import export
from gonio_fit.qc import bundled_library

ROOT = Path(__file__).resolve().parent.parent
SCHEMA_PATH = ROOT / "docs" / "schema" / f"{export.GLTF_EXTENSION}.schema.json"
EXAMPLES = ROOT / "docs" / "examples"


def validate(instance, schema) -> list[str]:
    """The errors of ``instance`` against ``schema`` (jsonschema, Draft 2020-12)."""
    validator = jsonschema.Draft202012Validator(schema)
    return [f"{e.json_path}: {e.message}" for e in validator.iter_errors(instance)]


def gltf_core_errors(doc) -> list[str]:
    """The glTF 2.0 core rules a materials-only document must meet (Khronos glTF 2.0
    specification: asset.version required; extensions used listed in extensionsUsed;
    baseColorFactor 4 numbers in [0, 1]; metallic/roughness factors in [0, 1])."""
    errors = []
    if doc.get("asset", {}).get("version") != "2.0":
        errors.append("asset.version must be '2.0'")
    used = set(doc.get("extensionsUsed", []))
    for i, m in enumerate(doc.get("materials", [])):
        for name in m.get("extensions", {}):
            if name not in used:
                errors.append(f"materials[{i}]: extension {name} not in extensionsUsed")
        pbr = m.get("pbrMetallicRoughness", {})
        base = pbr.get("baseColorFactor", [1, 1, 1, 1])
        if len(base) != 4 or not all(0 <= v <= 1 for v in base):
            errors.append(f"materials[{i}]: baseColorFactor out of range")
        for key in ("metallicFactor", "roughnessFactor"):
            if not 0 <= pbr.get(key, 1) <= 1:
                errors.append(f"materials[{i}]: {key} out of range")
    return errors


@pytest.fixture(scope="module")
def blue():
    return bundled_library()[0]


def test_table_csv_values(blue):
    text = export.table_csv([blue, bundled_library()[1]])
    rows = list(csv.reader(io.StringIO(text)))
    assert rows[0] == ["sample", "aspecular_deg", "L*", "a*", "b*", "r_linear_srgb",
                       "g_linear_srgb", "b_linear_srgb"]
    assert len(rows) == 1 + 2 * 181
    body = [r for r in rows[1:] if r[0] == blue.name]
    angles = np.array([float(r[1]) for r in body])
    np.testing.assert_array_equal(angles, np.arange(181.0))
    lab = np.array([[float(v) for v in r[2:5]] for r in body])
    np.testing.assert_allclose(lab, blue.evaluate(angles), atol=1e-6)
    # Linear sRGB by colour-science's own chain: Lab(D65/10) -> XYZ -> sRGB (Bradford), the
    # white D65's published one (gonio_fit.colorimetry.STANDARD_WHITES, ASTM E308).
    from gonio_fit.colorimetry import STANDARD_WHITES

    white = colour.XYZ_to_xy(np.array(STANDARD_WHITES["D65", "10"]))
    ref = colour.XYZ_to_RGB(colour.Lab_to_XYZ(blue.evaluate(angles), white), "sRGB",
                            illuminant=white, chromatic_adaptation_transform="Bradford")
    rgb = np.array([[float(v) for v in r[5:8]] for r in body])
    np.testing.assert_allclose(rgb, ref, atol=1e-6)
    assert rgb.max() > 1  # the face is brighter than white: unclipped on purpose


def test_table_csv_quotes_names(blue):
    import dataclasses

    text = export.table_csv([dataclasses.replace(blue, name='Blue, "new"')], angles_deg=[45])
    assert list(csv.reader(io.StringIO(text)))[1][0] == 'Blue, "new"'


def test_gltf_example_validates_against_schema():
    schema = json.loads(SCHEMA_PATH.read_text())
    doc = json.loads((EXAMPLES / "blue_metallic.gltf").read_text())
    assert gltf_core_errors(doc) == []
    ext = doc["materials"][0]["extensions"][export.GLTF_EXTENSION]
    jsonschema.Draft202012Validator.check_schema(schema)
    assert validate(ext, schema) == []
    angles = ext["aspecularAnglesDeg"]
    assert angles == sorted(angles) and len(angles) == len(ext["color"]) == len(ext["lab"])


def test_schema_validator_rejects_broken_extensions():
    schema = json.loads(SCHEMA_PATH.read_text())
    ext = json.loads((EXAMPLES / "blue_metallic.gltf").read_text())["materials"][0][
        "extensions"][export.GLTF_EXTENSION]
    broken = [
        {k: v for k, v in ext.items() if k != "lab"},
        {**ext, "color": [[1.5, 0, 0]] + ext["color"][1:]},
        {**ext, "labWhite": {"illuminant": "D65", "observer": "5"}},
        {**ext, "interpolation": "CUBIC"},
        {**ext, "extra": 1},
        {**ext, "controlPoints": {**ext["controlPoints"], "L": {"face": 1, "flop": 2}}},
    ]
    for b in broken:
        assert validate(b, schema), b.keys()


def test_gltf_document_contents(blue):
    doc = export.gltf_document([blue])
    m = doc["materials"][0]
    ext = m["extensions"][export.GLTF_EXTENSION]
    i45 = ext["aspecularAnglesDeg"].index(45.0)
    assert m["pbrMetallicRoughness"]["baseColorFactor"][:3] == pytest.approx(ext["color"][i45],
                                                                           abs=1e-6)
    np.testing.assert_allclose(ext["lab"], blue.evaluate(np.array(ext["aspecularAnglesDeg"])),
                               atol=1e-6)
    # The control points reproduce the table exactly (the documented formula).
    t = np.array(ext["aspecularAnglesDeg"])
    for j, c in enumerate("Lab"):
        cp = ext["controlPoints"][c]
        y = cp["flop"] + (cp["face"] - cp["flop"]) * (1 - np.minimum(t, cp["thetaCDeg"])
                                                       / cp["thetaCDeg"]) ** 2
        np.testing.assert_allclose(y, np.array(ext["lab"])[:, j], atol=1e-5)


def _mdl_colours(text: str) -> list[list[float]]:
    body = text.split("curve_values: color[](", 1)[1].split("\n                ),", 1)[0]
    return [[float(v) for v in m.groups()]
            for m in re.finditer(r"color\(([-\d.]+), ([-\d.]+), ([-\d.]+)\)", body)]


def test_mdl_module_structure_and_values(blue):
    text = export.mdl_module([blue])
    code = re.sub(r"//[^\n]*", "", text)
    assert code.startswith("mdl 1.6;")
    for open_, close in ("()", "[]"):
        assert code.count(open_) == code.count(close)
    assert "import ::df::*;" in code and "export material blue_metallic()" in code
    assert "df::measured_curve_factor(" in code
    values = np.array(_mdl_colours(text))
    assert values.shape == (export.MDL_CURVE_POINTS, 3)
    assert values.min() >= 0 and values.max() <= 1
    theta_d, aspecular = export.mdl_aspecular_angles(45.0)
    expected = np.clip(export.linear_srgb(blue, blue.evaluate(aspecular)), 0, 1)
    np.testing.assert_allclose(values, expected, atol=1e-6)


def test_mdl_angle_mapping():
    # Light at 45°: theta_d 0 (view along the light) is aspecular 90°, theta_d 45° the
    # specular direction (0°), theta_d 90° folds back to 90° on the far side.
    theta_d, aspecular = export.mdl_aspecular_angles(45.0, n=5)
    np.testing.assert_allclose(theta_d, [0, 22.5, 45, 67.5, 90])
    np.testing.assert_allclose(aspecular, [90, 45, 0, 45, 90])
    _, aspecular = export.mdl_aspecular_angles(None, n=3)
    np.testing.assert_allclose(aspecular, [90, 0, 90])


def test_mdl_identifiers():
    assert export.mdl_identifier("Blue Metallic") == "blue_metallic"
    assert export.mdl_identifier("3-coat pearl") == "m_3_coat_pearl"
    assert export.mdl_identifier("material") == "material_material"
    assert export.mdl_identifier("***") == "paint"
    lib = bundled_library()
    import dataclasses

    twins = [lib[0], dataclasses.replace(lib[0], name="Blue  Metallic")]
    text = export.mdl_module(twins)
    assert "export material blue_metallic()" in text
    assert "export material blue_metallic_2()" in text


def _numbers_close(a, b) -> bool:
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_numbers_close(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return len(a) == len(b) and all(_numbers_close(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) or isinstance(b, float):
        return abs(a - b) <= 1e-6 * max(1.0, abs(a))
    return a == b


def test_examples_are_what_the_exporter_makes():
    made = export.example_files()
    assert set(made) == {"blue_metallic.gltf", "blue_metallic.mdl"}
    stored = json.loads((EXAMPLES / "blue_metallic.gltf").read_text())
    assert _numbers_close(json.loads(made["blue_metallic.gltf"]), stored)
    stored_mdl = (EXAMPLES / "blue_metallic.mdl").read_text()
    np.testing.assert_allclose(_mdl_colours(made["blue_metallic.mdl"]),
                               _mdl_colours(stored_mdl), atol=2e-6)
    strip = re.compile(r"[-\d.]+")
    assert strip.sub("#", made["blue_metallic.mdl"]) == strip.sub("#", stored_mdl)


def test_exports_refuse_non_finite_colours_and_unknown_whites(blue):
    import dataclasses

    huge = dataclasses.replace(blue, channels={
        **blue.channels, "L": dataclasses.replace(blue.channels["L"], face=1e300)})
    for writer in (export.table_csv, export.gltf_text, export.mdl_module):
        with pytest.raises(export.ExportError) as info:
            writer([blue, huge])
        assert info.value.index == 1 and "non-finite" in str(info.value)
    odd = dataclasses.replace(blue, illuminant="Q9")
    with pytest.raises(export.ExportError) as info:
        export.table_csv([odd])
    assert (info.value.index, info.value.key) == (0, "illuminant")
