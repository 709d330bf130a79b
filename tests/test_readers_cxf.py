"""CxF3 (ISO 17972-1) files written by colour-cxf: read as the other exports are, and
bad CxF named by element path."""

from __future__ import annotations

import functools
import re

import numpy as np
import pytest

from gonio_fit.io.errors import InputError
from gonio_fit.io.readers import read
from gonio_fit.testing import samples


@functools.cache
def lab_only() -> bytes:
    return samples.cxf_bytes(spectra=False)


def write(tmp_path, data: bytes, name="panels.cxf"):
    path = tmp_path / name
    path.write_bytes(data)
    return path


def test_same_measurements_as_the_text_export(tmp_path):
    ms = {(m.name, m.illumination_deg): m for m in read(write(tmp_path, lab_only()))}
    text = {(m.name, m.illumination_deg): m for m in read(samples.data_dir()
                                                           / "sample_panels_iqc.csv")}
    assert ms.keys() == text.keys()
    for key, m in ms.items():
        t = text[key]
        np.testing.assert_array_equal(m.lab, t.lab)
        np.testing.assert_array_equal(m.aspecular_deg, t.aspecular_deg)
        np.testing.assert_array_equal(m.replicate, t.replicate)
        assert (m.illuminant, m.observer) == ("D65", "10")
        assert m.metadata["device"] == "X-Rite MA-T12"
        assert m.metadata["cxf_creator"] == "gonio-fit sample generator"
        assert m.spectral_delta_e00 is None
    m = ms[("Blue Metallic", 45.0)]
    assert m.source_rows[0] == "Object[1]/ColorValues/ColorCIELab[1]"
    assert m.columns["cxf_object_id"][:2] == ("Blue Metallic-1", "Blue Metallic-1")


def test_agrees_with_colour_cxf_as_reference(tmp_path):
    """The ElementTree reader against colour-cxf's own parser (the reference), value by
    value: geometry, reported Lab, spectra (through the spectral path), conditions,
    device, object ids."""
    import colour_cxf

    from gonio_fit.io.readers.spectral import spectra_to_lab

    data = samples.cxf_many(28)
    doc = colour_cxf.read_cxf(data)
    specs = {s.id: s for s in doc.resources.color_specification_collection.color_specification}
    expected: dict[str, list] = {}
    for obj in doc.resources.object_collection.object_value:
        geometries: dict[str, dict] = {}  # one row per geometry, in document order
        for v in obj.color_values.choice:
            spec = specs[v.color_specification]
            (angle,) = spec.measurement_spec.geometry_choice.choice.brdfangle
            row = geometries.setdefault(spec.id, {"id": obj.id, "aspecular": angle.aspecular})
            if isinstance(v, colour_cxf.cxf3.ColorCielab):
                row["lab"] = (v.l, v.a, v.b)
            else:
                wr = spec.measurement_spec.wavelength_range
                row["wl"] = v.start_wl + wr.increment * np.arange(len(v.value))
                row["spectrum"] = v.value
            tri, device = spec.tristimulus_spec, spec.measurement_spec.device
            row["conditions"] = (angle.illumination_angle,
                                 tri.illuminant_or_custom_illuminant.value.value,
                                 tri.observer.value.value.split("_")[0])
            row["device"] = f"{device.manufacturer} {device.model}"
        expected.setdefault(obj.name, []).extend(geometries.values())
    path = write(tmp_path, data)
    ms = read(path)
    spectral = {m.name: m for m in read(path, "spectral")}
    assert {m.name for m in ms} == set(expected) == set(spectral)
    for m in ms:
        rows = expected[m.name]
        assert m.aspecular_deg.tolist() == [r["aspecular"] for r in rows]
        assert [tuple(v) for v in m.lab.tolist()] == [r["lab"] for r in rows]
        assert {r["conditions"] for r in rows} == {(m.illumination_deg, m.illuminant,
                                                    m.observer)}
        assert {r["device"] for r in rows} == {m.metadata["device"]}
        assert m.columns["cxf_object_id"] == tuple(r["id"] for r in rows)
        np.testing.assert_allclose(
            spectral[m.name].lab, spectra_to_lab(rows[0]["wl"], [r["spectrum"] for r in rows],
                                                 m.illuminant, m.observer), atol=1e-12)


def test_spectra_only_are_converted_and_checked(tmp_path):
    data = samples.cxf_bytes(illuminations=(45,))
    (m, *_) = read(write(tmp_path, data))
    assert m.metadata["spectral_conditions"] == "D65/10"
    assert np.median(m.spectral_delta_e00) < 0.1
    (s, *_) = read(write(tmp_path, data), "spectral")
    assert s.spectral_delta_e00 is None and 0 < np.abs(s.lab - m.lab).max() < 0.5


