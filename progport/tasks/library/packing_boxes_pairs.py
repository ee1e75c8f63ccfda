"""packing-boxes-pairs: tightly pack the boxes of one or two named colours into the brown container."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from progport.core.vocabulary import colors_for
from progport.tasks.assets.blocks import box_urdf
from progport.tasks.assets.containers import WALL, container_size
from progport.tasks.base import Goal, Task, register_task
from progport.tasks.geometry import Region, make_pose, multiply
from progport.tasks.library._brown_box import add_brown_box
from progport.tasks.scene import Scene

MIN_BOX = 0.05  # smallest box side (m)
MARGIN = 0.01  # gap between neighbouring boxes in the packed layout
HEIGHT = 0.05  # box height and container wall height
DISTRACTORS = 4


@dataclass(frozen=True)
class Cell:
    """An axis-aligned cell of the container interior (container frame, metres)."""

    lower: tuple[float, float]
    upper: tuple[float, float]


def split_cells(rng: np.random.Generator, cell: Cell) -> list[Cell]:
    """Recursively cut ``cell`` along random axes while a side exceeds two minimum boxes (Ravens' KD split)."""
    size = np.subtract(cell.upper, cell.lower)
    can = size > 2 * MIN_BOX
    if not can.any():
        return [cell]
    axis = int(rng.choice(2, p=can / can.sum()))
    cut = cell.lower[axis] + MIN_BOX + float(rng.random()) * (size[axis] - 2 * MIN_BOX)
    upper1, lower2 = list(cell.upper), list(cell.lower)
    upper1[axis] = cut - MARGIN / 2
    lower2[axis] = cut + MARGIN / 2
    first = Cell(cell.lower, (upper1[0], upper1[1]))
    second = Cell((lower2[0], lower2[1]), cell.upper)
    return split_cells(rng, first) + split_cells(rng, second)


@register_task
class PackingBoxesPairs(Task):
    """Pack all boxes of the named colours into the brown box; they fill it exactly.

    Task Description: a brown open container whose interior is split into tightly fitting boxes
    (1 cm gaps) of one or two colours, scattered on the table, plus 4 distractor boxes of other
    colours; "pack all the {colors} blocks into the brown box".
    Randomizations: container size (5-30 cm per side) and pose, the KD split, the two colours (the
    split's colours except brown), each box's colour among them, distractor sizes/colours, all poses.
    Success: volume fraction of the named boxes inside the container's footprint.
    """

    id = "packing-boxes-pairs"
    template = "pack all the {colors} blocks into the brown box"
    words = ("pack", "all", "the", "blocks", "into")
    max_steps = 20

    def build(self, scene: Scene) -> None:
        rng = scene.rng
        colors = [c for c in colors_for(scene.split) if c != "brown"]
        interior = (float(rng.uniform(0.05, 0.3)), float(rng.uniform(0.05, 0.3)), HEIGHT)
        outer = container_size(interior)
        box_pose = scene.random_pose(outer, z=0.0)
        container = add_brown_box(scene, interior, box_pose)
        half = (interior[0] / 2 - MARGIN / 2, interior[1] / 2 - MARGIN / 2)
        cells = split_cells(rng, Cell((-half[0], -half[1]), half))
        chosen = [str(c) for c in rng.choice(colors, 2, replace=False)]
        packed, targets, used = [], [], []
        for cell in cells:
            size = (cell.upper[0] - cell.lower[0], cell.upper[1] - cell.lower[1], HEIGHT)
            centre = (0.5 * (cell.lower[0] + cell.upper[0]), 0.5 * (cell.lower[1] + cell.upper[1]))
            target = multiply(box_pose, make_pose(centre[0], centre[1], WALL + HEIGHT / 2))
            color = chosen[int(rng.integers(2))]
            packed.append(self._box(scene, size, color))
            targets.append(target)
            used.append(color)
        others = [c for c in colors if c not in chosen]
        for k in range(DISTRACTORS):
            cell = cells[int(rng.integers(len(cells)))]
            size = (cell.upper[0] - cell.lower[0], cell.upper[1] - cell.lower[1], HEIGHT)
            self._box(scene, size, others[k % len(others)])
        named = [c for c in chosen if c in used]
        scene.add_goal(
            Goal(
                objects=tuple(packed),
                targets=tuple(targets),
                metric="zone",
                zone=Region(box_pose, (interior[0], interior[1], HEIGHT + WALL)),
                matches=tuple(tuple(i == j for j in range(len(packed))) for i in range(len(packed))),
                symmetries=(math.pi,) * len(packed),  # a box fits its slot turned by 180 degrees
                place_parts=(container,),
            )
        )
        scene.instruction = self.instruction(colors=" and ".join(named))

    @staticmethod
    def _box(scene: Scene, size: tuple[float, float, float], color: str) -> int:
        return scene.add(
            box_urdf(scene.assets, size),
            scene.random_pose(size),
            name=f"{color} block",
            category="block",
            concepts={"block", color},
            color=color,
            size=size,
        )
