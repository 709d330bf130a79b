"""float64 for fitting, scoped: JAX's 64-bit mode only inside gonio-fit's own calls.

Importing gonio_fit does not switch the user's whole JAX process to 64-bit. The core
wraps each entry point that runs JAX in :func:`x64` (JAX's ``jax.enable_x64``
context manager, which is thread-local), so its traced kernels see float64 and the
caller's own JAX code keeps its default.
"""

from __future__ import annotations

import functools

__all__ = ["uses_x64", "x64"]


def x64():
    """A context manager: JAX 64-bit mode on inside the ``with`` block."""
    import jax

    return jax.enable_x64(True)


def uses_x64(fn):
    """Decorator: run ``fn`` with JAX 64-bit mode on."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with x64():
            return fn(*args, **kwargs)

    return wrapper
