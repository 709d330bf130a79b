"""The ``gonio`` command line (typer).

One module per subcommand; :mod:`gonio_fit.cli.main` only wires them. A module
``gonio_fit.cli.<name>`` that defines ``register(app)`` adds its command(s);
modules starting with ``_`` and ``bench_*`` (registered by ``bench``) are skipped.
Heavy imports (Qt, moderngl, matplotlib) happen inside the command functions, so
``gonio --help`` stays fast.
"""
