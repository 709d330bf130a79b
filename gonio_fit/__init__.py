"""gonio-fit: fit, check and render goniochromatic paint colours.

Public API
----------
- :func:`fit`, :func:`fit_one`, :class:`FitResult` -- the exact clamped-quadratic fit
- :mod:`gonio_fit.model` -- the curve in its three forms (coefficients, control
  points, data points)

Importing gonio_fit switches JAX to 64-bit floats (fits are done in float64).
It loads neither Qt, moderngl nor typer.
"""

import jax as _jax

_jax.config.update("jax_enable_x64", True)

from gonio_fit._version import __version__ as __version__  # noqa: E402
from gonio_fit.fit import STATUS_VALUES as STATUS_VALUES  # noqa: E402
from gonio_fit.fit import FitResult as FitResult  # noqa: E402
from gonio_fit.fit import fit as fit  # noqa: E402
from gonio_fit.fit import fit_one as fit_one  # noqa: E402
from gonio_fit.model import Coefficients as Coefficients  # noqa: E402
from gonio_fit.model import ControlPoints as ControlPoints  # noqa: E402
from gonio_fit.model import coefficients_to_control as coefficients_to_control  # noqa: E402
from gonio_fit.model import control_to_coefficients as control_to_coefficients  # noqa: E402
from gonio_fit.model import evaluate as evaluate  # noqa: E402
from gonio_fit.model import sample as sample  # noqa: E402
