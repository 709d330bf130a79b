"""``python -m gonio_fit.cli``: the same as the ``gonio`` console script."""

from gonio_fit.cli.main import run

if __name__ == "__main__":  # not when a spawned worker process imports it
    run()
