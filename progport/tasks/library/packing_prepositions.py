"""packing-prepositions: pack the named shape into the brown box left/right of a reference shape."""

from __future__ import annotations

from progport.core.vocabulary import colors_for
from progport.tasks.base import register_task
from progport.tasks.instructions import RELATIONS
from progport.tasks.library import _kitting as kt
from progport.tasks.scene import Scene

N_SHAPES = 5


@register_task
class PackingPrepositions(kt.BoxPackingTask):
    """Pack the named shape into the brown box in the named relation to a reference shape.

    Task Description: five different kitting shapes and two open brown boxes; "pack the {shape} in
    the brown box {rel} the {ref}", rel in "left of"/"right of", ref one of the four distractors.
    The reference lies between the boxes in world y: the target box's centre is at least 0.1 m on
    the named side of the reference's, the other box's at least 0.1 m on the opposite side.
    Randomizations: shapes, colours, relation, reference, box sizes, poses.
    Success: binary; 1 when the named shape lies inside the box in that relation, else 0.
    """

    id = "packing-prepositions"
    template = "pack the {shape} in the brown box {rel} the {ref}"
    words = ("pack", "the", "in")
    max_steps = 1

    def build(self, scene: Scene) -> None:
        rng = scene.rng
        rel = str(rng.choice(RELATIONS))
        radii = {"T": kt.BOX_RADIUS, "O": kt.BOX_RADIUS, "S": kt.SHAPE_RADIUS_FREE}
        before = [kt.relation_pair("T", rel, "S"), kt.relation_pair("S", rel, "O")]
        ys = kt.sample_ys(rng, radii, before, kt.RELATION_MARGIN, [("T", "O", kt.BOX_APART)])
        box, interior = kt.add_box(scene, "brown", kt.within_y(ys["T"]))
        kt.add_box(scene, "brown", kt.within_y(ys["O"]))
        names = kt.distinct_shapes(scene, N_SHAPES)  # names[0]: to pack, names[1]: the reference
        colors = kt.random_colors(scene, N_SHAPES, colors_for(scene.split))
        kt.place_shape(scene, names[1], colors[1], kt.within_y(ys["S"]))
        target = kt.place_shape(scene, names[0], colors[0])
        for name, color in zip(names[2:], colors[2:], strict=True):
            kt.place_shape(scene, name, color)
        self.pack_goal(scene, target, box, interior)
        scene.instruction = self.instruction(shape=names[0], rel=rel, ref=names[1])
