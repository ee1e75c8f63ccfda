"""separating-large-piles: push a pile of 15 large, heavy, high-friction blocks into the named square."""

from __future__ import annotations

from progport.tasks.assets.blocks import LARGE_BLOCK
from progport.tasks.base import register_task
from progport.tasks.piles import ColorPileTask


@register_task
class SeparatingLargePiles(ColorPileTask):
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
