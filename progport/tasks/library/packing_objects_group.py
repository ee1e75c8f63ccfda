"""packing-objects-group: pack both objects of a named kind into the brown box, among distractors."""

from __future__ import annotations

import os

from progport.tasks.assets.objects.source import ObjectSource, object_source
from progport.tasks.base import Goal, Task, register_task
from progport.tasks.library._objects_packing import SYMMETRY, add_box, fill_slots
from progport.tasks.scene import Scene

REPEATS = 2  # objects of the target name, and of one distractor name (CLIPort: randint(2, 3) == 2)


@register_task
class PackingObjectsGroup(Task):
    """Pack all objects of the named kind into the brown box.

    Task Description: a brown box (20-35 cm a side) and one household object per slot of a random
    k-d split of its floor (at least 4): two objects of the target name, two of a distractor name and
    other distractors, scattered on the table; "pack all the {obj} objects in the brown box"
    (CLIPort's packing-google-objects-group on progport's object set, or the user's meshes).
    Randomizations: box size and pose, the split, the target and distractor names (from the split),
    the other distractors, poses and yaws.
    Success: the reward is the bounding-box volume of the two target objects inside the box (all of
    an object's points within the box footprint) over their total volume. Step limit: 3.
    """

    id = "packing-objects-group"
    template = "pack all the {obj} objects in the brown box"
    words = ("pack", "all", "the", "objects", "in")
    max_steps = REPEATS + 1

    def __init__(self, meshes: str | os.PathLike[str] | None = None) -> None:
        self.source: ObjectSource = object_source(meshes)

    def build(self, scene: Scene) -> None:
        rng = scene.rng
        box, zone, slots = add_box(scene)
        pool = list(self.source.names(scene.split))
        target, distractor = (str(n) for n in rng.choice(pool, size=2, replace=False))
        rest = [n for n in pool if n != target]
        extra = len(slots) - 2 * REPEATS
        names = [target] * REPEATS + [distractor] * REPEATS
        names += [str(n) for n in rng.choice(rest, size=extra, replace=extra > len(rest))]
        objects = fill_slots(scene, self.source, box, slots, names)
        targets = objects[:REPEATS]
        scene.add_goal(
            Goal(
                objects=tuple(p.body for p in targets),
                targets=tuple(p.target for p in targets),
                metric="zone",
                zone=zone,
                matches=tuple(tuple(i == j for j in range(REPEATS)) for i in range(REPEATS)),
                symmetries=(SYMMETRY,) * REPEATS,
                place_parts=(box,),
            )
        )
        scene.instruction = self.instruction(obj=target)
        scene.max_steps = REPEATS + 1
