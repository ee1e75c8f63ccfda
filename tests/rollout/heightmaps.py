"""Test aid: a simulated observation written as the files ``progport act`` reads."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

from progport.core.records import Observation, Privileged
from progport.tasks.env import TabletopEnv


def heightmap_files(task: str, seed: int, folder: Path) -> tuple[Observation, Privileged, list[str]]:
    """The first observation of a test episode written as ``--rgb`` PNG and ``--depth`` .npy files."""
    env = TabletopEnv(task, split="test", cache_dir=str(folder / "cache"))
    try:
        env.reset(seed=seed)
        obs, privileged = env.current()
    finally:
        env.close()
    Image.fromarray(obs.rgb).save(folder / "rgb.png")
    np.save(folder / "depth.npy", obs.height)
    return obs, privileged, ["--rgb", str(folder / "rgb.png"), "--depth", str(folder / "depth.npy")]
