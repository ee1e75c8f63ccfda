"""packing-shapes: pack the named one of five different kitting shapes into the brown box."""

from __future__ import annotations

from progport.core.vocabulary import colors_for
from progport.tasks.base import register_task
from progport.tasks.library import _kitting as kt
from progport.tasks.scene import Scene

N_SHAPES = 5


@register_task
class PackingShapes(kt.BoxPackingTask):
    """Pack the named shape into the brown box.

    Task Description: five different kitting shapes (one named, four distractors) and an open brown
    box; "pack the {shape} in the brown box".
    Randomizations: the five shapes (from the split's shapes), their colours (split colours) and
    poses, the box's interior size (0.14-0.2 m a side) and pose.
    Success: binary; 1 when the named shape lies inside the box (its whole outline within the box's
    interior), else 0.
    """

    id = "packing-shapes"
    template = "pack the {shape} in the brown box"
    words = ("pack", "the", "in")
    max_steps = 1

    def build(self, scene: Scene) -> None:
        box, interior = kt.add_box(scene, "brown")
        names = kt.distinct_shapes(scene, N_SHAPES)
        colors = kt.random_colors(scene, N_SHAPES, colors_for(scene.split))
        objs = [kt.place_shape(scene, n, c) for n, c in zip(names, colors, strict=True)]
        self.pack_goal(scene, objs[0], box, interior)
        scene.instruction = self.instruction(shape=names[0])
