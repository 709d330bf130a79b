"""Entry point of ``gonio``: finds the subcommand modules and wires them.

:func:`run` is the console script: whatever happens inside a command, the process
ends with one line on stderr and an exit code of :class:`ExitCode` -- bad input 2,
Ctrl-C 130, SIGTERM 143 -- never a traceback (``GONIO_FIT_TRACEBACK=1`` shows one
for an internal error).
"""

from __future__ import annotations

import os
import signal
import sys
from pathlib import Path


def _stop_while_starting(signum, frame) -> None:
    # Nothing can have been written yet: say so and leave without a traceback.
    name = signal.Signals(signum).name
    os.write(2, f"gonio: interrupted ({name}) while starting; no file was written\n".encode())
    os._exit(143 if signum == signal.SIGTERM else 130)


# As the console script (or python -m gonio_fit.cli), Ctrl-C while the imports below run
# must not print a traceback; run() installs the handlers that clean up on the way out.
_argv0 = Path(sys.argv[0]) if sys.argv and sys.argv[0] else Path()
_AS_SCRIPT = _argv0.name == "gonio" or (_argv0.name == "__main__.py"
                                        and _argv0.parent.name == "cli")
if _AS_SCRIPT:
    for _signal in (signal.SIGINT, signal.SIGTERM):
        signal.signal(_signal, _stop_while_starting)

import importlib  # noqa: E402
import pkgutil  # noqa: E402
import threading  # noqa: E402

import typer  # noqa: E402
from gonio_fit.cli import _common  # noqa: E402
from gonio_fit.cli._common import (  # noqa: E402
    ExitCode,
    Terminated,
    install_signal_handlers,
    plain_coercion,
)

from gonio_fit._version import __version__  # noqa: E402

try:  # typer >= 0.20 carries its own click; older ones use click's
    from typer._click import exceptions as _click  # noqa: E402
except ImportError:  # pragma: no cover - an older typer, built on the click it depends on
    import typer.core  # noqa: E402

    _click = typer.core.click.exceptions
#: click >= 8.2 raises this for a command given no arguments that shows its help instead
_NO_ARGS_IS_HELP = getattr(_click, "NoArgsIsHelpError", ())

def _version(value: bool) -> None:
    if value:
        typer.echo(f"gonio-fit {__version__}")
        raise typer.Exit(0)


def _root(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print the version and exit."
    ),
) -> None:
    """Fit, check and render goniochromatic (metallic, pearlescent, colour-shifting) paints."""


def subcommand_modules() -> list[str]:
    """Names of the modules that add subcommands (``gonio_fit.cli.<name>``)."""
    from gonio_fit import cli

    return sorted(info.name for info in pkgutil.iter_modules(cli.__path__)
                  if not (info.name.startswith(("_", "bench_")) or info.name == "main"))


def build_app(only: str | None = None) -> typer.Typer:
    """The ``gonio`` app with every subcommand, or with subcommand module ``only``: a
    command's process imports its own module, not the other commands' (and typer
    builds only its parameters; measured with ``gonio bench latency``)."""
    app = typer.Typer(
        name="gonio",
        help="Fit, check and render goniochromatic (metallic, pearlescent, colour-shifting) "
        "paints.",
        no_args_is_help=True,
        add_completion=False,
        pretty_exceptions_enable=False,
        # click's plain help: typer's rich help imports rich's markdown, syntax and
        # traceback modules, 40 % of `gonio --help`'s CPU time (measured side by side).
        rich_markup_mode=None,
    )
    app.callback()(_root)
    for name in [only] if only is not None else subcommand_modules():
        importlib.import_module(f"gonio_fit.cli.{name}").register(app)
    return app


def __getattr__(name: str):
    if name == "app":  # the whole app, for callers that import it (tests, CliRunner)
        globals()["app"] = value = build_app()
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _app_for(argv: list[str]) -> typer.Typer:
    """The app a command line needs: its subcommand's alone when the first argument
    names one (``gonio fit ...``), else all (``gonio``, ``--help``, a typo)."""
    if argv and argv[0] in subcommand_modules():
        return build_app(argv[0])
    return build_app()


