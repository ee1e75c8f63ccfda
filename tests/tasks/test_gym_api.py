"""The benchmark as a standard Gymnasium environment: the checker, make, spaces, vector envs."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from progport.core.records import observation_from_gym, privileged_from_gym
from progport.tasks.gym import env_id, register_envs
from progport.tasks.registry import TASKS, get_task

TASK_IDS = TASKS.names()


@pytest.mark.slow
@pytest.mark.parametrize("task", TASK_IDS)
def test_gymnasium_checker_passes(task: str, sim_cache: str) -> None:
    register_envs()
    env = gymnasium.make(env_id(task), cache_dir=sim_cache, render_mode="rgb_array")
    try:
        assert env.spec is not None and env.spec.max_episode_steps == get_task(task).max_steps
        check_env(env.unwrapped, skip_render_check=False)
    finally:
        env.close()


def test_make_without_split_uses_the_first_split(sim_cache: str) -> None:
    register_envs()
    for task in ("packing-color-box", "packing-shapes"):  # test-only and train/val/test
        env = gymnasium.make(env_id(task), cache_dir=sim_cache)
        try:
            assert env.unwrapped.config.split == get_task(task).splits[0]  # type: ignore[attr-defined]
        finally:
            env.close()


def test_observations_lie_in_the_space_and_privileged_data_is_opt_in(sim_cache: str) -> None:
    register_envs()
    public = gymnasium.make(env_id("packing-shapes"), split="test", cache_dir=sim_cache)
    private = gymnasium.make(env_id("packing-shapes"), split="test", cache_dir=sim_cache, privileged=True)
    try:
        obs, info = public.reset(seed=10001)
        assert set(obs) == {"rgb", "height"} and obs in public.observation_space
        assert "objects" not in info and "pick_target" not in info and info["instruction"]
        assert privileged_from_gym(obs, info) is None
        full, full_info = private.reset(seed=10001)
        assert set(full) == {"rgb", "height", "segm"} and full in private.observation_space
        privileged = privileged_from_gym(full, full_info)
        assert privileged is not None and privileged.pick_target is not None and privileged.objects
        assert np.array_equal(full["rgb"], obs["rgb"])
        record = observation_from_gym(obs, info)
        assert record.instruction == info["instruction"] and record.rgb is obs["rgb"]
        assert public.render() is None  # render_mode None: no render work
    finally:
        public.close()
        private.close()


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["sync", "async"])
def test_vector_env_steps(mode: str, sim_cache: str) -> None:
    register_envs()
    envs = gymnasium.make_vec(
        env_id("put-blocks-in-bowls"),
        num_envs=2,
        vectorization_mode=mode,
        vector_kwargs={"autoreset_mode": gymnasium.vector.AutoresetMode.NEXT_STEP},
        split="test",
        cache_dir=sim_cache,
    )
    try:
        obs, _ = envs.reset(seed=[10001, 10003])
        assert obs["rgb"].shape == (2, 320, 160, 3) and obs["height"].dtype == np.float32
        assert not np.array_equal(obs["rgb"][0], obs["rgb"][1])
        for _ in range(2):
            obs, reward, terminated, _truncated, _info = envs.step(envs.action_space.sample())
            assert reward.shape == (2,) and terminated.shape == (2,) and obs in envs.observation_space
    finally:
        envs.close()
