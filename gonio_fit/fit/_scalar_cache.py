"""Whether fit_one's compiled path (:mod:`._scalar`) is in numba's cache, and filling
it in a separate process, without importing numba here.

numba keeps a function's machine code in :func:`numba_cache_dir`,
valid while the source file keeps its modification time and size. A marker file named
after those (of the kernel's files: ``_scalar`` bakes constants of the others in), the
Python version and numba's says the cache was filled; without it a child process
``python -m gonio_fit.fit._scalar_cache`` compiles and writes it, at the lowest CPU
priority (10-20 s of Python that would otherwise hold the caller's GIL: the viewer's UI
thread would stall).
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

from gonio_fit._cache import cache_dir, cache_enabled

__all__ = ["compiled_elsewhere", "numba_cache_dir"]

_SOURCES = ("_scalar.py", "_exact.py", "_roots.py", "../model.py")
_COMPILE_TIMEOUT_S = 600


def numba_cache_dir() -> Path:
    """Where numba keeps the machine code, and the marker with it: ``NUMBA_CACHE_DIR``
    if the user set it, else ``cache_dir("numba")``."""
    own = os.environ.get("NUMBA_CACHE_DIR")
    return Path(own) if own else cache_dir("numba")


def _marker() -> Path | None:
    from importlib import metadata

    try:
        numba_version = metadata.version("numba")
        here = Path(__file__).parent
        stamps = [(name, os.stat(here / name).st_mtime_ns, os.stat(here / name).st_size)
                  for name in _SOURCES]
        folder = numba_cache_dir()
    except (metadata.PackageNotFoundError, OSError):
        return None
    key = repr((stamps, sys.version, numba_version)).encode()
    return folder / f"fit_one-{hashlib.sha256(key).hexdigest()[:20]}.ready"


def compiled_elsewhere() -> bool:
    """True when the cache holds the compiled path (filled now in a child process if
    it did not) or the cache is off (the caller then compiles in-process); False when
    numba is missing or the child failed."""
    if not cache_enabled():
        return True
    marker = _marker()
    if marker is None:
        return False
    if marker.is_file():
        return True
    try:
        done = subprocess.run([sys.executable, "-m", "gonio_fit.fit._scalar_cache"],
                              stdin=subprocess.DEVNULL, capture_output=True,
                              timeout=_COMPILE_TIMEOUT_S)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return done.returncode == 0 and marker.is_file()


def _fill() -> None:
    # At the lowest priority: the caller (the viewer's UI, the render process) goes
    # first on the cores; an orphaned child (its viewer closed) still fills the cache
    # for the next launch.
    try:
        os.nice(19)
    except (AttributeError, OSError):
        pass
    from gonio_fit.fit import _scalar

    _scalar.warm()
    marker = _marker()
    if marker is not None:
        marker.touch()


if __name__ == "__main__":
    _fill()