def _say(message: str) -> None:
    sys.stderr.write(f"gonio: {message}\n")
    sys.stderr.flush()


def _left_behind() -> str:
    from gonio_fit.io.atomic import completed

    done = completed()
    if not done:
        return "no file was written"
    names = ", ".join(str(p) for p in done[:5]) + (f" and {len(done) - 5} more"
                                                  if len(done) > 5 else "")
    return f"complete files written before it: {names}; nothing half-written"


def _main() -> int:
    from gonio_fit.io import atomic
    from gonio_fit.io.errors import InputError

    install_signal_handlers()
    try:
        try:
            # Not standalone: usage errors come here as exceptions, to be said in one line.
            command = typer.main.get_command(_app_for(sys.argv[1:]))
            plain_coercion(command)  # no pydantic for plain options (see there)
            result = command(prog_name="gonio", standalone_mode=False)
            code = result if isinstance(result, int) else int(ExitCode.OK)
        except _NO_ARGS_IS_HELP as exc:  # `gonio fit` alone: its help
            exc.show()
            code = int(ExitCode.BAD_INPUT)
        except _click.UsageError as exc:  # bad option, missing argument ...
            path = exc.ctx.command_path if exc.ctx is not None else "gonio"
            message = " ".join(exc.format_message().split())
            _say(f"error: {message} (see '{path} --help')")
            code = int(ExitCode.BAD_INPUT)
        except typer.Abort:  # click's word for an interrupted prompt or read
            code = int(ExitCode.INTERRUPTED)
        except _click.ClickException as exc:
            _say(f"error: {' '.join(exc.format_message().split())}")
            code = exc.exit_code
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        except InputError as exc:
            _say(f"error: {exc}")
            code = int(ExitCode.BAD_INPUT)
        except OSError as exc:
            where = exc.filename or "<output>"
            _say(f"error: {where}: {exc.strerror or exc}")
            code = int(ExitCode.BAD_INPUT)
        except (KeyboardInterrupt, Terminated):
            code = 0  # decided below from the recorded signal
        except Exception as exc:  # a bug: one line, the traceback only on request
            if os.environ.get("GONIO_FIT_TRACEBACK"):
                raise
            _say(f"internal error: {type(exc).__name__}: {str(exc)[:300]} (please report; "
                 "GONIO_FIT_TRACEBACK=1 shows the traceback)")
            code = int(ExitCode.INTERNAL_ERROR)
        # Ctrl-C is honoured even where JAX swallowed the KeyboardInterrupt.
        signal_name = atomic.interrupted()
        if signal_name is not None or code == int(ExitCode.INTERRUPTED):
            signal_name = signal_name or "SIGINT"
            _say(f"interrupted ({signal_name}); {_left_behind()}")
            code = int(ExitCode.TERMINATED if signal_name == "SIGTERM"
                       else ExitCode.INTERRUPTED)
    except (KeyboardInterrupt, Terminated):  # a second signal while reporting the first
        code = int(ExitCode.INTERRUPTED)
    return code


def run() -> None:
    """Console-script entry (``gonio``; also ``python -m gonio_fit.cli``).

    As the process's entry point it leaves without tearing itself down where nothing
    else runs: the exit handlers run and the output is flushed, then ``os._exit``.
    Freeing a big job's objects and every module one by one took 0.15-0.2 s of a
    10,000-sample ``gonio fit`` (measured); threads other than the kernel's idle pool get
    the normal exit, and so does a caller that runs commands in its own process."""
    _common.leave_fast(_AS_SCRIPT)
    code = _main()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    me = threading.current_thread()
    if _AS_SCRIPT and all(t is me or t.daemon or t.name.startswith("gonio-fit")
           for t in threading.enumerate()):
        import atexit

        atexit._run_exitfuncs()
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):
                pass
        os._exit(code)
    _common.leave_fast(False)
    raise SystemExit(code)