def mutate(old: str, new: str, count: int = 1) -> bytes:
    text = lab_only().decode()
    assert old in text
    return text.replace(old, new, count).encode()


@pytest.mark.parametrize(("data", "expected"), [
    (lambda: lab_only()[:5000], r":2:\d+: malformed CxF XML \(unclosed token\)"),
    (lambda: b"<?xml version='1.0'?><Other/>", " [Other]: not a CxF document"),
    (lambda: mutate("<ns0:L>61.3</ns0:L>", "<ns0:L>61,3</ns0:L>"),
     " [Object[1]/ColorValues/ColorCIELab[2]/L]: L: not a number ('61,3')"),
    (lambda: mutate("<ns0:L>61.3</ns0:L>", "<ns0:L>1e400</ns0:L>"),
     " [Object[1]/ColorValues/ColorCIELab[2]/L]: L: number '1e400' is out of range"),
    (lambda: mutate("<ns0:L>61.3</ns0:L>", "<ns0:L>" + "9" * 400 + "</ns0:L>"),
     " [Object[1]/ColorValues/ColorCIELab[2]/L]: L: number '9999"),
    (lambda: mutate("<ns0:L>61.3</ns0:L>", "<ns0:L>6130</ns0:L>"),
     " [Object[1]/ColorValues/ColorCIELab[2]/L]: L = 6130 is outside the CIELAB range"),
    (lambda: mutate("<ns0:L>61.3</ns0:L>", ""),
     " [Object[1]/ColorValues/ColorCIELab[2]]: ColorCIELab without L"),
    (lambda: mutate('ColorSpecification="CS_45as15"', 'ColorSpecification="CS_9"'),
     " [Object[1]/ColorValues/ColorCIELab[2]]: ColorCIELab names no known ColorSpecification"),
    (lambda: mutate("<ns0:Aspecular>15.0</ns0:Aspecular>", "<ns0:Aspecular>500</ns0:Aspecular>"),
     " [Resources/ColorSpecificationCollection/ColorSpecification[2]]: aspecular angle 500°"),
    (lambda: mutate("<ns0:Observer>10_Degree</ns0:Observer>", "<ns0:Observer>7</ns0:Observer>"),
     " [Resources/ColorSpecificationCollection/ColorSpecification[1]/TristimulusSpec/Observer]"),
])
def test_bad_cxf_names_file_and_element(tmp_path, data, expected):
    path = write(tmp_path, data())
    with pytest.raises(InputError) as err:
        read(path)
    message = str(err.value)
    assert "\n" not in message
    assert message.startswith(f"{path}{expected}") or re.match(f"{re.escape(str(path))}{expected}",
                                                             message), message


def same_measurements(a, b, rows=True):
    assert [(m.name, m.illumination_deg) for m in a] == [(m.name, m.illumination_deg) for m in b]
    for x, y in zip(a, b, strict=True):
        for field in ("aspecular_deg", "lab", "replicate", "spectral_delta_e00"):
            u, v = getattr(x, field), getattr(y, field)
            assert (u is None) == (v is None), field
            if u is not None:
                assert u.dtype == v.dtype and np.array_equal(u, v, equal_nan=True), field
        assert (x.timestamps, x.metadata, x.columns) == (y.timestamps, y.metadata, y.columns)
        assert not rows or (x.source_rows, x.location["where"]) == (y.source_rows,
                                                                    y.location["where"])


def test_layouts_the_fast_path_does_not_take_read_the_same(tmp_path):
    """Numbers or layouts that the all-at-once conversion leaves to the object-by-object
    walk (a digit separator Python accepts, channels in another order, spectra across
    lines, a value repeated for one geometry) give the same measurements as the plain
    file."""
    text = samples.cxf_bytes(illuminations=(45,)).decode()
    plain = read(write(tmp_path, text.encode(), "plain.cxf"))
    lab = re.compile(r"(<ns0:L>[^<]*</ns0:L>)(<ns0:A>[^<]*</ns0:A>)(<ns0:B>[^<]*</ns0:B>)")
    variants = {
        "underscore": text.replace("<ns0:L>61.3</ns0:L>", "<ns0:L>6_1.3</ns0:L>"),
        "channels": lab.sub(r"\3\1\2", text),
        "lines": re.sub(r">([\d. ]+)</ns0:ReflectanceSpectrum>",
                        lambda m: ">\n\t" + m[1].replace(" ", "\n  ")
                        + "\n</ns0:ReflectanceSpectrum>", text),
        "nbsp": text.replace("0.2836 ", "0.2836\u00a0"),
    }
    for name, variant in variants.items():
        assert variant != text, name
        same_measurements(read(write(tmp_path, variant.encode(), f"{name}.cxf")), plain)
    first = re.search(r"<ns0:ColorCIELab ColorSpecification=\"CS_45as15\">.*?</ns0:ColorCIELab>",
                      text).group(0)
    twice = text.replace(first, first.replace("61.3", "99.9") + first, 1)
    same_measurements(read(write(tmp_path, twice.encode(), "twice.cxf")), plain, rows=False)


