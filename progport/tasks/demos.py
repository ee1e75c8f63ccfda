"""Oracle demonstration datasets: N successful episodes per (task, split), resumable and parallel.

Seeds follow ``progport.tasks.seeds``; an attempt is kept only if its total reward exceeds 0.99.
``progress.json`` in the output folder records every attempted seed and its reward (written
atomically after each attempt), so an interrupted run resumes where it stopped and reports the same
attempt counts. Workers are separate processes, each with its own env; results are merged in seed
order, so the saved episodes do not depend on the number of workers.
"""

from __future__ import annotations

import functools
import json
import multiprocessing
import signal
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from progport.errors import ConfigError, DataError
from progport.io.atomic import atomic_write_bytes, atomic_write_text
from progport.tasks.dataset import FORMAT_VERSION, Episode, episode_name, load_episode, save_episode
from progport.tasks.seeds import split_seed

PROGRESS = "progress.json"


@dataclass(frozen=True)
class DemoConfig:
    """What to generate: ``n`` episodes of ``task`` on ``split`` into ``out/<task>-<split>/``."""

    task: str
    split: str
    n: int
    out: Path
    workers: int = 1
    gif: bool = False
    renderer: str = "fast"
    cache_dir: str | None = None

    def __post_init__(self) -> None:
        from progport.tasks.registry import get_task

        cls = get_task(self.task)
        if self.split not in cls.splits:
            raise ConfigError(
                f"task {self.task!r} has no split {self.split!r} (valid: {', '.join(cls.splits)})"
            )
        if self.n < 1:
            raise ConfigError(f"--n must be at least 1, got {self.n}")
        if self.workers < 1:
            raise ConfigError(f"--workers must be at least 1, got {self.workers}")

    @property
    def folder(self) -> Path:
        """Where this task/split's episodes go."""
        return self.out / f"{self.task}-{self.split}"


@dataclass(frozen=True)
class DemoSummary:
    """The CLI's JSON line: episodes kept, attempts used, mean reward over attempts, seconds per attempt."""

    task: str
    split: str
    episodes: int
    attempts: int
    mean_reward: float
    seconds_per_episode: float

    def as_json(self) -> str:
        """The one-line JSON summary printed by ``progport demos --json``."""
        return json.dumps(
            {
                "task": self.task,
                "split": self.split,
                "episodes": self.episodes,
                "attempts": self.attempts,
                "mean_reward": round(self.mean_reward, 6),
                "seconds_per_episode": round(self.seconds_per_episode, 4),
            }
        )


@functools.lru_cache(maxsize=2)
def _env(task: str, split: str, renderer: str, cache_dir: str | None) -> Any:
    """One env per worker process (memoised so consecutive attempts reuse its clients)."""
    from progport.tasks.env import TabletopEnv

    return TabletopEnv(task, split=split, renderer=renderer, cache_dir=cache_dir)


def attempt(config: DemoConfig, seed: int) -> tuple[int, float, int]:
    """Run the oracle on ``seed``; save the episode (and GIF) if it succeeded. Returns (seed, reward, steps)."""
    from progport.tasks.rollout import run_oracle

    env = _env(config.task, config.split, config.renderer, config.cache_dir)
    result = run_oracle(env, seed, record=True)
    if result.success and result.episode is not None:
        save_episode(config.folder / episode_name(seed), result.episode)
        if config.gif:
            write_gif(config.folder / f"episode-{seed:06d}.gif", result.episode)
    return seed, result.total_reward, result.steps


def _quiet_worker() -> None:
    """Worker setup: the parent handles Ctrl-C; termination unwinds (so temp files are removed)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _exit_on_term)


def _exit_on_term(signum: int, frame: object) -> None:
    raise SystemExit(128 + signum)


def write_gif(path: Path, episode: Episode, scale: int = 2) -> None:
    """A GIF of the episode's observations as seen from across the table (transposed), ``scale``x enlarged."""
    import imageio.v3 as iio

    frames = [np.repeat(np.repeat(np.transpose(f, (1, 0, 2)), scale, 0), scale, 1) for f in episode.rgb]
    data = iio.imwrite("<bytes>", np.stack(frames), extension=".gif", duration=600, loop=0)
    atomic_write_bytes(path, data)


