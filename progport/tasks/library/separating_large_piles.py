"""separating-large-piles: push a pile of 15 large, heavy, high-friction blocks into the named square."""

from __future__ import annotations

from progport.tasks.assets.blocks import LARGE_BLOCK
from progport.tasks.base import register_task
from progport.tasks.instructions import TEMPLATES
from progport.tasks.library.separating_small_piles import SeparatingSmallPiles
from progport.tasks.piles import PileLayout
from progport.tasks.scene import Scene


@register_task
class SeparatingLargePiles(SeparatingSmallPiles):
    """Push the pile of 15 large blocks into the square of the named colour.

    Task Description: as separating-small-piles with 15 blocks of 2.2 cm that are 6x heavier and have
    more lateral friction (0.8 instead of 0.5); "push the pile of {block_color} blocks into the
    {square_color} square".
    Randomizations: the three colours, square poses and yaws, block positions and yaws, the target.
    Success: fraction of the blocks' volume inside the target square.
    """

    id = "separating-large-piles"
    block = LARGE_BLOCK
    count = 15

    def target_and_instruction(
        self, scene: Scene, zones: tuple[int, int], layout: PileLayout
    ) -> tuple[int, str]:
        target = int(scene.rng.integers(2))
        text = TEMPLATES[self.id].format(
            block_color=layout.block_color, square_color=layout.zone_colors[target]
        )
        return target, text
