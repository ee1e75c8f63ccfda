"""``progport demos export``: progport episode files -> the demonstrations folder format ``import`` reads.

For each episode of SRC (one ``progport demos`` folder, or a folder of them) and each of its steps:
``OUT/<task>-<split>/episode-SSSSSS/rgb-TTT.png`` and ``height-TTT.npy`` (float32 metres), and one line
of ``OUT/episodes.jsonl`` (written last). The episode's final observation (after its last action) is
not a step and is not exported. Useful as a worked example of the format, and how the import is tested:
exporting simulated episodes and importing them back gives the same training samples.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np

from progport.errors import ConfigError, DataError
from progport.io import lock
from progport.io.atomic import atomic_write_bytes, atomic_write_text
from progport.pipeline.demos_folder import STEPS_FILE, step_line
from progport.tasks.dataset import Dataset, Episode


def dataset_folders(src: Path) -> list[Path]:
    """``src`` itself when it holds episode files, else its sub-folders that do (sorted)."""
    if not src.is_dir():
        raise ConfigError(f"{src}: no such folder")
    if any(src.glob("episode-*.npz")):
        return [src]
    folders = sorted(p for p in src.iterdir() if p.is_dir() and any(p.glob("episode-*.npz")))
    if not folders:
        raise DataError(f"{src}: no episode files (episode-*.npz) in it or in its sub-folders")
    return folders


def episode_id(episode: Episode) -> str | int:
    """The id an exported episode gets: an imported one keeps its own, a simulated one ``task-split-seed``."""
    if episode.extra.get("source") == "import" and isinstance(episode.extra.get("episode"), str | int):
        return episode.extra["episode"]
    return f"{episode.task}-{episode.split}-{episode.seed:06d}"


def png_bytes(rgb: np.ndarray) -> bytes:
    """An (H, W, 3) uint8 image as PNG bytes."""
    from PIL import Image

    buffer = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(rgb, dtype=np.uint8), "RGB").save(buffer, format="PNG")
    return buffer.getvalue()


def npy_bytes(array: np.ndarray) -> bytes:
    """An array as ``.npy`` bytes (float32)."""
    buffer = io.BytesIO()
    np.save(buffer, np.ascontiguousarray(array, dtype=np.float32), allow_pickle=False)
    return buffer.getvalue()


def export_demos(src: Path, out: Path) -> dict[str, Any]:
    """Write every episode of ``src`` into ``out`` in the folder format; returns the summary JSON object.

    A rerun into the same folder rewrites the same files; a folder whose ``episodes.jsonl`` lists
    other steps is refused before anything is written.
    """
    folders = dataset_folders(src)
    place = out.resolve()
    if place == src.resolve() or src.resolve() in place.parents or any(out.glob("episode-*.npz")):
        raise ConfigError(f"--out {out} is inside {src} or holds episode files; export into a folder of its own")
    with lock.folder_lock(out, "demos export"):
        target = out / STEPS_FILE
        expected = _export(folders, None)  # every episode read first: a damaged one is refused before any file
        if target.exists() and target.read_text(encoding="utf-8", errors="replace") != expected:
            raise ConfigError(f"--out {out} holds another export ({STEPS_FILE}); export into another folder")
        listing = _export(folders, out)
        atomic_write_text(target, listing)
    return {"source": str(src), "out": str(out), "episodes": _count(folders), "steps": listing.count("\n")}


def _count(folders: list[Path]) -> int:
    return sum(len(Dataset(folder)) for folder in folders)


def _export(folders: list[Path], out: Path | None) -> str:
    """The ``episodes.jsonl`` text of ``folders``; with ``out``, each step's two files written there too."""
    lines: list[str] = []
    for folder in folders:
        for episode in Dataset(folder):
            base = f"{episode.task}-{episode.split}/episode-{episode.seed:06d}"
            for t in range(episode.steps):
                rgb, height = f"{base}/rgb-{t:03d}.png", f"{base}/height-{t:03d}.npy"
                if out is not None:
                    (out / base).mkdir(parents=True, exist_ok=True)
                    atomic_write_bytes(out / rgb, png_bytes(episode.rgb[t]))
                    atomic_write_bytes(out / height, npy_bytes(episode.height[t]))
                action = episode.action(t)
                lines.append(
                    step_line(
                        episode_id(episode), t, episode.instructions[t], rgb, height, action, episode.task
                    )
                )
    return "".join(line + "\n" for line in lines)