class Progress:
    """Attempted seeds and their total rewards, persisted in ``progress.json``."""

    def __init__(self, config: DemoConfig) -> None:
        self.config = config
        self.path = config.folder / PROGRESS
        self.rewards: dict[int, float] = {}
        if self.path.exists():
            self._load()

    def _load(self) -> None:
        try:
            data = json.loads(self.path.read_text())
        except (OSError, ValueError) as err:
            raise DataError(
                f"{self.path}: unreadable progress file ({err}); delete it to start over"
            ) from None
        expected = {"task": self.config.task, "split": self.config.split, "format_version": FORMAT_VERSION}
        found = {k: data.get(k) for k in expected}
        if found != expected:
            raise DataError(f"{self.path}: belongs to {found}, not {expected}; use another --out folder")
        for seed, reward in data.get("attempts", {}).items():
            self.rewards[int(seed)] = float(reward)
        # An attempt recorded as a success must still have a valid episode file; otherwise redo it.
        for seed, reward in list(self.rewards.items()):
            if reward > 0.99:
                try:
                    load_episode(self.config.folder / episode_name(seed))
                except DataError:
                    del self.rewards[seed]

    def save(self) -> None:
        """Write ``progress.json`` atomically."""
        data = {
            "task": self.config.task,
            "split": self.config.split,
            "format_version": FORMAT_VERSION,
            "renderer": self.config.renderer,
            "attempts": {str(s): r for s, r in sorted(self.rewards.items())},
        }
        atomic_write_text(self.path, json.dumps(data, indent=1) + "\n")

    def prefix(self) -> tuple[int, int, list[float]]:
        """(successes, attempts, rewards) over the longest run of known seeds from attempt 0, up to n successes."""
        successes, rewards = 0, []
        k = 0
        while successes < self.config.n:
            seed = split_seed(self.config.split, k)
            if seed not in self.rewards:
                break
            rewards.append(self.rewards[seed])
            successes += self.rewards[seed] > 0.99
            k += 1
        return successes, k, rewards


def generate(config: DemoConfig, on_progress: Callable[[int, int], None] | None = None) -> DemoSummary:
    """Generate (or resume) the dataset; ``on_progress(successes, attempts)`` is called as results arrive."""
    config.folder.mkdir(parents=True, exist_ok=True)
    for pattern in (".episode-*.tmp", f".{PROGRESS}.*.tmp"):  # left by a killed run (kill -9)
        for stale in config.folder.glob(pattern):
            stale.unlink(missing_ok=True)
    progress = Progress(config)
    existing = set(progress.rewards)  # never deleted below: a smaller --n must not lose data
    on_disk = {path.name for path in config.folder.glob("episode-*")}
    started = time.perf_counter()
    ran = 0

    def record(seed: int, reward: float) -> None:
        nonlocal ran
        progress.rewards[seed] = reward
        progress.save()
        ran += 1
        if on_progress is not None:
            done, tried, _ = progress.prefix()
            on_progress(done, tried)

    if on_progress is not None:
        done, tried, _ = progress.prefix()
        on_progress(done, tried)
    if config.workers == 1:
        while progress.prefix()[0] < config.n:
            _, k, _ = progress.prefix()
            seed = split_seed(config.split, k)
            _, reward, _ = attempt(config, seed)
            record(seed, reward)
    else:
        _run_parallel(config, progress, record)
    _drop_extras(config, progress, keep=existing, on_disk=on_disk)
    done, tried, rewards = progress.prefix()
    elapsed = time.perf_counter() - started
    return DemoSummary(
        task=config.task,
        split=config.split,
        episodes=done,
        attempts=tried,
        mean_reward=float(np.mean(rewards)) if rewards else 0.0,
        seconds_per_episode=elapsed / ran if ran else 0.0,
    )


def _run_parallel(config: DemoConfig, progress: Progress, record: Callable[[int, float], None]) -> None:
    """Keep ``2 * workers`` attempts in flight, scheduled in seed order, until n successes are known."""
    pool = multiprocessing.get_context().Pool(config.workers, initializer=_quiet_worker)
    pending: dict[int, Any] = {}
    try:
        k = 0
        while True:
            done, _, _ = progress.prefix()
            if done >= config.n:
                break
            while len(pending) < 2 * config.workers:
                seed = split_seed(config.split, k)
                k += 1
                if seed not in progress.rewards:
                    pending[seed] = pool.apply_async(attempt, (config, seed))
            finished = [s for s, res in pending.items() if res.ready()]
            if not finished:
                time.sleep(0.02)
                continue
            for seed in sorted(finished):
                _, reward, _ = pending.pop(seed).get()
                record(seed, reward)
        pool.close()
    except BaseException:
        pool.terminate()
        raise
    finally:
        pool.terminate()
        pool.join()


def _drop_extras(config: DemoConfig, progress: Progress, keep: set[int], on_disk: set[str]) -> None:
    """Forget this run's attempts after the n-th success (run speculatively by parallel workers), delete their files.

    Seeds in ``keep`` and files in ``on_disk`` (there before this run) always stay. Files of attempts
    that were still in flight when the n-th success arrived were never recorded; they go too.
    """
    _, tried, _ = progress.prefix()
    keep = keep | {split_seed(config.split, k) for k in range(tried)}
    extras = [s for s in progress.rewards if s not in keep]
    for seed in extras:
        del progress.rewards[seed]
    wanted = on_disk | {name for s in keep for name in (episode_name(s), f"episode-{s:06d}.gif")}
    for path in config.folder.glob("episode-*"):
        if path.name not in wanted:
            path.unlink(missing_ok=True)
    if extras:
        progress.save()
