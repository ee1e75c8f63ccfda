"""Oracle demonstration datasets: N successful episodes per (task, split), resumable and parallel.

Seeds follow ``progport.tasks.seeds``; an attempt is kept only if its total reward exceeds 0.99.
``progress.json`` in the output folder records every attempted seed and its reward (written
atomically after each attempt), so an interrupted run resumes where it stopped and reports the same
attempt counts. Attempts are units of work (``progport.runners``: this process, a local process
pool or Ray workers, each with its own env); a worker returns the episode's bytes and this process
writes them (atomically, as each attempt finishes), so a worker that dies leaves no partial file and
is simply run again. The kept episodes are the first ``n`` successes in seed order, whatever ran
where, so the saved files do not depend on the number of workers or on the work pool.

One run at a time per folder: ``generate`` holds an exclusive ``flock`` on ``.demos.lock`` inside it
(a second run fails at once naming the folder; the lock goes with the process, even on kill -9).
``n`` is checked against the split's seed capacity before anything runs (val and test have 5000 seeds each).
With ``gif`` a rerun also writes the GIFs missing for episodes already on disk.
"""

from __future__ import annotations

import functools
import json
import math
import time
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, closing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from progport.core.limits import MAX_DEMOS, MAX_WORKERS
from progport.core.vocabulary import vocabulary_of
from progport.errors import ConfigError, DataError
from progport.io import jsonfile, lock
from progport.io.atomic import atomic_write_bytes, atomic_write_text
from progport.runners import PoolConfig, WorkPool, open_pool
from progport.tasks.dataset import (
    IMPORT_MANIFEST,
    READABLE_VERSIONS,
    Episode,
    encode,
    episode_name,
    load_episode,
    stored_vocabulary,
    written_version,
)
from progport.tasks.seeds import SEED_START, split_capacity, split_seed

PROGRESS = "progress.json"
LOCK = ".demos.lock"


