"""Records exchanged between the simulator, the program executor and the learned modules.

``Observation`` is what a policy sees (heightmap, segmentation, instruction) plus privileged
metadata that only the ``gt``/``oracle`` backends and the scripted oracles may read.
``Action`` is a CLIPort-style SE(2) action: pick/place poses, or push start/end.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

Primitive = Literal["pick_place", "push"]


@dataclass(frozen=True)
class SE2Pose:
    """A planar pose on the table: position (metres, world frame) and yaw (radians)."""

    x: float
    y: float
    yaw: float = 0.0

    def as_tuple(self) -> tuple[float, float, float]:
        return (self.x, self.y, self.yaw)


@dataclass(frozen=True)
class Action:
    """One step: ``pick_place`` moves the object under ``pose0`` to ``pose1``; ``push`` sweeps pose0 -> pose1."""

    pose0: SE2Pose
    pose1: SE2Pose
    primitive: Primitive = "pick_place"


@dataclass(frozen=True)
class ObjectInfo:
    """Privileged metadata of one scene object (or virtual part such as a kit hole or a zone).

    ``concepts`` holds every word that truly describes the object (lemmatised name words, colour,
    category, shape words), which is what the ``oracle`` grounding backend filters on.
    """

    id: int
    name: str
    category: str
    concepts: frozenset[str]
    color: str | None = None
    shape: str | None = None
    size: tuple[float, float, float] = (0.0, 0.0, 0.0)
    pose: tuple[float, float, float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
    goal: int | None = None
    virtual: bool = False


@dataclass(frozen=True)
class Observation:
    """A top-down observation on the 320x160 workspace grid (see ``progport.tasks.workspace``).

    rgb: (320, 160, 3) uint8; height: (320, 160) float32 metres above the table;
    segm: (320, 160) int32 object ids as in ``objects`` (0 = table/background);
    pick_target / place_target: (320, 160) bool ground-truth masks of the current goal's objects
    to move and of its target location (privileged, used by the ``gt`` backend and for training).
    """

    rgb: np.ndarray
    height: np.ndarray
    segm: np.ndarray
    instruction: str
    objects: Mapping[int, ObjectInfo] = field(default_factory=dict)
    pick_target: np.ndarray | None = None
    place_target: np.ndarray | None = None
