"""The 20 kitting shapes (letters R A T G V E L M and 12 geometric shapes) as extruded 2-D outlines.

Each outline is registered with its rotational symmetry (the yaw period the pose reward works
modulo) and normalised so its area centroid is the body origin and its circumradius is
``SHAPE_RADIUS`` (8 cm across, small enough that five fit a 0.28 x 0.2 m kit in any yaw).
Colour is set per episode on the loaded body; the asset itself is colourless (white).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np
from shapely import affinity
from shapely.geometry import LineString, Point, Polygon
from shapely.ops import unary_union

from progport.core import vocabulary
from progport.errors import UnknownNameError
from progport.tasks.assets import polygon_mesh
from progport.tasks.assets.cache import AssetCache
from progport.tasks.assets.urdf import Contact, Link, Shape, write_link_urdf, write_obj

SHAPE_RADIUS: Final = 0.04  # circumradius about the centroid (m)
SHAPE_HEIGHT: Final = 0.02  # extrusion thickness (m)
SHAPE_MASS: Final = 0.05  # kg
SHAPE_FRICTION: Final = 0.6
ANY_YAW: Final = 0.0  # symmetry period meaning "every yaw is equivalent" (circle, ring)
NO_SYMMETRY: Final = 2.0 * math.pi


@dataclass(frozen=True)
class ShapeSpec:
    """One kitting shape: its instruction name, file-safe key, yaw symmetry period and outline builder."""

    name: str
    key: str
    symmetry: float
    build: Callable[[], Polygon]

    @property
    def words(self) -> frozenset[str]:
        """Lower-case words of the instruction name ("letter R shape" -> letter, r, shape)."""
        return frozenset(w.lower() for w in self.name.split())


SHAPE_SPECS: dict[str, ShapeSpec] = {}


def _shape(name: str, symmetry: float) -> Callable[[Callable[[], Polygon]], Callable[[], Polygon]]:
    """Decorator registering a raw outline builder (any scale, any origin) for vocabulary shape ``name``."""

    def decorate(fn: Callable[[], Polygon]) -> Callable[[], Polygon]:
        key = name.lower().replace(" shape", "").replace(" ", "_")
        SHAPE_SPECS[name] = ShapeSpec(name=name, key=key, symmetry=symmetry, build=fn)
        return fn

    return decorate


def _strokes(paths: list[list[tuple[float, float]]], width: float = 1.3) -> Polygon:
    """Block-letter outline: polylines on a 4 x 5 letter box thickened to ``width`` with square corners."""
    parts = [
        LineString(p).buffer(width / 2, cap_style="square", join_style="mitre", mitre_limit=2.0)
        for p in paths
    ]
    letter = unary_union(parts)
    # Letters are drawn upright for a reader across the table: letter-right = +y, letter-up = -x.
    return polygon_mesh.as_polygon(affinity.rotate(letter, 90.0, origin=(0.0, 0.0)), "letter")


@_shape("letter R shape", NO_SYMMETRY)
def _letter_r() -> Polygon:
    return _strokes([[(0, 0), (0, 5), (3.2, 5), (3.2, 2.6), (0, 2.6)], [(1.2, 2.6), (3.4, 0)]])


@_shape("letter A shape", NO_SYMMETRY)
def _letter_a() -> Polygon:
    return _strokes([[(0, 0), (1.4, 5), (2.6, 5), (4, 0)], [(0.8, 1.8), (3.2, 1.8)]])


@_shape("letter T shape", NO_SYMMETRY)
def _letter_t() -> Polygon:
    return _strokes([[(0, 5), (4, 5)], [(2, 5), (2, 0)]])


@_shape("letter G shape", NO_SYMMETRY)
def _letter_g() -> Polygon:
    return _strokes([[(3.6, 5), (0, 5), (0, 0), (3.6, 0), (3.6, 2.4), (2, 2.4)]])


@_shape("letter V shape", NO_SYMMETRY)
def _letter_v() -> Polygon:
    return _strokes([[(0, 5), (1.5, 0), (2.5, 0), (4, 5)]])


@_shape("letter E shape", NO_SYMMETRY)
def _letter_e() -> Polygon:
    return _strokes([[(3.4, 5), (0, 5), (0, 0), (3.4, 0)], [(0, 2.5), (2.8, 2.5)]])


@_shape("letter L shape", NO_SYMMETRY)
def _letter_l() -> Polygon:
    return _strokes([[(0, 5), (0, 0), (3.2, 0)]])


@_shape("letter M shape", NO_SYMMETRY)
def _letter_m() -> Polygon:
    return _strokes([[(0, 0), (0, 5), (2, 2.2), (4, 5), (4, 0)]], width=1.2)


@_shape("triangle", 2.0 * math.pi / 3.0)
def _triangle() -> Polygon:
    return polygon_mesh.regular_polygon(3, phase=math.pi / 2)


@_shape("square", math.pi / 2.0)
def _square() -> Polygon:
    return polygon_mesh.regular_polygon(4, phase=math.pi / 4)


@_shape("plus", math.pi / 2.0)
def _plus() -> Polygon:
    bar = Polygon([(-3, -1), (3, -1), (3, 1), (-3, 1)])
    return polygon_mesh.as_polygon(unary_union([bar, affinity.rotate(bar, 90.0)]), "plus")


@_shape("diamond", math.pi)
def _diamond() -> Polygon:
    return Polygon([(1.6, 0), (0, 1), (-1.6, 0), (0, -1)])


@_shape("pentagon", 2.0 * math.pi / 5.0)
def _pentagon() -> Polygon:
    return polygon_mesh.regular_polygon(5, phase=math.pi / 2)


@_shape("rectangle", math.pi)
def _rectangle() -> Polygon:
    return Polygon([(-1.8, -1), (1.8, -1), (1.8, 1), (-1.8, 1)])


@_shape("flower", math.pi / 2.0)
def _flower() -> Polygon:
    petals = [
        Point(1.25 * math.cos(a), 1.25 * math.sin(a)).buffer(0.85, 6) for a in np.arange(4) * math.pi / 2
    ]
    return polygon_mesh.as_polygon(unary_union([Point(0, 0).buffer(1.0, 6), *petals]), "flower")


@_shape("star", 2.0 * math.pi / 5.0)
def _star() -> Polygon:
    angles = math.pi / 2 + np.arange(10) * math.pi / 5
    radii = np.where(np.arange(10) % 2 == 0, 1.0, 0.45)
    return Polygon(np.stack([radii * np.cos(angles), radii * np.sin(angles)], axis=1))


@_shape("circle", ANY_YAW)
def _circle() -> Polygon:
    return polygon_mesh.regular_polygon(32)


@_shape("ring", ANY_YAW)
def _ring() -> Polygon:
    # 12 sides: each side bulges under half a pixel (1.4 mm) and each is one convex collision part.
    return polygon_mesh.regular_polygon(12).difference(polygon_mesh.regular_polygon(12, radius=0.55))


@_shape("hexagon", math.pi / 3.0)
def _hexagon() -> Polygon:
    return polygon_mesh.regular_polygon(6)


@_shape("heart", NO_SYMMETRY)
def _heart() -> Polygon:
    lobes = [Point(-0.5, 0.3).buffer(0.55, 6), Point(0.5, 0.3).buffer(0.55, 6)]
    tip = Polygon([(-1.0, 0.15), (1.0, 0.15), (0.0, -1.1)])
    heart = unary_union([*lobes, tip]).simplify(1e-3)
    # The tip points to the reader across the table (+x after the letters' convention).
    return polygon_mesh.as_polygon(affinity.rotate(heart, 90.0, origin=(0.0, 0.0)), "heart")


def spec(name: str) -> ShapeSpec:
    """The registered shape called ``name`` (a vocabulary.SHAPES entry)."""
    try:
        return SHAPE_SPECS[name]
    except KeyError:
        raise UnknownNameError(
            f"unknown kitting shape {name!r} (valid: {', '.join(vocabulary.SHAPES)})"
        ) from None


def symmetry(name: str) -> float:
    """Yaw period of shape ``name`` in radians (2*pi: none; ``ANY_YAW`` (0): every yaw is equivalent)."""
    return spec(name).symmetry


def outline(name: str) -> Polygon:
    """Outline of shape ``name`` in its body frame: centroid at the origin, circumradius ``SHAPE_RADIUS``."""
    raw = polygon_mesh.as_polygon(spec(name).build(), name)
    c = raw.centroid
    centred = affinity.translate(raw, -c.x, -c.y)
    pts = np.asarray(centred.exterior.coords)
    scale = SHAPE_RADIUS / float(np.max(np.hypot(pts[:, 0], pts[:, 1])))
    return polygon_mesh.as_polygon(affinity.scale(centred, scale, scale, origin=(0.0, 0.0)), name)


def concepts(name: str, color: str | None) -> frozenset[str]:
    """ObjectInfo concepts of a ``color`` shape ``name``: the name's words plus the colour word."""
    words = spec(name).words
    return words | {color} if color else words


