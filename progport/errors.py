"""Root of progport's error hierarchy: every user-facing failure is a ``ProgportError``.

The CLI catches ``ProgportError`` and prints its message on one line (exit code 2) instead of a
traceback, so each subclass must carry a message that says what was wrong and where.
"""

from __future__ import annotations

from pathlib import Path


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


class DivergedError(ProgportError):
    """Training reached a non-finite loss: it stops there, and the last checkpoint written stays as it was."""

    @classmethod
    def at(cls, loss: float, iteration: int, kept: Path) -> DivergedError:
        """The error of a ``loss`` (NaN or infinite) at ``iteration``; ``kept``: the last good checkpoint."""
        where = (
            f"{kept} keeps the last finite state"
            if kept.is_file()
            else "no checkpoint was written before it"
        )
        return cls(
            f"training diverged: the loss is {loss} at iteration {iteration} (a learning rate, loss weight "
            f"or input scale too large?); stopped, {where}"
        )
