"""The ``learned`` grounding backend: vision only, from a checkpoint (the shipped one by default).

Importing this module registers the backend and stays light; torch loads when a backend is built.
The network reads the colour heightmap and heights, nothing else, so it runs unchanged on a real
robot's heightmap; training alone reads the simulator (``samples``).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

from progport.backends.grounding.base import GROUNDING, Grounding
from progport.backends.grounding.objectness import SCENE_MAPS
from progport.core.records import Observation
from progport.core.vocabulary import word_kinds

if TYPE_CHECKING:
    from progport.backends.grounding.learned.grounder import LearnedGrounder


class LearnedOptions(BaseModel):
    """``checkpoint`` (file or run folder; None: the shipped model), ``device``, ``scene_map``, cache size,
    ``snap``: average each mask over the observation's RGB-D segments (``grounding.segments``),
    ``flip_average``: average the network's logits over the four flips it was trained with, and
    ``contrast``: word kinds (``color``, ``shape``; none by default) whose words are scored against
    the seen words of their kind (a softmax, not a sigmoid), so confusable shapes compete. The
    defaults are chosen on val by ``progport select`` (docs/measurements/2026-12-24-protocol.md)."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    checkpoint: Path | None = None
    device: str = "cpu"
    scene_map: str = "uniform"
    image_cache_size: int = Field(default=8, ge=0, le=1024)
    snap: bool = True
    flip_average: bool = False
    contrast: tuple[str, ...] = ()

    @field_validator("contrast")
    @classmethod
    def _known_kinds(cls, value: tuple[str, ...]) -> tuple[str, ...]:
        known = sorted(set(word_kinds().values()))
        unknown = [kind for kind in value if kind not in known]
        if unknown:
            raise ValueError(f"unknown word kind {unknown[0]!r} (known: {', '.join(known)})")
        return tuple(dict.fromkeys(value))

    @field_validator("scene_map")
    @classmethod
    def _known_map(cls, value: str) -> str:
        SCENE_MAPS.get(value)
        return value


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
