"""``python -m gonio_fit.cli``: the same as the ``gonio`` console script."""

from gonio_fit.cli.main import run

run()
