"""The ``oracle`` grounding backend: perfect per-concept perception from the simulator's metadata.

``filter(x, c)`` keeps the objects whose metadata lists the word ``c`` (colour, shape, category or
name word). A word the scene does not know yields an empty mask and a warning: an honest failure,
never a guess.
"""

from __future__ import annotations

import logging

import numpy as np

from progport.backends.grounding.base import GROUNDING, GroundingBackend
from progport.tasks.records import Observation

log = logging.getLogger(__name__)


def concept_ids(obs: Observation, concept: str) -> list[int]:
    """Ids of the scene objects (and virtual parts) whose metadata lists ``concept``."""
    return sorted(oid for oid, info in obs.objects.items() if concept in info.concepts)


def ids_mask(obs: Observation, ids: list[int]) -> np.ndarray:
    """Float32 mask of the pixels whose segmentation id is in ``ids``."""
    return np.isin(obs.segm, np.asarray(ids, dtype=obs.segm.dtype)).astype(np.float32)


@GROUNDING.register("oracle")
class OracleGrounding(GroundingBackend):
    """Masks from ground-truth segmentation and object metadata (no learning, no guessing)."""

    name = "oracle"

    def __init__(self, **_options: object) -> None:
        pass

    def ground(self, obs: Observation, concept: str) -> np.ndarray:
        ids = concept_ids(obs, concept)
        if not ids:
            known = sorted({w for info in obs.objects.values() for w in info.concepts})
            log.warning(
                "oracle grounding: no object in the scene is described by %r (known: %s)", concept, known
            )
        return ids_mask(obs, ids)
