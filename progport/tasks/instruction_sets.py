"""The instructions of every registered task, derived from the registry (each task declares its own).

A task's class holds its template (``Task.template``), the fillers of its slots
(``Task.slot_values``) and the words it brings (``Task.words``); this module reads them through the
registry, so the parser's tests, the paraphrase sets and ``progport check-task`` cover a new task
without a list to edit. It sits above the registry (``progport.tasks.instructions``, which the task
files import, must not import the registry).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping

from progport.tasks import instructions
from progport.tasks.registry import get_task, task_names
from progport.tasks.task import Task


def templates() -> dict[str, str]:
    """{task id: instruction template} of every registered task that declares one, by id."""
    found = {name: get_task(name).template for name in task_names()}
    return {name: template for name, template in found.items() if template}


def slot_values(task: str, split: str) -> dict[str, tuple[str, ...]]:
    """The fillers of each slot of ``task``'s template in ``split`` (the task's own ``slot_values``)."""
    return get_task(task).slot_values(split)


def fill(task: str, slots: Mapping[str, str]) -> str:
    """``task``'s template with ``slots`` filled in, runs of spaces collapsed."""
    return get_task(task).instruction(**slots)


def covering_slots(task: str, split: str) -> Iterator[dict[str, str]]:
    """Slot fillings of ``task`` in ``split`` that together use every filler of every slot at least once."""
    return instructions.covering(slot_values(task, split))


def covering_instructions(task: str | type[Task], split: str) -> Iterator[str]:
    """Instructions of ``task`` (an id, or a task class, registered or not) in ``split`` that together
    use every word its template can produce."""
    cls = get_task(task) if isinstance(task, str) else task
    for slots in instructions.covering(cls.slot_values(split)):
        yield cls.instruction(**slots)
