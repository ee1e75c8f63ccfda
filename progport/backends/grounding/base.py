"""The grounding-backend interface: one concept word -> a soft mask over the heightmap.

Backends register in ``GROUNDING`` (entry-point group ``progport.grounding``) exactly as third-party
plugins do, so the paper's ground-truth ablation is a backend switch (``--grounding gt``).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, ClassVar

import numpy as np

from progport.registry import Registry
from progport.tasks.records import Observation


class GroundingBackend(ABC):
    """Maps (observation, concept) to a float32 mask of shape (320, 160) with values in [0, 1].

    Spatial words (left, right, middle, ...) never reach a backend: the executor computes them from
    instance geometry. ``goal_masks`` lets a backend (``gt``) replace whole pick/place groundings.
    """

    name: ClassVar[str] = ""

    @abstractmethod
    def ground(self, obs: Observation, concept: str) -> np.ndarray:
        """Soft mask of where ``concept`` is in ``obs`` (float32, (H, W), in [0, 1])."""

    def goal_masks(self, obs: Observation) -> tuple[np.ndarray, np.ndarray] | None:
        """Optional override of the current goal's (pick, place) masks; None = use the program."""
        return None


GROUNDING: Registry[type[GroundingBackend]] = Registry("grounding backend", "progport.grounding")


def create_grounding(name: str, **options: Any) -> GroundingBackend:
    """Instantiate the grounding backend registered as ``name`` with its options."""
    return GROUNDING.get(name)(**options)
