"""Square target zones drawn on the table: a flat square or a thin outline, visual only (no collision).

Having no collision keeps pushed blocks from snagging on the zone; the zone still shows in the
heightmap colour and segmentation.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from progport.errors import ConfigError
from progport.tasks.assets.cache import AssetCache
from progport.tasks.assets.urdf import Link, Shape, write_link_urdf

ZONE_SIZE = 0.15
ZONE_THICKNESS = 0.001
OUTLINE_WIDTH = 0.008
ZoneStyle = Literal["flat", "outline"]


def zone_urdf(cache: AssetCache, size: float = ZONE_SIZE, style: ZoneStyle = "flat") -> Path:
    """A ``size`` x ``size`` square zone (origin at its centre on the table)."""
    if style not in ("flat", "outline"):
        raise ConfigError(f"zone style {style!r} is unknown (valid: flat, outline)")
    params = {"size": round(size, 6), "style": style, "t": ZONE_THICKNESS, "w": OUTLINE_WIDTH}

    def build(folder: Path) -> str:
        t, w, h = ZONE_THICKNESS, OUTLINE_WIDTH, size / 2
        if style == "flat":
            shapes: tuple[Shape, ...] = (
                Shape("box", (size, size, t), xyz=(0.0, 0.0, t / 2), collision=False),
            )
        else:
            shapes = (
                Shape("box", (size, w, t), xyz=(0.0, -h + w / 2, t / 2), collision=False),
                Shape("box", (size, w, t), xyz=(0.0, h - w / 2, t / 2), collision=False),
                Shape("box", (w, size - 2 * w, t), xyz=(-h + w / 2, 0.0, t / 2), collision=False),
                Shape("box", (w, size - 2 * w, t), xyz=(h - w / 2, 0.0, t / 2), collision=False),
            )
        return write_link_urdf(folder, "zone", Link(shapes=shapes, mass=0.0))

    return cache.get("zone", params, build)
