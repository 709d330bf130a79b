"""``gonio bench models``: the protocols, the models on curves they must get exactly,
and the command's output."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from gonio_fit.bench import models
from gonio_fit.fit import stretched
from gonio_fit.model import evaluate

ANGLES = np.array([15.0, 25.0, 45.0, 75.0, 110.0])




def _case(name, truth, group="effect", angles=ANGLES, reps=1):
    a = np.repeat(angles, reps)
    return models.Case(name, group, a, truth(a), np.ones(a.size), truth=truth)


def test_leave_one_out_holds_out_interior_angles_only():
    rng = np.random.default_rng(3)
    a = np.repeat(ANGLES, 2)
    lab = rng.normal(0, 10, (a.size, 3))
    case = models.Case("x", "effect", a, lab, np.ones(a.size))
    problems = models.leave_one_out([case])
    assert [float(p.target_deg[0]) for p in problems] == [25.0, 45.0, 75.0]
    for p in problems:
        held = p.target_deg[0]
        assert held not in p.angles_deg and p.angles_deg.size == 8
        np.testing.assert_allclose(p.target_lab[0], lab[a == held].mean(axis=0))


def test_sweep_of_a_dense_file_fits_the_standard_angles():
    dense = np.arange(5.0, 115.0, 5.0)
    case = models.Case("dense", "effect", dense, np.stack([dense, -dense, dense], 1),
                       np.ones(dense.size))
    (p,) = models.sweep([case])
    np.testing.assert_array_equal(np.unique(p.angles_deg), ANGLES)
    assert set(p.target_deg) == set(dense[(dense > 15) & (dense < 110)]) - set(ANGLES)
    # Leave-one-out on such a file uses the standard angles too.
    assert [float(q.target_deg[0]) for q in models.leave_one_out([case])] == [25.0, 45.0, 75.0]


def _rows(cases, *model_names):
    rows = models.run({"sweep": cases}, models=model_names, repeat=1)
    return {(r.group, r.model): r for r in rows}


def test_each_model_is_exact_on_its_own_family():
    line = lambda t: np.stack([60 - 0.4 * t, 0.05 * t, -10 + 0.02 * t], axis=-1)  # noqa: E731
    rows = _rows([_case("line", line)], "linear", "measured")
    assert rows["all", "linear"].p90 < 1e-9 and rows["all", "measured"].p90 < 1e-9

    def clamped(t):
        return np.asarray(evaluate(np.asarray(t)[..., None], np.array([95.0, -3, -30]),
                                   np.array([5.0, 1, -8]), np.array([100.0, 120, 90])))

    assert _rows([_case("clamped", clamped)], "clamped")["all", "clamped"].p90 < 1e-6

    def sexp(t):
        return stretched.evaluate(np.asarray(t)[..., None], np.array([60.0, -2, -25]),
                                  np.array([4.0, 0.5, -9]), 27.0, 0.8, 15.0, 110.0)

    assert _rows([_case("sexp", sexp)], "sexp")["all", "sexp"].p90 < 1e-5


def test_rows_cover_every_protocol_group_and_model():
    cases = [c for c in models.bundled_cases() if c.name in ("Blue Metallic", "Jet Black Solid")]
    assert {c.group for c in cases} == {"effect", "solid"}
    rows = models.run({p: cases for p in models.PROTOCOLS}, repeat=1)
    keys = {(r.protocol, r.group, r.model) for r in rows}
    assert keys == {(p, g, m) for p in models.PROTOCOLS for g in ("effect", "solid", "all")
                    for m in models.MODELS}
    for r in rows:
        assert np.isfinite([r.median, r.p90, r.mean]).all() and r.fit_s_per_sample > 0
        assert r.median <= r.p90
    loo = {(r.group, r.model): r for r in rows if r.protocol == "leave-one-out"}
    assert loo["all", "clamped"].points == 3 * len(cases)
    # sexp says how many of its fits are proven globally optimal; the others have no
    # certificate to report.
    assert loo["all", "sexp"].fits == 3 * len(cases)
    assert 0 <= loo["all", "sexp"].proven <= loo["all", "sexp"].fits
    assert loo["all", "clamped"].proven is None


def test_command_json_and_plot(tmp_path):
    from gonio_fit.cli.main import app
    from typer.testing import CliRunner

    csv = tmp_path / "two.csv"
    lines = ["sample,aspecular_deg,L*,a*,b*"]
    for name, scale in (("A", 1.0),):
        for t in (15, 25, 45, 75, 110):
            lines.append(f"{name},{t},{scale * 90 * np.exp(-t / 30) + 5:.3f},{t / 50:.3f},-3")
    csv.write_text("\n".join(lines) + "\n")
    png = tmp_path / "models.png"
    out = CliRunner().invoke(app, ["bench", "models", "--no-bundled", str(csv), "--json",
                                   "--plot", str(png)])
    assert out.exit_code == 0, out.output
    doc = json.loads(out.stdout)
    assert (doc["schema"], doc["version"]) == ("gonio-fit.bench-models", 1)
    assert {r["model"] for r in doc["rows"]} == set(models.MODELS)
    assert {r["data"] for r in doc["rows"]} == {"two.csv"}
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("content", ["sample,aspecular_deg,L*,a*,b*\nA,15,x,1,2\n"])
def test_bad_file_is_one_line_and_exit_2(tmp_path, content):
    bad = tmp_path / "bad.csv"
    bad.write_text(content)
    out = subprocess.run([sys.executable, "-m", "gonio_fit.cli", "bench", "models",
                          "--no-bundled", str(bad)], capture_output=True, text=True, timeout=300)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and str(bad) in lines[0] and "Traceback" not in out.stderr
