"""Fixtures shared by the simulator tests: one asset cache per test session, envs reused per module."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import pytest

from progport.tasks.assets.cache import AssetCache
from progport.tasks.env import TabletopEnv
from progport.tasks.world import World


@pytest.fixture(scope="session")
def sim_cache(tmp_path_factory: pytest.TempPathFactory) -> str:
    """An asset-cache folder shared by every simulator test of the session."""
    return str(tmp_path_factory.mktemp("progport-cache"))


@pytest.fixture(scope="module")
def make_env(sim_cache: str) -> Iterator[Callable[..., TabletopEnv]]:
    """``make_env(task, split="train", renderer="fast")``: an env reused within the test module."""
    made: dict[tuple[str, str, str], TabletopEnv] = {}

    def factory(task: str, split: str = "train", renderer: str = "fast") -> TabletopEnv:
        key = (task, split, renderer)
        if key not in made:
            made[key] = TabletopEnv(task, split=split, renderer=renderer, cache_dir=sim_cache)
        return made[key]

    yield factory
    for env in made.values():
        env.close()


@pytest.fixture(scope="module")
def cache(tmp_path_factory: pytest.TempPathFactory) -> AssetCache:
    """A fresh asset cache per test module (asset tests build into it)."""
    return AssetCache(tmp_path_factory.mktemp("assets"))


@pytest.fixture()
def world() -> Iterator[World]:
    """A reset PyBullet world per test (some modules override it with a module-scoped one)."""
    w = World()
    w.reset()
    yield w
    w.close()
