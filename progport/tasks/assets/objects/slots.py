"""Split a container's floor into object slots with CLIPort's random k-d tree (as in its object-packing tasks).

A box side longer than twice ``min_side`` is cut at a random point leaving both parts at least
``min_side`` long, recursively; the leaves are the slots, one object each, so every object of an
episode fits in the box at once. Slots are in the container frame (origin at the floor centre).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MIN_SIDE = 0.08  # CLIPort's min_object_dim (m)
MARGIN = 0.01  # gap between neighbouring slots and between slots and walls (m)


@dataclass(frozen=True)
class Slot:
    """A rectangle of the container floor: centre (x, y) and extents (x, y), container frame, metres."""

    center: tuple[float, float]
    size: tuple[float, float]

    @property
    def long_side(self) -> float:
        return max(self.size)

    @property
    def yaw(self) -> float:
        """Yaw (container frame) that lays an object's x (long) axis along the slot's long side."""
        return 0.0 if self.size[0] >= self.size[1] else float(np.pi / 2)


def split_container(
    rng: np.random.Generator,
    interior: tuple[float, float],
    min_side: float = MIN_SIDE,
    margin: float = MARGIN,
) -> list[Slot]:
    """Slots tiling ``interior`` (x, y) of a container, leaves of a random k-d tree, in depth-first order."""
    lo = np.array([-interior[0] / 2 + margin / 2, -interior[1] / 2 + margin / 2])
    hi = -lo
    slots: list[Slot] = []
    _split(rng, lo, hi, min_side, margin, slots)
    return slots


def _split(
    rng: np.random.Generator, lo: np.ndarray, hi: np.ndarray, min_side: float, margin: float, out: list[Slot]
) -> None:
    size = hi - lo
    can = size > 2 * min_side
    if not can.any():
        inner = size - margin
        out.append(
            Slot((float((lo[0] + hi[0]) / 2), float((lo[1] + hi[1]) / 2)), (float(inner[0]), float(inner[1])))
        )
        return
    axis = int(rng.choice(2, p=can / can.sum()))
    cut = lo[axis] + min_side + rng.random() * (size[axis] - 2 * min_side)
    first_hi, second_lo = hi.copy(), lo.copy()
    first_hi[axis] = cut
    second_lo[axis] = cut
    _split(rng, lo, first_hi, min_side, margin, out)
    _split(rng, second_lo, hi, min_side, margin, out)
