"""Instruction templates of the 16 benchmark tasks and the vocabularies of their slots.

One source of truth shared by the simulated tasks (which fill the templates) and by the lexicon's
property tests (which generate every template with train-split words and check the parse).
"""

from __future__ import annotations

import itertools
import string
from collections.abc import Iterator
from typing import Final

from progport.core import vocabulary as vocab

TEMPLATES: Final[dict[str, str]] = {
    # basic tasks
    "packing-boxes-pairs": "pack all the {colors} blocks into the brown box",  # colors: "c1 and c2" or "c1"
    "packing-objects-seq": "pack the {obj} in the brown box",
    "packing-objects-group": "pack all the {obj} objects in the brown box",
    "separating-small-piles": "push the pile of {block_color} blocks into the {square_color} square",
    "separating-large-piles": "push the pile of {block_color} blocks into the {square_color} square",
    "align-rope": "align the rope from {direction}",
    "packing-shapes": "pack the {shape} in the brown box",
    "assembling-kits": "put the {color} {shape} in the {loc}{shape} hole",  # loc: "" or "left " etc.
    "put-blocks-in-bowls": "put the {pick_color} blocks in a {place_color} bowl",
    "towers-of-hanoi": "move the {color} ring to the {hanoi_loc}",
    # compositional tasks (test only)
    "packing-color-box": "pack the {shape} in the {color} box",
    "packing-location-box": "pack the {shape} in the {loc} brown box",
    "separating-location-piles": "push the pile of {block_color} blocks into the {loc} square",
    "pushing-shapes": "push the {color} {shape} into the {loc} {square_color} square",
    # prepositions
    "packing-prepositions": "pack the {shape} in the brown box {rel} the {ref}",
    "packing-nested-prepositions": "pack the {shape} in the brown box {rel} the {ref} {rel2} the {ref2}",
}

ROPE_DIRECTIONS: Final = (
    "front left tip to front right tip",
    "front right tip to back right corner",
    "front left tip to back left corner",
    "back right corner to back left corner",
)
HANOI_LOCATIONS: Final = ("lighter brown side", "middle of the stand", "darker brown side")
LOCATIONS: Final = ("left", "middle", "right")  # spatial descriptors of boxes, holes and zones
RELATIONS: Final = ("left of", "right of")  # prepositions relating a box to a reference shape


def slot_names(template: str) -> list[str]:
    """The slot names of ``template`` in order ("pack the {shape} ..." -> ["shape"])."""
    return [field for _, field, _, _ in string.Formatter().parse(template) if field]


def slot_values(task: str, split: str) -> dict[str, tuple[str, ...]]:
    """The fillers of each slot of ``task``'s template in ``split``."""
    colors = vocab.colors_for(split)
    shapes = vocab.shapes_for(split)
    pairs = tuple(f"{a} and {b}" for a, b in itertools.permutations(colors, 2))
    table: dict[str, tuple[str, ...]] = {
        "colors": colors + pairs,
        "obj": vocab.objects_for(split),
        "block_color": colors,
        "square_color": colors,
        "pick_color": colors,
        "place_color": colors,
        "color": colors,
        "direction": ROPE_DIRECTIONS,
        "shape": shapes,
        "ref": shapes,
        "ref2": shapes,
        "loc": ("", *(f"{loc} " for loc in LOCATIONS)) if task == "assembling-kits" else LOCATIONS,
        "hanoi_loc": HANOI_LOCATIONS,
        "rel": RELATIONS,
        "rel2": RELATIONS,
    }
    return {name: table[name] for name in slot_names(TEMPLATES[task])}


def fill(task: str, slots: dict[str, str]) -> str:
    """``task``'s template with ``slots`` filled in, runs of spaces collapsed."""
    return " ".join(TEMPLATES[task].format(**slots).split())


def covering_slots(task: str, split: str) -> Iterator[dict[str, str]]:
    """Slot fillings of ``task`` in ``split`` that together use every filler of every slot at least once."""
    values = slot_values(task, split)
    rounds = max((len(v) for v in values.values()), default=1)
    for k in range(rounds):
        yield {name: vals[(k + 3 * i) % len(vals)] for i, (name, vals) in enumerate(values.items())}


def covering_instructions(task: str, split: str) -> Iterator[str]:
    """Instructions of ``task`` in ``split`` that together use every word its template can produce."""
    for slots in covering_slots(task, split):
        yield fill(task, slots)
