"""Deprecated: ``progport.tasks.demonstrator_run`` (``run_oracle`` is ``run_demonstrator``). Importing this warns."""

from __future__ import annotations

import warnings

from progport.tasks.demonstrator_run import SUCCESS_THRESHOLD, RolloutResult, run_demonstrator

warnings.warn(
    "progport.tasks.oracle_run is deprecated: import progport.tasks.demonstrator_run "
    "(run_oracle -> run_demonstrator)",
    DeprecationWarning,
    stacklevel=2,
)

run_oracle = run_demonstrator

__all__ = ["SUCCESS_THRESHOLD", "RolloutResult", "run_oracle"]
