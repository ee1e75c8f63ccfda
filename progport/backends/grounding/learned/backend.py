"""The ``learned`` grounding backend: vision only, from a checkpoint (the shipped one by default).

Importing this module registers the backend and stays light; torch loads when a backend is built.
The network reads the colour heightmap and heights, nothing else, so it runs unchanged on a real
robot's heightmap; training alone reads the simulator (``samples``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

import numpy as np

from progport.backends.grounding.base import GROUNDING, Grounding
from progport.backends.grounding.learned.config import LearnedOptions
from progport.backends.grounding.objectness import SCENE_MAPS
from progport.core.records import Observation

if TYPE_CHECKING:
    from progport.backends.grounding.learned.grounder import LearnedGrounder

__all__ = ["LearnedGrounding", "LearnedOptions"]  # LearnedOptions lives in config.py (no circle with grounder)


@GROUNDING.register("learned")
class LearnedGrounding(Grounding):
    """Soft masks from the learned RGB-D network; new words reach it through the frozen MiniLM encoder."""

    name: ClassVar[str] = "learned"
    Options: ClassVar[type[LearnedOptions]] = LearnedOptions

    def __init__(self, options: LearnedOptions | None = None) -> None:
        from progport.backends.grounding.learned.grounder import LearnedGrounder

        self.options = options or LearnedOptions()
        self.grounder: LearnedGrounder = LearnedGrounder.from_options(self.options)

    def ground(self, obs: Observation, concept: str) -> np.ndarray:
        """(320, 160) float32 mask in [0, 1] of ``concept``, from the observation's pixels."""
        return self.grounder.ground(obs, concept)

    def scene(self, obs: Observation) -> np.ndarray:
        """``scene()`` from pixels only (``scene_map`` option)."""
        return SCENE_MAPS.get(self.options.scene_map)(obs)
