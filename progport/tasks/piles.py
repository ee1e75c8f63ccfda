"""Shared scene and scripted oracle of the three pile-pushing tasks (small, large, location piles).

Scene (as in CLIPort's separating-piles): a pile of blocks scattered over a 20 x 20 cm patch in the
middle of the table and two 15 cm square zones elsewhere; the goal is to push every block into one
zone. The oracle sweeps: it pushes the block farthest from the target zone's centre towards the
centre with the spatula starting just behind it, so each stroke also carries the blocks in its path.
"""

from __future__ import annotations

import math
from abc import abstractmethod
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from progport.core.records import Action, Privileged, SE2Pose
from progport.core.vocabulary import colors_for
from progport.tasks.assets.blocks import BlockSpec, block_urdf
from progport.tasks.assets.zones import ZONE_SIZE, zone_urdf
from progport.tasks.base import Goal, Task
from progport.tasks.geometry import Pose, Region, make_pose, quat_yaw
from progport.tasks.reward import zone_fractions
from progport.tasks.scene import Scene

PILE_CENTRE = (0.5, 0.0)
PILE_HALF = 0.1  # the pile covers x, y within +-10 cm of PILE_CENTRE
ZONE_FOOTPRINT = (ZONE_SIZE, ZONE_SIZE, 0.0)
ZONE_MARGIN = 0.03  # squares keep this clear of the table border so spilled blocks stay reachable
BLADE_HALF = 0.003
BLADE_WIDTH = 0.09  # spatula blade width (progport.tasks.robot)
HEAP_PACKING = 1.6  # blocks heaped in front of the blade fill about 1/1.6 of the heap's area
MIN_STROKE = 0.02


@dataclass(frozen=True)
class PileLayout:
    """What a pile task decided: block spec and colour, the two zones' colours, which one is the target."""

    block: BlockSpec
    count: int
    block_color: str
    zone_colors: tuple[str, str]


class PileTask(Task):
    """Base of the pile tasks: subclasses choose colours/count and phrase the instruction."""

    primitive = "push"
    max_steps = 20

    @abstractmethod
    def layout(self, scene: Scene) -> PileLayout:
        """Choose the block kind, count and colours of this episode."""

    @abstractmethod
    def zone_poses(self, scene: Scene) -> tuple[Pose, Pose]:
        """Sample the two zone poses (the pile patch is already reserved)."""

    @abstractmethod
    def target_and_instruction(
        self, scene: Scene, zones: tuple[int, int], layout: PileLayout
    ) -> tuple[int, str]:
        """Index (0/1) of the target zone and the instruction."""

    def build(self, scene: Scene) -> None:
        layout = self.layout(scene)
        patch = 2 * PILE_HALF + layout.block.size[0] * 2
        scene.reserve(make_pose(*PILE_CENTRE), (patch, patch))
        poses = self.zone_poses(scene)
        zone_file = zone_urdf(scene.assets, ZONE_SIZE)
        zones = tuple(
            scene.add(
                zone_file,
                pose,
                name=f"{color} square",
                category="zone",
                concepts={"square", color},
                color=color,
                size=(ZONE_SIZE, ZONE_SIZE, 0.001),
                fixed=True,
            )
            for pose, color in zip(poses, layout.zone_colors, strict=True)
        )
        assert len(zones) == 2
        blocks = scatter_blocks(scene, layout)
        target, instruction = self.target_and_instruction(scene, (zones[0], zones[1]), layout)
        scene.settle(240)
        scene.add_goal(
            Goal(
                objects=tuple(blocks),
                targets=(poses[target],),
                metric="zone",
                zone=Region(poses[target], (ZONE_SIZE, ZONE_SIZE, 0.0)),
                replace=True,
                place_parts=(zones[target],),
            )
        )
        scene.instruction = instruction

    def oracle(self, scene: Scene, privileged: Privileged) -> Action | None:
        return sweep_action(scene, scene.goals[0])


class ColorPileTask(PileTask):
    """The pile tasks named by colour (small and large piles): three distinct colours, zones anywhere.

    Subclasses set ``block`` and ``count``; the instruction fills the task's template with the
    block colour and the target zone's colour.
    """

    template = "push the pile of {block_color} blocks into the {square_color} square"
    words = ("push", "the", "pile", "of", "blocks", "into")
    block: ClassVar[BlockSpec]
    count: ClassVar[int]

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
        text = self.instruction(block_color=layout.block_color, square_color=layout.zone_colors[target])
        return target, text


def scatter_blocks(scene: Scene, layout: PileLayout) -> list[int]:
    """Drop ``layout.count`` blocks over the pile patch, avoiding overlaps (extra layers when crowded)."""
    rng, spec = scene.rng, layout.block
    urdf = block_urdf(scene.assets, spec)
    side = spec.size[0]
    spacing = side * math.sqrt(2) + 1e-3
    placed: list[tuple[float, float, int]] = []
    blocks = []
    for _ in range(layout.count):
        layer, x, y = 0, 0.0, 0.0
        while True:  # up to 20 spots per layer, then one layer up
            for _try in range(20):
                x = PILE_CENTRE[0] + float(rng.uniform(-PILE_HALF, PILE_HALF))
                y = PILE_CENTRE[1] + float(rng.uniform(-PILE_HALF, PILE_HALF))
                if not any(lay == layer and math.hypot(x - px, y - py) < spacing for px, py, lay in placed):
                    break
            else:
                layer += 1
                continue
            break
        placed.append((x, y, layer))
        pose = make_pose(x, y, side / 2 + 0.002 + layer * (side + 0.004), float(rng.uniform(0, 2 * math.pi)))
        blocks.append(
            scene.add(
                urdf,
                pose,
                name=f"{layout.block_color} block",
                category="block",
                concepts={"block", layout.block_color},
                color=layout.block_color,
                size=spec.size,
            )
        )
    return blocks


