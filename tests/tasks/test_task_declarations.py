"""A task declares its instructions on its class: template, own slots' fillers, words (issue 29 item 1)."""

from __future__ import annotations

import string

import pytest

from progport.core import vocabulary
from progport.errors import ConfigError
from progport.tasks import instruction_sets, instructions
from progport.tasks.library.align_rope import ROPE_DIRECTIONS, AlignRope
from progport.tasks.library.assembling_kits import AssemblingKits
from progport.tasks.registry import get_task, task_names


def _brought_words(task: str) -> set[str]:
    """Words of the template's text and of the fillers of slots no task shares, less vocabulary words."""
    cls = get_task(task)
    found = {w for literal, _, _, _ in string.Formatter().parse(cls.template) for w in literal.split()}
    for split in cls.splits:
        for name, fillers in cls.slot_values(split).items():
            if name not in instructions.SHARED_SLOTS:
                found |= vocabulary.words(fillers)
    return {w.lower() for w in found} - vocabulary.all_words()


@pytest.mark.parametrize("task", task_names())
def test_every_task_declares_its_template_and_the_words_it_brings(task: str) -> None:
    cls = get_task(task)
    assert cls.template, f"{task} declares no template"
    assert _brought_words(task) <= set(cls.words), sorted(_brought_words(task) - set(cls.words))
    for split in cls.splits:
        values = cls.slot_values(split)
        assert list(values) == list(dict.fromkeys(instructions.slot_names(cls.template)))
        assert all(values.values()), f"{task} {split}: a slot without fillers"


def test_templates_are_derived_from_the_registry() -> None:
    found = instruction_sets.templates()
    assert set(found) == set(task_names())  # every built-in task declares one
    assert found["packing-shapes"] == "pack the {shape} in the brown box"
    assert found["separating-small-piles"] == found["separating-large-piles"]  # shared by tasks/piles.py


def test_a_task_gives_its_own_slots_fillers_in_template_order() -> None:
    assert AlignRope.slot_values("train") == {"direction": ROPE_DIRECTIONS}
    kits = AssemblingKits.slot_values("test")
    assert list(kits) == ["color", "shape", "loc"]
    assert kits["loc"] == ("", "left ", "middle ", "right ") and kits["color"] == vocabulary.colors_for(
        "test"
    )
    assert instruction_sets.slot_values("packing-location-box", "train")["loc"] == instructions.LOCATIONS


def test_instruction_fills_the_template_and_collapses_spaces() -> None:
    assert (
        AssemblingKits.instruction(color="red", shape="star", loc="") == "put the red star in the star hole"
    )
    assert (
        AssemblingKits.instruction(color="red", shape="star", loc="left ")
        == "put the red star in the left star hole"
    )
    texts = list(instruction_sets.covering_instructions("align-rope", "train"))
    assert texts == [f"align the rope from {d}" for d in ROPE_DIRECTIONS]


def test_a_slot_no_task_shares_needs_the_tasks_own_fillers() -> None:
    with pytest.raises(ConfigError, match=r"template slot \{height\} is not a shared slot"):
        instructions.slot_values("stack the {color} block on the {height} tower", "train")
    own = instructions.slot_values(
        "stack the {color} block on the {height} tower", "train", {"height": ("tall",)}
    )
    assert own == {"color": vocabulary.colors_for("train"), "height": ("tall",)}
