"""The assembling-kits kit: a 0.28 x 0.2 m plate with five shaped recesses at given yaws.

The plate is a dark base slab under a light top layer. Visually the top layer has five round
slots, each filled by a round tile with the shape's outline (plus clearance) cut out and turned to
the hole's yaw; plate and tiles are meshes built once (one per shape). For collision each slot's
cell of the plate minus a few-sided convex recess around its hole is split into one convex piece
per recess edge, written per episode with the small URDF that places the tiles. Hole footprints
are returned as polygons for painting the holes' virtual parts.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np
from shapely.geometry import MultiPolygon, Polygon, box

from progport.errors import ConfigError
from progport.tasks.assets import polygon_mesh, shapes
from progport.tasks.assets.cache import AssetCache
from progport.tasks.assets.urdf import RGBA, Contact, Link, Shape, write_link_urdf, write_obj

KIT_SIZE: Final = (0.28, 0.2)  # plate extents in its own frame (x, y), m
BASE_HEIGHT: Final = 0.004  # dark base slab, the floor of every recess
TOP_HEIGHT: Final = 0.006  # light top layer with the cut-outs (recess depth)
KIT_HEIGHT: Final = BASE_HEIGHT + TOP_HEIGHT
HOLE_CLEARANCE: Final = 0.0025  # outline grown by this much so a shape drops in
SLOT_RADIUS: Final = 0.0445  # round tile around each hole; slots 0.09 m apart keep a 1 mm wall
SLOTS: Final = ((-0.09, 0.045), (0.0, 0.045), (0.09, 0.045), (-0.045, -0.045), (0.045, -0.045))
TOP_RGBA: Final[RGBA] = (0.80, 0.78, 0.74, 1.0)
BASE_RGBA: Final[RGBA] = (0.22, 0.22, 0.24, 1.0)
_DISC_SIDES: Final = 48
# Cells of the plate, one per slot (kit frame x0, y0, x1, y1): each slot's hole lies inside its cell.
CELLS: Final = (
    (-0.14, 0.0, -0.045, 0.1),
    (-0.045, 0.0, 0.045, 0.1),
    (0.045, 0.0, 0.14, 0.1),
    (-0.14, -0.1, 0.0, 0.0),
    (0.0, -0.1, 0.14, 0.0),
)
HULL_BULGE: Final = 0.0015  # the collision recess may exceed the hole's hull by this much (m)


@dataclass(frozen=True)
class KitHole:
    """One recess: the shape it fits, the slot index (0..4) and its yaw in the kit frame (radians)."""

    shape: str
    slot: int
    yaw: float

    def __post_init__(self) -> None:
        shapes.spec(self.shape)
        if not 0 <= self.slot < len(SLOTS):
            raise ConfigError(f"kit hole slot {self.slot} is out of range (valid: 0..{len(SLOTS) - 1})")

    def local_pose(self) -> tuple[float, float, float]:
        """(x, y, yaw) of the hole centre in the kit frame; a shape fits when its centroid pose equals it."""
        x, y = SLOTS[self.slot]
        return (x, y, self.yaw)


def hole_outline(shape: str) -> Polygon:
    """Outline of the recess for ``shape`` in the hole frame (the shape's outline plus clearance)."""
    grown = shapes.outline(shape).buffer(HOLE_CLEARANCE, quad_segs=2, join_style="round")
    return polygon_mesh.as_polygon(grown.simplify(1e-5), f"{shape} hole")


def world_pose(kit_pose: tuple[float, float, float], hole: KitHole) -> tuple[float, float, float]:
    """World (x, y, yaw) of ``hole`` for a kit lying at world (x, y, yaw) ``kit_pose``."""
    kx, ky, kyaw = kit_pose
    hx, hy, hyaw = hole.local_pose()
    c, s = math.cos(kyaw), math.sin(kyaw)
    return (kx + c * hx - s * hy, ky + s * hx + c * hy, kyaw + hyaw)


def hole_footprint(kit_pose: tuple[float, float, float], hole: KitHole) -> Polygon:
    """World-frame outline of ``hole`` (what its virtual part covers in the segmentation)."""
    return polygon_mesh.posed(hole_outline(hole.shape), *world_pose(kit_pose, hole))


def _slot_disc(x: float = 0.0, y: float = 0.0) -> Polygon:
    disc = polygon_mesh.regular_polygon(_DISC_SIDES, SLOT_RADIUS)
    return Polygon([(px + x, py + y) for px, py in disc.exterior.coords])


def _plate_layer() -> Polygon:
    hx, hy = KIT_SIZE[0] / 2, KIT_SIZE[1] / 2
    plate = box(-hx, -hy, hx, hy)
    for x, y in SLOTS:
        plate = plate.difference(_slot_disc(x, y))
    return polygon_mesh.as_polygon(plate, "kit plate")


def _tile(shape: str) -> list[Polygon]:
    """The slot disc minus the hole; shapes with a counter (ring, letters R and A) leave an island."""
    rest = _slot_disc().difference(hole_outline(shape))
    pieces = list(rest.geoms) if isinstance(rest, MultiPolygon) else [rest]
    return [polygon_mesh.as_polygon(p, f"{shape} kit tile") for p in pieces]


def _layer_meshes(folder: Path, name: str, polys: Sequence[Polygon]) -> str:
    """Write ``name``.obj, the visual mesh of top-layer pieces ``polys``."""
    write_obj(folder / f"{name}.obj", [polygon_mesh.extrude(p, TOP_HEIGHT, BASE_HEIGHT) for p in polys])
    return f"{name}.obj"


def plate_mesh(cache: AssetCache) -> Path:
    """Visual mesh of the plate's top layer with its five round slots (cached once)."""
    layer = _plate_layer()
    params = {"layer": polygon_mesh.digest([layer]), "z": (BASE_HEIGHT, TOP_HEIGHT)}
    return cache.get("kit-plate", params, lambda folder: _layer_meshes(folder, "plate", [layer]))


def tile_mesh(cache: AssetCache, shape: str) -> Path:
    """Visual mesh of the round tile around ``shape``'s hole, in the hole frame (cached once per shape)."""
    pieces = _tile(shape)
    params = {"shape": shape, "tile": polygon_mesh.digest(pieces), "z": (BASE_HEIGHT, TOP_HEIGHT)}
    return cache.get("kit-tile", params, lambda folder: _layer_meshes(folder, "tile", pieces))


def _visual(mesh: Path, xyz: tuple[float, float, float], yaw: float) -> Shape:
    """A visual-only element showing the cached top-layer ``mesh`` (path relative to the kit's folder)."""
    extent = (2 * SLOT_RADIUS, 2 * SLOT_RADIUS, TOP_HEIGHT)
    rel = Path("..") / mesh.parent.name / mesh.name
    return Shape("mesh", (1.0, 1.0, 1.0), xyz=xyz, rpy=(0.0, 0.0, yaw), rgba=TOP_RGBA, mesh=str(rel),
                 extent=extent, collision=False)  # fmt: skip


def outer_simplify(hull: Polygon, tol: float = HULL_BULGE) -> Polygon:
    """A convex polygon containing ``hull`` with fewer edges: drop an edge by extending its neighbours.

    Edges are dropped greedily, smallest bulge first, while the new corner lies within ``tol`` of the
    dropped edge.
    """
    pts = [np.asarray(p) for p in np.asarray(polygon_mesh.as_polygon(hull, "hull").exterior.coords)[:-1]]
    while len(pts) > 4:
        best: tuple[float, int, np.ndarray] | None = None
        n = len(pts)
        for i in range(n):
            a0, a1 = pts[i - 1], pts[i]  # edge before
            b0, b1 = pts[(i + 1) % n], pts[(i + 2) % n]  # edge after the dropped edge (pts[i], pts[i+1])
            da, db = a1 - a0, b1 - b0
            den = da[0] * db[1] - da[1] * db[0]
            if den <= 1e-12:  # neighbours parallel or diverging: they never meet outside
                continue
            t = ((b0[0] - a0[0]) * db[1] - (b0[1] - a0[1]) * db[0]) / den
            q = a0 + t * da
            edge = b0 - a1
            bulge = abs(edge[0] * (q[1] - a1[1]) - edge[1] * (q[0] - a1[0])) / max(
                float(np.hypot(*edge)), 1e-12
            )
            if t >= 1.0 and bulge <= tol and (best is None or bulge < best[0]):
                best = (bulge, i, q)
        if best is None:
            break
        _, i, q = best
        j = (i + 1) % n
        pts = [q if k == i else p for k, p in enumerate(pts) if k != j]
    return polygon_mesh.as_polygon(Polygon(pts), "simplified hull")


def recess(hole: KitHole) -> Polygon:
    """Collision outline (kit frame) of ``hole``'s recess: a few-sided convex polygon around the hole."""
    hull = hole_outline(hole.shape).convex_hull
    return polygon_mesh.posed(outer_simplify(Polygon(hull.exterior.coords)), *hole.local_pose())


def _cell_parts(cell: Polygon, hull: Polygon, centre: tuple[float, float]) -> list[Polygon]:
    """``cell`` minus the convex ``hull`` as one convex piece per hull edge (radial cuts from ``centre``)."""
    c = np.asarray(centre, dtype=np.float64)
    pts = np.asarray(hull.exterior.coords)[:-1]
    pieces = []
    for i in range(len(pts)):
        a, b = pts[i], pts[(i + 1) % len(pts)]
        far_a, far_b = c + 100.0 * (a - c), c + 100.0 * (b - c)  # rays far beyond the cell
        wedge = Polygon([tuple(a), tuple(b), tuple(far_b), tuple(far_a)])
        piece = wedge.intersection(cell)
        if isinstance(piece, Polygon) and piece.area > 1e-9:
            pieces.append(polygon_mesh.as_polygon(piece, "kit collision piece"))
    return pieces


def top_collision(holes: Sequence[KitHole]) -> list[Polygon]:
    """Convex parts (kit frame) of the top layer's collision: each slot's cell minus its hole's recess.

    Recess walls follow the hole's convex hull (at most ``HULL_BULGE`` wider), so a shape still drops
    in and cannot turn, while each hole costs only about ten contact pieces.
    """
    parts: list[Polygon] = []
    for h in holes:
        x0, y0, x1, y1 = CELLS[h.slot]
        parts += _cell_parts(box(x0, y0, x1, y1), recess(h), SLOTS[h.slot])
    return parts


def kit_urdf(cache: AssetCache, holes: Sequence[KitHole]) -> Path:
    """URDF of a static kit whose slots hold ``holes`` (one per slot); origin at the plate's bottom centre.

    Visuals reuse the cached plate and tile meshes; the episode's own folder holds only the URDF and
    the top layer's collision OBJ (about 40 kB).
    """
    slots = sorted(h.slot for h in holes)
    if slots != list(range(len(SLOTS))):
        raise ConfigError(f"a kit needs one hole per slot 0..{len(SLOTS) - 1}; got slots {slots}")
    ordered = sorted(holes, key=lambda h: h.slot)
    plate = plate_mesh(cache)
    tiles = {h.shape: tile_mesh(cache, h.shape) for h in ordered}
    pieces = top_collision(ordered)
    params = {
        "holes": [(h.shape, h.slot, round(h.yaw, 6)) for h in ordered],
        "collision": polygon_mesh.digest(pieces),
        "visual": [plate.parent.name, *(tiles[h.shape].parent.name for h in ordered)],
    }

    def build(folder: Path) -> str:
        parts = [polygon_mesh.extrude(p, TOP_HEIGHT, BASE_HEIGHT) for p in pieces]
        write_obj(folder / "top_collision.obj", parts)
        extent = (KIT_SIZE[0], KIT_SIZE[1], TOP_HEIGHT)
        shapes_ = [
            Shape(
                "box",
                (KIT_SIZE[0], KIT_SIZE[1], BASE_HEIGHT),
                xyz=(0.0, 0.0, BASE_HEIGHT / 2),
                rgba=BASE_RGBA,
            ),
            Shape("mesh", (1.0, 1.0, 1.0), mesh="top_collision.obj", extent=extent, visual=False),
            _visual(plate, (0.0, 0.0, 0.0), 0.0),
        ]
        for h in ordered:
            x, y, yaw = h.local_pose()
            shapes_.append(_visual(tiles[h.shape], (x, y, 0.0), round(yaw, 6)))
        link = Link(shapes=tuple(shapes_), mass=0.0, contact=Contact(lateral_friction=0.6))
        return write_link_urdf(folder, "kit", link)

    return cache.get("kit", params, build)
