"""The task API: a ``Task`` builds one episode into a ``Scene`` and declares its goals and instruction.

A task file holds one class registered with ``@register_task``. Its ``build(scene)`` hook adds bodies
(``scene.add``), virtual parts (``scene.add_virtual``), goals (``scene.add_goal``) and the instruction,
using only ``scene.rng`` for randomness, so an episode depends on (task, split, seed) alone. The env
(``progport.tasks.env.TabletopEnv``) renders observations, executes actions with the robot and turns
goal progress into rewards; the generic scripted oracle (``progport.tasks.oracle``) solves most goals,
and a task overrides ``oracle`` only when it needs its own strategy.

Minimal example (a complete task; see ``library/put_blocks_in_bowls.py`` for a real one)::

    @register_task
    class BlockInBowl(Task):
        '''Put one block in one bowl.

        Task Description: put the block of the named colour in the bowl.
        Randomizations: colours, poses.
        Success: the block lies inside the bowl.
        '''

        id = "example-block-in-bowl"
        max_steps = 2

        def build(self, scene: Scene) -> None:
            color, other = scene.rng.choice(colors_for(scene.split), 2, replace=False)
            bowl = scene.add(bowl_urdf(scene.assets), scene.random_pose(BOWL_SIZE), name="bowl",
                             category="bowl", concepts={"bowl", other}, color=other, size=BOWL_SIZE)
            block = scene.add(block_urdf(scene.assets), scene.random_pose(BLOCK_SIZE), name="block",
                              category="block", concepts={"block", color}, color=color, size=BLOCK_SIZE)
            scene.add_goal(Goal(objects=(block,), targets=(scene.pose(bowl),), pos_eps=0.03,
                                place_parts=(bowl,)))
            scene.instruction = f"put the {color} blocks in a {other} bowl"
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar, Literal, TypeVar

from progport.core.records import Action, PrimitiveName, Privileged
from progport.core.vocabulary import SPLITS
from progport.errors import ConfigError
from progport.tasks.geometry import Pose, Region

if TYPE_CHECKING:
    from progport.tasks.primitives import MotionPrimitive
    from progport.tasks.scene import Scene

Metric = Literal["pose", "zone"]
DEFAULT_ROT_EPS = math.radians(15.0)


@dataclass(frozen=True)
class Goal:
    """One unit of reward: move ``objects`` onto ``targets`` (metric "pose") or into ``zone`` ("zone").

    - ``targets``: target poses. For "pose" an object scores when its xy lies within ``pos_eps`` of an
      allowed target and its yaw within ``rot_eps`` modulo its symmetry. For "zone" they are only the
      oracle's place poses (may be empty: the oracle then aims at the zone centre).
    - ``matches[i][j]``: whether object i may go to target j (None: any object to any target).
    - ``replace``: whether one target may take several objects (False: each target holds one).
    - ``symmetries[i]``: yaw period of object i in radians (0 = yaw ignored, 2*pi = no symmetry);
      None = yaw ignored for all objects. The "pose" metric checks yaw modulo it, and the generic
      oracle turns the object to its target's yaw modulo it (for "zone" goals too, e.g. tight packing).
    - ``zone``: the region whose inside counts for "zone" (object points inside, z below its top).
    - ``share``: this goal's part of the episode's total reward 1.0 (the shares of a task sum to 1).
    - ``instruction``: the instruction while this goal is current (sequential tasks); None keeps
      ``scene.instruction``.
    - ``place_parts``: object ids (bodies or virtual parts) whose pixels form the ``place_target``
      mask; empty = the target footprints / zone are painted instead.
    Goals are pursued in order: the first unfinished goal is current and its progress is frozen at
    completion, so later moves cannot undo the reward of an earlier goal.
    """

    objects: tuple[int, ...]
    targets: tuple[Pose, ...] = ()
    metric: Metric = "pose"
    zone: Region | None = None
    matches: tuple[tuple[bool, ...], ...] | None = None
    replace: bool = False
    symmetries: tuple[float, ...] | None = None
    pos_eps: float = 0.01
    rot_eps: float = DEFAULT_ROT_EPS
    share: float = 1.0
    instruction: str | None = None
    place_parts: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        if not self.objects:
            raise ConfigError("Goal.objects is empty: a goal needs at least one object to move")
        if self.metric not in ("pose", "zone"):
            raise ConfigError(f"Goal.metric is {self.metric!r}; valid: 'pose', 'zone'")
        if self.metric == "pose" and not self.targets:
            raise ConfigError("Goal.targets is empty but metric is 'pose': give at least one target pose")
        if self.metric == "zone" and self.zone is None:
            raise ConfigError("Goal.zone is None but metric is 'zone': give the Region that counts")
        if not 0.0 < self.share <= 1.0 + 1e-9:
            raise ConfigError(f"Goal.share is {self.share}; it must lie in (0, 1]")
        if self.matches is not None:
            shape_ok = len(self.matches) == len(self.objects) and all(
                len(row) == len(self.targets) for row in self.matches
            )
            if not shape_ok:
                raise ConfigError(
                    f"Goal.matches must be {len(self.objects)} rows x {len(self.targets)} columns "
                    "(objects x targets)"
                )
        if self.symmetries is not None and len(self.symmetries) != len(self.objects):
            raise ConfigError(
                f"Goal.symmetries has {len(self.symmetries)} entries for {len(self.objects)} objects"
            )

    def allowed(self, i: int, j: int) -> bool:
        """Whether object index ``i`` may go to target index ``j``."""
        return True if self.matches is None else bool(self.matches[i][j])

    def symmetry(self, i: int) -> float:
        """Yaw period of object index ``i`` (0 = yaw ignored)."""
        return 0.0 if self.symmetries is None else float(self.symmetries[i])


class Task(ABC):
    """One benchmark task. Subclasses set ``id``/``max_steps`` (and maybe ``splits``/``primitive``) and ``build``.

    ``splits``: the dataset splits the task offers (compositional tasks: ``("test", "val")``, unseen words only).
    ``max_steps``: the step limit listed by ``progport tasks``; ``build`` may lower it per episode
    through ``scene.max_steps`` (e.g. n + 1 for n target objects).
    ``primitive``: "pick_place" (suction tool) or "push" (spatula tool).
    """

    id: ClassVar[str] = ""
    splits: ClassVar[tuple[str, ...]] = SPLITS
    max_steps: ClassVar[int] = 10
    primitive: ClassVar[PrimitiveName] = "pick_place"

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
    def describe(cls) -> str:
        """First line of the task's docstring (for listings)."""
        doc = (cls.__doc__ or "").strip()
        return doc.splitlines()[0] if doc else cls.id


TaskT = TypeVar("TaskT", bound=type[Task])


def register_task(cls: TaskT) -> TaskT:
    """Class decorator: register a ``Task`` subclass in ``progport.tasks.registry.TASKS`` under its ``id``."""
    from progport.tasks.registry import TASKS

    if not cls.id:
        raise ConfigError(f"task class {cls.__name__} has no id")
    bad = [s for s in cls.splits if s not in SPLITS]
    if bad:
        raise ConfigError(f"task {cls.id!r} declares unknown splits {bad} (valid: {', '.join(SPLITS)})")
    if cls.max_steps < 1:
        raise ConfigError(f"task {cls.id!r} has max_steps {cls.max_steps}; it must be at least 1")
    TASKS.add(cls.id, cls)
    return cls


TaskFactory = Callable[[], Task]
