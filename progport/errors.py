"""Root of progport's error hierarchy: every user-facing failure is a ``ProgportError``.

The CLI catches ``ProgportError`` and prints its message on one line (exit code 2) instead of a
traceback, so each subclass must carry a message that says what was wrong and where.
"""

from __future__ import annotations


class ProgportError(Exception):
    """Base class of all errors progport raises for bad input or bad state."""


class ConfigError(ProgportError, ValueError):
    """A configuration value, option or name is invalid (also a ``ValueError``)."""


class UnknownNameError(ConfigError, KeyError):
    """A name (task, backend, concept) is not registered; the message lists the valid choices."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class DataError(ProgportError):
    """A file on disk is missing, truncated, corrupt or of an unsupported version."""
