"""Scene pieces shared by the kitting-shape tasks: adding shapes and boxes, footprints, box progress.

The packing, preposition, pushing and kit tasks all place extruded shapes (``assets.shapes``) and
judge them by their true outline, not their bounding box: an object counts as inside a region by
the fraction of its outline's area that lies in it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from shapely.geometry import Polygon

from progport.core import workspace as ws
from progport.tasks.assets import polygon_mesh, shapes
from progport.tasks.assets.containers import WALL, container_size, container_urdf
from progport.tasks.base import Goal, Task
from progport.tasks.geometry import Pose, Region, Vec3, make_pose, quat_yaw
from progport.tasks.scene import PlacementError, Scene

SHAPE_FOOTPRINT: Vec3 = (2 * shapes.SHAPE_RADIUS, 2 * shapes.SHAPE_RADIUS, shapes.SHAPE_HEIGHT)
BOX_INTERIOR_RANGE = (0.14, 0.2)  # side of a box's interior (m): any shape fits in any yaw
BOX_DEPTH = 0.05
BAND = 0.02  # half-width of the y strip an ordered object's centre is placed in
BOX_RADIUS = 0.5 * math.hypot(*(2 * [BOX_INTERIOR_RANGE[1] + 2 * WALL])) + 0.01
BOX_APART = 2 * BOX_RADIUS + 2 * BAND + 0.01  # two boxes' y distance: both fit the narrow x range
RELATION_MARGIN = 0.1  # y distance between centres for "left of" / "right of" to be clear
SHAPE_RADIUS_FREE = 0.5 * math.hypot(SHAPE_FOOTPRINT[0], SHAPE_FOOTPRINT[1]) + 0.01
INSIDE_FRACTION = 0.999  # share of a shape's outline area that must lie inside to count as inside
PLACE_MARGIN = 0.01


def shape_size(name: str) -> Vec3:
    """Bounding-box extents (body frame) of shape ``name``."""
    x0, y0, x1, y1 = shapes.outline(name).bounds
    return (x1 - x0, y1 - y0, shapes.SHAPE_HEIGHT)


def add_shape(scene: Scene, name: str, color: str, pose: Pose) -> int:
    """Load a ``color`` kitting shape ``name`` at ``pose`` (z is set so it rests on the table)."""
    (x, y, _), orn = pose
    return scene.add(
        shapes.shape_urdf(name, scene.assets),
        make_pose(x, y, shapes.SHAPE_HEIGHT / 2, quat_yaw(orn)),
        name=f"{color} {name}",
        category="shape",
        concepts=shapes.concepts(name, color),
        color=color,
        shape=name,
        size=shape_size(name),
    )


def place_shape(scene: Scene, name: str, color: str, within: Region | None = None) -> int:
    """Add a shape at a random free pose (optionally with its centre inside ``within``)."""
    pose = scene.random_pose(SHAPE_FOOTPRINT, margin=PLACE_MARGIN, within=within)
    return add_shape(scene, name, color, pose)


def add_box(scene: Scene, color: str, within: Region | None = None) -> tuple[int, Region]:
    """A fixed open box of random interior size and pose; returns its id and its interior region."""
    rng = scene.rng
    ix, iy = (float(v) for v in rng.uniform(*BOX_INTERIOR_RANGE, size=2))
    outer = container_size((ix, iy, BOX_DEPTH))
    pose = scene.random_pose(outer, z=0.0, margin=PLACE_MARGIN, within=within)
    box = scene.add(
        container_urdf(scene.assets, (ix, iy, BOX_DEPTH)),
        pose,
        name=f"{color} box",
        category="box",
        concepts={"box", color},
        color=color,
        size=outer,
        fixed=True,
    )
    return box, Region(pose, (ix, iy, BOX_DEPTH + WALL))


def band(y_lo: float, y_hi: float) -> Region:
    """The workspace strip of world y in [y_lo, y_hi] (for keeping a centre left/right of another)."""
    y_lo, y_hi = max(y_lo, ws.Y_MIN), min(y_hi, ws.Y_MAX)
    if y_hi - y_lo < ws.PIXEL_SIZE:
        raise PlacementError(f"empty strip y in [{y_lo:.3f}, {y_hi:.3f}]")
    cx, cy = 0.5 * (ws.X_MIN + ws.X_MAX), 0.5 * (y_lo + y_hi)
    return Region(make_pose(cx, cy), (ws.X_MAX - ws.X_MIN, y_hi - y_lo, 0.0))


def outline_now(scene: Scene, obj: int) -> Polygon:
    """World-frame outline of shape ``obj`` at its current pose."""
    name = scene.record(obj).info.shape
    assert name is not None, f"object {obj} is not a kitting shape"
    (x, y, _), orn = scene.pose(obj)
    return polygon_mesh.posed(shapes.outline(name), x, y, quat_yaw(orn))


def region_polygon(region: Region) -> Polygon:
    """The footprint of a ``Region`` as a shapely polygon."""
    return Polygon(region.corners())


def fraction_inside(scene: Scene, obj: int, region: Region) -> float:
    """Share of shape ``obj``'s outline area inside ``region`` (0 if it lies above the region's top)."""
    if scene.pose(obj)[0][2] > region.pose[0][2] + region.size[2] + shapes.SHAPE_HEIGHT:
        return 0.0
    outline = outline_now(scene, obj)
    return float(outline.intersection(region_polygon(region)).area / outline.area)


def inside_progress(scene: Scene, obj: int, region: Region) -> float:
    """Binary progress of the packing tasks: 1 when the shape lies inside the box, else 0."""
    return 1.0 if fraction_inside(scene, obj, region) >= INSIDE_FRACTION else 0.0


def distinct_shapes(scene: Scene, n: int) -> list[str]:
    """``n`` different shape names of the split, in random order."""
    names = shapes_of(scene)
    return [str(s) for s in scene.rng.choice(names, n, replace=False)]


def shapes_of(scene: Scene) -> list[str]:
    """Shape names of the scene's split."""
    from progport.core.vocabulary import shapes_for

    return list(shapes_for(scene.split))


