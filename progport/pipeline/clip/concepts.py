"""The corpus's concept inventory: colour names with values and object kinds with their name variants.

Wider than the benchmark's: every benchmark colour plus the XKCD colour survey's 949 names (as
matplotlib ships them), the 12 geometric kit shapes (the "ring" also as flat disks with a hole, the
"square" also as outlines), the letters A-Z and digits 0-9, simple colourable primitives (block,
bowl, box, cylinder, rope, peg stand), a hole of every kit shape ("star hole": a board's cut-out) and
every household object. ``inventory(exclude_split="test")`` leaves out every concept unseen in the
benchmark's train split (the control corpus): test-only colours and every XKCD name with a word
starting with one of them, test-only shapes (their letters and their holes), and the test objects.
"""

from __future__ import annotations

import re
import string
from dataclasses import dataclass
from typing import Final, Literal

from progport.core import vocabulary

Family = Literal["shape", "letter", "digit", "primitive", "hole", "object"]
RGB = tuple[int, int, int]

GEOMETRIC_SHAPES: Final = tuple(s for s in vocabulary.SHAPES if not s.startswith("letter "))
PRIMITIVES: Final = ("block", "bowl", "box", "cylinder", "rope", "stand")
_VARIANTS: Final[dict[str, tuple[str, ...]]] = {
    "block": ("block", "cube"),
    "box": ("box", "container"),
    "bowl": ("bowl",),
    "cylinder": ("cylinder",),
    "rope": ("rope",),
    "stand": ("stand", "peg stand"),
}
# Kit shapes whose word also names a structure of the benchmark: a towers-of-hanoi ring, a zone.
_SHAPE_VARIANTS: Final[dict[str, tuple[str, ...]]] = {"ring": ("disk",), "square": ("zone",)}
# A rope is long and thin and a hole a part of its board: drawn as small as a block, the beads and
# the hole vanish (pixels across at 96 x 96; see compose).
_SIZES: Final[dict[str, tuple[float, float]]] = {"rope": (24.0, 64.0), "square": (16.0, 56.0)}
HOLE_SIZE: Final = (16.0, 48.0)
# Parts of a model captioned as regions of their own (carved out of their object's mask, see compose):
# the tips (the open side's ends) and corners of square outlines, the halves of a two-tone stand.
TIP: Final = "tip"
CORNER: Final = "corner"
LIGHTER_SIDE: Final = "lighter side"
DARKER_SIDE: Final = "darker side"
PARTS: Final = (TIP, CORNER, LIGHTER_SIDE, DARKER_SIDE)
# The words true of every part of a kind besides its own name: "side" of either half of a stand, and
# "lighter" or "darker" alone, which the benchmark's programs ground on their own
# (filter(filter(filter(scene(), side), brown), lighter)).
PART_CATEGORIES: Final[dict[str, tuple[str, ...]]] = {
    TIP: (), CORNER: (), LIGHTER_SIDE: ("side", "lighter"), DARKER_SIDE: ("side", "darker")
}  # fmt: skip
HOLE_SHARE: Final = 4.0  # the hole kinds together are drawn as often as four other kinds
# The kinds with named parts are drawn this much more often than others: a part is a few pixels of
# one model of its kind (1 image in 30 held one at weight 1, a tip 1 in 700), too rare to be learnt.
PART_KIND_WEIGHT: Final = 4.0
_PART_KINDS: Final = ("square", "stand")
_WORD: Final = re.compile(r"[a-z]+")
# XKCD survey names left out of captions a model learns from (crude words; the colours stay as others).
CRUDE_WORDS: Final = frozenset({"shit", "piss", "poo", "poop", "puke", "vomit", "barf", "booger"})


@dataclass(frozen=True)
class Kind:
    """An object kind: its concept name (a region caption's ``kind``), family and caption name variants.

    ``colourable`` kinds are drawn white and tinted with a colour of the inventory; the others (the
    household objects) keep their own colours, which their names carry.
    """

    name: str
    family: Family
    variants: tuple[str, ...]
    weight: float = 1.0  # how often a corpus draws it, against the other kinds
    size: tuple[float, float] | None = None  # pixels across at 96 x 96 if not compose's SIZE_RANGE

    @property
    def colourable(self) -> bool:
        """Drawn white and tinted; a household object and a hole board keep their own colours."""
        return self.family not in ("object", "hole")


@dataclass(frozen=True)
class Inventory:
    """Colours (name -> RGB; benchmark names first) and kinds a corpus draws from, and what was left out."""

    colours: dict[str, RGB]
    benchmark_colours: tuple[str, ...]
    kinds: tuple[Kind, ...]
    excluded_words: tuple[str, ...]

    def kind(self, name: str) -> Kind:
        return next(k for k in self.kinds if k.name == name)


def letter_kind(char: str) -> str:
    """The concept name of a letter, as the benchmark names its kit letters: "letter Q shape"."""
    return f"letter {char} shape"


def hole_kind(shape: str) -> str:
    """The concept name of the hole a kit shape fits, as the benchmark names it: "letter R shape hole"."""
    return f"{shape} hole"


