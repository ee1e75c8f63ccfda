"""The household-object registry: name -> ``ObjectSpec`` (size, mass, colour words, concepts, builder).

Builders register with ``@household_object(name, size=..., mass=...)``; the spec is cheap (no mesh is
built until ``object_urdf`` asks for it), so tasks can plan layouts from ``size`` alone.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Final

from progport.core.vocabulary import COLORS
from progport.registry import Registry
from progport.tasks.assets.objects.parts import Part

Builder = Callable[[], tuple[Part, ...]]

# Words that name a colour when they occur in an object name ("black fedora", "silver tape").
COLOR_WORDS: Final = frozenset(COLORS) | {"black", "silver", "grey", "golden"}


def name_concepts(name: str) -> frozenset[str]:
    """Concepts of an object called ``name``: its lower-case words and the words joined by ``_``."""
    words = name.lower().split()
    return frozenset(words) | {"_".join(words)}


def name_color(name: str) -> str | None:
    """The benchmark colour an object's name starts with ("red cup" -> "red"; "black fedora" -> None)."""
    first = name.lower().split()[0]
    return first if first in COLORS else None


@dataclass(frozen=True)
class ObjectSpec:
    """A household object: its instruction name, natural bounding box (x, y, z metres), mass (kg) and builder.

    ``size`` is the box the built mesh spans in its resting pose (length along x); ``concepts`` are the
    words that describe it as the parser's programs name them (its name words, lower-case, and the
    name joined by ``_``); ``colors`` are the colour words in the name, in order.
    """

    name: str
    size: tuple[float, float, float]
    mass: float
    build: Builder

    @property
    def words(self) -> tuple[str, ...]:
        return tuple(self.name.lower().split())

    @property
    def concepts(self) -> frozenset[str]:
        return name_concepts(self.name)

    @property
    def colors(self) -> tuple[str, ...]:
        return tuple(w for w in self.words if w in COLOR_WORDS)

    @property
    def color(self) -> str | None:
        """``ObjectInfo.color``: the vocabulary colour the name starts with ("red cup" -> "red"), else None."""
        return name_color(self.name)


HOUSEHOLD_OBJECTS: Registry[ObjectSpec] = Registry("household object")


def household_object(
    name: str, *, size: tuple[float, float, float], mass: float
) -> Callable[[Builder], Builder]:
    """Decorator: register the decorated builder as the household object ``name``."""

    def register(build: Builder) -> Builder:
        HOUSEHOLD_OBJECTS.add(name, ObjectSpec(name=name, size=size, mass=mass, build=build))
        return build

    return register
