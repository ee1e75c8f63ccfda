"""packing-nested-prepositions: pack a shape into the box "left of the star right of the diamond"."""

from __future__ import annotations

from progport.core.vocabulary import colors_for
from progport.tasks.base import register_task
from progport.tasks.instructions import RELATIONS
from progport.tasks.library import _kitting as kt
from progport.tasks.scene import Scene

N_SHAPES = 5


@register_task
class PackingNestedPrepositions(kt.BoxPackingTask):
    """Pack the named shape into the brown box picked out by two chained spatial relations.

    Task Description: five different kitting shapes and two open brown boxes; "pack the {shape} in
    the brown box {rel} the {ref} {rel2} the {ref2}". Both readings of the phrase pick the same box:
    the target box T is {rel} the reference R and {rel2} R2, R is {rel2} R2, and the other box is on
    the opposite side of R (world y, centres at least 0.1 m apart for every stated relation).
    Compositional: relations come from packing-prepositions.
    Randomizations: shapes, colours, both relations, both references, box sizes, poses.
    Success: binary; 1 when the named shape lies inside the target box, else 0.
    """

    id = "packing-nested-prepositions"
    template = "pack the {shape} in the brown box {rel} the {ref} {rel2} the {ref2}"
    words = ("pack", "the", "in")
    splits = ("test", "val")  # unseen words only: test to report, val to select on
    max_steps = 1

    def build(self, scene: Scene) -> None:
        rng = scene.rng
        rel, rel2 = (str(r) for r in rng.choice(RELATIONS, 2))
        radii = {
            "T": kt.BOX_RADIUS,
            "O": kt.BOX_RADIUS,
            "R": kt.SHAPE_RADIUS_FREE,
            "R2": kt.SHAPE_RADIUS_FREE,
        }
        before = [
            kt.relation_pair("T", rel, "R"),  # the box is rel the reference
            kt.relation_pair("R", rel2, "R2"),  # reading (box rel (R rel2 R2))
            kt.relation_pair("T", rel2, "R2"),  # reading ((box rel R) rel2 R2)
            kt.relation_pair("R", rel, "O"),  # the other box fails the first relation
        ]
        ys = kt.sample_ys(rng, radii, before, kt.RELATION_MARGIN, [("T", "O", kt.BOX_APART)])
        box, interior = kt.add_box(scene, "brown", kt.within_y(ys["T"]))
        kt.add_box(scene, "brown", kt.within_y(ys["O"]))
        names = kt.distinct_shapes(scene, N_SHAPES)  # [to pack, reference, second reference, ...]
        colors = kt.random_colors(scene, N_SHAPES, colors_for(scene.split))
        kt.place_shape(scene, names[1], colors[1], kt.within_y(ys["R"]))
        kt.place_shape(scene, names[2], colors[2], kt.within_y(ys["R2"]))
        target = kt.place_shape(scene, names[0], colors[0])
        for name, color in zip(names[3:], colors[3:], strict=True):
            kt.place_shape(scene, name, color)
        self.pack_goal(scene, target, box, interior)
        scene.instruction = self.instruction(shape=names[0], rel=rel, ref=names[1], rel2=rel2, ref2=names[2])
