"""Atomic file output: write to a hidden temporary file in the same folder, then rename.

A failed or interrupted run never leaves a partial file behind; an existing file
is replaced only by a complete new one (``os.replace`` is atomic on POSIX and
Windows within one filesystem).

Temporary files are named ``.<target name>.gonio-tmp-<pid>-<random><suffix>`` and
are removed on every exit path Python sees: an exception (a signal handler that
raises, as the command line installs for SIGINT and SIGTERM, included) and interpreter
exit (:mod:`atexit`). A process killed outright (SIGKILL, power loss) cannot clean
up; the next write into the same folder sweeps temporary files whose process is gone.

The command line records a Ctrl-C or SIGTERM with :func:`note_interrupt` before
raising. JAX can swallow the resulting exception inside a callback, so a write that
would complete after an interrupt is refused (:func:`raise_if_interrupted`): a file
is never committed once the user asked the run to stop.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import re
import signal
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

__all__ = [
    "TEMP_MARK",
    "atomic_path",
    "completed",
    "interrupted",
    "note_interrupt",
    "raise_if_interrupted",
    "sweep_stale",
    "write_bytes",
    "write_text",
]

TEMP_MARK = ".gonio-tmp-"
_TEMP_NAME = re.compile(r"^\..*\.gonio-tmp-(\d+)-[^/]*$")
#: Test hook: seconds to wait between writing a temporary file and renaming it.
SLOW_WRITE_ENV = "GONIO_FIT_TEST_SLOW_WRITE"

_live: set[Path] = set()
_completed: list[Path] = []
_swept: set[Path] = set()
_interrupts: list[str] = []


def note_interrupt(signal_name: str) -> None:
    """Record that the run was asked to stop (called from a signal handler)."""
    _interrupts.append(signal_name)


def interrupted() -> str | None:
    """The first signal recorded by :func:`note_interrupt`, or None."""
    return _interrupts[0] if _interrupts else None


def raise_if_interrupted() -> None:
    """Raise KeyboardInterrupt if the run was interrupted (even if JAX swallowed it)."""
    if _interrupts:
        raise KeyboardInterrupt


def completed() -> list[Path]:
    """The files this process has committed, in order."""
    return list(_completed)


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    return True


def sweep_stale(folder: str | os.PathLike) -> list[Path]:
    """Remove temporary files left in ``folder`` by processes that no longer run."""
    removed = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    for entry in entries:
        match = _TEMP_NAME.match(entry.name)
        if match and not _pid_alive(int(match.group(1))):
            with contextlib.suppress(OSError):
                os.unlink(entry.path)
                removed.append(Path(entry.path))
    return removed


def _cleanup_live() -> None:
    for tmp in list(_live):
        with contextlib.suppress(OSError):
            tmp.unlink()
        _live.discard(tmp)


atexit.register(_cleanup_live)

_SIGNALS = {getattr(signal, name) for name in ("SIGINT", "SIGTERM") if hasattr(signal, name)}


@contextlib.contextmanager
def _signals_deferred() -> Iterator[None]:
    """Hold SIGINT/SIGTERM while a temporary file is created and registered, so no
    handler can run between the two (which left 0-byte files behind)."""
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path`` (same suffix); rename it on success.

    For writers that need a file name (matplotlib, OpenImageIO). On an exception
    the temporary file is removed and ``path`` is untouched.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    folder = target.parent.resolve()
    if folder not in _swept:
        _swept.add(folder)
        sweep_stale(folder)
    with _signals_deferred():
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}{TEMP_MARK}{os.getpid()}-",
                                   suffix=target.suffix, dir=target.parent)
        tmp_path = Path(tmp)
        _live.add(tmp_path)
        os.close(fd)
    try:
        # mkstemp creates the file 0600; give the result the mode a plain open() would.
        os.chmod(tmp_path, 0o666 & ~_umask())
        yield tmp_path
        delay = os.environ.get(SLOW_WRITE_ENV)
        if delay:
            time.sleep(float(delay))
        raise_if_interrupted()
        os.replace(tmp_path, target)
        _live.discard(tmp_path)
        _completed.append(target)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp_path.unlink()
        _live.discard(tmp_path)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_bytes(path: str | os.PathLike, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def write_text(path: str | os.PathLike, text: str) -> None:
    write_bytes(path, text.encode("utf-8"))
