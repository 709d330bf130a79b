"""Shared pieces of the command line: exit codes, JSON envelopes, error output."""

from __future__ import annotations

import enum
import json
import sys
from typing import Any

import typer

__all__ = ["ExitCode", "envelope", "fail", "print_json", "stderr_is_terminal"]


class ExitCode(enum.IntEnum):
    """Exit codes of every ``gonio`` command (documented in the README)."""

    OK = 0
    #: The command ran, and something it checks did not pass (a fit problem, a
    #: failed QC check).
    PROBLEMS = 1
    #: Bad input or usage: a file could not be read, a value is impossible.
    BAD_INPUT = 2
    INTERRUPTED = 130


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
