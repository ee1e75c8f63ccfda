"""Instruction templates: the slot fillers the tasks share and the helpers that fill a template.

Each task declares its own template (``Task.template``) and the fillers of its own slots
(``Task.slot_values``); this module holds what they share: the fillers of the common slots by name
(colours, shapes, objects, locations, relations, in each split), filling a template, and the slot
fillings that cover every filler. ``progport.tasks.instruction_sets`` derives the sets of every
registered task from the registry (this module must not import it: the task files import this one).
"""

from __future__ import annotations

import itertools
import string
from collections.abc import Callable, Iterator, Mapping
from types import MappingProxyType
from typing import Final

from progport.core import vocabulary as vocab
from progport.errors import ConfigError

LOCATIONS: Final = ("left", "middle", "right")  # spatial descriptors of boxes, holes and zones
RELATIONS: Final = ("left of", "right of")  # prepositions relating a box to a reference shape


def slot_names(template: str) -> list[str]:
    """The slot names of ``template`` in order ("pack the {shape} ..." -> ["shape"])."""
    return [field for _, field, _, _ in string.Formatter().parse(template) if field]


def _one_or_two_colors(split: str) -> tuple[str, ...]:
    """One colour or an ordered pair of them ("red and blue")."""
    colors = vocab.colors_for(split)
    return colors + tuple(f"{a} and {b}" for a, b in itertools.permutations(colors, 2))


def _fixed(words: tuple[str, ...]) -> Callable[[str], tuple[str, ...]]:
    """Fillers that are the same in every split."""
    return lambda split: words


SHARED_SLOTS: Final[Mapping[str, Callable[[str], tuple[str, ...]]]] = MappingProxyType({
    "colors": _one_or_two_colors,
    "obj": vocab.objects_for,
    "block_color": vocab.colors_for,
    "square_color": vocab.colors_for,
    "pick_color": vocab.colors_for,
    "place_color": vocab.colors_for,
    "color": vocab.colors_for,
    "shape": vocab.shapes_for,
    "ref": vocab.shapes_for,
    "ref2": vocab.shapes_for,
    "loc": _fixed(LOCATIONS),
    "rel": _fixed(RELATIONS),
    "rel2": _fixed(RELATIONS),
})  # fmt: skip
"""The slots every task may use, by name: split -> fillers (a task gives the fillers of its own slots)."""


def shared_slot(name: str, split: str) -> tuple[str, ...]:
    """The fillers of the shared slot ``name`` in ``split`` (ConfigError for a name no task shares)."""
    fillers = SHARED_SLOTS.get(name)
    if fillers is None:
        raise ConfigError(
            f"template slot {{{name}}} is not a shared slot ({', '.join(SHARED_SLOTS)}); "
            "give its fillers in the task's slot_values"
        )
    return fillers(split)


def slot_values(
    template: str, split: str, own: Mapping[str, tuple[str, ...]] | None = None
) -> dict[str, tuple[str, ...]]:
    """The fillers of each slot of ``template`` in ``split``, in template order: ``own`` first, else shared."""
    own = own or {}
    return {name: own[name] if name in own else shared_slot(name, split) for name in slot_names(template)}


def fill(template: str, slots: Mapping[str, str]) -> str:
    """``template`` with ``slots`` filled in, runs of spaces collapsed."""
    return " ".join(template.format(**slots).split())


def covering(values: Mapping[str, tuple[str, ...]]) -> Iterator[dict[str, str]]:
    """Slot fillings that together use every filler of every slot of ``values`` at least once."""
    rounds = max((len(v) for v in values.values()), default=1)
    for k in range(rounds):
        yield {name: vals[(k + 3 * i) % len(vals)] for i, (name, vals) in enumerate(values.items())}
