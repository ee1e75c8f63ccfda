"""Errors of the DSL: program text that does not parse, and programs that do not type-check."""

from __future__ import annotations

from progport.errors import ProgportError


class DslSyntaxError(ProgportError, ValueError):
    """Program text is malformed; the message gives line:column and the line with a caret."""

    def __init__(self, message: str, line: int = 0, column: int = 0) -> None:
        super().__init__(message)
        self.line = line
        self.column = column


class DslTypeError(ProgportError, TypeError):
    """A program node has the wrong arity or argument types; ``path`` names the offending node."""

    def __init__(self, message: str, path: str = "") -> None:
        super().__init__(message)
        self.path = path


class ProgramFormatError(ProgportError, ValueError):
    """A JSON program does not follow the NODE format; the message gives the JSON path."""
