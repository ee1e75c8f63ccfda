"""The task registry: discovery of the library, decorator checks, lookups, Gymnasium ids."""

from __future__ import annotations

import re

import gymnasium
import pytest

from progport.core.vocabulary import SPLITS
from progport.errors import ConfigError, UnknownNameError
from progport.tasks.base import Task, register_task
from progport.tasks.registry import TASKS, get_task, task_names

CORE_TASKS = (
    "put-blocks-in-bowls",
    "packing-boxes-pairs",
    "separating-small-piles",
    "separating-large-piles",
    "separating-location-piles",
)


def test_library_is_discovered() -> None:
    names = task_names()
    for name in CORE_TASKS:
        assert name in names
    assert get_task("separating-location-piles").splits == ("test", "val")


def test_unknown_task_suggests_a_name() -> None:
    with pytest.raises(UnknownNameError, match=r"did you mean 'put-blocks-in-bowls'\?"):
        get_task("put-block-in-bowls")


@pytest.mark.parametrize("name", task_names())
def test_every_task_is_well_formed(name: str) -> None:
    cls = get_task(name)
    assert cls.id == name
    assert set(cls.splits) <= set(SPLITS) and cls.splits
    assert cls.max_steps >= 1
    assert cls.primitive in ("pick_place", "push")
    doc = cls.__doc__ or ""
    for section in ("Task Description:", "Randomizations:", "Success:"):
        assert section in doc, f"{name}: docstring lacks {section!r}"


def test_register_task_validates() -> None:
    class NoId(Task):
        def build(self, scene: object) -> None:
            pass

    with pytest.raises(ConfigError, match="has no id"):
        register_task(NoId)

    class BadSplit(NoId):
        id = "bad-split-task"
        splits = ("train", "dev")

    with pytest.raises(ConfigError, match="unknown splits"):
        register_task(BadSplit)
    assert "bad-split-task" not in TASKS


def test_gymnasium_ids() -> None:
    from progport.tasks.gym import env_id, register_envs

    ids = register_envs()
    assert env_id("put-blocks-in-bowls") == "progport/put-blocks-in-bowls-v0"
    assert all(re.fullmatch(r"progport/[a-z-]+-v0", i) for i in ids)
    assert set(ids) <= set(gymnasium.registry)
    assert len(ids) == len(task_names())