def random_colors(scene: Scene, n: int, palette: Sequence[str]) -> list[str]:
    """``n`` colours drawn with replacement from ``palette``."""
    return [str(c) for c in scene.rng.choice(list(palette), n)]


def side_sign(relation: str) -> float:
    """-1 for "left" / "left of" (smaller y), +1 for "right" / "right of"."""
    word = relation.split()[0]
    dy = ws.DIRECTIONS[word][1]
    return math.copysign(1.0, dy)


def keyhole(poly: Polygon) -> np.ndarray:
    """One (N, 2) ring tracing ``poly`` and, through zero-width cuts, its holes (for scanline painting)."""
    ring = [tuple(p) for p in np.asarray(poly.exterior.coords)[:-1]]
    for interior in poly.interiors:
        hole = np.asarray(interior.coords)[:-1]
        pts = np.asarray(ring)
        # Bridge from the exterior vertex nearest to the hole's first vertex.
        d = np.hypot(pts[:, 0] - hole[0, 0], pts[:, 1] - hole[0, 1])
        k = int(np.argmin(d))
        loop = [tuple(p) for p in hole] + [tuple(hole[0])]
        ring = ring[: k + 1] + loop + ring[k:]
    return np.asarray(ring, dtype=np.float64)


def sample_ys(
    rng: np.random.Generator,
    radii: dict[str, float],
    before: Sequence[tuple[str, str]],
    margin: float,
    apart: Sequence[tuple[str, str, float]] = (),
    tries: int = 2000,
) -> dict[str, float]:
    """Random world y per key with ``y[a] + margin <= y[b]`` for every (a, b) in ``before``.

    ``radii`` keeps each centre that far from the workspace's y borders; ``apart`` lists pairs whose
    centres must differ by at least the given distance (e.g. two boxes that cannot share an x).
    """
    for _ in range(tries):
        ys = {k: float(rng.uniform(ws.Y_MIN + r, ws.Y_MAX - r)) for k, r in radii.items()}
        ordered = all(ys[a] + margin <= ys[b] for a, b in before)
        if ordered and all(abs(ys[a] - ys[b]) >= d for a, b, d in apart):
            return ys
    raise PlacementError(f"no y order {list(before)} with margin {margin} m found in {tries} tries")


def relation_pair(target: str, relation: str, reference: str) -> tuple[str, str]:
    """The ``before`` pair saying ``target`` lies ``relation`` ("left of"/"right of") ``reference``."""
    return (target, reference) if side_sign(relation) < 0 else (reference, target)


def within_y(y: float | None) -> Region | None:
    """The narrow strip around world y = ``y`` (None: anywhere)."""
    return None if y is None else band(y - BAND, y + BAND)


class BoxPackingTask(Task):
    """Base of the tasks that pack one shape into one of one or two boxes (binary success)."""

    max_steps = 1

    @staticmethod
    def pack_goal(scene: Scene, obj: int, box: int, interior: Region) -> None:
        """The single goal: ``obj`` inside ``box`` (whose interior is ``interior``)."""
        scene.add_goal(
            Goal(objects=(obj,), targets=(scene.pose(box),), metric="zone", zone=interior, place_parts=(box,))
        )
        scene.extras["region"] = interior

    def progress(self, scene: Scene, goal_index: int) -> float | None:
        return inside_progress(scene, scene.goals[goal_index].objects[0], scene.extras["region"])
