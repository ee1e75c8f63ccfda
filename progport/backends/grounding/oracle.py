"""The ``oracle`` grounding backend: perfect per-concept perception from the simulator's metadata.

``filter(x, c)`` keeps the objects whose metadata lists the word ``c`` (colour, shape, category or
name word). A word the scene does not know yields an empty mask and a warning: an honest failure,
never a guess. It is privileged: it reads the ``Privileged`` record, so it cannot run on a real image.
"""

from __future__ import annotations

import logging
from typing import ClassVar

import numpy as np

from progport.backends.grounding.base import GROUNDING
from progport.backends.options import NoOptions
from progport.core.records import Observation, Privileged
from progport.dsl.grounding import PrivilegedGrounding

log = logging.getLogger(__name__)


def concept_ids(privileged: Privileged, concept: str) -> list[int]:
    """Ids of the scene objects (and virtual parts) whose metadata lists ``concept``."""
    return sorted(oid for oid, info in privileged.objects.items() if concept in info.concepts)


def ids_mask(privileged: Privileged, ids: list[int]) -> np.ndarray:
    """Float32 mask of the pixels whose segmentation id is in ``ids``."""
    segm = privileged.segm
    return np.isin(segm, np.asarray(ids, dtype=segm.dtype)).astype(np.float32)


@GROUNDING.register("oracle")
class OracleGrounding(PrivilegedGrounding):
    """Masks from ground-truth segmentation and object metadata (no learning, no guessing)."""

    name: ClassVar[str] = "oracle"
    Options: ClassVar[type[NoOptions]] = NoOptions

    def __init__(self, options: NoOptions | None = None) -> None:
        self.options = options or NoOptions()

    def ground(self, obs: Observation, privileged: Privileged, concept: str) -> np.ndarray:
        ids = concept_ids(privileged, concept)
        if not ids:
            known = sorted({w for info in privileged.objects.values() for w in info.concepts})
            log.warning(
                "oracle grounding: no object in the scene is described by %r (known: %s)", concept, known
            )
        return ids_mask(privileged, ids)
