"""Evaluate a policy on the episodes of one split for several tasks: the loop behind ``progport eval``.

Every (task, seed) episode is a unit of work (``progport.pipeline.rollout.units``) run on the given
work pool (default: this process, one after the other), so the episodes of all tasks share the
workers. With an ``EpisodeLog`` each finished episode is recorded as it arrives and the episodes
already recorded are not played again. Scores are computed from the results in seed order, so they
are the same on any pool.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from progport.pipeline.config import EnvSection, RunConfig
from progport.pipeline.evaluation.episode_log import EpisodeLog
from progport.pipeline.rollout.episode import EpisodeResult, score
from progport.pipeline.rollout.policy import Policy
from progport.pipeline.rollout.units import EpisodeJob, adopt, play_episodes, release
from progport.runners import WorkPool
from progport.tasks.seeds import episode_seeds

EpisodeHook = Callable[[str, EpisodeResult], None]


def evaluate_tasks(
    policy: Policy,
    config: RunConfig,
    tasks: Sequence[str],
    split: str,
    episodes: int,
    on_episode: EpisodeHook | None = None,
    *,
    pool: WorkPool[Any, Any] | None = None,
    log: EpisodeLog | None = None,
    threads: int | None = None,
    first_seed: int | None = None,
) -> dict[str, float]:
    """Score (mean reward x100, 2 decimals) per task over ``episode_seeds(split, episodes, first_seed)``.

    ``policy`` plays the episodes run in this process; workers of a parallel ``pool`` build
    their own from ``config`` (with ``threads`` torch threads each, default 1).
    """
    played = evaluate_episodes(
        policy,
        config,
        tasks,
        split,
        episodes,
        on_episode,
        pool=pool,
        log=log,
        threads=threads,
        first_seed=first_seed,
    )
    return {task: round(score(results), 2) for task, results in played.items()}


def evaluate_episodes(
    policy: Policy,
    config: RunConfig,
    tasks: Sequence[str],
    split: str,
    episodes: int,
    on_episode: EpisodeHook | None = None,
    *,
    pool: WorkPool[Any, Any] | None = None,
    log: EpisodeLog | None = None,
    threads: int | None = None,
    first_seed: int | None = None,
) -> dict[str, list[EpisodeResult]]:
    """Every task's episode results in seed order (``evaluate_tasks`` without the averaging)."""
    seeds = episode_seeds(split, episodes, first_seed)
    renderer = config.env.renderer if config.env is not None else "fast"
    pool = pool if pool is not None else WorkPool()
    parallel = pool.kind != "serial"
    known: dict[tuple[str, int], EpisodeResult] = {}
    jobs: list[EpisodeJob] = []
    for task in tasks:  # task after task, so that a worker mostly keeps one env
        section = EnvSection(task=task, split=split, renderer=renderer)
        task_config = config.model_copy(update={"env": section})
        if not parallel:
            adopt(task_config, policy)
        for seed in seeds:
            recorded = log.get(task, seed) if log is not None else None
            if recorded is not None:
                known[(task, seed)] = recorded
            else:
                jobs.append(EpisodeJob(task_config, seed, threads=(threads or 1) if parallel else None))
    if on_episode is not None:
        for (task, _), result in known.items():
            on_episode(task, result)

    def finished(job: EpisodeJob, result: EpisodeResult) -> None:
        if log is not None:
            log.add(result)
        if on_episode is not None:
            assert job.config.env is not None
            on_episode(job.config.env.task, result)

    try:
        played = play_episodes(jobs, pool, on_result=finished)
    finally:
        if not parallel:
            release()
    for job, result in zip(jobs, played, strict=True):
        assert job.config.env is not None
        known[(job.config.env.task, job.seed)] = result
    return {task: [known[(task, seed)] for seed in seeds] for task in tasks}
