"""The ``Task`` base class: one benchmark task builds one episode into a ``Scene`` (see ``progport.tasks.base``).

Its own module so that the task registry can name the class without importing ``register_task``'s
module (``progport.tasks.base``, which re-exports ``Task``), and the registry and the API import no circle.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import TYPE_CHECKING, ClassVar, TypeVar

from progport.core.records import Action, PrimitiveName, Privileged
from progport.core.vocabulary import SPLITS
from progport.tasks import instructions

if TYPE_CHECKING:
    from progport.tasks.primitives import MotionPrimitive
    from progport.tasks.scene import Scene


class Task(ABC):
    """One benchmark task. Subclasses set ``id``/``max_steps``/``template`` (maybe the others below) and ``build``.

    ``splits``: the dataset splits the task offers (compositional tasks: ``("test", "val")``, unseen words only).
    ``max_steps``: the step limit listed by ``progport tasks``; ``build`` may lower it per episode
    through ``scene.max_steps`` (e.g. n + 1 for n target objects).
    ``primitive``: "pick_place" (suction tool) or "push" (spatula tool).
    ``template``: the instruction template ("pack the {shape} in the brown box"); ``build`` fills it
    with ``instruction(...)``, and ``progport check-task`` parses every instruction it can produce.
    ``words``: the words its instructions bring (of the template's text and of its own slots'
    fillers) beyond the shared vocabularies (colours, shapes, objects): the lexicon must know each
    (``progport check-task`` names a missing one).
    """

    id: ClassVar[str] = ""
    splits: ClassVar[tuple[str, ...]] = SPLITS
    max_steps: ClassVar[int] = 10
    primitive: ClassVar[PrimitiveName] = "pick_place"
    template: ClassVar[str] = ""
    words: ClassVar[tuple[str, ...]] = ()

    @abstractmethod
    def build(self, scene: Scene) -> None:
        """Populate ``scene`` for one episode: bodies, virtual parts, goals and the instruction."""

    def make_primitive(self) -> MotionPrimitive:
        """The motion primitive that runs this task's actions (default: the one registered as ``primitive``)."""
        from progport.tasks.primitives import create_primitive

        return create_primitive(self.primitive)

    def oracle(self, scene: Scene, privileged: Privileged) -> Action | None:
        """A task-specific scripted action for the current state, or None to use the generic oracle."""
        return None

    def progress(self, scene: Scene, goal_index: int) -> float | None:
        """Custom progress in [0, 1] of goal ``goal_index``, or None to use the goal's metric."""
        return None

    @classmethod
    def slot_values(cls, split: str) -> dict[str, tuple[str, ...]]:
        """The fillers of each slot of ``template`` in ``split`` (default: the shared slots, by name).

        A task whose template has slots of its own overrides this, passing their fillers as ``own``
        to ``instructions.slot_values`` (see ``library/align_rope.py``).
        """
        return instructions.slot_values(cls.template, split)

    @classmethod
    def instruction(cls, **slots: str) -> str:
        """``template`` filled with ``slots``, runs of spaces collapsed (an empty slot leaves none)."""
        return instructions.fill(cls.template, slots)

    @classmethod
    def describe(cls) -> str:
        """First line of the task's docstring (for listings)."""
        doc = (cls.__doc__ or "").strip()
        return doc.splitlines()[0] if doc else cls.id


TaskT = TypeVar("TaskT", bound=type[Task])

TaskFactory = Callable[[], Task]
