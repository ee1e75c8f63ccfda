"""Deprecated: ``progport.pipeline.learned_grounding.train``. Importing this warns."""

from __future__ import annotations

import warnings

from progport.pipeline.learned_grounding.train import (
    CONFIG_FILE,
    OWN_FLAGS,
    GroundingTrainRunConfig,
    Log,
    check_grounding_run_folder,
    demo_observations,
    grounding_train_run,
)

warnings.warn(
    "progport.pipeline.grounding.train is deprecated: import progport.pipeline.learned_grounding.train "
    "(the same names)",
    DeprecationWarning,
    stacklevel=2,
)

__all__ = [
    "CONFIG_FILE", "OWN_FLAGS", "GroundingTrainRunConfig", "Log", "check_grounding_run_folder",
    "demo_observations", "grounding_train_run",
]  # fmt: skip
