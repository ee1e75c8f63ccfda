"""separating-small-piles: push a pile of 50 small blocks into the square of the named colour."""

from __future__ import annotations

from progport.core.vocabulary import colors_for
from progport.tasks.assets.blocks import SMALL_BLOCK
from progport.tasks.base import register_task
from progport.tasks.geometry import Pose
from progport.tasks.instructions import TEMPLATES
from progport.tasks.piles import ZONE_FOOTPRINT, ZONE_MARGIN, PileLayout, PileTask
from progport.tasks.scene import Scene


@register_task
class SeparatingSmallPiles(PileTask):
    """Push the pile of 50 small blocks into the square of the named colour.

    Task Description: 50 small (1.2 cm) blocks of one colour scattered over a 20 x 20 cm patch in
    the middle of the table and two 15 cm squares of two other colours; "push the pile of
    {block_color} blocks into the {square_color} square".
    Randomizations: the three colours (distinct, from the split's colours), square poses and yaws,
    block positions and yaws, which square is the target.
    Success: fraction of the blocks' volume inside the target square.
    """

    id = "separating-small-piles"
    block = SMALL_BLOCK
    count = 50

    def layout(self, scene: Scene) -> PileLayout:
        block, zone_a, zone_b = (str(c) for c in scene.rng.choice(colors_for(scene.split), 3, replace=False))
        return PileLayout(self.block, self.count, block, (zone_a, zone_b))

    def zone_poses(self, scene: Scene) -> tuple[Pose, Pose]:
        first = scene.random_pose(ZONE_FOOTPRINT, z=0.0, margin=ZONE_MARGIN)
        return first, scene.random_pose(ZONE_FOOTPRINT, z=0.0, margin=ZONE_MARGIN)

    def target_and_instruction(
        self, scene: Scene, zones: tuple[int, int], layout: PileLayout
    ) -> tuple[int, str]:
        target = int(scene.rng.integers(2))
        text = TEMPLATES[self.id].format(
            block_color=layout.block_color, square_color=layout.zone_colors[target]
        )
        return target, text
