"""The one user cache directory of gonio-fit (compiled kernels, prefiltered environments).

``$GONIO_FIT_CACHE`` if set, else platformdirs' user cache directory for "gonio-fit"
(``$XDG_CACHE_HOME/gonio-fit``, by default ``~/.cache/gonio-fit`` on Linux). Set
``GONIO_FIT_CACHE=off`` to turn every on-disk cache off (:func:`cache_enabled`).
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["cache_dir", "cache_enabled"]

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
