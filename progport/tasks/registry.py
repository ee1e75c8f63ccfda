"""The task registry: built-in tasks from ``progport/tasks/library/`` plus ``progport.tasks`` entry points.

Every module in the library folder is imported on first lookup, so adding a task is adding a file;
third-party packages register theirs through the ``progport.tasks`` entry-point group.
"""

from __future__ import annotations

import importlib
import pkgutil
from typing import TYPE_CHECKING

from progport.registry import Registry

if TYPE_CHECKING:
    from progport.tasks.task import Task


class TaskRegistry(Registry["type[Task]"]):
    """A ``Registry`` of task classes that imports the built-in task library before any lookup."""

    def __init__(self) -> None:
        super().__init__("task", "progport.tasks")
        self._library_loaded = False

    def load_library(self) -> None:
        """Import every module of ``progport/tasks/library/`` once (each registers its task)."""
        if self._library_loaded:
            return
        self._library_loaded = True
        from progport.tasks import library

        for info in sorted(pkgutil.iter_modules(library.__path__), key=lambda m: m.name):
            if not info.name.startswith("_"):
                importlib.import_module(f"{library.__name__}.{info.name}")

    def get(self, name: str) -> type[Task]:
        """The task class ``name`` (after importing the library)."""
        self.load_library()
        return super().get(name)

    def names(self) -> list[str]:
        """Every task id, built-in and from entry points."""
        self.load_library()
        return super().names()


TASKS = TaskRegistry()


def get_task(name: str) -> type[Task]:
    """The task class registered as ``name`` (UnknownNameError with the valid ids otherwise)."""
    return TASKS.get(name)


def task_names() -> list[str]:
    """Ids of every registered task, sorted."""
    return TASKS.names()


# The paper's task suites (Sec. 4): basic tasks are trained on; compositional and preposition tasks
# are only evaluated (their instructions combine what the basic tasks teach).
BASIC_TASKS: tuple[str, ...] = (
    "align-rope", "assembling-kits", "packing-boxes-pairs", "packing-objects-group", "packing-objects-seq",
    "packing-shapes", "put-blocks-in-bowls", "separating-large-piles", "separating-small-piles",
    "towers-of-hanoi",
)  # fmt: skip
COMPOSITIONAL_TASKS: tuple[str, ...] = (
    "packing-color-box", "packing-location-box", "pushing-shapes", "separating-location-piles",
)  # fmt: skip
PREPOSITION_TASKS: tuple[str, ...] = ("packing-prepositions", "packing-nested-prepositions")
