"""Compiled fit kernels: one per (kernel, argument shapes), loaded instead of traced.

Tracing the tiled exact kernel costs about a second; a new process (or a new angle
count bucket, see :func:`gonio_fit.fit._angle_bucket`) would pay it again. Each traced
kernel is therefore exported with :mod:`jax.export` and its serialized form kept in the
user cache directory (``cache_dir("kernels")``); a later process deserializes it (no
tracing) and XLA's compilation comes from JAX's persistent compilation cache in the same
directory. The file name includes a digest of the kernel's source files and the JAX
version, so a changed kernel is never loaded stale. ``GONIO_FIT_CACHE=off`` turns both
caches off (the kernels are then traced and compiled in-process, as plain ``jax.jit``).
"""

from __future__ import annotations

import functools
import hashlib
import os
import tempfile
import threading
from pathlib import Path

__all__ = ["call"]

_LOADED: dict = {}
_LOCK = threading.Lock()
_SOURCES = ("_exact.py", "_roots.py", "../model.py", "_kernels.py")


@functools.cache
def _source_digest() -> str:
    import jax

    h = hashlib.sha256(jax.__version__.encode())
    here = Path(__file__).parent
    for name in _SOURCES:
        h.update((here / name).read_bytes())
    return h.hexdigest()[:16]


def call(name: str, kernel, *args):
    """``kernel(*args)`` through the loaded (or exported and saved) compiled kernel."""
    key = (name, tuple((a.shape, a.dtype.str) for a in args))
    fn = _LOADED.get(key)
    if fn is None:
        with _LOCK:
            fn = _LOADED.get(key)
            if fn is None:
                fn = _load(name, kernel, args, key)
                _LOADED[key] = fn
    return fn(*args)


def _load(name, kernel, args, key):
    from gonio_fit._cache import cache_dir, cache_enabled

    if not cache_enabled():
        return kernel
    import jax
    from jax import export

    digest = hashlib.sha256(repr((key, _source_digest())).encode()).hexdigest()[:24]
    try:
        path = cache_dir("kernels") / f"{name}-{digest}.jax"
    except OSError:
        return kernel
    if path.is_file():
        try:
            return jax.jit(export.deserialize(bytearray(path.read_bytes())).call)
        except Exception:  # noqa: BLE001 - a corrupt or foreign file: export it afresh
            pass
    try:
        exported = export.export(kernel)(
            *(jax.ShapeDtypeStruct(a.shape, a.dtype) for a in args)
        )
        blob = exported.serialize()
    except Exception:  # noqa: BLE001 - not exportable here: run the jitted kernel
        return kernel
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".kernel-", suffix=".tmp")
        with os.fdopen(fd, "wb") as f:
            f.write(blob)
        os.replace(tmp, path)
    except OSError:
        pass
    return jax.jit(exported.call)
