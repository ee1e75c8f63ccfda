"""``progport demos import``: a checked demonstrations folder -> progport's versioned episode files.

Every line and file of the input is checked first (``progport.pipeline.demos_folder``); only then is
anything written. Episodes go to ``OUT/<task>-<split>/episode-SSSSSS.npz`` (the split's seeds in the
order the episodes first appear), so ``progport train --data OUT --demos N`` reads them as it reads
``progport demos`` output. An imported episode has no simulator knowledge: its segmentation and target
masks are empty, its rewards 0, and its last observation (the episode format keeps one after the last
action) repeats the last step's. ``extra`` records the provenance: ``source: import``, the input's
SHA-256 and the episode's own id.

``OUT/import.json`` says what the folder holds. It is written before the first episode (``complete``
false) and again after the last, so a rerun with the same input completes or confirms the folder
(files whose bytes are already right are not rewritten) and an input with other contents is refused.
One run at a time: the folder's lock (``progport.io.lock``).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any, Final

import numpy as np

from progport.core import workspace
from progport.core.limits import MAX_DEMOS
from progport.errors import ConfigError, DataError
from progport.io import jsonfile, lock
from progport.io.atomic import atomic_write_bytes, atomic_write_text
from progport.pipeline.demos_folder import DemoFolder, FolderEpisode, read_folder, read_heights, read_image
from progport.tasks.dataset import IMPORT_MANIFEST, Episode, encode, episode_name

SOURCE: Final = "import"
RENDERER: Final = "import"  # the Episode field that names a simulated episode's renderer
MANIFEST_VERSION: Final = 1
SPLITS: Final = ("train", "val", "test")  # heldout scenes are never demonstrated


def check_task(task: str | None, split: str, where: str = "--task") -> None:
    """``split`` is one demonstrations come from and ``task`` (when given) a registered task that has it;
    ConfigError naming ``where``."""
    from progport.tasks.registry import get_task

    if split not in SPLITS:
        raise ConfigError(f"--split must be one of {', '.join(SPLITS)}, got {split!r}")
    if task is None:
        return
    try:
        cls = get_task(task)
    except ConfigError as err:
        raise ConfigError(f"{where}: {err}") from None
    if split not in cls.splits:
        raise ConfigError(f"{where}: task {task!r} has no split {split!r} (valid: {', '.join(cls.splits)})")


def plan(folder: DemoFolder, task: str | None, split: str) -> dict[str, list[FolderEpisode]]:
    """The episodes of each task (an episode's own label, else ``task``), every label checked."""
    from progport.tasks.seeds import split_capacity

    listing = folder.root / "episodes.jsonl"
    tasks: dict[str, list[FolderEpisode]] = {}
    for episode in folder.episodes:
        where = f"{listing} line {episode.steps[0].line}"
        chosen = episode.task or task
        if chosen is None:
            raise DataError(f"{where}: episode {episode.episode!r} has no 'task'; label it or pass --task")
        if episode.task is not None:
            try:
                check_task(episode.task, split, "'task'")
            except ConfigError as err:
                raise DataError(f"{where}: {err}") from None
        tasks.setdefault(chosen, []).append(episode)
    for name, episodes in tasks.items():
        capacity = split_capacity(split)
        if capacity is not None and len(episodes) > capacity:
            raise DataError(
                f"{listing}: {len(episodes)} episodes of {name}; the {split} split has {capacity} seeds"
            )
        if len(episodes) > MAX_DEMOS:
            raise DataError(
                f"{listing}: {len(episodes)} episodes of {name}, at most {MAX_DEMOS} (docs/limits.md)"
            )
    return tasks


def import_demos(
    src: Path,
    out: Path,
    task: str | None = None,
    split: str = "train",
    log: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Check ``src`` completely, then write its episodes into ``out``; returns the summary JSON object."""
    from progport.tasks.demos import folder_lock as task_folder_lock
    from progport.tasks.seeds import split_seed

    check_task(task, split)
    folder = read_folder(src)
    tasks = plan(folder, task, split)
    manifest = {
        "format_version": MANIFEST_VERSION,
        "source": SOURCE,
        "input": str(src),
        "input_sha256": folder.sha256,
        "split": split,
        "episodes": {name: len(episodes) for name, episodes in tasks.items()},
        "steps": folder.steps,
    }
    written = 0
    with lock.folder_lock(out, "demos import"):
        _check_out(out, manifest)
        atomic_write_text(out / IMPORT_MANIFEST, json.dumps({**manifest, "complete": False}, indent=1) + "\n")
        for name, episodes in tasks.items():
            target = out / f"{name}-{split}"
            with task_folder_lock(target):
                for k, recorded in enumerate(episodes):
                    seed = split_seed(split, k)
                    data = encode(to_episode(recorded, name, split, seed, folder))
                    path = target / episode_name(seed)
                    if not (path.is_file() and path.read_bytes() == data):
                        atomic_write_bytes(path, data)
                        written += 1
                    if log is not None:
                        log(f"{name}: episode {recorded.episode!r} -> {path}")
        atomic_write_text(out / IMPORT_MANIFEST, json.dumps({**manifest, "complete": True}, indent=1) + "\n")
    return {"input": str(src), "out": str(out), **manifest, "written": written}


def _check_out(out: Path, manifest: dict[str, Any]) -> None:
    """``out`` is new, empty, or holds an import of the same input (resumed); anything else is refused."""
    path = out / IMPORT_MANIFEST
    if path.exists():
        try:
            found = jsonfile.loads(path.read_bytes(), str(path))
        except (OSError, ValueError) as err:
            raise DataError(f"{path}: unreadable import record ({err}); use another --out") from None
        same = isinstance(found, dict) and all(
            found.get(key) == manifest[key] for key in ("input_sha256", "split", "episodes")
        )
        if not same:
            raise ConfigError(
                f"--out {out} holds the import of other demonstrations ({IMPORT_MANIFEST}); "
                "import into another folder"
            )
        return
    others = sorted(p.name for p in out.iterdir() if not p.name.startswith("."))
    if others:
        raise ConfigError(
            f"--out {out} already holds {others[0]}{' and more' if len(others) > 1 else ''}; "
            "import into a new or empty folder"
        )


def to_episode(recorded: FolderEpisode, task: str, split: str, seed: int, folder: DemoFolder) -> Episode:
    """One folder episode as a progport ``Episode`` without simulator knowledge (see the module docstring)."""
    listing = folder.root / "episodes.jsonl"
    steps = recorded.steps
    rgb = [read_image(s.rgb, f"{listing} line {s.line}") for s in steps]
    height = [read_heights(s.height, f"{listing} line {s.line}") for s in steps]
    frames = len(steps) + 1
    blank = np.zeros((frames, workspace.HEIGHT, workspace.WIDTH))
    return Episode(
        task=task,
        split=split,
        seed=seed,
        renderer=RENDERER,
        rgb=np.stack([*rgb, rgb[-1]]),
        height=np.stack([*height, height[-1]]),
        segm=blank.astype(np.uint16),
        pick_target=blank.astype(bool),
        place_target=blank.astype(bool),
        actions=np.array(
            [[*s.action.pose0.as_tuple(), *s.action.pose1.as_tuple()] for s in steps], dtype=np.float64
        ).reshape(-1, 6),
        rewards=np.zeros(len(steps), dtype=np.float64),
        primitives=tuple(s.action.primitive for s in steps),
        instructions=(*(s.instruction for s in steps), steps[-1].instruction),
        objects=tuple({} for _ in range(frames)),
        extra={"source": SOURCE, "input_sha256": folder.sha256, "episode": recorded.episode},
    )


def imported(data: Path) -> dict[str, Any] | None:
    """What ``data/import.json`` says (None when ``data`` holds no import)."""
    path = data / IMPORT_MANIFEST
    if not path.is_file():
        return None
    try:
        found = jsonfile.loads(path.read_bytes(), str(path))
    except (OSError, ValueError) as err:
        raise DataError(f"{path}: unreadable import record ({err})") from None
    if not isinstance(found, dict):
        raise DataError(f"{path}: malformed import record (not a JSON object)")
    return found
