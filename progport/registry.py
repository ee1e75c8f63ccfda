"""A name -> factory registry filled by decorators and by ``importlib.metadata`` entry points.

Built-in backends and tasks register exactly as third-party plugins do, so choosing one is a lookup,
never an if/elif chain. Entry points are imported lazily, only when their name is asked for (torch stays unimported
until a neural backend is chosen).
"""

from __future__ import annotations

import difflib
import types
from collections.abc import Callable, Iterator
from importlib import metadata
from typing import Generic, TypeVar

from progport.errors import ConfigError, UnknownNameError

T = TypeVar("T")


class Registry(Generic[T]):
    """Maps names to objects of one kind (``kind`` names it in messages, ``group`` is the entry-point group)."""

    def __init__(self, kind: str, group: str | None = None) -> None:
        self.kind = kind
        self.group = group
        self._items: dict[str, T] = {}

    def register(self, name: str) -> Callable[[T], T]:
        """Decorator: register the decorated object under ``name`` (duplicates are an error)."""

        def decorate(obj: T) -> T:
            self.add(name, obj)
            return obj

        return decorate

    def add(self, name: str, obj: T) -> None:
        if name in self._items and self._items[name] is not obj:
            raise ConfigError(f"{self.kind} {name!r} is registered twice")
        self._items[name] = obj

    def _entry_points(self) -> dict[str, metadata.EntryPoint]:
        if self.group is None:
            return {}
        return {ep.name: ep for ep in metadata.entry_points(group=self.group)}

    def _load(self, name: str) -> None:
        """Import the entry point called ``name``; a module entry point registers itself on import."""
        ep = self._entry_points().get(name)
        if ep is None:
            return
        loaded = ep.load()
        if name not in self._items and not isinstance(loaded, types.ModuleType):
            self._items[name] = loaded

    def get(self, name: str) -> T:
        """Return the object registered as ``name``; unknown names raise with the valid choices."""
        if name not in self._items:
            self._load(name)
        try:
            return self._items[name]
        except KeyError:
            raise UnknownNameError(self.unknown_message(name)) from None

    def unknown_message(self, name: str) -> str:
        choices = self.names()
        close = difflib.get_close_matches(name, choices, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        return f"unknown {self.kind} {name!r}{hint} (valid: {', '.join(choices) or 'none'})"

    def names(self) -> list[str]:
        """Registered names plus those of not-yet-loaded entry points (nothing is imported)."""
        return sorted(set(self._items) | set(self._entry_points()))

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and name in self.names()

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())
