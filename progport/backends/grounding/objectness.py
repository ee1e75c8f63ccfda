"""Vision-only ``scene()`` maps: what a non-privileged grounding may call "every object" from pixels.

``uniform`` is the paper's choice (every pixel may be an object). ``height`` marks pixels standing
above the table by more than ``TABLE_CLEARANCE`` (objects, containers, kit boards), from the
heightmap alone, so it is the same in simulation and on a real robot's depth camera.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Final

import numpy as np

from progport.core.records import Observation
from progport.registry import Registry

TABLE_CLEARANCE: Final = 0.002  # metres above the table; below it a pixel counts as table

SceneMap = Callable[[Observation], np.ndarray]
SCENE_MAPS: Registry[SceneMap] = Registry("scene map")


@SCENE_MAPS.register("uniform")
def uniform_scene(obs: Observation) -> np.ndarray:
    """Every pixel (the paper's ``scene()`` for MaskCLIP)."""
    return np.ones(obs.height.shape, dtype=np.float32)


@SCENE_MAPS.register("height")
def height_objectness(obs: Observation) -> np.ndarray:
    """1 where the heightmap stands more than ``TABLE_CLEARANCE`` above the table, else 0."""
    height = np.nan_to_num(np.asarray(obs.height, dtype=np.float32), nan=0.0)
    return (height > TABLE_CLEARANCE).astype(np.float32)
