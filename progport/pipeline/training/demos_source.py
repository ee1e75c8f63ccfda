"""Training demonstrations on disk: make sure N train episodes exist per task, then list their steps.

Demonstrations are ``progport demos`` folders (``DATA/<task>-train/``); missing ones are generated
with the same resumable code path, so ``progport train`` works from nothing and never regenerates
what exists.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

from progport.errors import ConfigError, DataError
from progport.pipeline.training.sample_bank import RecordedStep
from progport.runners import WorkPool
from progport.tasks.dataset import Dataset
from progport.tasks.demos import DemoConfig, DemoSummary, generate


def ensure_demos(
    task: str,
    n: int,
    data_dir: Path,
    workers: int = 1,
    on_progress: Callable[[int, int], None] | None = None,
    pool: WorkPool[Any, Any] | None = None,
    split: str = "train",
) -> tuple[Path, DemoSummary | None]:
    """The folder holding at least ``n`` ``split`` episodes of ``task`` (generated or completed as needed).

    A folder that already holds ``n`` or more episodes is used as it is (None summary): a larger
    dataset is never trimmed to the number asked for here.
    """
    config = DemoConfig(task=task, split=split, n=n, out=data_dir, workers=workers)
    if config.folder.is_dir() and len(Dataset(config.folder)) >= n:
        return config.folder, None
    return config.folder, generate(config, on_progress, pool)


def check_imported_demos(data_dir: Path, tasks: Sequence[str], n: int, grounding: str | None) -> None:
    """Before any work: a folder of imported demonstrations (``progport demos import``) holds ``n`` train
    episodes of every task (it is never completed with simulated ones) and ``grounding`` needs no
    simulator masks (imported episodes have none). Nothing to check for a folder of simulated demos."""
    from progport.pipeline.demos_import import imported

    record = imported(data_dir)
    if record is None:
        return
    if record.get("complete") is not True:
        raise DataError(
            f"--data {data_dir}: its import did not finish; rerun `progport demos import` with the same folder"
        )
    for task in tasks:
        folder = data_dir / f"{task}-train"
        have = len(Dataset(folder)) if folder.is_dir() else 0
        if have < n:
            raise ConfigError(
                f"--data {data_dir} holds {have} imported train episodes of {task}, --demos {n} asked for; "
                f"pass --demos {have} or fewer (imported demonstrations are not completed with simulated ones)"
                if have
                else f"--data {data_dir} holds imported demonstrations but none of {task} (train split)"
            )
    if grounding is not None:
        from progport.backends.grounding.base import GROUNDING, PrivilegedGrounding

        if issubclass(GROUNDING.get(grounding), PrivilegedGrounding):
            raise ConfigError(
                f"--grounding {grounding} needs the simulator's masks, which imported demonstrations "
                f"(--data {data_dir}) do not have; train with --grounding learned (or maskclip)"
            )


def demo_steps(folder: Path, n: int) -> Iterator[RecordedStep]:
    """Every step of the first ``n`` episodes of a dataset folder, with each instruction's repeat index."""
    dataset = Dataset(folder)
    if len(dataset) < n:
        raise DataError(f"{folder}: {len(dataset)} episodes, {n} needed")
    for index in range(n):
        episode = dataset[index]
        previous, repeat = None, 0
        for t in range(episode.steps):
            obs = episode.observation(t)
            repeat = repeat + 1 if obs.instruction == previous else 0
            previous = obs.instruction
            yield RecordedStep(obs, episode.privileged(t), episode.action(t), repeat)


def demo_provenance(tasks: list[str], folders: list[Path], n: int, split: str = "train") -> dict[str, Any]:
    """What a model trained on: the split, its vocabulary and, per task, the seeds of the first ``n``
    episodes of each folder (read from the file names; recorded in every checkpoint's metadata); for
    imported demonstrations also ``source: import`` and the input's SHA-256."""
    from progport.core.vocabulary import vocabulary_of
    from progport.pipeline.demos_import import imported
    from progport.tasks.seeds import seed_span

    seeds = {}
    for task, folder in zip(tasks, folders, strict=True):
        numbers = [int(path.stem.split("-")[-1]) for path in Dataset(folder).files[:n]]
        seeds[task] = seed_span(numbers)
    found: dict[str, Any] = {"split": split, "vocabulary": vocabulary_of(split), "seeds": seeds}
    record = imported(folders[0].parent) if folders else None
    if record is not None:
        found |= {"source": record.get("source"), "input_sha256": record.get("input_sha256")}
    return found
