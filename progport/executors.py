"""Deprecated: ``progport.runners`` (work pools). Kept so that code importing the old names still runs.

"Executor" is the program executor's name (``progport.dsl.executor.ProgramExecutor``); where units
of work run is a *work pool*: ``Executor`` is ``WorkPool``, ``PoolExecutor`` is ``ProcessPool``,
``RayExecutor`` is ``RayPool``, ``ExecutorConfig`` is ``PoolConfig``, ``open_executor`` is
``open_pool``. Importing this module warns once (``DeprecationWarning``).
"""

from __future__ import annotations

import warnings

from progport.runners import (
    KINDS,
    MAX_WORKERS,
    PoolConfig,
    ProcessPool,
    RayPool,
    Resources,
    WorkerLost,
    WorkPool,
    check_ray,
    check_reachable,
    open_pool,
)

warnings.warn(
    "progport.executors is deprecated: import progport.runners (Executor -> WorkPool, PoolExecutor -> "
    "ProcessPool, RayExecutor -> RayPool, ExecutorConfig -> PoolConfig, open_executor -> open_pool)",
    DeprecationWarning,
    stacklevel=2,
)

Executor = WorkPool
PoolExecutor = ProcessPool
RayExecutor = RayPool
ExecutorConfig = PoolConfig
open_executor = open_pool

__all__ = [
    "KINDS",
    "MAX_WORKERS",
    "Executor",
    "ExecutorConfig",
    "PoolExecutor",
    "RayExecutor",
    "Resources",
    "WorkerLost",
    "check_ray",
    "check_reachable",
    "open_executor",
]
