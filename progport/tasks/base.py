"""The task API: a ``Task`` builds one episode into a ``Scene`` and declares its goals and instruction.

A task file holds one class registered with ``@register_task``; the class declares its instruction
``template`` (and the ``words`` it brings). Its ``build(scene)`` hook adds bodies
(``scene.add``), virtual parts (``scene.add_virtual``), goals (``scene.add_goal``) and the instruction,
using only ``scene.rng`` for randomness, so an episode depends on (task, split, seed) alone. The env
(``progport.tasks.env.TabletopEnv``) renders observations, executes actions with the robot and turns
goal progress into rewards; the generic scripted demonstrator (``progport.tasks.demonstrator``) solves
most goals, and a task overrides its ``oracle`` hook only when it needs its own strategy.

This module is the API a task file imports; ``Goal`` lives in ``tasks/goals.py`` and ``Task`` in
``tasks/task.py`` (both re-exported here), so the scene, the registry and this module import no circle.

Minimal example (a complete task; see ``library/put_blocks_in_bowls.py`` for a real one)::

    @register_task
    class BlockInBowl(Task):
        '''Put one block in one bowl.

        Task Description: put the block of the named colour in the bowl.
        Randomizations: colours, poses.
        Success: the block lies inside the bowl.
        '''

        id = "example-block-in-bowl"
        template = "put the {pick_color} blocks in a {place_color} bowl"
        words = ("put", "the", "blocks", "in", "bowl")
        max_steps = 2

        def build(self, scene: Scene) -> None:
            color, other = scene.rng.choice(colors_for(scene.split), 2, replace=False)
            bowl = scene.add(bowl_urdf(scene.assets), scene.random_pose(BOWL_SIZE), name="bowl",
                             category="bowl", concepts={"bowl", other}, color=other, size=BOWL_SIZE)
            block = scene.add(block_urdf(scene.assets), scene.random_pose(BLOCK_SIZE), name="block",
                              category="block", concepts={"block", color}, color=color, size=BLOCK_SIZE)
            scene.add_goal(Goal(objects=(block,), targets=(scene.pose(bowl),), pos_eps=0.03,
                                place_parts=(bowl,)))
            scene.instruction = self.instruction(pick_color=color, place_color=other)
"""

from __future__ import annotations

from progport.core.vocabulary import SPLITS
from progport.errors import ConfigError
from progport.tasks.goals import DEFAULT_ROT_EPS, Goal, Metric
from progport.tasks.task import Task, TaskFactory, TaskT

__all__ = ["DEFAULT_ROT_EPS", "Goal", "Metric", "Task", "TaskFactory", "TaskT", "register_task"]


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
