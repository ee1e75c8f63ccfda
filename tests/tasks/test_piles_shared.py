"""The two colour-named pile tasks share one implementation (``tasks.piles.ColorPileTask``)."""

from __future__ import annotations

from collections.abc import Callable

import pytest

from progport.tasks.env import TabletopEnv
from progport.tasks.piles import ColorPileTask
from progport.tasks.registry import get_task

SHARED = ("layout", "zone_poses", "target_and_instruction")


@pytest.mark.parametrize(("task", "count"), [("separating-small-piles", 50), ("separating-large-piles", 15)])
def test_pile_tasks_differ_only_in_block_and_count(task: str, count: int) -> None:
    cls = get_task(task)
    assert issubclass(cls, ColorPileTask) and cls.count == count
    assert not set(SHARED) & set(vars(cls)), "the shared block lives in tasks/piles.py"


def test_large_pile_episode_names_its_colours(make_env: Callable[..., TabletopEnv]) -> None:
    env = make_env("separating-large-piles")
    _obs, info = env.reset(seed=0)
    assert info["instruction"].startswith("push the pile of ")
    assert env.scene is not None and len(env.scene.goals[0].objects) == 15
