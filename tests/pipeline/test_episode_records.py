"""The episode loop reads the env's records, never its Gymnasium dicts (issue 29 item 4).

An env whose ``reset`` and ``step`` fail plays the whole episode: ``run_episode`` only calls
``begin``/``act``, so an observation crosses tasks -> pipeline -> backends once, as records.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, NoReturn

from progport.pipeline.config import BackendSection, RunConfig
from progport.pipeline.rollout.build import build_policy
from progport.pipeline.rollout.episode import run_episode
from progport.tasks.env import TabletopEnv


class RecordsOnlyEnv(TabletopEnv):
    """The real env with its Gymnasium methods refused."""

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> NoReturn:
        raise AssertionError("the episode loop called the Gymnasium reset")

    def step(self, action: Any) -> NoReturn:
        raise AssertionError("the episode loop called the Gymnasium step")


def test_an_episode_plays_on_records_alone(tmp_path: Path) -> None:
    config = RunConfig(grounding=BackendSection(name="oracle"), action=BackendSection(name="heuristic"))
    env = RecordsOnlyEnv("put-blocks-in-bowls", split="test", cache_dir=str(tmp_path), privileged=True)
    try:
        result = run_episode(env, build_policy(config), 10001)
    finally:
        env.close()
    # what `progport run put-blocks-in-bowls --episodes 1` reports for seed 10001
    assert (result.reward, result.steps, result.errors, result.failure) == (1.0, 2, (), None)
