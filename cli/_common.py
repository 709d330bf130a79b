"""Shared pieces of the command line: exit codes, JSON envelopes, error output."""

from __future__ import annotations

import enum
import gc
import json
import signal
import sys
from typing import Any

import typer

from gonio_fit.io import atomic

__all__ = [
    "ExitCode",
    "Terminated",
    "envelope",
    "fail",
    "install_signal_handlers",
    "keep_to_exit",
    "leave_fast",
    "plain_coercion",
    "print_json",
    "stderr_is_terminal",
]


class ExitCode(enum.IntEnum):
    """Exit codes of every ``gonio`` command (documented in the README)."""

    OK = 0
    #: The command ran, and something it checks did not pass (a fit problem, a
    #: failed QC check).
    PROBLEMS = 1
    #: Bad input or usage: a file could not be read, a value is impossible.
    BAD_INPUT = 2
    #: A bug in gonio-fit (one line on stderr; GONIO_FIT_TRACEBACK=1 shows the traceback).
    INTERNAL_ERROR = 70
    #: Ctrl-C (SIGINT).
    INTERRUPTED = 130
    #: SIGTERM.
    TERMINATED = 143


class Terminated(BaseException):
    """Raised by the SIGTERM handler; a BaseException so no ``except Exception`` eats it."""


#: Packages whose import an exception must not cut through: jaxlib's native start-up
#: does not survive a KeyboardInterrupt raised inside it (a crash, not a clean exit).
_UNINTERRUPTIBLE_IMPORTS = ("jax", "jaxlib", "ml_dtypes")


def _importing_jax(frame) -> bool:
    """Whether the interrupted code is (inside) the import of JAX: a module-level frame of
    one of :data:`_UNINTERRUPTIBLE_IMPORTS` is on the stack."""
    while frame is not None:
        if frame.f_code.co_name == "<module>" and str(
                frame.f_globals.get("__name__", "")).split(".")[0] in _UNINTERRUPTIBLE_IMPORTS:
            return True
        frame = frame.f_back
    return False


def _on_sigint(signum, frame) -> None:
    atomic.note_interrupt("SIGINT")
    if _importing_jax(frame):
        return  # recorded: honoured once the import is done (raise_if_interrupted, exit 130)
    raise KeyboardInterrupt


def _on_sigterm(signum, frame) -> None:
    atomic.note_interrupt("SIGTERM")
    if _importing_jax(frame):
        return
    raise Terminated


def install_signal_handlers() -> None:
    """SIGINT and SIGTERM record the interrupt (so a KeyboardInterrupt swallowed inside a
    JAX callback is still honoured, :func:`gonio_fit.io.atomic.raise_if_interrupted`)
    and raise, so temporary files are removed on the way out -- except while JAX is
    being imported, where the recorded interrupt is acted on right after the import
    (the commands call ``raise_if_interrupted`` after each phase)."""
    signal.signal(signal.SIGINT, _on_sigint)
    signal.signal(signal.SIGTERM, _on_sigterm)


_kept: list = []
_leaving_fast = [False]


def leave_fast(on: bool) -> None:
    """Whether the process leaves through ``os._exit`` (set by the console script,
    :func:`gonio_fit.cli.main.run`)."""
    _leaving_fast[0] = on
    if not on:
        _kept.clear()


def keep_to_exit(*objects: Any) -> None:
    """Keep a command's big objects (a job's samples) alive to the end of a process that
    leaves through ``os._exit``: it never frees them one by one (0.05-0.1 s for 10,000
    samples, measured), and no collection walks them: every object there is now is
    frozen (the first collection after a job that paused the collector walked every
    object the job made, 0.04 s for 10,000 samples, measured). Elsewhere (a command
    called in-process) they are freed and collected as usual."""
    if _leaving_fast[0]:
        _kept.append(objects)
        gc.freeze()


def envelope(schema: str, version: int, **payload: Any) -> dict[str, Any]:
    """A versioned JSON document: ``{"schema": ..., "version": ..., **payload}``."""
    return {"schema": schema, "version": version, **payload}


def print_json(doc: Any) -> None:
    sys.stdout.write(json.dumps(doc, indent=2, sort_keys=True, allow_nan=False) + "\n")


def fail(message: str, code: ExitCode = ExitCode.BAD_INPUT) -> typer.Exit:
    """Print a one-line error on stderr and return the Exit to raise."""
    sys.stderr.write(f"gonio: error: {message}\n")
    return typer.Exit(int(code))


def stderr_is_terminal() -> bool:
    """Progress bars go to stderr, and only when it is a terminal."""
    return sys.stderr.isatty()


def plain_coercion(command) -> None:
    """Give ``command``'s parameters (and its subcommands') of plain types -- str, Path,
    lists of them, bool -- typer's own coercion without pydantic.

    typer 0.29 checks every value of every parameter but a bool flag through a pydantic
    ``TypeAdapter``, built when the command runs, whether the option was given or not:
    importing pydantic and building the adapters is about 0.17 s of each ``gonio fit``
    (measured), and no way of declaring a str or Path option avoids it (a bool flag's
    adapter is built too, for its value None when not given). For those types and
    values the adapters do no more than this: a str or bool stays as it is, and a Path
    is made and checked by typer's own path check. Anything else keeps typer's coercion
    (also where typer's internals are not the ones this was written for)."""
    try:
        from typer._coercion import RuntimeParam, build_runtime_param
        from typer._param_types import coerce_cli_path
    except ImportError:  # pragma: no cover - another typer: its own coercion
        return
    from pathlib import Path
    from typing import get_origin

    plain = {str: str, Path: Path, bool: bool, list[str]: str, list[Path]: Path}

    class Plain(RuntimeParam):
        def _coerce_value(self, value, param, ctx):
            many = get_origin(self.annotation) is list
            item = plain[self.annotation]
            values = (value if isinstance(value, (list, tuple)) else [value]) if many \
                else [value]
            if not all(isinstance(v, item) or (item is Path and isinstance(v, str))
                       for v in values):  # typer's own (a bool flag's "yes" from a variable)
                return build_runtime_param(param.type_descriptor)._coerce_value(
                    value, param, ctx)
            if item is Path:
                values = [coerce_cli_path(Path(v), self.parameter_info, path_type=Path,
                                          param=param, ctx=ctx) for v in values]
            return values if many else values[0]

    # --help too: made (and kept) on first use, from a context like the command's own.
    helper = command.get_help_option(command.context_class(command, **command.context_settings))
    for param in [*command.params, *([helper] if helper is not None else [])]:
        desc = getattr(param, "type_descriptor", None)
        info = getattr(desc, "parameter_info", None)
        if (getattr(param, "_runtime_param", True) is None and info is not None
                and desc.annotation in plain
                and desc.file_annotation is None and info.parser is None
                and info.path_type is None):
            param._runtime_param = Plain(parameter_info=info, annotation=desc.annotation)
    for sub in getattr(command, "commands", {}).values():
        plain_coercion(sub)
