"""put-blocks-in-bowls: put every block of one colour into bowls of another colour (one block per bowl)."""

from __future__ import annotations

from progport.core.vocabulary import colors_for
from progport.tasks.assets.blocks import BLOCK, block_urdf
from progport.tasks.assets.bowls import BOWL_INNER_RADIUS, BOWL_SIZE, bowl_urdf
from progport.tasks.base import Goal, Task, register_task
from progport.tasks.scene import Scene

MAX_BOWLS = 3
DISTRACTORS = 6
FOOTPRINT_BOWL = (0.12, 0.12, 0.0)


@register_task
class PutBlocksInBowls(Task):
    """Put all blocks of the named colour into bowls of the named colour.

    Task Description: 1-3 bowls of the place colour, 1..(number of bowls) blocks of the pick colour and
    6 distractors (blocks and bowls of other colours); "put the {pick_color} blocks in a
    {place_color} bowl". Each bowl holds one block.
    Randomizations: the two colours (from the split's colours), counts, poses and yaws, distractor
    kinds and colours.
    Success: fraction of the pick-colour blocks lying inside distinct place-colour bowls (block centre
    within 3 cm of the bowl centre); the step limit is the number of blocks + 1.
    """

    id = "put-blocks-in-bowls"
    template = "put the {pick_color} blocks in a {place_color} bowl"
    words = ("put", "the", "blocks", "in", "bowl")
    max_steps = MAX_BOWLS + 1

    def build(self, scene: Scene) -> None:
        rng = scene.rng
        colors = list(colors_for(scene.split))
        pick_color, place_color = (str(c) for c in rng.choice(colors, 2, replace=False))
        n_bowls = int(rng.integers(1, MAX_BOWLS + 1))
        n_blocks = int(rng.integers(1, n_bowls + 1))
        bowl_file, block_file = bowl_urdf(scene.assets), block_urdf(scene.assets, BLOCK)
        bowls = [self._bowl(scene, bowl_file, place_color) for _ in range(n_bowls)]
        blocks = [self._block(scene, block_file, pick_color) for _ in range(n_blocks)]
        others = [c for c in colors if c not in (pick_color, place_color)]
        for k in range(DISTRACTORS):
            color = others[k % len(others)]
            if rng.random() > 0.5:
                self._block(scene, block_file, color)
            else:
                self._bowl(scene, bowl_file, color)
        scene.add_goal(
            Goal(
                objects=tuple(blocks),
                targets=tuple(scene.pose(b) for b in bowls),
                metric="pose",
                pos_eps=BOWL_INNER_RADIUS - 0.5 * BLOCK.size[0],
                place_parts=tuple(bowls),
            )
        )
        scene.instruction = self.instruction(pick_color=pick_color, place_color=place_color)
        scene.max_steps = n_blocks + 1

    @staticmethod
    def _bowl(scene: Scene, urdf: object, color: str) -> int:
        pose = scene.random_pose(FOOTPRINT_BOWL, z=0.0)
        return scene.add(
            urdf,  # type: ignore[arg-type]
            pose,
            name=f"{color} bowl",
            category="bowl",
            concepts={"bowl", color},
            color=color,
            size=BOWL_SIZE,
            fixed=True,
        )

    @staticmethod
    def _block(scene: Scene, urdf: object, color: str) -> int:
        pose = scene.random_pose(BLOCK.size)
        return scene.add(
            urdf,  # type: ignore[arg-type]
            pose,
            name=f"{color} block",
            category="block",
            concepts={"block", color},
            color=color,
            size=BLOCK.size,
        )