def seed_capacity(split: str) -> int | None:
    """How many attempts ``split`` has seeds for (None: unbounded); see ``progport.tasks.seeds``."""
    return split_capacity(split)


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
        if self.n > MAX_DEMOS:
            raise ConfigError(f"--n must be at most {MAX_DEMOS} (docs/limits.md), got {self.n}")
        if self.workers < 1:
            raise ConfigError(f"--workers must be at least 1, got {self.workers}")
        if self.workers > MAX_WORKERS:
            raise ConfigError(f"--workers must be at most {MAX_WORKERS}, got {self.workers}")
        capacity = seed_capacity(self.split)
        if capacity is not None and self.n > capacity:
            raise ConfigError(
                f"--n {self.n} is more than the {self.split} split has seeds for: {capacity} attempts at most "
                f"(each attempt uses one seed, failed ones too); ask for at most {capacity}"
            )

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
        """The one-line JSON summary printed by ``progport demos --json`` (never NaN: mean of no reward)."""
        return jsonfile.dumps(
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


@dataclass(frozen=True)
class Attempt:
    """What one attempt gives back to the process that records it: the episode file's bytes on success."""

    seed: int
    reward: float
    steps: int
    episode: bytes | None = None  # the ``episode-SSSSSS.npz`` file (successes only)
    gif: bytes | None = None  # its GIF, when asked for

    def store(self, config: DemoConfig) -> None:
        """Write the episode (and GIF) into ``config.folder``, each file atomically."""
        if self.episode is not None:
            atomic_write_bytes(config.folder / episode_name(self.seed), self.episode)
            if self.gif is not None:
                atomic_write_bytes(config.folder / gif_name(self.seed), self.gif)


def run_attempt(config: DemoConfig, seed: int) -> Attempt:
    """Run the oracle on ``seed`` (in any process) and return the result with the files' bytes; writes nothing."""
    from progport.tasks.demonstrator_run import run_demonstrator

    env = _env(config.task, config.split, config.renderer, config.cache_dir)
    result = run_demonstrator(env, seed, record=True)
    if result.success and result.episode is not None:
        gif = gif_bytes(result.episode) if config.gif else None
        return Attempt(seed, result.total_reward, result.steps, encode(result.episode), gif)
    return Attempt(seed, result.total_reward, result.steps)


def attempt(config: DemoConfig, seed: int) -> tuple[int, float, int]:
    """Run the oracle on ``seed``; save the episode (and GIF) if it succeeded. Returns (seed, reward, steps)."""
    outcome = run_attempt(config, seed)
    outcome.store(config)
    return seed, outcome.reward, outcome.steps


def gif_name(seed: int) -> str:
    """File name of the GIF of the episode of ``seed``."""
    return f"episode-{seed:06d}.gif"


def write_gif(path: Path, episode: Episode, scale: int = 2) -> None:
    """A GIF of the episode's observations as seen from across the table (transposed), ``scale``x enlarged."""
    atomic_write_bytes(path, gif_bytes(episode, scale))


def gif_bytes(episode: Episode, scale: int = 2) -> bytes:
    """The bytes of ``write_gif``'s file."""
    import imageio.v3 as iio

    frames = [np.repeat(np.repeat(np.transpose(f, (1, 0, 2)), scale, 0), scale, 1) for f in episode.rgb]
    return bytes(iio.imwrite("<bytes>", np.stack(frames), extension=".gif", duration=600, loop=0))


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
            data = jsonfile.loads(self.path.read_bytes().decode("utf-8"), f"{self.path}: progress file")
        except (OSError, ValueError, RecursionError) as err:  # ValueError: bad UTF-8 or JSON
            raise DataError(
                f"{self.path}: unreadable progress file ({err}); delete it to start over"
            ) from None
        if not isinstance(data, dict):
            raise DataError(
                f"{self.path}: malformed progress file (not a JSON object); delete it to start over"
            )
        expected = {"task": self.config.task, "split": self.config.split}
        found = {k: data.get(k) for k in (*expected, "format_version")}
        if {k: found[k] for k in expected} != expected or found["format_version"] not in READABLE_VERSIONS:
            wanted = {**expected, "format_version": written_version(self.config.split)}
            raise DataError(f"{self.path}: belongs to {found}, not {wanted}; use another --out folder")
        if stored_vocabulary(self.config.split, found["format_version"]) != vocabulary_of(self.config.split):
            raise DataError(
                f"{self.path}: made when the {self.config.split} split drew the "
                f"{stored_vocabulary(self.config.split, found['format_version'])} words (format version "
                f"{found['format_version']}); new episodes would draw others: use another --out folder"
            )
        attempts = data.get("attempts", {})
        if not isinstance(attempts, dict):
            raise DataError(
                f"{self.path}: malformed progress file ('attempts' is not an object); delete it to start over"
            )
        for seed, reward in attempts.items():
            try:
                number, value = int(seed), float(reward)
                if split_seed(self.config.split, (number - SEED_START[self.config.split]) // 2) != number:
                    raise ValueError(f"seed {number} is not a {self.config.split} seed")
                if not math.isfinite(value):
                    raise ValueError(f"reward {value} is not a number")
            except (ValueError, TypeError, ConfigError) as err:
                raise DataError(
                    f"{self.path}: malformed progress file (attempt {seed!r}: {reward!r}: {err}); "
                    "delete it to start over"
                ) from None
            self.rewards[number] = value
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
            "format_version": written_version(self.config.split),
            "renderer": self.config.renderer,
            "attempts": {str(s): r for s, r in sorted(self.rewards.items())},
        }
        atomic_write_text(self.path, json.dumps(data, indent=1) + "\n")

    def prefix(self) -> tuple[int, int, list[float]]:
        """(successes, attempts, rewards) over the longest run of known seeds from attempt 0, up to n successes."""
        successes, rewards = 0, []
        k = 0
        capacity = seed_capacity(self.config.split)
        while successes < self.config.n and (capacity is None or k < capacity):
            seed = split_seed(self.config.split, k)
            if seed not in self.rewards:
                break
            rewards.append(self.rewards[seed])
            successes += self.rewards[seed] > 0.99
            k += 1
        return successes, k, rewards


def folder_lock(folder: Path) -> AbstractContextManager[None]:
    """Create ``folder`` if needed and hold its lock ``.demos.lock`` for the block (ConfigError at once if
    taken; ``progport.io.lock.folder_lock``).

    Re-entrant within a process, so a caller (the CLI, before it draws a progress bar) can take it
    around ``generate``, which takes it again; another process holding it is the error.
    """
    return lock.folder_lock(folder, "demos", LOCK)


def check_not_imported(config: DemoConfig) -> None:
    """Refuse to generate into a folder of imported demonstrations (``progport demos import``)."""
    if (config.out / IMPORT_MANIFEST).exists():
        raise ConfigError(
            f"{config.out} holds imported demonstrations ({IMPORT_MANIFEST}); simulated episodes are never "
            "added to them: generate into another folder"
        )


def generate(
    config: DemoConfig,
    on_progress: Callable[[int, int], None] | None = None,
    pool: WorkPool[Any, Any] | None = None,
) -> DemoSummary:
    """Generate (or resume) the dataset; ``on_progress(successes, attempts)`` is called as results arrive.

    Attempts run on ``pool`` (default: this process, or a local pool of ``config.workers``), which
    stays open for the caller's next use. Holds the folder's lock throughout (see ``folder_lock``): a
    second run on it fails at once. A folder of imported demonstrations (``IMPORT_MANIFEST``) is refused:
    simulated episodes would take the imported ones' file names.
    """
    check_not_imported(config)
    config.folder.mkdir(parents=True, exist_ok=True)
    with folder_lock(config.folder):
        if pool is not None:
            return _generate_locked(config, on_progress, pool)
        with open_pool(PoolConfig(workers=config.workers)) as own:
            return _generate_locked(config, on_progress, own)


def _out_of_seeds(config: DemoConfig, done: int) -> ConfigError:
    return ConfigError(
        f"the {config.split} split ran out of seeds: {done} successful episodes of {config.task} from all "
        f"{seed_capacity(config.split)} attempts, {config.n} asked for (they are kept in {config.folder})"
    )


def _generate_locked(
    config: DemoConfig, on_progress: Callable[[int, int], None] | None, pool: WorkPool[Any, Any]
) -> DemoSummary:
    for pattern in (".episode-*.tmp", f".{PROGRESS}.*.tmp"):  # left by a killed run (kill -9)
        for stale in config.folder.glob(pattern):
            stale.unlink(missing_ok=True)
    progress = Progress(config)
    existing = set(progress.rewards)  # never deleted below: a smaller --n must not lose data
    on_disk = {path.name for path in config.folder.glob("episode-*")}
    started = time.perf_counter()
    ran = 0

    def record(outcome: Attempt) -> None:
        nonlocal ran
        outcome.store(config)  # the files first: a recorded success always has its episode
        progress.rewards[outcome.seed] = outcome.reward
        progress.save()
        ran += 1
        if on_progress is not None:
            done, tried, _ = progress.prefix()
            on_progress(done, tried)

    if on_progress is not None:
        done, tried, _ = progress.prefix()
        on_progress(done, tried)
    _run_attempts(config, progress, record, pool)
    _drop_extras(config, progress, keep=existing, on_disk=on_disk)
    if config.gif:
        write_missing_gifs(config, progress)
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


def _run_attempts(
    config: DemoConfig, progress: Progress, record: Callable[[Attempt], None], pool: WorkPool[Any, Any]
) -> None:
    """Attempt the unrecorded seeds in seed order, ``2 * slots`` in flight, until n successes are known.

    Results are recorded as they finish (any order); once the first ``n`` successes in seed order are
    known the attempts still in flight are abandoned (nothing of theirs was written).
    """
    if progress.prefix()[0] >= config.n:
        return
    capacity = seed_capacity(config.split)

    def unrecorded() -> Iterator[int]:
        k = 0
        while capacity is None or k < capacity:
            seed = split_seed(config.split, k)
            k += 1
            if seed not in progress.rewards:
                yield seed

    unit = functools.partial(run_attempt, config)
    with closing(pool.map(unit, unrecorded(), in_flight=2 * pool.slots)) as results:
        for _, outcome in results:
            record(outcome)
            if progress.prefix()[0] >= config.n:
                return
    raise _out_of_seeds(config, progress.prefix()[0])


def write_missing_gifs(config: DemoConfig, progress: Progress) -> int:
    """Write the GIF of each kept episode (of the first ``n`` successes) that has none; returns how many.

    Episodes made by a run without ``--gif`` (or interrupted between episode and GIF) get theirs here,
    rendered from the stored episode file.
    """
    _, tried, _ = progress.prefix()
    written = 0
    for k in range(tried):
        seed = split_seed(config.split, k)
        gif = config.folder / gif_name(seed)
        if progress.rewards[seed] > 0.99 and not gif.exists():
            write_gif(gif, load_episode(config.folder / episode_name(seed)))
            written += 1
    return written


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
    wanted = on_disk | {name for s in keep for name in (episode_name(s), gif_name(s))}
    for path in config.folder.glob("episode-*"):
        if path.name not in wanted:
            path.unlink(missing_ok=True)
    if extras:
        progress.save()
