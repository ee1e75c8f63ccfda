"""The brown open-topped container of any size: a floor plate and four walls around a given interior."""

from __future__ import annotations

from pathlib import Path

from progport.tasks.assets.cache import AssetCache
from progport.tasks.assets.urdf import Contact, Link, Shape, write_link_urdf

WALL = 0.005  # wall and floor thickness (m)


def container_size(interior: tuple[float, float, float]) -> tuple[float, float, float]:
    """Outer extents of a container whose interior is ``interior`` (x, y, wall height)."""
    return (interior[0] + 2 * WALL, interior[1] + 2 * WALL, interior[2] + WALL)


def container_urdf(cache: AssetCache, interior: tuple[float, float, float]) -> Path:
    """An open box: floor on z = 0 .. WALL, walls up to ``WALL + interior[2]``; origin at the floor centre."""
    ix, iy, iz = interior
    params = {"interior": [round(v, 6) for v in interior], "wall": WALL}

    def build(folder: Path) -> str:
        ox, oy = ix + 2 * WALL, iy + 2 * WALL
        zc = WALL + iz / 2
        shapes = (
            Shape("box", (ox, oy, WALL), xyz=(0.0, 0.0, WALL / 2)),
            Shape("box", (WALL, oy, iz), xyz=(-(ix + WALL) / 2, 0.0, zc)),
            Shape("box", (WALL, oy, iz), xyz=((ix + WALL) / 2, 0.0, zc)),
            Shape("box", (ix, WALL, iz), xyz=(0.0, -(iy + WALL) / 2, zc)),
            Shape("box", (ix, WALL, iz), xyz=(0.0, (iy + WALL) / 2, zc)),
        )
        return write_link_urdf(folder, "container", Link(shapes=shapes, mass=0.0, contact=Contact(0.6)))

    return cache.get("container", params, build)
