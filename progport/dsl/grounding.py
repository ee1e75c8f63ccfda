"""What the executor needs of a grounding module: concept word -> soft mask, and the ``scene()`` map.

The perception contract lives in these two signatures. A ``Grounding`` sees the public
``Observation`` only (RGB, heights, instruction), so it behaves identically in simulation and on a
real robot's heightmap. A ``PrivilegedGrounding`` (``gt``, ``oracle``) declares that it reads the
simulator and receives the ``Privileged`` record as a separate argument; nothing else ever does.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from progport.core.records import Observation, Privileged

if TYPE_CHECKING:
    from progport.dsl.interpreter import OpTable


class Grounding(ABC):
    """A vision-only grounding: (observation, concept) -> float32 (320, 160) mask in [0, 1].

    Spatial words (left, right, middle, ...) never reach a grounding: the executor computes them from
    instance geometry. ``ops`` may name an op-table variant (None: the executor's standard table).
    """

    name: ClassVar[str] = ""
    privileged: ClassVar[bool] = False
    ops: ClassVar[OpTable | None] = None

    @abstractmethod
    def ground(self, obs: Observation, concept: str) -> np.ndarray:
        """Soft mask of where ``concept`` is in ``obs`` (float32, (H, W), in [0, 1])."""

    def scene(self, obs: Observation) -> np.ndarray:
        """``scene()``: every object pixel; the paper's uniform map unless a backend knows better."""
        return np.ones(obs.height.shape, dtype=np.float32)


class PrivilegedGrounding(ABC):
    """A grounding that reads the simulator's ``Privileged`` record (segmentation, objects, targets)."""

    name: ClassVar[str] = ""
    privileged: ClassVar[bool] = True
    ops: ClassVar[OpTable | None] = None

    @abstractmethod
    def ground(self, obs: Observation, privileged: Privileged, concept: str) -> np.ndarray:
        """Soft mask of where ``concept`` is, from the simulator's knowledge of the scene."""

    def scene(self, obs: Observation, privileged: Privileged) -> np.ndarray:
        """``scene()``: the pixels of every segmented object (uniform when none is segmented)."""
        segm = privileged.segm
        if (segm > 0).any():
            return (segm > 0).astype(np.float32)
        return np.ones(obs.height.shape, dtype=np.float32)


AnyGrounding = Grounding | PrivilegedGrounding
