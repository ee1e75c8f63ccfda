"""Checks run on every registered task (built-in or plugin): the registry drives the list.

Per task: reset determinism, observation/metadata consistency, split vocabulary (train and heldout
episodes never show test-only words, val episodes never name train-only words), reward bounds and oracle success on two test-split seeds.
"""

from __future__ import annotations

import re
from collections.abc import Callable

import numpy as np
import pytest

from progport.core import vocabulary
from progport.tasks.demonstrator_run import run_demonstrator
from progport.tasks.env import TabletopEnv
from progport.tasks.registry import get_task, task_names
from progport.tasks.seeds import split_seed
from progport.testing.sim import reset_state

MakeEnv = Callable[..., TabletopEnv]
TASKS = task_names()
ORACLE_SEEDS = (split_seed("test", 0), split_seed("test", 1))


def _first_split(task: str) -> str:
    return "train" if "train" in get_task(task).splits else get_task(task).splits[0]


@pytest.mark.parametrize("task", TASKS)
def test_reset_is_deterministic(task: str, make_env: MakeEnv) -> None:
    env = make_env(task, _first_split(task))
    a, _ = reset_state(env, 4)
    b, _ = reset_state(env, 4)
    for name in ("rgb", "height", "segm", "pick_target", "place_target"):
        assert np.asarray(getattr(a, name)).tobytes() == np.asarray(getattr(b, name)).tobytes(), name
    assert a.instruction == b.instruction and a.objects == b.objects


@pytest.mark.parametrize("task", TASKS)
def test_observation_and_metadata_agree(task: str, make_env: MakeEnv) -> None:
    env = make_env(task, _first_split(task))
    obs, info = reset_state(env, 6)
    assert obs.instruction and obs.instruction == obs.instruction.strip()
    ids = set(np.unique(obs.segm).tolist()) - {0}
    assert ids <= set(obs.objects), f"segmentation ids without metadata: {ids - set(obs.objects)}"
    for oid, meta in obs.objects.items():
        assert meta.id == oid and meta.concepts, f"object {oid} has no concepts"
        assert all(w == w.lower() and " " not in w for w in meta.concepts), meta.concepts
    assert obs.pick_target is not None and obs.pick_target.any(), "nothing to move at the start"
    assert obs.place_target is not None and obs.place_target.any(), "no place target at the start"
    assert 1 <= info["max_steps"] <= get_task(task).max_steps


@pytest.mark.parametrize("task", [t for t in TASKS if {"train", "heldout"} & set(get_task(t).splits)])
@pytest.mark.parametrize("split", ["train", "heldout"])
def test_seen_splits_use_only_seen_vocabulary(task: str, split: str, make_env: MakeEnv) -> None:
    """Train/heldout scenes hold no unseen colour, kitting shape or household object."""
    if split not in get_task(task).splits:
        pytest.skip(f"{task} has no {split} split")
    unseen_colors = set(vocabulary.TEST_COLORS) - set(vocabulary.TRAIN_COLORS)
    env = make_env(task, split)
    for attempt in range(3):
        obs, _ = reset_state(env, split_seed(split, attempt))
        words = set(re.findall(r"[a-z]+", obs.instruction.lower()))
        assert not words & unseen_colors, f"{split} instruction {obs.instruction!r} names unseen colours"
        for meta in obs.objects.values():
            assert meta.color not in unseen_colors, (
                f"{split} object {meta.name!r} has unseen colour {meta.color}"
            )
            assert meta.shape not in vocabulary.TEST_SHAPES, (
                f"{split} object {meta.name!r} is an unseen shape"
            )
            assert meta.name not in vocabulary.TEST_OBJECTS, (
                f"{split} scene holds unseen object {meta.name!r}"
            )
            assert not meta.concepts & unseen_colors, (
                f"{split} object {meta.name!r} has unseen colour concepts"
            )


@pytest.mark.parametrize("task", [t for t in TASKS if "val" in get_task(t).splits])
def test_val_uses_the_unseen_vocabulary(task: str, make_env: MakeEnv) -> None:
    """Val scenes draw the test words, as in CLIPort (``TRAIN_COLORS if mode == 'train' else
    EVAL_COLORS``): an instruction names no train-only colour, no train shape or object (issue 28)."""
    train_only = set(vocabulary.TRAIN_COLORS) - set(vocabulary.TEST_COLORS)
    env = make_env(task, "val")
    for attempt in range(2):
        obs, _ = reset_state(env, split_seed("val", attempt))
        text = obs.instruction.lower()
        for fixed in ("brown box", "brown side", *vocabulary.TEST_OBJECTS):  # containers, hanoi, names
            text = text.replace(fixed, "")
        assert not set(re.findall(r"[a-z]+", text)) & train_only, f"val instruction {text!r}"
        assert not [name for name in vocabulary.TRAIN_OBJECTS if name in text], f"val instruction {text!r}"
        for meta in obs.objects.values():
            assert meta.shape not in vocabulary.TRAIN_SHAPES, f"val object {meta.name!r} is a seen shape"
            assert meta.name not in vocabulary.TRAIN_OBJECTS, f"val scene holds seen object {meta.name!r}"


@pytest.mark.slow
@pytest.mark.parametrize("task", TASKS)
def test_oracle_solves_two_test_seeds_within_reward_bounds(task: str, make_env: MakeEnv) -> None:
    env = make_env(task, "test")
    for seed in ORACLE_SEEDS:
        _, info = reset_state(env, seed)
        total = 0.0
        for _ in range(info["max_steps"]):
            action = env.demonstrator_action()
            assert action is not None, f"seed {seed}: the oracle gave up with total {total:.3f}"
            _, reward, terminated, truncated, info = env.step(action)
            assert "invalid_action" not in info, info["invalid_action"]
            assert -1.0 <= reward <= 1.0
            total += reward
            assert -1e-9 <= total <= 1.0 + 1e-9
            assert info["total_reward"] == pytest.approx(total)
            if terminated or truncated:
                break
        assert total > 0.99, f"seed {seed}: oracle total reward {total:.3f}"
        assert terminated


def test_rollout_records_consistent_episode(make_env: MakeEnv) -> None:
    """Recording is task-independent; one fast task covers it."""
    result = run_demonstrator(make_env("put-blocks-in-bowls", "test"), ORACLE_SEEDS[0], record=True)
    assert result.episode is not None
    assert result.episode.rgb.shape[0] == result.steps + 1
    assert result.episode.total_reward == pytest.approx(result.total_reward)
