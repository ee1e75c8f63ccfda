"""Bowls: a smooth visual mesh (trimesh annulus + floor disc) over a floor-and-staves collision shape.

Each bowl holds one 4 cm block; collision uses primitives so the bowl also works as a dynamic body.
"""

from __future__ import annotations

import math
from pathlib import Path

from progport.tasks.assets.cache import AssetCache
from progport.tasks.assets.urdf import Contact, Link, Shape, write_link_urdf, write_obj

BOWL_INNER_RADIUS = 0.05
BOWL_WALL = 0.006
BOWL_HEIGHT = 0.04
BOWL_FLOOR = 0.004
BOWL_SIZE = (2 * (BOWL_INNER_RADIUS + BOWL_WALL),) * 2 + (BOWL_HEIGHT,)
STAVES = 16


def bowl_urdf(cache: AssetCache) -> Path:
    """The standard bowl (origin at the floor's centre on the table)."""
    params = {
        "r": BOWL_INNER_RADIUS,
        "wall": BOWL_WALL,
        "h": BOWL_HEIGHT,
        "floor": BOWL_FLOOR,
        "staves": STAVES,
        "v": 2,
    }

    def build(folder: Path) -> str:
        import trimesh

        outer = BOWL_INNER_RADIUS + BOWL_WALL
        ring = trimesh.creation.annulus(r_min=BOWL_INNER_RADIUS, r_max=outer, height=BOWL_HEIGHT, sections=48)
        ring.apply_translation((0.0, 0.0, BOWL_HEIGHT / 2))
        floor = trimesh.creation.cylinder(radius=BOWL_INNER_RADIUS + 1e-4, height=BOWL_FLOOR, sections=48)
        floor.apply_translation((0.0, 0.0, BOWL_FLOOR / 2))
        bowl = trimesh.util.concatenate([ring, floor])
        assert isinstance(bowl, trimesh.Trimesh)
        write_obj(folder / "bowl.obj", [bowl], digits=8, normal_digits=None, named=False)
        shapes: list[Shape] = [
            Shape("mesh", (1.0, 1.0, 1.0), mesh="bowl.obj", extent=BOWL_SIZE, collision=False),
            Shape("cylinder", (BOWL_INNER_RADIUS, BOWL_FLOOR), xyz=(0.0, 0.0, BOWL_FLOOR / 2), visual=False),
        ]
        stave = 2 * outer * math.tan(math.pi / STAVES) + 1e-3
        r_mid = BOWL_INNER_RADIUS + BOWL_WALL / 2
        for k in range(STAVES):
            a = 2 * math.pi * k / STAVES
            shapes.append(
                Shape(
                    "box",
                    (BOWL_WALL, stave, BOWL_HEIGHT),
                    xyz=(r_mid * math.cos(a), r_mid * math.sin(a), BOWL_HEIGHT / 2),
                    rpy=(0.0, 0.0, a),
                    visual=False,
                )
            )
        return write_link_urdf(folder, "bowl", Link(shapes=tuple(shapes), mass=0.0, contact=Contact(0.6)))

    return cache.get("bowl", params, build)
