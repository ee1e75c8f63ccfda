"""``Object`` values of the executor: a soft mask over the heightmap plus its instances.

Soft maps are first-class. A map's *support* is every pixel at or above ``RELATIVE`` times the map's
own peak: for binary privileged masks (peak 1) that is the usual 0.5 cut, and a weak map (a MaskCLIP
map whose peak is 0.2) keeps its strongest region instead of vanishing. A map is empty only when its
peak is below ``EMPTY_PEAK``. Instances are the connected components of the support (components
smaller than ``MIN_PIXELS`` are noise); spatial filters, ``relate`` and ``goal`` work on them.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy import ndimage

from progport.core import workspace

RELATIVE = 0.5
EMPTY_PEAK = 1e-3
MIN_PIXELS = 6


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
        """Connected components of the support, ordered by size (largest first)."""
        labels, count = ndimage.label(self.support)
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
