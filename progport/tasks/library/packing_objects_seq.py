"""packing-objects-seq: pack named household objects into the brown box, one instruction per step."""

from __future__ import annotations

import os

from progport.tasks.assets.objects.source import ObjectSource, object_source
from progport.tasks.base import Goal, Task, register_task
from progport.tasks.library._objects_packing import SYMMETRY, add_box, fill_slots
from progport.tasks.scene import Scene

MAX_PACKED = 5


@register_task
class PackingObjectsSeq(Task):
    """Pack the named household object into the brown box, a new object at every step.

    Task Description: a brown box (20-35 cm a side) and one household object per slot of a random
    k-d split of its floor (at least 4), scattered on the table. At each step the instruction "pack
    the {obj} in the brown box" names the next object to pack; 1..5 objects are named, one per step
    (CLIPort's packing-google-objects-seq on progport's object set, or the user's meshes).
    Randomizations: box size and pose, the split, which objects (distinct names of the split), their
    poses and yaws, how many are named and in which order.
    Success: the reward is the bounding-box volume of the named objects inside the box (all of an
    object's points within the box footprint) over the volume of all named objects; an object once
    packed keeps its share. Step limit: number of named objects + 1.
    """

    id = "packing-objects-seq"
    template = "pack the {obj} in the brown box"
    words = ("pack", "the", "in")
    max_steps = MAX_PACKED + 1

    def __init__(self, meshes: str | os.PathLike[str] | None = None) -> None:
        self.source: ObjectSource = object_source(meshes)

    def build(self, scene: Scene) -> None:
        rng = scene.rng
        box, zone, slots = add_box(scene)
        pool = self.source.names(scene.split)
        names = [str(n) for n in rng.choice(pool, size=len(slots), replace=len(slots) > len(pool))]
        objects = fill_slots(scene, self.source, box, slots, names)
        k = int(rng.integers(1, min(MAX_PACKED, len(objects) - 1) + 1))
        named = objects[:k]  # names are drawn in random order, so the first k are a random subset
        volumes = [scene.record(p.body).volume for p in named]
        for packed, volume in zip(named, volumes, strict=True):
            scene.add_goal(
                Goal(
                    objects=(packed.body,),
                    targets=(packed.target,),
                    metric="zone",
                    zone=zone,
                    symmetries=(SYMMETRY,),
                    share=volume / sum(volumes),
                    instruction=self.instruction(obj=packed.fitted.name),
                    place_parts=(box,),
                )
            )
        scene.instruction = self.instruction(obj=named[0].fitted.name)
        scene.max_steps = k + 1
