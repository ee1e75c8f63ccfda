"""packing-location-box: pack the named shape into the left or right one of two brown boxes."""

from __future__ import annotations

from progport.core.vocabulary import colors_for
from progport.tasks.base import register_task
from progport.tasks.library import _kitting as kt
from progport.tasks.scene import Scene

N_SHAPES = 5
SIDES = ("left", "right")  # two boxes: "middle" would not single one out


@register_task
class PackingLocationBox(kt.BoxPackingTask):
    """Pack the named shape into the brown box on the named side.

    Task Description: five different kitting shapes and two open brown boxes, one clearly left
    (smaller world y) of the other; "pack the {shape} in the {loc} brown box", loc in left/right.
    Compositional: spatial words come from assembling-kits; training packs into one box only.
    Randomizations: shapes, colours, box sizes and poses (box centres at least 0.36 m apart in y),
    the side.
    Success: binary; 1 when the named shape lies inside the box on the named side, else 0.
    """

    id = "packing-location-box"
    template = "pack the {shape} in the {loc} brown box"
    words = ("pack", "the", "in")
    splits = ("test", "val")  # unseen words only: test to report, val to select on
    max_steps = 1

    def build(self, scene: Scene) -> None:
        loc = str(scene.rng.choice(SIDES))
        radii = {"T": kt.BOX_RADIUS, "O": kt.BOX_RADIUS}
        ys = kt.sample_ys(scene.rng, radii, [kt.relation_pair("T", loc, "O")], kt.BOX_APART)
        box, interior = kt.add_box(scene, "brown", kt.within_y(ys["T"]))
        kt.add_box(scene, "brown", kt.within_y(ys["O"]))
        names = kt.distinct_shapes(scene, N_SHAPES)
        colors = kt.random_colors(scene, N_SHAPES, colors_for(scene.split))
        objs = [kt.place_shape(scene, n, c) for n, c in zip(names, colors, strict=True)]
        self.pack_goal(scene, objs[0], box, interior)
        scene.instruction = self.instruction(shape=names[0], loc=loc)
