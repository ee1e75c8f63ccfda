"""Gymnasium registration: every task as ``progport/<task-id>-v0`` (split, renderer as make() kwargs).

``import progport.tasks.gym`` registers them; ``gymnasium.make("progport/put-blocks-in-bowls-v0",
split="test")`` then builds a ``TabletopEnv``. Observations are ``Observation`` records rather than
dicts, so Gymnasium's passive checker is disabled for these ids.
"""

from __future__ import annotations

VERSION = 0


def env_id(task: str) -> str:
    """The Gymnasium id of a task."""
    return f"progport/{task}-v{VERSION}"


def register_envs() -> list[str]:
    """Register every known task with Gymnasium (idempotent); returns the ids."""
    import gymnasium

    from progport.tasks.registry import TASKS

    ids = []
    for name in TASKS.names():
        gid = env_id(name)
        if gid not in gymnasium.registry:
            gymnasium.register(
                gid,
                entry_point="progport.tasks.env:TabletopEnv",
                kwargs={"task": name},
                disable_env_checker=True,
            )
        ids.append(gid)
    return ids


register_envs()
