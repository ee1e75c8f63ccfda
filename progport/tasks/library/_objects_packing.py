"""Scene building shared by packing-objects-seq and -group: a brown box split into slots, one object per slot.

As in CLIPort's Google-object tasks, the box (20-35 cm a side, 5 cm deep) is split by a random k-d
tree into slots, one object is chosen per slot and sized for it, and all objects start scattered on
the table outside the box, so every object of the episode would fit in the box at once. The oracle's
place pose for an object is its slot, long side along the slot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from progport.tasks.assets.containers import WALL
from progport.tasks.assets.objects.slots import Slot, split_container
from progport.tasks.assets.objects.source import Fitted, ObjectSource
from progport.tasks.geometry import Pose, Region, make_pose, multiply
from progport.tasks.library._brown_box import add_brown_box
from progport.tasks.scene import Scene

BOX_SIDES = (0.2, 0.35)  # outer side range of the box (m), as CLIPort's zone_size
BOX_HEIGHT = 0.05
SYMMETRY = math.pi  # objects are aligned with their slot either way round


@dataclass(frozen=True)
class Packed:
    """One object of the episode: its body id, what was loaded, and its place pose in the box."""

    body: int
    fitted: Fitted
    target: Pose


def add_box(scene: Scene) -> tuple[int, Region, list[Slot]]:
    """A brown box of random size and pose, the region that counts as inside it, and its floor's slots."""
    rng = scene.rng
    outer = (float(rng.uniform(*BOX_SIDES)), float(rng.uniform(*BOX_SIDES)), BOX_HEIGHT)
    interior = (outer[0] - 2 * WALL, outer[1] - 2 * WALL, BOX_HEIGHT - WALL)
    pose = scene.random_pose(outer, z=0.0)
    box = add_brown_box(scene, interior, pose)
    return box, Region(pose, outer), split_container(rng, (interior[0], interior[1]))


def slot_pose(box: Pose, slot: Slot, yaw: float) -> Pose:
    """World pose of an object lying in ``slot`` of the box at ``box`` turned by ``yaw`` (slot frame)."""
    local = make_pose(slot.center[0], slot.center[1], 0.0, slot.yaw + yaw)
    return multiply(box, local)


def fill_slots(
    scene: Scene, source: ObjectSource, box: int, slots: list[Slot], names: list[str]
) -> list[Packed]:
    """Give ``names[i]`` a slot (bigger objects to bigger slots), load each object scattered on the table.

    Returned in the order of ``names``.
    """
    by_area = sorted(range(len(slots)), key=lambda k: -slots[k].size[0] * slots[k].size[1])
    by_size = sorted(range(len(names)), key=lambda i: -source.footprint(names[i]))
    slot_of = dict(zip(by_size, by_area, strict=False))
    box_pose = scene.pose(box)
    packed = []
    for i, name in enumerate(names):
        slot = slots[slot_of[i]]
        fitted = source.fit(name, slot, scene.assets)
        pose = scene.random_pose(fitted.size, z=fitted.rest_z, margin=0.005)
        body = scene.add(
            fitted.urdf,
            pose,
            name=name,
            category=name,
            concepts=fitted.concepts,
            color=fitted.color,
            size=fitted.size,
            scale=fitted.scale,
            recolor=False,
        )
        packed.append(Packed(body, fitted, slot_pose(box_pose, slot, fitted.yaw)))
    return packed
