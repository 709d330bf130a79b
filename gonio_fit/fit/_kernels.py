"""Compiled fit kernels: one per (kernel, argument shapes), loaded instead of traced.

The kernels are the generic ones of :mod:`gonio_fit.fit._exact`, traced with JAX
arrays and streamed over tiles of the batch (:func:`_tiled`); this module is the only
part of the fit that imports JAX, and only when a batch is large enough to need it.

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

# The kernel's intermediates are (candidates, points, batch) arrays; XLA on CPU
# materialises many of them, so a large batch is streamed through the cache in
# tiles of this many curves (measured 3-5x faster than one pass over 16k curves).
TILE = 32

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


def _tiled(kernel, batch_axes: tuple[int | None, ...]):
    """Run ``kernel`` over tiles of TILE curves of the batch (last) axis with lax.map.

    ``batch_axes[i]`` is None for an argument shared by the whole batch."""
    import jax
    import jax.numpy as jnp

    def run(*args):
        nb = max(a.shape[-1] for a, ax in zip(args, batch_axes, strict=True) if ax is not None)
        if nb <= TILE or nb % TILE:
            return kernel(*args)
        split = []
        for a, ax in zip(args, batch_axes, strict=True):
            if ax is None or a.shape[-1] == 1:
                split.append(None)
            else:
                split.append(jnp.moveaxis(a.reshape(*a.shape[:-1], nb // TILE, TILE), -2, 0))
        tiled_args = [s for s in split if s is not None]

        def one(parts):
            it = iter(parts)
            full = [a if s is None else next(it) for a, s in zip(args, split, strict=True)]
            return kernel(*full)

        outs = jax.lax.map(one, tiled_args)
        return tuple(jnp.moveaxis(o, 0, -2).reshape(*o.shape[1:-1], nb) for o in outs)

    return jax.jit(run)


@functools.cache
def _jitted(name: str):
    """The jitted, tiled kernel ``name`` ("per_channel" or "shared")."""
    from gonio_fit.fit import _exact

    if name == "per_channel":
        return _tiled(_exact.fit_per_channel, (0, 0, 0, 0, None))
    return _tiled(_exact.fit_shared, (0, 0, 0, 0, 0, None))


def call(name: str, *args):
    """The kernel ``name`` on ``args`` (numpy arrays) through the loaded (or exported and
    saved) compiled kernel, in JAX's 64-bit mode (scoped: thread-local, the caller's
    own JAX precision is left alone)."""
    from gonio_fit._x64 import x64

    key = (name, tuple((a.shape, a.dtype.str) for a in args))
    with x64():
        fn = _LOADED.get(key)
        if fn is None:
            with _LOCK:
                fn = _LOADED.get(key)
                if fn is None:
                    _compilation_cache()
                    fn = _load(name, _jitted(name), args, key)
                    _LOADED[key] = fn
        return fn(*args)


@functools.cache
def _compilation_cache() -> None:
    """Turn JAX's persistent compilation cache on in gonio-fit's cache directory (once),
    unless the caller chose a directory already."""
    import jax

    from gonio_fit._cache import cache_dir, cache_enabled

    if not cache_enabled() or os.environ.get("JAX_COMPILATION_CACHE_DIR"):
        return
    if jax.config.jax_compilation_cache_dir:
        return
    try:
        directory = cache_dir("jax", f"jax-{jax.__version__}")
    except OSError:
        return
    jax.config.update("jax_compilation_cache_dir", str(directory))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)


def _load(name, jitted, args, key):
    from gonio_fit._cache import cache_dir, cache_enabled

    if not cache_enabled():
        return jitted
    import jax
    from jax import export

    digest = hashlib.sha256(repr((key, _source_digest())).encode()).hexdigest()[:24]
    try:
        path = cache_dir("kernels") / f"{name}-{digest}.jax"
    except OSError:
        return jitted
    if path.is_file():
        try:
            return jax.jit(export.deserialize(bytearray(path.read_bytes())).call)
        except Exception:  # noqa: BLE001 - a corrupt or foreign file: export it afresh
            pass
    try:
        exported = export.export(jitted)(
            *(jax.ShapeDtypeStruct(a.shape, a.dtype) for a in args)
        )
        blob = exported.serialize()
    except Exception:  # noqa: BLE001 - not exportable here: run the jitted kernel
        return jitted
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".kernel-", suffix=".tmp")
        with os.fdopen(fd, "wb") as f:
            f.write(blob)
        os.replace(tmp, path)
    except OSError:
        pass
    return jax.jit(exported.call)
