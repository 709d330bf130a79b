"""gonio-fit: fit, check and render goniochromatic paint colours.

Public API (everything else is importable but private by name or ``__all__``):

- :func:`fit`, :func:`fit_one`, :class:`FitResult`, :data:`STATUS_VALUES` -- the exact
  clamped-quadratic fit (:mod:`gonio_fit.fit`)
- :func:`evaluate`, :func:`control_to_coefficients`, :func:`coefficients_to_control`
  -- the curve and its control points (:mod:`gonio_fit.model`)

``import gonio_fit`` is light: it loads neither JAX nor Qt, moderngl or typer; the
names above load their modules on first use. It does not switch the process's JAX to
64-bit: the fit entry points run in float64 inside a scoped ``jax.enable_x64``
(:mod:`gonio_fit._x64`), so a caller's own JAX code keeps its default precision.

Compiled kernels are cached in the user cache directory (:mod:`gonio_fit._cache`);
``GONIO_FIT_CACHE=off`` turns every on-disk cache off, ``GONIO_FIT_CACHE=DIR`` moves it.
"""

from __future__ import annotations

import importlib
import sys
import types

from gonio_fit._lazy import lazy_attribute
from gonio_fit._version import __version__

__all__ = [
    "STATUS_VALUES",
    "FitResult",
    "__version__",
    "coefficients_to_control",
    "control_to_coefficients",
    "evaluate",
    "fit",
    "fit_one",
]

_LAZY = {
    "fit_one": "gonio_fit.fit",
    "FitResult": "gonio_fit.fit",
    "STATUS_VALUES": "gonio_fit.fit",
    "evaluate": "gonio_fit.model",
    "control_to_coefficients": "gonio_fit.model",
    "coefficients_to_control": "gonio_fit.model",
    # Importable for existing callers, not part of __all__.
    "data_points": "gonio_fit.model",
    "Coefficients": "gonio_fit.model",
    "ControlPoints": "gonio_fit.model",
}


def __getattr__(name: str):
    return lazy_attribute(globals(), _LAZY, name)


def __dir__():
    return sorted(set(globals()) | set(_LAZY) | {"fit"})


class _Package(types.ModuleType):
    """``gonio_fit.fit`` is the function, although a subpackage has the same name: the
    import system's binding of the subpackage is ignored (it stays in sys.modules)."""

    @property
    def fit(self):
        return sys.modules["gonio_fit.fit"].fit if "gonio_fit.fit" in sys.modules else (
            importlib.import_module("gonio_fit.fit").fit)

    @fit.setter
    def fit(self, value):
        pass


sys.modules[__name__].__class__ = _Package
