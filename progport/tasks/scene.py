"""The scene a task builds an episode into: bodies with their metadata, virtual parts, goals, free space.

``Scene`` is the only object a task's ``build`` talks to. It loads bodies into the env's PyBullet
client, records each object's ``ObjectInfo`` fields, samples collision-free poses on a free-space
grid (so layouts depend on the episode generator alone), and maps rendered body ids to object ids,
painting virtual parts (kit holes, peg sites, rope-square corners) into the segmentation.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
from PIL import Image, ImageDraw

from progport.core import workspace as ws
from progport.core.records import ObjectInfo
from progport.core.vocabulary import COLORS
from progport.errors import ConfigError, ProgportError
from progport.tasks.assets.cache import AssetCache
from progport.tasks.geometry import Pose, Region, Vec3, make_pose, quat_yaw

if TYPE_CHECKING:
    from progport.tasks.goals import Goal
    from progport.tasks.world import World

VIRTUAL_ID_START = 1000
RGBA = tuple[float, float, float, float]


class PlacementError(ProgportError):
    """No free spot was found for an object; the env rebuilds the episode with the same generator."""


def color_rgba(name: str, alpha: float = 1.0) -> RGBA:
    """RGBA in [0, 1] of a vocabulary colour name."""
    if name not in COLORS:
        raise ConfigError(f"unknown colour {name!r} (valid: {', '.join(COLORS)})")
    r, g, b = COLORS[name]
    return (r / 255.0, g / 255.0, b / 255.0, alpha)


@dataclass(frozen=True)
class VirtualPart:
    """A named region with no body of its own: its footprint polygon (world xy) and the body it lies on."""

    polygon: np.ndarray
    host: int | None


def box_points(
    lower: npt.ArrayLike, upper: npt.ArrayLike, spacing: float = 0.01, max_per_axis: int = 6
) -> np.ndarray:
    """A regular grid of points (N, 3) filling the box [lower, upper] (object frame), for zone metrics."""
    lo, hi = np.asarray(lower, dtype=np.float64), np.asarray(upper, dtype=np.float64)
    axes = []
    for a, b in zip(lo, hi, strict=True):
        n = int(np.clip(round((b - a) / spacing) + 1, 2, max_per_axis))
        axes.append(np.linspace(a, b, n))
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    return np.asarray(grid)


def polygon_mask(polygon: npt.ArrayLike, height: int = ws.HEIGHT, width: int = ws.WIDTH) -> np.ndarray:
    """Boolean (H, W) mask of the workspace pixels whose centres lie inside a world-xy polygon."""
    pts = np.asarray(polygon, dtype=np.float64).reshape(-1, 2)
    cols = (pts[:, 0] - ws.X_MIN) / ws.PIXEL_SIZE - 0.5
    rows = (pts[:, 1] - ws.Y_MIN) / ws.PIXEL_SIZE - 0.5
    img = Image.new("1", (width, height), 0)
    ImageDraw.Draw(img).polygon(
        [(float(c), float(r)) for c, r in zip(cols, rows, strict=True)], fill=1, outline=1
    )
    return np.asarray(img, dtype=bool)


class FreeSpace:
    """Occupancy of the workspace grid; samples poses whose footprint keeps clear of occupied cells."""

    def __init__(self) -> None:
        self.occupied = np.zeros((ws.HEIGHT, ws.WIDTH), dtype=bool)

    def reserve(self, polygon: npt.ArrayLike) -> None:
        """Mark the cells under a world-xy polygon as occupied."""
        self.occupied |= polygon_mask(polygon)

    def sample(
        self, rng: np.random.Generator, radius: float, within: Region | None = None
    ) -> tuple[float, float] | None:
        """A random (x, y) at least ``radius`` from occupied cells and the workspace border (or inside ``within``)."""
        from scipy.ndimage import distance_transform_edt

        free = ~self.occupied
        dist = (
            distance_transform_edt(free) * ws.PIXEL_SIZE
            if self.occupied.any()
            else np.full(free.shape, np.inf)
        )
        xs, ys = ws.pix_to_xy(*np.indices(free.shape))
        ok = (dist >= radius) & (xs - radius >= ws.X_MIN) & (xs + radius <= ws.X_MAX)
        ok &= (ys - radius >= ws.Y_MIN) & (ys + radius <= ws.Y_MAX)
        if within is not None:
            pts = np.stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)], axis=1)
            ok &= within.contains(pts).reshape(ok.shape)
        candidates = np.flatnonzero(ok)
        if candidates.size == 0:
            return None
        pick = int(candidates[rng.integers(candidates.size)])
        u, v = divmod(pick, ws.WIDTH)
        jitter = rng.uniform(-0.5, 0.5, size=2) * ws.PIXEL_SIZE
        x, y = ws.pix_to_xy(u, v)
        return float(x) + float(jitter[0]), float(y) + float(jitter[1])


@dataclass(frozen=True)
class ObjectRecord:
    """What the scene knows about one object: its ObjectInfo template and zone-metric points (object frame)."""

    info: ObjectInfo
    points: np.ndarray
    volume: float


class Scene:
    """The episode under construction and, later, its privileged state (read by rewards and oracles).

    Attributes a task uses: ``rng`` (the episode's only random generator), ``split``, ``assets``
    (the asset cache), ``client`` (the PyBullet client, for anything not wrapped here),
    ``instruction`` (set it in ``build``), ``max_steps`` (lower it per episode if needed), ``goals``.
    """

    def __init__(
        self, world: World, assets: AssetCache, split: str, rng: np.random.Generator, max_steps: int
    ) -> None:
        self.world = world
        self.client: Any = world.client
        self.assets = assets
        self.split = split
        self.rng = rng
        self.instruction = ""
        self.max_steps = max_steps
        self.goals: list[Goal] = []
        self.free = FreeSpace()
        self.extras: dict[str, Any] = {}  # task-private episode state (e.g. a move sequence)
        self._records: dict[int, ObjectRecord] = {}
        self._part_of: dict[int, int] = {}
        self._virtual: dict[int, VirtualPart] = {}
        self._bodies: list[int] = []

    # ----- adding things ----------------------------------------------------------------------
    def load(
        self,
        urdf: str | os.PathLike[str],
        pose: Pose,
        *,
        fixed: bool = False,
        scale: float = 1.0,
        rgba: RGBA | None = None,
        part_of: int | None = None,
    ) -> int:
        """Load a URDF body without metadata; ``part_of`` makes its pixels show as that object's id."""
        path = Path(urdf)
        if not path.is_file():
            raise ConfigError(f"asset file {str(path)!r} does not exist")
        c = self.client
        # Single-link bodies as maximal-coordinate rigid bodies: 20% cheaper contacts in big piles.
        maximal = "<joint" not in path.read_text()
        body = int(
            c.loadURDF(
                os.fspath(path),
                pose[0],
                pose[1],
                useFixedBase=fixed,
                globalScaling=scale,
                useMaximalCoordinates=maximal,
            )
        )
        if rgba is not None:
            for link in range(-1, c.getNumJoints(body)):
                c.changeVisualShape(body, link, rgbaColor=list(rgba))
        if part_of is not None:
            self._part_of[body] = part_of
        self._bodies.append(body)
        return body

    def add(
        self,
        urdf: str | os.PathLike[str],
        pose: Pose,
        *,
        name: str,
        category: str,
        concepts: Iterable[str],
        color: str | None = None,
        shape: str | None = None,
        size: Vec3 | None = None,
        fixed: bool = False,
        scale: float = 1.0,
        rgba: RGBA | None = None,
        recolor: bool = True,
    ) -> int:
        """Load an object and record its metadata; returns its id (= PyBullet body id).

        The body is coloured with ``rgba`` or, if None and ``recolor``, the vocabulary RGB of ``color``.
        ``size`` defaults to the body's bounding box; it also defines the zone-metric points.
        """
        if rgba is None and recolor and color is not None:
            rgba = color_rgba(color)
        body = self.load(urdf, pose, fixed=fixed, scale=scale, rgba=rgba)
        lower, upper = self._local_bounds(body)
        extents = upper - lower
        if size is None:
            size = (float(extents[0]), float(extents[1]), float(extents[2]))
        info = ObjectInfo(
            id=body,
            name=name,
            category=category,
            concepts=frozenset(w.lower() for w in concepts),
            color=color,
            shape=shape,
            size=(float(size[0]), float(size[1]), float(size[2])),
        )
        volume = float(np.prod(np.maximum(extents, 1e-4)))
        self._records[body] = ObjectRecord(info, box_points(lower, upper), volume)
        return body

    def add_virtual(
        self,
        polygon: npt.ArrayLike,
        *,
        name: str,
        category: str,
        concepts: Iterable[str],
        color: str | None = None,
        shape: str | None = None,
        size: Vec3 = (0.0, 0.0, 0.0),
        pose: Pose | None = None,
        host: int | None = None,
    ) -> int:
        """Register a virtual part: ``polygon`` (N, 2) world xy is painted with its id in the segmentation.

        It is painted over the table and over ``host`` (the body it belongs to, e.g. the kit), never
        over other objects lying on it. Returns the part's id (from 1000 up).
        """
        poly = np.asarray(polygon, dtype=np.float64).reshape(-1, 2)
        if poly.shape[0] < 3:
            raise ConfigError(f"virtual part {name!r} needs a polygon of at least 3 points")
        part = VIRTUAL_ID_START + len(self._virtual)
        centre = poly.mean(axis=0)
        info = ObjectInfo(
            id=part,
            name=name,
            category=category,
            concepts=frozenset(w.lower() for w in concepts),
            color=color,
            shape=shape,
            size=size,
            pose=_flat(pose or make_pose(float(centre[0]), float(centre[1]))),
            virtual=True,
        )
        self._records[part] = ObjectRecord(info, np.zeros((1, 3)), 0.0)
        self._virtual[part] = VirtualPart(poly, host)
        return part

    def add_goal(self, goal: Goal) -> None:
        """Append a goal (pursued in order); its objects must already be in the scene."""
        unknown = [o for o in goal.objects if o not in self._records and o not in self._part_of]
        if unknown:
            raise ConfigError(f"goal {len(self.goals)} names objects {unknown} that are not in the scene")
        self.goals.append(goal)

    # ----- free space -------------------------------------------------------------------------
    def random_pose(
        self,
        size: Sequence[float],
        *,
        z: float | None = None,
        yaw: float | None = None,
        margin: float = 0.0,
        within: Region | None = None,
        reserve: bool = True,
    ) -> Pose:
        """A random pose whose footprint (``size`` x, y) clears every reserved footprint by ``margin``.

        ``z`` defaults to half of ``size[2]`` (resting on the table); ``yaw`` is uniform unless given.
        The footprint is reserved so later samples avoid it. Raises PlacementError when the table is full.
        """
        sx, sy = float(size[0]), float(size[1])
        radius = 0.5 * float(np.hypot(sx, sy)) + margin
        spot = self.free.sample(self.rng, radius, within)
        if spot is None:
            raise PlacementError(f"no free spot of radius {radius:.3f} m left on the table")
        theta = float(self.rng.uniform(0, 2 * np.pi)) if yaw is None else float(yaw)
        height = 0.5 * float(size[2]) if z is None and len(size) > 2 else float(z or 0.0)
        pose = make_pose(spot[0], spot[1], height, theta)
        if reserve:
            self.reserve(pose, (sx, sy))
        return pose

    def reserve(self, pose: Pose, size: Sequence[float]) -> None:
        """Mark the footprint of a ``size`` (x, y) box at ``pose`` as occupied."""
        self.free.reserve(Region(pose, (float(size[0]), float(size[1]), 0.0)).corners())

    # ----- state ------------------------------------------------------------------------------
    def pose(self, obj: int) -> Pose:
        """Current pose of a body (or the fixed pose of a virtual part)."""
        if obj in self._virtual:
            p = self._records[obj].info.pose
            return ((p[0], p[1], p[2]), (p[3], p[4], p[5], p[6]))
        pos, orn = self.client.getBasePositionAndOrientation(obj)
        return (
            (float(pos[0]), float(pos[1]), float(pos[2])),
            (float(orn[0]), float(orn[1]), float(orn[2]), float(orn[3])),
        )

    def yaw(self, obj: int) -> float:
        """Current yaw of a body (radians)."""
        return quat_yaw(self.pose(obj)[1])

    def set_pose(self, obj: int, pose: Pose) -> None:
        """Teleport a body (during ``build`` only)."""
        self.client.resetBasePositionAndOrientation(obj, pose[0], pose[1])

    def record(self, obj: int) -> ObjectRecord:
        """The stored metadata and zone-metric points of an object."""
        if obj not in self._records:
            raise ConfigError(f"object {obj} has no metadata in this scene")
        return self._records[obj]

    def volume(self, obj: int) -> float:
        """Bounding-box volume of an object (1.0 for bodies without metadata, e.g. parts)."""
        record = self._records.get(obj)
        return record.volume if record is not None else 1.0

    def info(self, obj: int) -> ObjectInfo:
        """The object's metadata with its current pose and goal index."""
        base = self.record(obj).info
        goal = next((i for i, g in enumerate(self.goals) if obj in g.objects), None)
        pose = base.pose if base.virtual else _flat(self.pose(obj))
        return replace(base, pose=pose, goal=goal)

    def objects(self) -> dict[int, ObjectInfo]:
        """Every object and virtual part by id."""
        return {obj: self.info(obj) for obj in sorted(self._records)}

    def bodies(self) -> list[int]:
        """Every body the task loaded (objects and parts)."""
        return list(self._bodies)

    def movable(self) -> list[int]:
        """Bodies with mass (the ones that can still be moving)."""
        return [b for b in self._bodies if self.client.getDynamicsInfo(b, -1)[0] > 0]

    def world_points(self, obj: int) -> np.ndarray:
        """The object's zone-metric points (N, 3) in the world frame."""
        from progport.tasks.geometry import apply

        return apply(self.pose(obj), self.record(obj).points)

    def settle(self, max_steps: int = 240) -> int:
        """Step physics until every movable body is at rest (during ``build``, e.g. after dropping a pile)."""
        return self.world.settle(self.movable(), max_steps)

    def _local_bounds(self, body: int) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounds of a body in its own frame (measured at the identity orientation)."""
        c = self.client
        pos, orn = c.getBasePositionAndOrientation(body)
        c.resetBasePositionAndOrientation(body, [0, 0, 5], [0, 0, 0, 1])
        lows, highs = [], []
        for link in range(-1, c.getNumJoints(body)):
            lo, hi = c.getAABB(body, link)
            lows.append(lo)
            highs.append(hi)
        c.resetBasePositionAndOrientation(body, pos, orn)
        lower = np.min(np.asarray(lows), axis=0) - np.array([0, 0, 5])
        upper = np.max(np.asarray(highs), axis=0) - np.array([0, 0, 5])
        return lower, upper

    # ----- segmentation -----------------------------------------------------------------------
    def segmentation(self, bodies: np.ndarray) -> np.ndarray:
        """Object ids per pixel from rendered body ids (robot, table and unknown bodies -> 0) plus virtual parts."""
        ids = np.zeros(bodies.shape, dtype=np.int32)
        for body in np.unique(bodies):
            if body < 0:
                continue
            obj = self._part_of.get(int(body), int(body))
            if obj in self._records:
                ids[bodies == body] = obj
        for part, vp in self._virtual.items():
            mask = polygon_mask(vp.polygon)
            allowed = ids == 0 if vp.host is None else (ids == 0) | (ids == vp.host)
            ids[mask & allowed] = part
        return ids

    def footprint(self, obj: int) -> np.ndarray:
        """Polygon (N, 2) of an object's footprint now: a virtual part's polygon or the rotated size box."""
        if obj in self._virtual:
            return self._virtual[obj].polygon
        size = self.record(obj).info.size
        return Region(self.pose(obj), size).corners()


def _flat(pose: Pose) -> tuple[float, float, float, float, float, float, float]:
    (x, y, z), (qx, qy, qz, qw) = pose
    return (x, y, z, qx, qy, qz, qw)
