"""Deprecated names (issue 29 item 2: one meaning per name) still import, and warn when they do."""

from __future__ import annotations

import importlib
import sys
from types import ModuleType

import pytest


def fresh_import(name: str) -> ModuleType:
    """Import ``name`` anew (a cached module would not warn again)."""
    sys.modules.pop(name, None)
    return importlib.import_module(name)


def test_executors_is_an_alias_of_runners_and_warns() -> None:
    from progport import runners

    with pytest.warns(DeprecationWarning, match=r"progport\.executors is deprecated: import progport\.runners"):
        old = fresh_import("progport.executors")
    assert old.Executor is runners.WorkPool
    assert old.PoolExecutor is runners.ProcessPool
    assert old.RayExecutor is runners.RayPool
    assert old.ExecutorConfig is runners.PoolConfig
    assert old.open_executor is runners.open_pool
    assert old.WorkerLost is runners.WorkerLost and old.Resources is runners.Resources
    with old.open_executor(old.ExecutorConfig()) as pool:  # the old spelling still runs work
        assert isinstance(pool, runners.WorkPool) and list(pool.map(abs, [-2])) == [(-2, 2)]
