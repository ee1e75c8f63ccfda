"""Deprecated: ``progport.pipeline.learned_grounding.evaluate``. Importing this warns."""

from __future__ import annotations

import warnings

from progport.pipeline.learned_grounding.evaluate import (
    GRID_CONCEPTS,
    GRID_ROWS,
    ConceptScore,
    Log,
    grounding_eval,
    iou_interval,
    mask_grid_png,
    miou_interval,
    seeded_observations,
)

warnings.warn(
    "progport.pipeline.grounding.evaluate is deprecated: import progport.pipeline.learned_grounding.evaluate "
    "(the same names)",
    DeprecationWarning,
    stacklevel=2,
)

__all__ = [
    "GRID_CONCEPTS", "GRID_ROWS", "ConceptScore", "Log", "grounding_eval", "iou_interval", "mask_grid_png",
    "miou_interval", "seeded_observations",
]  # fmt: skip
