"""packing-color-box: pack the named shape into the box of the named colour (two boxes, two colours)."""

from __future__ import annotations

from progport.core.vocabulary import colors_for
from progport.tasks.base import register_task
from progport.tasks.library import _kitting as kt
from progport.tasks.scene import Scene

N_SHAPES = 5


@register_task
class PackingColorBox(kt.BoxPackingTask):
    """Pack the named shape into the box of the named colour.

    Task Description: five different kitting shapes and two open boxes of different colours;
    "pack the {shape} in the {color} box". Compositional: shapes come from packing-shapes, box
    colours from the colour tasks; training only ever packs into one brown box.
    Randomizations: shapes, shape colours, the two box colours (split colours), box sizes and poses,
    which box is the target.
    Success: binary; 1 when the named shape lies inside the named box, else 0.
    """

    id = "packing-color-box"
    template = "pack the {shape} in the {color} box"
    words = ("pack", "the", "in")
    splits = ("test", "val")  # unseen words only: test to report, val to select on
    max_steps = 1

    def build(self, scene: Scene) -> None:
        palette = colors_for(scene.split)
        target_color, other_color = (str(c) for c in scene.rng.choice(list(palette), 2, replace=False))
        ys = kt.sample_ys(
            scene.rng, {"T": kt.BOX_RADIUS, "O": kt.BOX_RADIUS}, (), 0.0, [("T", "O", kt.BOX_APART)]
        )
        box, interior = kt.add_box(scene, target_color, kt.within_y(ys["T"]))
        kt.add_box(scene, other_color, kt.within_y(ys["O"]))
        names = kt.distinct_shapes(scene, N_SHAPES)
        colors = kt.random_colors(scene, N_SHAPES, palette)
        objs = [kt.place_shape(scene, n, c) for n, c in zip(names, colors, strict=True)]
        self.pack_goal(scene, objs[0], box, interior)
        scene.instruction = self.instruction(shape=names[0], color=target_color)
