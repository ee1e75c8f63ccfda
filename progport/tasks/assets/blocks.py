"""Cubic blocks and rectangular boxes: the movable props of the bowl, pile and box-packing tasks.

Small pile blocks are light; large pile blocks are bigger, heavier and have more friction, as in
the paper's separating-large-piles task.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from progport.tasks.assets.cache import AssetCache
from progport.tasks.assets.urdf import Contact, Link, Shape, write_link_urdf


@dataclass(frozen=True)
class BlockSpec:
    """Size (full extents, m), mass (kg) and lateral friction of a block kind."""

    size: tuple[float, float, float]
    mass: float
    friction: float


BLOCK = BlockSpec(size=(0.04, 0.04, 0.04), mass=0.05, friction=0.5)
SMALL_BLOCK = BlockSpec(size=(0.012, 0.012, 0.012), mass=0.01, friction=0.5)
LARGE_BLOCK = BlockSpec(size=(0.022, 0.022, 0.022), mass=0.06, friction=0.8)


def box_urdf(
    cache: AssetCache, size: tuple[float, float, float], mass: float = 0.05, friction: float = 0.5
) -> Path:
    """A solid box of full extents ``size`` (white; the scene colours it)."""
    params = {"size": [round(s, 6) for s in size], "mass": mass, "friction": friction}

    def build(folder: Path) -> str:
        link = Link(
            shapes=(Shape("box", tuple(size)),),
            mass=mass,
            contact=Contact(lateral_friction=friction),
        )
        return write_link_urdf(folder, "box", link)

    return cache.get("box", params, build)


def block_urdf(cache: AssetCache, spec: BlockSpec = BLOCK) -> Path:
    """A block of the given kind (``BLOCK``, ``SMALL_BLOCK`` or ``LARGE_BLOCK``)."""
    return box_urdf(cache, spec.size, spec.mass, spec.friction)
