"""Models of the benchmark's structural nouns for the sprite atlas: rings, ropes, square outlines, peg
stands and boards with a shaped hole.

Generic geometry only, in natural sizes (metres, resting on z = 0): no benchmark episode, scene or
seed is read. A model is a list of ``Part``s: a mesh, its colour (white unless shading within the
model matters: a two-tone stand, a hole's dark floor) whether its visible pixels are the region
the model's caption names, and the name of the part it is when that part is captioned on its own (a
square outline's tips and corners, a two-tone stand's lighter and darker side). A board's region is its hole: the floor seen through the cut-out, so the
caption "a star hole" owns those pixels and the board around them none. Ropes are beads along a smooth
random curve drawn from ``default_rng(model number)``, so the atlas is the same on every machine.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from functools import partial
from typing import Any, Final

import numpy as np
from shapely.geometry import MultiPolygon, Point, Polygon, box

from progport.pipeline.clip.concepts import CORNER, DARKER_SIDE, LIGHTER_SIDE, TIP

RGBA = tuple[float, float, float, float]
WHITE: Final[RGBA] = (1.0, 1.0, 1.0, 1.0)
BOARD_RGBA: Final[RGBA] = (0.80, 0.78, 0.74, 1.0)  # a light kit board, as the benchmark's kit
FLOOR_RGBA: Final[RGBA] = (0.22, 0.22, 0.24, 1.0)  # the floor of its hole
ROPE_MODELS: Final = 6
HOLE_BOARDS: Final = ("round", "square")  # one board model of each outline per hole shape
_BOARD_HEIGHT: Final = 0.01
_FLOOR_HEIGHT: Final = 0.004
CORNER_REACH: Final = 2.0  # a corner patch reaches this many bar widths from the corner along each bar


@dataclass(frozen=True)
class Part:
    """One piece of a model: a trimesh mesh, its colour, whether it shows the captioned region, and
    the name of the part it is (``concepts.PARTS``) if its pixels are captioned apart from the model's."""

    mesh: Any
    rgba: RGBA = WHITE
    region: bool = False
    part: str | None = None


Builder = Callable[[], list[Part]]


def _extruded(shape: Polygon | MultiPolygon, height: float, z0: float = 0.0) -> list[Any]:
    """Prisms of every polygon of ``shape`` from z0 to z0 + height."""
    from progport.tasks.assets import polygon_mesh

    polygons = shape.geoms if isinstance(shape, MultiPolygon) else (shape,)
    return [polygon_mesh.extrude(p, height, z0) for p in polygons if p.area > 0]


def _parts(meshes: Iterable[Any], rgba: RGBA = WHITE, region: bool = False) -> list[Part]:
    return [Part(m, rgba, region) for m in meshes]


def ring(outer: float, inner: float, height: float) -> list[Part]:
    """A flat ring (a towers-of-hanoi disk): an annulus ``height`` thick."""
    import trimesh

    mesh = trimesh.creation.annulus(r_min=inner, r_max=outer, height=height, sections=48)
    return [Part(mesh.apply_translation((0, 0, height / 2)))]


def torus(major: float, minor: float) -> list[Part]:
    """A round ring: a torus lying flat."""
    import trimesh

    mesh = trimesh.creation.torus(
        major_radius=major, minor_radius=minor, major_sections=48, minor_sections=12
    )
    return [Part(mesh.apply_translation((0, 0, minor)))]


def square_outline(side: float, bar: float, sides: int = 4) -> list[Part]:
    """A flat square outline (a zone marker) of bars ``bar`` wide; ``sides=3`` leaves the +x side open.

    Each corner is a patch of its own (``CORNER_REACH`` bar widths along both bars), named as the
    benchmark's align-rope names them: the open side's two ends are "tip"s, closed corners "corner"s.
    The bars between them are the rest of the outline; together they draw the same picture.
    """
    h, reach = side / 2, CORNER_REACH * bar
    frame = box(-h, -h, h, h).difference(box(-h + bar, -h + bar, h - bar, h - bar))
    if sides == 3:
        frame = frame.difference(box(h - bar, -h + bar, h, h - bar))
    corners, rest = [], frame
    for sx, sy in ((1, -1), (1, 1), (-1, -1), (-1, 1)):  # the +x side's corners (an open outline's tips) first
        x0, x1 = sorted((sx * h, sx * (h - reach)))
        y0, y1 = sorted((sy * h, sy * (h - reach)))
        patch = frame.intersection(box(x0, y0, x1, y1))
        rest = rest.difference(patch)
        name = TIP if sides == 3 and sx > 0 else CORNER
        corners += [Part(mesh, part=name) for mesh in _extruded(patch, 0.002)]
    return _parts(_extruded(rest, 0.002)) + corners


