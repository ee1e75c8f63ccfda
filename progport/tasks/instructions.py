"""Instruction templates of the 16 benchmark tasks and the vocabularies of their slots.

One source of truth shared by the simulated tasks (which fill the templates) and by the lexicon's
property tests (which generate every template with train-split words and check the parse).
"""

from __future__ import annotations

from typing import Final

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
