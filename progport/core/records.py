"""Records exchanged between the simulator, the program executor and the learned modules.

``Observation`` is what any robot's camera gives (the RGB-D heightmap) and the instruction: every
backend may read it. ``Privileged`` is what only a simulator knows (segmentation, object metadata,
the current goal's target masks): only backends that declare themselves privileged (``gt``,
``oracle``), the scripted oracles and dataset writers receive it, always as a separate argument.
``Action`` is a CLIPort-style SE(2) action: pick/place poses, or push start/end.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

PrimitiveName = Literal["pick_place", "push"]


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
    primitive: PrimitiveName = "pick_place"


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
    """A top-down observation on the 320x160 workspace grid (see ``progport.core.workspace``).

    rgb: (320, 160, 3) uint8; height: (320, 160) float32 metres above the table; the instruction text.
    Nothing else: this is all a real robot's heightmap gives, in simulation as on hardware.
    """

    rgb: np.ndarray
    height: np.ndarray
    instruction: str = ""


@dataclass(frozen=True)
class Privileged:
    """Simulator-only knowledge of the scene an ``Observation`` shows (never given to vision backends).

    segm: (320, 160) int32 object ids as in ``objects`` (0 = table/background);
    pick_target / place_target: (320, 160) bool ground-truth masks of the current goal's objects to
    move and of its target location (for the ``gt`` ablation and for training).
    """

    segm: np.ndarray
    objects: Mapping[int, ObjectInfo] = field(default_factory=dict)
    pick_target: np.ndarray | None = None
    place_target: np.ndarray | None = None


def observation_from_gym(obs: Mapping[str, Any], info: Mapping[str, Any]) -> Observation:
    """progport's ``Observation`` from a Gymnasium observation dict and its info (the instruction).

    For observations that come from outside (a user's ``gymnasium.make`` loop): progport's own code
    gets the records from ``TabletopEnv.begin``/``act`` and never unpacks its dicts.
    """
    return Observation(rgb=obs["rgb"], height=obs["height"], instruction=str(info.get("instruction", "")))


def privileged_from_gym(obs: Mapping[str, Any], info: Mapping[str, Any]) -> Privileged | None:
    """The ``Privileged`` record of an env made with ``privileged=True`` (segm in obs, the rest in info)."""
    if "segm" not in obs:
        return None
    return Privileged(
        segm=obs["segm"],
        objects=info.get("objects", {}),
        pick_target=info.get("pick_target"),
        place_target=info.get("place_target"),
    )
