"""separating-location-piles: push the pile into the left or right one of two same-coloured squares."""

from __future__ import annotations

from progport.core.vocabulary import colors_for
from progport.core.workspace import X_MAX, X_MIN, Y_MAX, Y_MIN
from progport.tasks.assets.blocks import SMALL_BLOCK
from progport.tasks.base import register_task
from progport.tasks.geometry import Pose, Region, make_pose
from progport.tasks.piles import PILE_CENTRE, PILE_HALF, ZONE_FOOTPRINT, ZONE_MARGIN, PileLayout, PileTask
from progport.tasks.scene import Scene

SIDES = ("left", "right")  # left = -y, right = +y (workspace.DIRECTIONS)


def side_region(side: str) -> Region:
    """The half of the table left (-y) or right (+y) of the pile patch."""
    inner = PILE_CENTRE[1] - PILE_HALF if side == "left" else PILE_CENTRE[1] + PILE_HALF
    outer = Y_MIN if side == "left" else Y_MAX
    cy = 0.5 * (inner + outer)
    return Region(make_pose(0.5 * (X_MIN + X_MAX), cy), (X_MAX - X_MIN, abs(outer - inner), 0.0))


@register_task
class SeparatingLocationPiles(PileTask):
    """Push the pile of 50 small blocks into the left or the right square (both squares share a colour).

    Task Description: 50 small blocks of one colour in the middle of the table, one 15 cm square on
    its left (-y) and one on its right (+y), both of another colour; "push the pile of {block_color}
    blocks into the {loc} square" with loc "left" or "right". Compositional: test split only.
    Randomizations: the two colours, square poses (each on its side of the pile) and yaws, block
    positions and yaws, the named side.
    Success: fraction of the blocks' volume inside the named square.
    """

    id = "separating-location-piles"
    template = "push the pile of {block_color} blocks into the {loc} square"
    words = ("push", "the", "pile", "of", "blocks", "into")
    splits = ("test", "val")  # unseen words only: test to report, val to select on

    def layout(self, scene: Scene) -> PileLayout:
        block, zone = (str(c) for c in scene.rng.choice(colors_for(scene.split), 2, replace=False))
        return PileLayout(SMALL_BLOCK, 50, block, (zone, zone))

    def zone_poses(self, scene: Scene) -> tuple[Pose, Pose]:
        left = scene.random_pose(ZONE_FOOTPRINT, z=0.0, margin=ZONE_MARGIN, within=side_region("left"))
        right = scene.random_pose(ZONE_FOOTPRINT, z=0.0, margin=ZONE_MARGIN, within=side_region("right"))
        return left, right

    def target_and_instruction(
        self, scene: Scene, zones: tuple[int, int], layout: PileLayout
    ) -> tuple[int, str]:
        target = int(scene.rng.integers(2))
        text = self.instruction(block_color=layout.block_color, loc=SIDES[target])
        return target, text