def border_distance(zone: Region, point: tuple[float, float], direction: tuple[float, float]) -> float:
    """Distance from ``point`` (inside the square zone) along ``direction`` to the zone's border."""
    yaw = quat_yaw(zone.pose[1])
    c, s = math.cos(yaw), math.sin(yaw)
    px, py = point[0] - zone.pose[0][0], point[1] - zone.pose[0][1]
    local = (c * px + s * py, -s * px + c * py)
    heading = (c * direction[0] + s * direction[1], -s * direction[0] + c * direction[1])
    half = 0.5 * zone.size[0]
    t = math.inf
    for p_, d_ in zip(local, heading, strict=True):
        if d_ > 1e-9:
            t = min(t, (half - p_) / d_)
        elif d_ < -1e-9:
            t = min(t, (-half - p_) / d_)
    return max(t, 0.0)


def sweep_action(scene: Scene, goal: Goal) -> Action | None:
    """Push the block farthest from the zone centre (among those not fully inside) into the zone.

    The blade starts just behind that block and heads for the zone centre. The blocks in its swath
    heap up in front of the blade; the stroke stops where that heap (depth estimated from the
    swath's block area over the blade width) ends up centred in the zone along the stroke, never
    past the far border.
    """
    assert goal.zone is not None
    zone = goal.zone
    fractions = zone_fractions(scene, goal)
    todo = [i for i in range(len(goal.objects)) if fractions[i] < 1.0]
    if not todo:
        return None
    zx, zy = zone.pose[0][0], zone.pose[0][1]
    every = np.array([scene.pose(o)[0][:2] for o in goal.objects])
    positions = every[todo]
    k = int(np.argmax(np.hypot(positions[:, 0] - zx, positions[:, 1] - zy)))
    ox, oy = float(positions[k, 0]), float(positions[k, 1])
    side = float(scene.record(goal.objects[todo[k]]).info.size[0])
    half = 0.5 * side * math.sqrt(2)

    aim = (zx, zy)
    dist = math.hypot(aim[0] - ox, aim[1] - oy)
    if dist < 1e-3:
        return None
    dx, dy = (aim[0] - ox) / dist, (aim[1] - oy) / dist
    entry = border_distance(zone, aim, (-dx, -dy))  # aim -> near border along the stroke
    exit_ = border_distance(zone, aim, (dx, dy))  # aim -> far border
    span = entry + exit_
    # Blocks the blade will collect: inside its swath, ahead of the start, before the far border.
    rel = every - np.array([ox, oy])
    along = rel @ np.array([dx, dy])
    lateral = np.abs(rel @ np.array([-dy, dx]))
    swath = (lateral <= BLADE_WIDTH / 2 + side / 2) & (along >= -side) & (along <= dist + exit_)
    depth = max(side, HEAP_PACKING * int(swath.sum()) * side * side / BLADE_WIDTH)
    # Blade stop measured from the near border into the zone (s = 0 at the border).
    stop_in = float(np.clip(0.5 * (span - depth), 0.005, max(span - depth - 0.01, 0.005)))
    back = free_start(every, (ox, oy), (dx, dy), half + BLADE_HALF + 0.01, side)
    start = (ox - dx * back, oy - dy * back)
    end = (aim[0] - dx * (entry - stop_in), aim[1] - dy * (entry - stop_in))
    if (end[0] - start[0]) * dx + (end[1] - start[1]) * dy < MIN_STROKE:  # block already past the stop
        end = (start[0] + dx * (back + half + 0.01), start[1] + dy * (back + half + 0.01))
    start = clamp_to_workspace(start)
    return Action(SE2Pose(start[0], start[1], 0.0), SE2Pose(end[0], end[1], 0.0), "push")


def free_start(
    blocks: np.ndarray, origin: tuple[float, float], direction: tuple[float, float], back: float, side: float
) -> float:
    """Smallest distance behind ``origin`` (>= ``back``) where the lowering blade lands on no block."""
    dx, dy = direction
    for extra in np.arange(0.0, 0.061, 0.005):
        b = back + float(extra)
        sx, sy = origin[0] - dx * b, origin[1] - dy * b
        rel = blocks - np.array([sx, sy])
        along = np.abs(rel @ np.array([dx, dy]))
        lateral = np.abs(rel @ np.array([-dy, dx]))
        if not np.any((along < BLADE_HALF + side) & (lateral < BLADE_WIDTH / 2 + side)):
            return b
    return back


def clamp_to_workspace(point: tuple[float, float]) -> tuple[float, float]:
    """The nearest point of the workspace rectangle (a stroke cannot start outside it)."""
    from progport.core import workspace as ws

    return (float(np.clip(point[0], ws.X_MIN, ws.X_MAX)), float(np.clip(point[1], ws.Y_MIN, ws.Y_MAX)))
