"""Captions of corpus images, drawn from the image's random generator: one per object and one per image.

A region caption names one object with a name variant ("cube" or "block", "letter Q", "letter Q
shape" or "Q") and, for colourable kinds, mostly its colour, in one of a few attribute orders
("purple hexagon", "a hexagon that is purple"). The image caption lists the objects (alike ones
counted: "two red cubes") in one of the ``TEMPLATES``, or relates two objects by where they are.
A part captioned as a region of its own (a square outline's tip or corner, a two-tone stand's lighter
or darker side) gets one of ``PART_VARIANTS`` ("the tip of the outline", "the lighter brown side"); the
image caption names the whole objects only.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final

import numpy as np

from progport.pipeline.clip.concepts import CORNER, DARKER_SIDE, LIGHTER_SIDE, TIP, Kind

_REGION: Final = ("{c} {n}", "a {c} {n}", "the {c} {n}", "{n} that is {c}", "a {n} in {c}", "{c} colored {n}")
_REGION_WEIGHTS: Final = (0.3, 0.25, 0.15, 0.1, 0.1, 0.1)
_PLAIN: Final = ("{n}", "a {n}", "the {n}")
TEMPLATES: Final = (
    "a photo of {list}.",
    "a top view of {list}.",
    "an overhead photo of {list}.",
    "a bird's-eye view of {list}.",
    "{list}.",
    "{list} on a table.",
    "a picture of {list} on a plain background.",
    "a rendering of {list}.",
    "a close-up photo of {list}.",
    "there is {list}.",
    "{list}, seen from above.",
    "a cropped photo of {list}.",
    "a tabletop with {list}.",
    "a low resolution photo of {list}.",
    "an image containing {list}.",
    "a photo of {count} things: {list}.",
)
_PAIRS: Final = ("{a} next to {b}.", "{a} beside {b}.", "{a} and {b} on a table.", "{a} near {b}.")
_NUMBERS: Final = ("zero", "one", "two", "three", "four", "five", "six")
# A part's captions; "{c}" is its object's colour name (variants with it only for a coloured object;
# "the lighter {c} side" twice, as the benchmark's towers-of-hanoi says it).
PART_VARIANTS: Final[dict[str, tuple[str, ...]]] = {
    TIP: ("tip", "a tip", "the tip of the outline", "an end of the open square", "open corner", "the open end"),
    CORNER: ("corner", "a corner", "the corner of the square", "a square's corner", "the {c} corner"),
    LIGHTER_SIDE: (
        "lighter side", "the lighter side", "the lighter side of the stand", "the lighter {c} side",
        "the lighter {c} side", "the light end", "lighter",
    ),
    DARKER_SIDE: (
        "darker side", "the darker side", "the darker side of the stand", "the darker {c} side",
        "the darker {c} side", "the dark end", "darker",
    ),
}  # fmt: skip
_AN_LETTERS: Final = frozenset("AEFHILMNORSX8")
_SAME_PLURAL: Final = frozenset({"scissors"})


@dataclass(frozen=True)
class Placed:
    """An object as the caption sees it: kind, colour name (None: its own colours), centre (row, col)."""

    kind: Kind
    colour: str | None
    centre: tuple[float, float]


def article(phrase: str) -> str:
    """"a" or "an" for ``phrase`` ("an orange hexagon", "an E", "a unicorn toy")."""
    first = phrase.split()[0]
    if len(first) == 1 and (first.isupper() or first.isdigit()):
        return "an" if first in _AN_LETTERS else "a"
    return "an" if first[0].lower() in "aeio" else "a"


def with_article(phrase: str) -> str:
    return f"{article(phrase)} {phrase}"


def plural(name: str) -> str:
    """The plural of a name variant ("boxes", "letter Q shapes", "Qs", "scissors")."""
    last = name.split()[-1]
    if last in _SAME_PLURAL:
        return name
    if len(last) == 1:  # a bare letter or digit
        return f"{name}s"
    if last.endswith(("s", "x", "ch", "sh")):
        return f"{name}es"
    return f"{name}s"


def _variant(kind: Kind, rng: np.random.Generator) -> str:
    return kind.variants[int(rng.integers(len(kind.variants)))]


def region_caption(kind: Kind, colour: str | None, rng: np.random.Generator) -> str:
    """One object's caption: "purple hexagon", "a light violet letter Q", "the red and black flashlight"."""
    name = _variant(kind, rng)
    if colour is None or rng.random() < 0.15:  # an object's own colours, or a colourless name
        template = _PLAIN[int(rng.integers(len(_PLAIN)))]
    else:
        template = _REGION[int(rng.choice(len(_REGION), p=_REGION_WEIGHTS))]
    text = template.format(c=colour, n=name)
    if text.startswith("a "):  # "a orange ..." -> "an orange ..."
        text = with_article(text[2:])
    return text


def part_caption(part: str, colour: str | None, rng: np.random.Generator) -> str:
    """A part's caption: "the tip of the outline", "a square's corner", "the lighter brown side"."""
    variants = PART_VARIANTS[part]
    if colour is None:
        variants = tuple(v for v in variants if "{c}" not in v)
    return variants[int(rng.integers(len(variants)))].format(c=colour)


def _group_phrase(kind: Kind, colour: str | None, count: int, rng: np.random.Generator) -> str:
    """"two red cubes", "a purple hexagon", "the alarm clock"."""
    name = _variant(kind, rng)
    if count == 1:
        phrase = f"{colour} {name}" if colour is not None and rng.random() < 0.8 else name
        return with_article(phrase) if kind.colourable or rng.random() < 0.5 else f"the {phrase}"
    head = plural(name)
    return f"{_NUMBERS[count]} {colour} {head}" if colour is not None else f"{_NUMBERS[count]} {head}"


def _joined(parts: Sequence[str]) -> str:
    return parts[0] if len(parts) == 1 else f"{', '.join(parts[:-1])} and {parts[-1]}"


def _where(a: Placed, b: Placed) -> str:
    """How ``a`` lies from ``b`` in the picture, by the larger offset of their centres."""
    rows, cols = a.centre[0] - b.centre[0], a.centre[1] - b.centre[1]
    if abs(cols) >= abs(rows):
        return "to the left of" if cols < 0 else "to the right of"
    return "above" if rows < 0 else "below"


def image_caption(objects: Sequence[Placed], rng: np.random.Generator) -> str:
    """The whole image's caption (alike objects counted; two objects sometimes related by position)."""
    groups: dict[tuple[str, str | None], list[Placed]] = {}
    for placed in objects:
        groups.setdefault((placed.kind.name, placed.colour), []).append(placed)
    if len(objects) == 2 and len(groups) == 2 and rng.random() < 0.35:
        a, b = objects[int(rng.integers(2))], None
        b = objects[1] if a is objects[0] else objects[0]
        first = _group_phrase(a.kind, a.colour, 1, rng)
        second = _group_phrase(b.kind, b.colour, 1, rng)
        if rng.random() < 0.5:
            return f"{first} {_where(a, b)} {second}."
        return _PAIRS[int(rng.integers(len(_PAIRS)))].format(a=first, b=second)
    order = list(groups.values())
    order = [order[i] for i in rng.permutation(len(order))]
    listed = _joined([_group_phrase(g[0].kind, g[0].colour, len(g), rng) for g in order])
    template = TEMPLATES[int(rng.integers(len(TEMPLATES) - (len(objects) < 2)))]
    return template.format(list=listed, count=_NUMBERS[len(objects)])