def _write_shape(folder: Path, name: str, height: float) -> str:
    poly = outline(name)
    key = spec(name).key
    visual = polygon_mesh.extrude(poly, height, -height / 2)
    parts = [polygon_mesh.extrude(p, height, -height / 2) for p in polygon_mesh.convex_parts(poly)]
    write_obj(folder / f"{key}.obj", [visual])
    write_obj(folder / f"{key}_collision.obj", parts)
    x0, y0, x1, y1 = poly.bounds
    extent = (x1 - x0, y1 - y0, height)
    link = Link(
        shapes=(
            Shape("mesh", (1.0, 1.0, 1.0), mesh=f"{key}.obj", extent=extent, collision=False),
            Shape("mesh", (1.0, 1.0, 1.0), mesh=f"{key}_collision.obj", extent=extent, visual=False),
        ),
        mass=SHAPE_MASS,
        contact=Contact(lateral_friction=SHAPE_FRICTION),
    )
    return write_link_urdf(folder, key, link)


def shape_urdf(name: str, cache: AssetCache, height: float = SHAPE_HEIGHT) -> Path:
    """Path of the URDF of shape ``name`` (built once into ``cache``); its body origin is the centroid at mid-height."""
    params = {
        "name": name,
        "outline": polygon_mesh.digest([outline(name)]),
        "height": height,
        "mass": SHAPE_MASS,
        "mu": SHAPE_FRICTION,
    }
    return cache.get("shape", params, lambda folder: _write_shape(folder, name, height))
