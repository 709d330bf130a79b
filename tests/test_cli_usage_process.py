"""Usage errors, text the reader cannot decode, and Ctrl-C while JAX loads: through the
real ``gonio`` process (``python -m gonio_fit.cli``), never CliRunner."""

from __future__ import annotations

import codecs
import subprocess
import sys
from pathlib import Path

GONIO = [sys.executable, "-m", "gonio_fit.cli"]


def _run(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([*GONIO, *args], cwd=cwd, capture_output=True, text=True, timeout=600)


def _one_error_line(done: subprocess.CompletedProcess) -> str:
    assert done.returncode == 2, (done.returncode, done.stderr)
    assert "Traceback" not in done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("gonio: error: "), done.stderr
    return lines[0]


def test_usage_errors_are_one_line_and_exit_2(tmp_path):
    doc = tmp_path / "doc.json"
    doc.write_text("{}")
    cases = {
        ("fit", "--bogus", "x.csv"): "No such option: --bogus",
        ("export", "--to"): "requires an argument",
        ("nosuch",): "No such command 'nosuch'",
        ("gloss", "abc"): "Invalid value for 'gu'",
    }
    for args, said in cases.items():
        line = _one_error_line(_run(list(args), tmp_path))
        assert said in line and "--help" in line, line
    # bad input raised inside a command passes the usage-error handling on its way out
    line = _one_error_line(_run(["export", str(tmp_path / "missing.json")], tmp_path))
    assert "missing.json: cannot read" in line
    # a command that needs an argument, given none, shows its help (and still exits 2)
    done = _run(["check"], tmp_path)
    assert done.returncode == 2 and "Usage: gonio check" in done.stdout + done.stderr


def test_invalid_utf16_text_is_located(tmp_path):
    text = "name,geometry,L*,a*,b*\nA,45as15,50,1,2\nA,45as45,40,1,2\nA,45as110,30,1,2\nB,4"
    path = tmp_path / "bad16.csv"
    path.write_bytes(codecs.BOM_UTF16_LE + text.encode("utf-16-le") + b"\x00\xdc"
                     + "5as15,1,1,1\n".encode("utf-16-le"))
    out = tmp_path / "out.json"
    line = _one_error_line(_run(["fit", str(path), "-o", str(out)], tmp_path))
    assert f"{path}:5:4: invalid UTF-16 text" in line
    assert not out.exists()


# The real entry point, with Ctrl-C delivered by the process to itself while `import jax`
# is half-way (when Python looks for jax._src.dtypes, imported by jax/__init__).
INTERRUPT_DURING_JAX_IMPORT = """
import importlib.abc, os, runpy, signal, sys

class Interrupt(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name == "jax._src.dtypes":
            sys.meta_path.remove(self)
            os.kill(os.getpid(), signal.SIGINT)
        return None

sys.meta_path.insert(0, Interrupt())
sys.argv = ["gonio", *sys.argv[1:]]
runpy.run_module("gonio_fit.cli", run_name="__main__")
"""


def test_ctrl_c_while_jax_is_imported_exits_130_cleanly(tmp_path):
    # A small fit runs in numpy; Laplace bands are what make this run import JAX.
    path = tmp_path / "long.csv"
    path.write_text("sample,geometry,L*,a*,b*\n" + "".join(
        f"P,45as{a},{60 - a / 4:.2f},1,2\n" for a in (15, 25, 45, 75, 110)))
    out = tmp_path / "out.json"
    done = subprocess.run([sys.executable, "-c", INTERRUPT_DURING_JAX_IMPORT, "fit", str(path),
                           "-o", str(out), "--bands", "laplace"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 130, done.stderr
    assert "Traceback" not in done.stderr
    assert "interrupted (SIGINT)" in done.stderr.strip().splitlines()[-1]
    assert not out.exists() and not list(tmp_path.glob(".out.json*"))


def test_plain_options_are_coerced_as_typer_does_without_pydantic(tmp_path):
    """typer's own coercion (pydantic) and :func:`plain_coercion` give the same values and
    the same errors; a real ``gonio fit`` process never imports pydantic (and runs its
    exit handlers, though it leaves through os._exit)."""
    script = """
import atexit, sys
sys.argv = ["gonio", *sys.argv[1:]]
from gonio_fit.cli.main import run
atexit.register(lambda: print("pydantic" in sys.modules, file=sys.stderr))
run()
"""
    csv = tmp_path / "a.csv"
    csv.write_text("sample,geometry,L*,a*,b*\n" + "".join(
        f"P,45as{a},{60 - a / 5},{2 + a / 50},{-3 - a / 40}\n" for a in (15, 25, 45, 75, 110)))
    done = subprocess.run([sys.executable, "-c", script, "fit", str(csv), "-o",
                           str(tmp_path / "o.json"), "--glob", "*.csv", "-q"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert done.stderr.strip().splitlines()[-1] == "False"

    import typer.main
    from gonio_fit.cli._common import plain_coercion
    from gonio_fit.cli.main import build_app
    from typer._coercion import build_runtime_param

    ours = typer.main.get_command(build_app("fit"))
    plain_coercion(ours)
    fit = ours.commands["fit"]
    ctx = fit.context_class(fit)
    missing = tmp_path / "missing"
    values = {"inputs": [[str(csv), "x y/"], (str(csv),), ["-"], [], ("",), None],
              "output": ["o.json", "", " a b ", str(tmp_path), csv, None],
              "clamp": ["shared", "", " x ", None], "glob": [["*.xlsx", "a b"], None],
              "quiet": [None, True]}
    for param in fit.params:
        if param.name not in values:
            continue
        assert type(param._runtime_param).__name__ == "Plain", param.name
        theirs = build_runtime_param(param.type_descriptor)
        for value in values[param.name]:
            assert param._runtime_param.coerce(value, param, ctx) == theirs.coerce(
                value, param, ctx), (param.name, value)
    # Not a command-line value: typer's own coercion (and its error) either way.
    output = next(p for p in fit.params if p.name == "output")
    for param_value in (3, missing):
        try:
            mine = output._runtime_param.coerce(param_value, output, ctx)
        except Exception as exc:  # noqa: BLE001 - the same error is expected
            mine = repr(exc)
        try:
            theirs = build_runtime_param(output.type_descriptor).coerce(param_value, output, ctx)
        except Exception as exc:  # noqa: BLE001
            theirs = repr(exc)
        assert mine == theirs, param_value
