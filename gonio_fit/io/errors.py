"""Errors for bad input: they name the file and the place in it.

Readers raise :class:`InputError`; the command line prints ``str(error)`` as one
line and exits with code 2 (no traceback).
"""

from __future__ import annotations

__all__ = ["InputError"]


class InputError(ValueError):
    """Bad input data, located as ``file:line:column`` (or ``file[sheet!cell]``, or a key).

    ``line`` and ``column`` are 1-based; ``where`` is a free-form location
    (a sheet cell such as ``"Color Data!D7"`` or a JSON key such as
    ``"samples[2].channels.L"``) used when line/column do not apply.
    """

    def __init__(
        self,
        message: str,
        *,
        file: str | None = None,
        line: int | None = None,
        column: int | None = None,
        where: str | None = None,
    ):
        self.message = message
        self.file = file
        self.line = line
        self.column = column
        self.where = where
        super().__init__(str(self))

    def __str__(self) -> str:
        place = self.file or "<input>"
        if self.line is not None:
            place += f":{self.line}"
            if self.column is not None:
                place += f":{self.column}"
        if self.where:
            place += f" [{self.where}]"
        return f"{place}: {self.message}"
