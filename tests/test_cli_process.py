"""The command line's bad-input and interrupt promises, through the real process.

Never CliRunner: it catches what a real run would print as a traceback. Each test
starts ``python -m gonio_fit.cli`` (or the installed ``gonio`` script); the batch
tests start one process that runs the real entry point (:func:`gonio_fit.cli.main.run`,
signal handlers, stderr at the file-descriptor level) once per document, so a
hundred documents cost one interpreter start.

The promise for every bad input: exit 2, exactly one line on stderr naming the file
and a location (``file:line:column`` or ``file [key.path]``), no traceback, nothing
written (the output folder unchanged, no temporary files).
"""

from __future__ import annotations

import copy
import json
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

GONIO = [sys.executable, "-m", "gonio_fit.cli"]
ENV = {**os.environ, "GONIO_FIT_CACHE": "off", "JAX_PLATFORMS": "cpu"}


def _channel(face: float, flop: float, tc: float) -> dict:
    a = (face - flop) / tc**2
    return {"face": face, "flop": flop, "theta_c_deg": tc, "A": a, "B": -2 * a * tc,
            "C": face, "rss": 0.01, "status": "ok"}


def _sample(name: str, l_face: float) -> dict:
    angles = [15.0, 25.0, 45.0, 75.0, 110.0]
    return {
        "kind": "measured", "replicate": [1, 1, 1, 1, 1], "gloss_gu": 88.0,
        "name": name, "source": "hand-written", "illumination_deg": 45.0,
        "illuminant": "D65", "observer": "10", "angles_deg": angles,
        "lab": [[l_face - 0.5 * a, -2.0, -20.0 + 0.1 * a] for a in angles],
        "excluded_angles_deg": [-15.0], "clamp": "per-channel",
        "channels": {"L": _channel(l_face, 20.0, 80.0), "a": _channel(-3.0, -1.0, 60.0),
                     "b": _channel(-25.0, -10.0, 70.0)},
        "fit_rms_delta_e00": 0.2,
    }


BASE = {"schema": "gonio-fit.control-points", "version": 1,
        "samples": [_sample("Blue Metallic", 90.0), _sample("Silver, \"new\"", 95.0)]}

#: The JSON key (``file [samples[0].x]``) or line:column (``file:3:7``) after the file.
LOCATION = r"(:\d+(:\d+)?\b|\s\[[^\]]+\])"

# Runs the real entry point once per case: argv, stdout/stderr redirected at the fd
# level, the exit code and anything that escaped recorded. Prints a JSON list.
DRIVER = r"""
import json, os, sys, traceback
from gonio_fit.cli.main import run
cases = json.loads(sys.argv[1])
results = []
for argv, out_path, err_path in cases:
    sys.argv = ["gonio", *argv]
    saved = os.dup(1), os.dup(2)
    with open(out_path, "wb") as out, open(err_path, "wb") as err:
        os.dup2(out.fileno(), 1); os.dup2(err.fileno(), 2)
        escaped = None
        try:
            run()
            code = None
        except SystemExit as exc:
            code = exc.code
        except BaseException:
            escaped = traceback.format_exc()
            code = None
        sys.stdout.flush(); sys.stderr.flush()
        os.dup2(saved[0], 1); os.dup2(saved[1], 2)
        os.close(saved[0]); os.close(saved[1])
    results.append({"code": code, "escaped": escaped})
print(json.dumps(results))
"""


