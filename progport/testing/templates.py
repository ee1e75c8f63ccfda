"""Synchronous generator of benchmark instructions and the programs they must parse to.

For every built-in task an expected-program builder (registered by task name) constructs the
program directly from the slot fillers with the DSL helpers, following the program conventions of
docs/lexicon.md; it never uses the lexicon, so it is an independent oracle for lexicon and parser
tests, golden files and the speed benchmark. The templates and slot fillers come from the tasks
themselves, through the registry (``progport.tasks.instruction_sets``); a registered task without a
builder is left to ``progport check-task``'s instruction check (parse and type-check).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from progport.dsl.program import Call, action, filters, relation
from progport.registry import Registry
from progport.tasks.instruction_sets import covering_slots, fill, slot_values, templates


@dataclass(frozen=True)
class TemplateSentence:
    """One generated instruction, the task it came from and its expected program."""

    task: str
    text: str
    program: Call
    slots: tuple[tuple[str, str], ...]


Slots = Mapping[str, str]
Builder = Callable[[Slots], Call]
BUILDERS: Registry[Builder] = Registry("instruction template")
_SPATIAL_RELATIONS = {"left of": "left", "right of": "right"}
ORDER = (
    "packing-boxes-pairs", "packing-objects-seq", "packing-objects-group", "separating-small-piles",
    "separating-large-piles", "align-rope", "packing-shapes", "assembling-kits", "put-blocks-in-bowls",
    "towers-of-hanoi", "packing-color-box", "packing-location-box", "separating-location-piles",
    "pushing-shapes", "packing-prepositions", "packing-nested-prepositions",
)  # fmt: skip
"""The built-in tasks in the order the generated sets list them (the paraphrase set's shuffles depend on it)."""


def noun_phrase(name: str, plural: bool = False) -> Call:
    """Filters of a (multi-word) name, head noun innermost: "letter R shape" -> shape, r, letter.

    "with" carries no concept. "A and B rest" names one object that is both before a singular head
    ("red and black flashlight": flashlight, black, red, as if the modifiers were stacked) and, when
    ``plural`` ("red and blue blocks"), the union of "A rest" and "B rest".
    """
    words = [w.lower() for w in name.split() if w.lower() != "with"]
    if "and" in words and plural:
        i = words.index("and")
        left, right, rest = words[:i], words[i + 1 : i + 2], words[i + 2 :]
        return Call(
            "obj_union", (noun_phrase(" ".join(left + rest), True), noun_phrase(" ".join(right + rest), True))
        )
    return filters(*reversed([w for w in words if w != "and"]))


def _modified(words: Sequence[str], base: Call) -> Call:
    """``base`` filtered by modifiers, the one closest to the noun first."""
    return filters(*reversed([w.lower() for w in words]), base=base)


def _do(verb: str, pick: Call, place: Call, rel: str = "in") -> Call:
    return Call("do", (Call("goal", (pick, place, relation(rel))), action(verb)))


BROWN_BOX = filters("box", "brown")


@BUILDERS.register("packing-boxes-pairs")
def _packing_boxes_pairs(s: Slots) -> Call:
    return _do("pack", noun_phrase(f"{s['colors']} block", plural=True), BROWN_BOX)  # "... blocks"


@BUILDERS.register("packing-objects-seq")
def _packing_objects_seq(s: Slots) -> Call:
    return _do("pack", noun_phrase(s["obj"]), BROWN_BOX)


@BUILDERS.register("packing-objects-group")
def _packing_objects_group(s: Slots) -> Call:
    return _do("pack", noun_phrase(s["obj"]), BROWN_BOX)


def _separating(s: Slots) -> Call:
    return _do("push", filters("block", s["block_color"]), filters("square", s["square_color"]))


BUILDERS.add("separating-small-piles", _separating)
BUILDERS.add("separating-large-piles", _separating)


@BUILDERS.register("align-rope")
def _align_rope(s: Slots) -> Call:
    start, end = s["direction"].split(" to ")
    place = Call("obj_span", (noun_phrase(start), noun_phrase(end)))
    return _do("align", filters("rope"), place, "to")


@BUILDERS.register("packing-shapes")
def _packing_shapes(s: Slots) -> Call:
    return _do("pack", noun_phrase(s["shape"]), BROWN_BOX)


@BUILDERS.register("assembling-kits")
def _assembling_kits(s: Slots) -> Call:
    pick = _modified([s["color"]], noun_phrase(s["shape"]))
    place = noun_phrase(f"{s['loc']}{s['shape']} hole")
    return _do("put", pick, place)


@BUILDERS.register("put-blocks-in-bowls")
def _put_blocks_in_bowls(s: Slots) -> Call:
    return _do("put", filters("block", s["pick_color"]), filters("bowl", s["place_color"]))


@BUILDERS.register("towers-of-hanoi")
def _towers_of_hanoi(s: Slots) -> Call:
    where = s["hanoi_loc"]
    place = filters("stand", "middle") if where == "middle of the stand" else noun_phrase(where)
    return _do("move", filters("ring", s["color"]), place, "to")


@BUILDERS.register("packing-color-box")
def _packing_color_box(s: Slots) -> Call:
    return _do("pack", noun_phrase(s["shape"]), filters("box", s["color"]))


@BUILDERS.register("packing-location-box")
def _packing_location_box(s: Slots) -> Call:
    return _do("pack", noun_phrase(s["shape"]), filters("box", "brown", s["loc"]))


@BUILDERS.register("separating-location-piles")
def _separating_location_piles(s: Slots) -> Call:
    return _do("push", filters("block", s["block_color"]), filters("square", s["loc"]))


@BUILDERS.register("pushing-shapes")
def _pushing_shapes(s: Slots) -> Call:
    pick = _modified([s["color"]], noun_phrase(s["shape"]))
    return _do("push", pick, filters("square", s["square_color"], s["loc"]))


@BUILDERS.register("packing-prepositions")
def _packing_prepositions(s: Slots) -> Call:
    place = Call("relate", (BROWN_BOX, noun_phrase(s["ref"]), relation(_SPATIAL_RELATIONS[s["rel"]])))
    return _do("pack", noun_phrase(s["shape"]), place)


@BUILDERS.register("packing-nested-prepositions")
def _packing_nested_prepositions(s: Slots) -> Call:
    inner = Call(
        "relate", (noun_phrase(s["ref"]), noun_phrase(s["ref2"]), relation(_SPATIAL_RELATIONS[s["rel2"]]))
    )
    place = Call("relate", (BROWN_BOX, inner, relation(_SPATIAL_RELATIONS[s["rel"]])))
    return _do("pack", noun_phrase(s["shape"]), place)


def template_tasks() -> list[str]:
    """The registered tasks with a template and a builder: those of ``ORDER`` in its order, then others by id."""
    found = [task for task in templates() if task in BUILDERS]
    return sorted(found, key=lambda task: (ORDER.index(task) if task in ORDER else len(ORDER), task))


def make_sentence(task: str, slots: Slots) -> TemplateSentence:
    """Fill ``task``'s template and build its expected program."""
    return TemplateSentence(
        task, fill(task, slots), BUILDERS.get(task)(slots), tuple(sorted(slots.items()))
    )


def covering_sentences(split: str = "train") -> Iterator[TemplateSentence]:
    """For every task, sentences that together use every filler of every slot at least once."""
    for task in template_tasks():
        for slots in covering_slots(task, split):
            yield make_sentence(task, slots)


def chained(first: TemplateSentence, second: TemplateSentence) -> TemplateSentence:
    """ "<first> and then <second>", whose program is ``action_concat`` of the two."""
    return TemplateSentence(
        f"{first.task}+{second.task}",
        f"{first.text} and then {second.text}",
        Call("action_concat", (first.program, second.program)),
        first.slots + second.slots,
    )


def chained_sentences(split: str = "train", step: int = 37) -> Iterator[TemplateSentence]:
    """A few two-clause instructions joined by "and then" (every ``step``-th pair of covering sentences)."""
    sentences = list(covering_sentences(split))
    for i in range(0, len(sentences) - 1, step):
        yield chained(sentences[i], sentences[(i * 7 + 3) % len(sentences)])


def all_sentences(task: str, split: str = "train") -> Iterator[TemplateSentence]:
    """Every combination of slot fillers of one task (large for the nested-preposition task)."""
    values = slot_values(task, split)
    names = list(values)
    for combo in itertools.product(*(values[n] for n in names)):
        yield make_sentence(task, dict(zip(names, combo, strict=True)))


def sample_sentences(rng: np.random.Generator, n: int, split: str = "train") -> list[TemplateSentence]:
    """``n`` sentences: a uniformly drawn task, then uniformly drawn fillers."""
    tasks = template_tasks()
    out = []
    for _ in range(n):
        task = tasks[int(rng.integers(len(tasks)))]
        values = slot_values(task, split)
        slots = {name: vals[int(rng.integers(len(vals)))] for name, vals in values.items()}
        out.append(make_sentence(task, slots))
    return out
