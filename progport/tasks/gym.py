"""Gymnasium registration: every task as ``progport/<task-id>-v0`` (split, renderer, privileged as make() kwargs).

``import progport.tasks.gym`` registers them; ``gymnasium.make("progport/put-blocks-in-bowls-v0",
split="test")`` then builds a ``TabletopEnv`` (without ``split``: the task's first split). As
Gymnasium wants it, time limits are wrappers: ``EpisodeStepLimit`` truncates at the episode's own
step limit (``info["max_steps"]``, which some tasks lower per episode) and ``TimeLimit`` at the
task's (``spec.max_episode_steps``); the unwrapped env never truncates.
"""

from __future__ import annotations

from typing import Any

import gymnasium

from progport.tasks.env import TabletopEnv

VERSION = 0


class EpisodeStepLimit(gymnasium.Wrapper[Any, Any, Any, Any]):
    """Truncates when the episode has used the steps its task allows (``info["max_steps"]``)."""

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        out_of_steps = not terminated and info["step"] >= info["max_steps"]
        return obs, float(reward), bool(terminated), bool(truncated or out_of_steps), info


def make_env(**kwargs: Any) -> gymnasium.Env[Any, Any]:
    """The entry point of every progport id: a ``TabletopEnv`` in its episode step limit."""
    return EpisodeStepLimit(TabletopEnv(**kwargs, step_limit=False))


# gymnasium.make reads the entry point's render modes from its metadata
make_env.metadata = TabletopEnv.metadata  # type: ignore[attr-defined]


def env_id(task: str) -> str:
    """The Gymnasium id of a task."""
    return f"progport/{task}-v{VERSION}"


def register_envs() -> list[str]:
    """Register every known task with Gymnasium (idempotent); returns the ids."""
    from progport.tasks.registry import TASKS, get_task

    ids = []
    for name in TASKS.names():
        gid = env_id(name)
        if gid not in gymnasium.registry:
            gymnasium.register(
                gid,
                entry_point="progport.tasks.gym:make_env",
                kwargs={"task": name},
                max_episode_steps=get_task(name).max_steps,
            )
        ids.append(gid)
    return ids


register_envs()