def test_keep_going_skips_bad_objects_of_a_big_file(tmp_path):
    """A bad object among many: without --keep-going the file is refused naming it;
    with it, that sample is left out (said once) and the rest read as without it."""
    text = samples.cxf_many(63, spectra=True).decode()
    objects = re.findall(r"<ns0:Object .*?</ns0:Object>", text)
    bad = re.sub(r"(<ns0:ReflectanceSpectrum [^>]*>[\d.]+)", r"\1x", objects[40], count=1)
    token = re.search(r"<ns0:ReflectanceSpectrum [^>]*>([\d.]+x)", bad).group(1)
    path = write(tmp_path, text.replace(objects[40], bad).encode(), "bad.cxf")
    with pytest.raises(InputError, match=r"\[Object\[41\]/ColorValues/ReflectanceSpectrum\[1\]\]"
                       rf": ReflectanceSpectrum: not a number \('{token}'\)"):
        read(path)
    skipped: list[str] = []
    got = read(path, keep_going=True, on_skip=skipped.append)
    name = re.search(r'Name="([^"]+)"', objects[40]).group(1)
    assert len(skipped) == 1 and skipped[0].startswith(f"skipped sample {name!r}: ")
    whole = [m for m in read(write(tmp_path, text.encode(), "good.cxf")) if m.name != name]
    same_measurements(got, whole)


@pytest.fixture
def in_parts(monkeypatch):
    """Files of any size read in 3 parts, the parts run one after another here."""
    from gonio_fit import _fork
    from gonio_fit.io.readers import cxf

    monkeypatch.setattr(cxf, "PART_MIN_BYTES", 1)
    monkeypatch.setattr(_fork, "workers", lambda count, per_worker: 3)
    monkeypatch.setattr(_fork, "run_parts", lambda fn, parts, here=None: [fn(*p) for p in parts])
    return cxf


@pytest.mark.parametrize("spectra", [True, False])
def test_read_in_parts_as_whole(tmp_path, in_parts, spectra):
    """A file cut into parts between objects reads as the whole file does; where a cut
    falls in a comment or CDATA, or deeper than the collection, the file is read whole."""
    text = samples.cxf_many(40, spectra=spectra).decode()
    path = write(tmp_path, text.encode())
    assert in_parts._read_in_parts(text.encode(), str(path)) is not None
    parts = read(path)
    in_parts.PART_MIN_BYTES = 10**12
    same_measurements(parts, read(path))
    end = "</ns0:Object>"
    body = text.index("<ns0:ObjectCollection>") + len("<ns0:ObjectCollection>")
    for odd in (f"<!-- {end} -->", f"<ns0:Note><![CDATA[{end}]]></ns0:Note>",
                f"<ns0:Object Name='inner'>{end}"):
        # just before the end tag where the first cut is looked for
        k = text.index(end, body + (len(text) + len(odd) - body) // 3)
        tricky = (text[:k] + odd + text[k:]).encode()
        assert in_parts._read_in_parts(tricky, "f") is None, odd
        in_parts.PART_MIN_BYTES = 10**12
        same_measurements(read(write(tmp_path, tricky, "tricky.cxf")), parts)
        in_parts.PART_MIN_BYTES = 1
    in_parts.PART_MIN_BYTES = 1
    bad = text.replace("<ns0:L>61.3</ns0:L>", "<ns0:L>61,3</ns0:L>")
    with pytest.raises(InputError, match=r"Object\[1\]/ColorValues/ColorCIELab\[2\]/L\]: L: not"):
        read(write(tmp_path, bad.encode(), "bad.cxf"))


def test_read_in_parts_in_forks(tmp_path):
    """In a fresh process (no JAX, no threads) a big file is read by forks of it, the
    same measurements as read whole."""
    path = write(tmp_path, samples.cxf_many(1500))
    code = f"""
import numpy as np
from gonio_fit.io.readers import cxf, read
data = open({str(path)!r}, "rb").read()
assert cxf._read_in_parts(data, "f") is not None
parts = read({str(path)!r})
cxf.PART_MIN_BYTES = 10**12
whole = read({str(path)!r})
assert len(parts) == len(whole) == 500
for x, y in zip(parts, whole):
    assert np.array_equal(x.lab, y.lab) and np.array_equal(x.spectral_delta_e00,
                                                           y.spectral_delta_e00)
    assert (x.name, x.source_rows, x.columns) == (y.name, y.source_rows, y.columns)
print("same")
"""
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0 and done.stdout.strip() == "same", done.stderr