def _run_batch(cases: list[tuple[list[str], Path]], tmp: Path) -> list[dict]:
    """Run each ``(argv, output folder)`` through the real entry point in one process."""
    spec = []
    for k, (argv, _) in enumerate(cases):
        spec.append([argv, str(tmp / f"stdout_{k}"), str(tmp / f"stderr_{k}")])
    proc = subprocess.run([sys.executable, "-c", DRIVER, json.dumps(spec)], env=ENV,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    results = json.loads(proc.stdout.strip().splitlines()[-1])
    for k, r in enumerate(results):
        r["stdout"] = Path(spec[k][1]).read_text(errors="replace")
        r["stderr"] = Path(spec[k][2]).read_text(errors="replace")
    return results


def _assert_bad_input(result: dict, file: Path, out_dir: Path | None, what: str) -> None:
    assert result["escaped"] is None, f"{what}: escaped\n{result['escaped']}"
    lines = result["stderr"].splitlines()
    assert result["code"] == 2, f"{what}: exit {result['code']}, stderr {result['stderr']!r}"
    assert len(lines) == 1, f"{what}: {len(lines)} stderr lines: {result['stderr']!r}"
    assert "Traceback" not in result["stderr"]
    assert str(file) in lines[0], f"{what}: the file is not named: {lines[0]!r}"
    rest = lines[0].split(str(file), 1)[1]
    assert re.match(LOCATION, rest), f"{what}: no location after the file: {lines[0]!r}"
    if out_dir is not None:
        assert list(out_dir.iterdir()) == [], f"{what}: wrote {list(out_dir.iterdir())}"


def _text(doc) -> str:
    return json.dumps(doc, separators=(",", ":"))


def _set(doc: dict, path: list, value) -> dict:
    doc = copy.deepcopy(doc)
    node = doc
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return doc


def _delete(doc: dict, path: list) -> dict:
    doc = copy.deepcopy(doc)
    node = doc
    for key in path[:-1]:
        node = node[key]
    del node[path[-1]]
    return doc


# The reproducers of issue 11 and the other classes of bad control-point documents:
# name -> file text.
BAD_DOCUMENTS = {
    "excluded angles a number": _text(_set(BASE, ["samples", 0, "excluded_angles_deg"], 5)),
    "excluded angles null": _text(_set(BASE, ["samples", 0, "excluded_angles_deg"], None)),
    "400-digit integer": _text(BASE).replace("90.0", "9" * 400, 1),
    "100k-deep nesting": '{"schema":' + "[" * 100_000 + "]" * 100_000 + "}",
    "face 1e308": _text(_set(BASE, ["samples", 0, "channels", "L", "face"], 1e308)),
    "replicate 1e300": _text(_set(BASE, ["samples", 1, "replicate"], [1e300, 1, 1, 1, 1])),
    "NaN literal": _text(BASE).replace("90.0", "NaN", 1),
    "overflowing literal": _text(BASE).replace("90.0", "1e5000", 1),
    "NaN in an open key": _text(_set(BASE, ["samples", 0, "gloss_extra"], 1.0)).replace(
        '"gloss_extra":1.0', '"gloss_extra":[NaN]'),
    "missing channel": _text(_delete(BASE, ["samples", 1, "channels", "b"])),
    "lab row of two": _text(_set(BASE, ["samples", 0, "lab", 2], [1.0, 2.0])),
    "lab shorter than angles": _text(_set(BASE, ["samples", 0, "lab"], [[50.0, 0.0, 0.0]])),
    "string for a number": _text(_set(BASE, ["samples", 0, "channels", "a", "flop"], "1.5")),
    "bool for a number": _text(_set(BASE, ["samples", 0, "angles_deg", 0], True)),
    "unknown clamp": _text(_set(BASE, ["samples", 0, "clamp"], "sometimes")),
    "unknown illuminant": _text(_set(BASE, ["samples", 0, "illuminant"], "Q9")),
    "wrong schema": _text(_set(BASE, ["schema"], "something-else")),
    "version 2": _text(_set(BASE, ["version"], 2)),
    "truncated": _text(BASE)[:300],
    "empty file": "",
    "not an object": "[1, 2, 3]",
    "lone surrogate": _text(BASE).replace("Blue Metallic", "Blue \\ud800", 1),
    "integer longer than Python reads": _text(BASE).replace("90.0", "7" * 5000, 1),
}


@pytest.fixture(scope="module")
def base_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("base") / "controls.json"
    path.write_text(_text(BASE))
    return path


def test_bad_documents_exit_2_with_one_located_line(tmp_path):
    cases, files = [], []
    commands = [["export", "--to", "table-csv"], ["export", "--to", "mdl"],
                ["export", "--to", "gltf"], ["check", "--json"]]
    for k, (name, text) in enumerate(BAD_DOCUMENTS.items()):
        file = tmp_path / f"bad_{k}.json"
        file.write_text(text, encoding="utf-8", errors="surrogatepass")
        out = tmp_path / f"out_{k}"
        out.mkdir()
        # gonio check is the colour helper's; an unknown illuminant is exported here.
        command = commands[0] if name == "unknown illuminant" else commands[k % len(commands)]
        argv = [command[0], str(file), *command[1:]]
        if command[0] == "export":
            argv += ["-o", str(out / "result")]
        cases.append((argv, out))
        files.append((name, file, out))
    # A UTF-8 byte-order mark is accepted (CSV readers accept it too).
    bom = tmp_path / "bom.json"
    bom.write_bytes(b"\xef\xbb\xbf" + _text(BASE).encode())
    bom_out = tmp_path / "bom_out"
    cases.append((["export", str(bom), "-o", str(bom_out / "t.csv")], bom_out))
    results = _run_batch(cases, tmp_path)
    for (name, file, out), result in zip(files, results, strict=False):
        _assert_bad_input(result, file, out, name)
    bom_result = results[-1]
    assert bom_result["code"] == 0, bom_result["stderr"]
    assert (bom_out / "t.csv").read_text().count("\n") == 1 + 2 * 181


def test_module_entry_point_bad_document(tmp_path):
    file = tmp_path / "deep.json"
    file.write_text(BAD_DOCUMENTS["100k-deep nesting"])
    proc = subprocess.run([*GONIO, "check", str(file), "--json"], env=ENV,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2, proc.stderr
    assert proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert re.search(re.escape(str(file)) + r":1:\d+: ", proc.stderr), proc.stderr


def test_installed_console_script(tmp_path):
    script = shutil.which("gonio", path=str(Path(sys.executable).parent))
    assert script is not None, "the gonio console script is not installed beside python"
    file = tmp_path / "face.json"
    file.write_text(BAD_DOCUMENTS["face 1e308"])
    out = tmp_path / "out"
    out.mkdir()
    proc = subprocess.run([script, "export", str(file), "--to", "mdl", "-o",
                           str(out / "paint.mdl")], env=ENV, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip() == (f"gonio: error: {file} [samples[0].channels.L.face]: "
                                   "1e+308 is out of range (expected at most 1000000)")
    assert list(out.iterdir()) == []


# ---------------------------------------------------------------------------- fuzz

_ODD_VALUES = [None, True, False, "", "x" * 5000, 0, -1, 1e308, -1e308, 1e300, 10**400,
               2**63, 1.5, [], {}, [[[]]], {"a": {"b": [1, None]}}, "NaN", -0.0]


def _paths(node, prefix=()):
    yield list(prefix)
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, (*prefix, i))


def _mutate(rng: random.Random) -> bytes:
    """One mutated document: a value replaced, a key dropped or added, a list grown or
    shrunk, or the text itself cut, spliced or re-encoded."""
    paths = [p for p in _paths(BASE) if p]
    op = rng.randrange(8)
    if op <= 2:
        doc = _set(BASE, (path := rng.choice(paths)), copy.deepcopy(rng.choice(_ODD_VALUES)))
        text = _text(doc)
    elif op == 3:
        text = _text(_delete(BASE, rng.choice(paths)))
    elif op == 4:
        path = rng.choice([p for p in paths if isinstance(_get(BASE, p), list)] or [paths[0]])
        node = copy.deepcopy(_get(BASE, path))
        if node and rng.random() < 0.5:
            node.pop(rng.randrange(len(node)))
        else:
            node.append(copy.deepcopy(rng.choice(node) if node else 1.0))
        text = _text(_set(BASE, path, node))
    elif op == 5:
        text = _text(BASE)
        cut = rng.randrange(len(text))
        text = text[:cut] + rng.choice(["", "}", "]", ",", '"', "\\", "1e999", "NaN",
                                        "Infinity", "-"]) + text[cut + rng.randrange(3):]
    elif op == 6:
        text = _text(BASE)
        numbers = list(re.finditer(r"-?\d+\.\d+", text))
        m = rng.choice(numbers)
        text = text[:m.start()] + rng.choice(["1e400", "-1e400", "9" * 350, "1e308",
                                              "0.0", "1" * 30]) + text[m.end():]
    else:
        data = _text(BASE).encode()
        cut = rng.randrange(len(data))
        return data[:cut] + rng.choice([b"\xff", b"\xc3", b"\x00", b"\xef\xbb\xbf"]) + data[cut:]
    return text.encode("utf-8", "surrogatepass")


def _get(doc, path):
    for key in path:
        doc = doc[key]
    return doc


def test_fuzz_documents_exit_0_valid_or_2_located(tmp_path):
    """Seeded corpus of 100 mutated documents: exit 0 with a valid result, or exit 2
    with one line naming the file and a location, and nothing written."""
    rng = random.Random(20261216)
    cases, files = [], []
    for k in range(100):
        file = tmp_path / f"doc_{k}.json"
        file.write_bytes(_mutate(rng))
        out = tmp_path / f"out_{k}"
        out.mkdir()
        if k % 5 == 4:
            argv = ["check", str(file), "--json"]
        else:
            fmt = ("table-csv", "gltf", "mdl", "table-csv")[k % 5]
            argv = ["export", str(file), "--to", fmt, "-o", str(out / "result")]
        cases.append((argv, out))
        files.append((file, out, argv))
    results = _run_batch(cases, tmp_path)
    outcomes = {0: 0, 2: 0}
    for (file, out, argv), result in zip(files, results, strict=True):
        what = f"{argv[0]} on {file.name}"
        if result["code"] == 0 and result["escaped"] is None:
            outcomes[0] += 1
            assert "Traceback" not in result["stderr"]
            if argv[0] == "check":
                assert json.loads(result["stdout"])["schema"] == "gonio-fit.check"
            else:
                written = list(out.iterdir())
                assert [p.name for p in written] == ["result"], what
                if argv[4] == "gltf":
                    json.loads(written[0].read_text())
                assert written[0].stat().st_size > 0
        elif argv[0] == "check" and result["code"] == 1:  # ran; a QC check failed
            outcomes[0] += 1
            json.loads(result["stdout"])
        else:
            _assert_bad_input(result, file, out, what)
            outcomes[2] += 1
    assert outcomes[0] > 0 and outcomes[2] > 0, outcomes


# ------------------------------------------------------------------------- signals


def _start_slow_export(doc: Path, target: Path, seconds: float) -> subprocess.Popen:
    env = {**ENV, "GONIO_FIT_TEST_SLOW_WRITE": str(seconds)}
    return subprocess.Popen([*GONIO, "export", str(doc), "-o", str(target)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for_temp(folder: Path, proc: subprocess.Popen, timeout: float = 240.0) -> Path:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        temps = [p for p in folder.iterdir() if ".gonio-tmp-" in p.name
                 and f"-{proc.pid}-" in p.name]
        if temps:
            return temps[0]
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    proc.kill()
    raise AssertionError("the export never created its temporary file")


@pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="POSIX signals")
def test_signals_during_a_write_leave_nothing(tmp_path, base_file):
    """SIGKILL leaves the temporary file (nothing can clean it) and the next run sweeps
    it; SIGINT exits 130 and SIGTERM 143, each without a target or a temporary file."""
    out = tmp_path / "out"
    out.mkdir()
    target = out / "table.csv"

    killed = _start_slow_export(base_file, target, 120)
    stale = _wait_for_temp(out, killed)
    killed.send_signal(signal.SIGKILL)
    killed.communicate(timeout=60)
    assert stale.exists() and not target.exists()

    for sig, code in ((signal.SIGINT, 130), (signal.SIGTERM, 143)):
        proc = _start_slow_export(base_file, target, 120)
        _wait_for_temp(out, proc)
        assert not stale.exists(), "the stale temporary file of a dead process was not swept"
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == code, err
        assert "Traceback" not in err
        assert err.strip().splitlines() == [
            f"gonio: interrupted ({sig.name}); no file was written"], err
        assert list(out.iterdir()) == [], list(out.iterdir())