def hole_shape(kind: Kind) -> str | None:
    """The kit shape a hole kind fits (None for any other kind)."""
    return kind.name.removesuffix(" hole") if kind.family == "hole" else None


def _hole_variants(shape: str) -> tuple[str, ...]:
    """"star hole", "star shaped hole", "hole for a star"; "letter R shape hole", "letter R hole"."""
    if shape.startswith("letter "):
        return (hole_kind(shape), f"{shape.removesuffix(' shape')} hole", f"hole for a {shape}")
    return (hole_kind(shape), f"{shape} shaped hole", f"hole for a {shape}")


def _weight(name: str) -> float:
    return PART_KIND_WEIGHT if name in _PART_KINDS else 1.0


def _all_kinds() -> tuple[Kind, ...]:
    kinds = [
        Kind(name, "shape", (name, f"{name} shape", *_SHAPE_VARIANTS.get(name, ())), _weight(name), _SIZES.get(name))
        for name in GEOMETRIC_SHAPES
    ]
    kinds += [
        Kind(letter_kind(c), "letter", (f"letter {c}", f"letter {c} shape", c)) for c in string.ascii_uppercase
    ]
    kinds += [Kind(f"digit {d}", "digit", (f"digit {d}", f"number {d}", d)) for d in string.digits]
    kinds += [Kind(name, "primitive", _VARIANTS[name], _weight(name), _SIZES.get(name)) for name in PRIMITIVES]
    share = HOLE_SHARE / len(vocabulary.SHAPES)
    kinds += [Kind(hole_kind(s), "hole", _hole_variants(s), share, HOLE_SIZE) for s in vocabulary.SHAPES]
    kinds += [Kind(name, "object", (name,)) for name in (*vocabulary.TRAIN_OBJECTS, *vocabulary.TEST_OBJECTS)]
    return tuple(kinds)


def xkcd_colours() -> dict[str, RGB]:
    """The XKCD colour survey's names and sRGB values (matplotlib's table, ``xkcd:`` prefix dropped),
    less the names with a ``CRUDE_WORDS`` word."""
    from matplotlib._color_data import XKCD_COLORS

    table = {name: str(value) for name, value in XKCD_COLORS.items()}  # "#rrggbb" strings
    return {
        name.removeprefix("xkcd:"): (int(hex_[1:3], 16), int(hex_[3:5], 16), int(hex_[5:7], 16))
        for name, hex_ in table.items()
        if not CRUDE_WORDS & set(_WORD.findall(name))
    }


def mentions(text: str, word: str) -> bool:
    """Whether a word of ``text`` starts with ``word`` ("pinkish red" mentions "pink"; "spring" not "ring")."""
    return any(w.startswith(word) for w in _WORD.findall(text.lower()))


def unseen_concepts() -> tuple[tuple[str, ...], tuple[str, ...], tuple[str, ...]]:
    """Colours, shapes and objects of the benchmark's test split that its train split never shows."""
    colours = tuple(c for c in vocabulary.TEST_COLORS if c not in vocabulary.TRAIN_COLORS)
    shapes = tuple(s for s in vocabulary.TEST_SHAPES if s not in vocabulary.TRAIN_SHAPES)
    objects = tuple(o for o in vocabulary.TEST_OBJECTS if o not in vocabulary.TRAIN_OBJECTS)
    return colours, shapes, objects


def unseen_in_benchmark(kind: str, colour: str | None) -> bool:
    """Whether a region of ``kind`` in ``colour`` shows a concept the benchmark's train split never
    shows: the rule ``inventory(exclude_split="test")`` leaves out by (a test-only shape or object,
    or a hole it fits; a colour name mentioning a test-only colour)."""
    colours, shapes, objects = unseen_concepts()
    if {kind, kind.removesuffix(" hole")} & {*shapes, *objects}:
        return True
    return colour is not None and any(mentions(colour, w) for w in colours)


def inventory(exclude_split: Literal["test"] | None = None) -> Inventory:
    """The concepts a corpus draws from; with ``exclude_split="test"`` without any test-only concept."""
    kinds = _all_kinds()
    benchmark = dict(vocabulary.COLORS)
    xkcd = {name: rgb for name, rgb in xkcd_colours().items() if name not in benchmark}
    excluded: tuple[str, ...] = ()
    if exclude_split == "test":
        colours, shapes, objects = unseen_concepts()
        excluded = (*colours, *shapes, *objects)
        single = tuple(w for w in excluded if " " not in w)  # colour and shape words, prefix-matched
        benchmark = {c: rgb for c, rgb in benchmark.items() if c not in colours}
        xkcd = {c: rgb for c, rgb in xkcd.items() if not any(mentions(c, w) for w in single)}
        kinds = tuple(k for k in kinds if not {k.name, hole_shape(k)} & {*shapes, *objects})
    return Inventory(
        colours={**benchmark, **xkcd},
        benchmark_colours=tuple(benchmark),
        kinds=kinds,
        excluded_words=excluded,
    )
