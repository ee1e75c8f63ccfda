"""Episodes as units of work for a work pool (``progport.runners``): ``run`` and ``eval`` on many workers.

An ``EpisodeJob`` says everything one episode needs (the run configuration with its env section,
the seed, whether to draw the per-step pictures), so it plays the same in any process: a worker
builds the policy and the env of the configuration once and keeps them for the next jobs. The
pictures are rendered into a private temporary folder and come back as bytes with the result;
only the process that asked for them writes them into the ``--viz`` folder (atomically), so a worker
that dies leaves nothing half-written there.

``play_episodes`` runs jobs on a work pool and returns the results in job order, whatever order
they finished in, so scores (sums in seed order) are bit-identical on any pool.
"""

from __future__ import annotations

import json
import tempfile
from collections import OrderedDict
from collections.abc import Callable, Iterable, Sequence
from contextlib import closing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from progport.io.atomic import atomic_write_bytes, inside
from progport.pipeline.config import RunConfig
from progport.pipeline.rollout.episode import EpisodeResult, run_episode
from progport.pipeline.rollout.policy import Policy
from progport.runners import WorkPool
from progport.tasks.env import TabletopEnv

ENVS_KEPT = 2  # envs a worker keeps open (eval visits the tasks one after the other)


@dataclass(frozen=True)
class EpisodeJob:
    """One episode: ``config`` (with its env section: task, split, renderer) played from ``seed``."""

    config: RunConfig
    seed: int
    viz: bool = False
    threads: int | None = None  # torch CPU threads in the worker (None: leave as it is)


@dataclass(frozen=True)
class EpisodeOutcome:
    """An episode's result and, with ``viz``, its pictures as (file name, PNG bytes)."""

    result: EpisodeResult
    figures: tuple[tuple[str, bytes], ...] = ()


class _Built:
    """This process's policies (by configuration without env) and open envs (by env section)."""

    def __init__(self) -> None:
        self.policies: dict[str, Policy] = {}
        self.envs: OrderedDict[str, TabletopEnv] = OrderedDict()

    @staticmethod
    def policy_key(config: RunConfig) -> str:
        """The configuration less what does not change the policy (the env and the episodes)."""
        what = {k: v for k, v in config.model_dump(mode="json").items() if k not in ("env", "episodes")}
        return json.dumps(what, sort_keys=True)

    def policy(self, config: RunConfig) -> Policy:
        from progport.pipeline.rollout.build import build_policy

        key = self.policy_key(config)
        if key not in self.policies:
            self.policies.clear()  # one model at a time per worker
            self.policies[key] = build_policy(config)
        return self.policies[key]

    def env(self, config: RunConfig) -> TabletopEnv:
        from progport.pipeline.rollout.build import build_env

        assert config.env is not None
        key = config.env.model_dump_json()
        if key in self.envs:
            self.envs.move_to_end(key)
            return self.envs[key]
        while len(self.envs) >= ENVS_KEPT:
            _, old = self.envs.popitem(last=False)
            old.close()
        env = self.envs[key] = build_env(config)
        return env


_BUILT = _Built()


def adopt(config: RunConfig, policy: Policy) -> None:
    """Use ``policy`` (already built here, e.g. by the command) for this process's jobs of ``config``."""
    _BUILT.policies[_Built.policy_key(config)] = policy


def release() -> None:
    """Close this process's envs and forget its policies (the command calls it when done)."""
    while _BUILT.envs:
        _, env = _BUILT.envs.popitem()
        env.close()
    _BUILT.policies.clear()


def play(job: EpisodeJob) -> EpisodeOutcome:
    """Play ``job`` in this process (any process): the unit every pool runs."""
    if job.threads is not None:
        import torch

        torch.set_num_threads(job.threads)
    policy = _BUILT.policy(job.config)
    env = _BUILT.env(job.config)
    if not job.viz:
        return EpisodeOutcome(run_episode(env, policy, job.seed))
    with tempfile.TemporaryDirectory(prefix="progport-viz-") as folder:
        result = run_episode(env, policy, job.seed, Path(folder))
        figures = tuple((path.name, path.read_bytes()) for path in sorted(Path(folder).glob("*.png")))
    return EpisodeOutcome(result, figures)


def play_episodes(
    jobs: Sequence[EpisodeJob],
    pool: WorkPool[Any, Any],
    viz_dir: Path | None = None,
    on_result: Callable[[EpisodeJob, EpisodeResult], None] | None = None,
) -> list[EpisodeResult]:
    """Every job's result, in job order; ``on_result`` sees each as it finishes; pictures go to ``viz_dir``."""
    results: dict[int, EpisodeResult] = {}
    numbered: Iterable[tuple[int, EpisodeJob]] = enumerate(jobs)
    with closing(pool.map(_play_numbered, numbered)) as finished:
        for (index, job), outcome in finished:
            if viz_dir is not None:
                for name, data in outcome.figures:
                    atomic_write_bytes(inside(viz_dir, name), data)
            results[index] = outcome.result
            if on_result is not None:
                on_result(job, outcome.result)
    return [results[i] for i in range(len(jobs))]


def _play_numbered(item: tuple[int, EpisodeJob]) -> EpisodeOutcome:
    return play(item[1])
