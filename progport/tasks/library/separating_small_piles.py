"""separating-small-piles: push a pile of 50 small blocks into the square of the named colour."""

from __future__ import annotations

from progport.tasks.assets.blocks import SMALL_BLOCK
from progport.tasks.base import register_task
from progport.tasks.piles import ColorPileTask


@register_task
class SeparatingSmallPiles(ColorPileTask):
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