def rope_curve(model: int, beads: int, spacing: float) -> np.ndarray:
    """(beads, 2) bead centres along a smooth curve: a heading that swings by a few random sinusoids."""
    rng = np.random.default_rng(model)
    s = np.linspace(0.0, 1.0, beads)
    heading = np.zeros(beads)
    for k in (1, 2, 3):  # bends of up to about a half turn: arcs, S and U shapes
        heading += rng.uniform(-2.4, 2.4) / k * np.sin(math.pi * k * s + rng.uniform(0, 2 * math.pi))
    steps = spacing * np.stack([np.cos(heading), np.sin(heading)], axis=1)
    points = np.cumsum(steps, axis=0)
    return points - points.mean(axis=0)


def rope(model: int, beads: int = 20, radius: float = 0.0075) -> list[Part]:
    """A rope: ``beads`` touching spheres along ``rope_curve(model)``."""
    import trimesh

    parts = []
    for x, y in rope_curve(model, beads, 1.9 * radius):
        parts.append(
            Part(trimesh.creation.icosphere(subdivisions=1, radius=radius).apply_translation((x, y, radius)))
        )
    return parts


def stand(depth: float, length: float, peg_height: float, two_tone: bool) -> list[Part]:
    """A peg stand: a flat board (its two halves of two shades, or one) with three pegs along it.

    A two-tone board's -y half is rendered white and named the "lighter side", its +y half grey and
    the "darker side" (a tint multiplies both alike, so the white half stays the lighter one)."""
    import trimesh

    thickness, spacing = 0.01, length / 3
    grey: RGBA = (0.62, 0.62, 0.62, 1.0)
    halves = ((WHITE, LIGHTER_SIDE), (grey, DARKER_SIDE)) if two_tone else ((WHITE, None), (WHITE, None))
    parts = [
        Part(
            trimesh.creation.box(extents=(depth, length / 2, thickness)).apply_translation(
                (0, s * length / 4, thickness / 2)
            ),
            rgba,
            part=name,
        )
        for s, (rgba, name) in zip((-1, 1), halves, strict=True)
    ]
    for k in (-1, 0, 1):
        peg = trimesh.creation.cylinder(radius=0.005, height=peg_height, sections=16)
        parts.append(
            Part(peg.apply_translation((0, k * spacing, thickness + peg_height / 2)), (0.85, 0.85, 0.85, 1.0))
        )
    return parts


def hole_outline(shape: str) -> Polygon:
    """The outline of the hole that fits kit shape ``shape`` (its outline and the kit's clearance)."""
    from progport.tasks.assets.kit import hole_outline as kit_hole

    return kit_hole(shape)


def holed_board(shape: str, board: str) -> list[Part]:
    """A flat board ("round" or "square") with a ``shape``-shaped hole: the board's top layer is cut
    through, a dark floor (the region) fills the hole's bottom."""
    hole = hole_outline(shape)
    radius = float(max(Point(0, 0).distance(Point(x, y)) for x, y in hole.exterior.coords))
    outline = (
        Point(0, 0).buffer(radius + 0.012, quad_segs=16)
        if board == "round"
        else box(*(-(radius + 0.015),) * 2, *(radius + 0.015,) * 2)
    )
    top = _parts(_extruded(outline.difference(hole), _BOARD_HEIGHT), BOARD_RGBA)
    floor = _parts(_extruded(hole.buffer(0.0005), _FLOOR_HEIGHT), FLOOR_RGBA, region=True)
    return top + floor


def structure_models() -> dict[str, tuple[Builder, ...]]:
    """The models of every structural kind (and the extra models of the kit shapes "ring" and "square")."""
    return {
        "ring": (
            partial(ring, 0.034, 0.015, 0.015), partial(ring, 0.042, 0.015, 0.015), partial(ring, 0.05, 0.022, 0.01),
            partial(torus, 0.03, 0.008),
        ),
        "square": (
            partial(square_outline, 0.15, 0.012), partial(square_outline, 0.15, 0.02),
            partial(square_outline, 0.15, 0.03), partial(square_outline, 0.15, 0.012, 3),
            partial(square_outline, 0.15, 0.02, 3), partial(square_outline, 0.15, 0.03, 3),
        ),
        "rope": tuple(partial(rope, m) for m in range(ROPE_MODELS)),
        "stand": (
            partial(stand, 0.12, 0.36, 0.06, True), partial(stand, 0.12, 0.36, 0.06, False),
            partial(stand, 0.08, 0.3, 0.04, True),
        ),
    }  # fmt: skip


def hole_models(shape: str) -> tuple[Builder, ...]:
    """The board models of the hole kind of ``shape``."""
    return tuple(partial(holed_board, shape, board) for board in HOLE_BOARDS)
