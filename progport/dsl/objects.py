"""``Object`` values of the executor: a soft mask over the heightmap plus its instances.

Soft maps are first-class. A map's *support* is every pixel at or above ``RELATIVE`` times the map's
own peak: for binary privileged masks (peak 1) that is the usual 0.5 cut, and a weak map (a MaskCLIP
map whose peak is 0.2) keeps its strongest region instead of vanishing. A map is empty only when its
peak is below ``EMPTY_PEAK``. Instances are the connected components of the support (components
smaller than ``MIN_PIXELS`` are noise); spatial filters, ``relate`` and ``goal`` work on them. An
object is *inside* a target when ``INSIDE_FRACTION`` of it lies in the target's ``inside_region``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy import ndimage
from scipy.spatial import ConvexHull

from progport.core import workspace

RELATIVE = 0.5
EMPTY_PEAK = 1e-3
MIN_PIXELS = 6
INSIDE_FRACTION = 0.6  # share of an instance in a target's inside region that counts it as inside


def support(mask: np.ndarray) -> np.ndarray:
    """Boolean pixels of ``mask`` at or above ``RELATIVE`` x its peak (all False when the peak < ``EMPTY_PEAK``)."""
    peak = float(mask.max()) if mask.size else 0.0
    if peak < EMPTY_PEAK:
        return np.zeros(mask.shape, dtype=bool)
    return np.asarray(mask >= RELATIVE * peak)


@dataclass(frozen=True)
class Instance:
    """One connected component: its boolean footprint and the world (x, y) of its centroid."""

    mask: np.ndarray
    x: float
    y: float

    @property
    def pixels(self) -> int:
        return int(self.mask.sum())


@dataclass(frozen=True, eq=False)
class ObjectSet:
    """A soft mask (float32, (H, W), values in [0, 1]) denoting a set of objects."""

    mask: np.ndarray

    @property
    def empty(self) -> bool:
        """Whether the map's peak is below ``EMPTY_PEAK`` (nothing to act on)."""
        return not bool(self.support.any())

    @cached_property
    def support(self) -> np.ndarray:
        """The map's support (see the module docstring)."""
        return support(self.mask)

    @cached_property
    def instances(self) -> tuple[Instance, ...]:
        """Connected components of the support of ``MIN_PIXELS`` or more, ordered by size (largest first)."""
        return components(self.support)

    def keep(self, chosen: list[Instance] | tuple[Instance, ...]) -> ObjectSet:
        """The mask restricted to the given instances (soft values kept)."""
        if not chosen:
            return ObjectSet(np.zeros_like(self.mask))
        footprint = np.logical_or.reduce([inst.mask for inst in chosen])
        return ObjectSet(np.where(footprint, self.mask, 0.0).astype(np.float32))

    def centroid(self) -> tuple[float, float]:
        """World (x, y) of the mask's weighted centroid (mask must not be empty)."""
        u, v = ndimage.center_of_mass(np.clip(self.mask, 0.0, 1.0))
        x, y = workspace.pix_to_xy(u, v)
        return float(x), float(y)


def components(binary: np.ndarray, min_pixels: int = MIN_PIXELS) -> tuple[Instance, ...]:
    """Connected components of a boolean image with at least ``min_pixels`` pixels, largest first."""
    labels, count = ndimage.label(binary)
    found = []
    for index in range(1, count + 1):
        component = labels == index
        if component.sum() < min_pixels:
            continue
        u, v = ndimage.center_of_mass(component)
        x, y = workspace.pix_to_xy(u, v)
        found.append(Instance(component, float(x), float(y)))
    return tuple(sorted(found, key=lambda inst: -inst.pixels))


def convex_hull(region: np.ndarray) -> np.ndarray:
    """The filled convex hull (boolean, same shape) of a boolean image's pixel centres."""
    points = np.argwhere(region).astype(np.float64)
    if len(points) < 3 or np.linalg.matrix_rank(points - points[0]) < 2:
        return _segment(region, points)  # collinear pixels: the hull is the segment between the extremes
    hull = ConvexHull(points)
    # only the points' bounding box can hold hull pixels (a pixel outside it lies a whole pixel or more
    # beyond one facet: the equations' normals are unit), so only it is tested: the same pixels, fewer sums
    (top, left), (bottom, right) = points.min(axis=0).astype(int), points.max(axis=0).astype(int) + 1
    rows, cols = np.indices((bottom - top, right - left))
    grid = np.stack([rows.ravel() + top, cols.ravel() + left], axis=1).astype(np.float64)
    inside = np.all(grid @ hull.equations[:, :2].T + hull.equations[:, 2] <= 1e-9, axis=1)
    filled = region.copy()
    filled[top:bottom, left:right] |= inside.reshape(bottom - top, right - left)
    return filled


def _segment(region: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``region`` and the pixels on the segment between its two extreme (collinear) pixels."""
    filled = region.copy()
    if len(points) < 2:
        return filled
    along = (points - points[0]) @ (points[-1] - points[0])
    start, end = points[np.argmin(along)], points[np.argmax(along)]
    steps = int(np.abs(end - start).max())
    line = np.rint(start + np.linspace(0.0, 1.0, steps + 1)[:, None] * (end - start)).astype(np.int64)
    filled[line[:, 0], line[:, 1]] = True
    return filled


def inside_region(place: ObjectSet) -> np.ndarray:
    """``place``'s support with its holes filled, and the convex hull of each of its instances: objects
    packed against a container's wall hide it, so the holes they leave in its mask open outwards."""
    region = ndimage.binary_fill_holes(place.support)
    for instance in place.instances:
        region |= convex_hull(instance.mask)
    return region


def is_inside(instance: Instance, region: np.ndarray) -> bool:
    """Whether ``INSIDE_FRACTION`` of ``instance`` lies in ``region`` (a target's ``inside_region``)."""
    return bool((instance.mask & region).sum() >= INSIDE_FRACTION * instance.pixels)


def outstanding(pick: ObjectSet, place: ObjectSet) -> ObjectSet:
    """Instances of ``pick`` not yet inside ``place`` (see ``is_inside``); all of ``pick`` if none."""
    region = inside_region(place)
    remaining = [inst for inst in pick.instances if not is_inside(inst, region)]
    return pick.keep(remaining) if remaining else pick
