"""``Object`` values of the executor: a soft mask over the heightmap plus its instances.

Instances are the connected components of the mask above ``THRESHOLD`` (components smaller than
``MIN_PIXELS`` are noise); spatial filters, ``relate`` and ``goal`` work on them.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy import ndimage

from progport.tasks import workspace

THRESHOLD = 0.5
MIN_PIXELS = 6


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
        return not bool((self.mask >= THRESHOLD).any())

    @cached_property
    def instances(self) -> tuple[Instance, ...]:
        """Connected components of the thresholded mask, ordered by size (largest first)."""
        labels, count = ndimage.label(self.mask >= THRESHOLD)
        found = []
        for index in range(1, count + 1):
            component = labels == index
            if component.sum() < MIN_PIXELS:
                continue
            u, v = ndimage.center_of_mass(component)
            x, y = workspace.pix_to_xy(u, v)
            found.append(Instance(component, float(x), float(y)))
        return tuple(sorted(found, key=lambda inst: -inst.pixels))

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
