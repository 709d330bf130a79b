"""The one user cache directory of gonio-fit (compiled kernels, prefiltered environments).

``$GONIO_FIT_CACHE`` if set, else platformdirs' user cache directory for "gonio-fit"
(``$XDG_CACHE_HOME/gonio-fit``, by default ``~/.cache/gonio-fit`` on Linux). Set
``GONIO_FIT_CACHE=off`` to turn every on-disk cache off (:func:`cache_enabled`).
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["cache_dir", "cache_enabled", "stored_array"]

_OFF = ("off", "0", "none", "no", "false")


def cache_enabled() -> bool:
    """False when ``GONIO_FIT_CACHE`` is set to off/0/none/no/false."""
    return os.environ.get("GONIO_FIT_CACHE", "").strip().lower() not in _OFF


def cache_dir(*parts: str) -> Path:
    """The cache directory (or a sub-folder of it), created on demand."""
    root = os.environ.get("GONIO_FIT_CACHE", "").strip()
    if not root or root.lower() in _OFF:
        import platformdirs

        root = platformdirs.user_cache_dir("gonio-fit", appauthor=False)
    path = Path(root, *parts)
    path.mkdir(parents=True, exist_ok=True)
    return path


def stored_array(folder: tuple[str, ...], name: str, compute):
    """``compute()`` as a read-only numpy array, kept in ``cache_dir(*folder)/name.npy``.

    For values derived once from a slow library (whites, weight tables, names): a later
    process loads them in microseconds instead of importing that library. The folder
    names the library and its version, so an upgrade recomputes. Written atomically
    (several reader processes may fill the cache at once); an unreadable file is
    recomputed; with the cache off, every call computes."""
    import numpy as np

    if not cache_enabled():
        value = np.asarray(compute())
        value.setflags(write=False)
        return value
    path = cache_dir(*folder) / f"{name}.npy"
    try:
        value = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError):
        value = np.asarray(compute())
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        try:
            with open(tmp, "wb") as fh:
                np.save(fh, value, allow_pickle=False)
            os.replace(tmp, path)
        except OSError:  # a read-only or full cache: the value is still right
            tmp.unlink(missing_ok=True)
    value.setflags(write=False)
    return value
