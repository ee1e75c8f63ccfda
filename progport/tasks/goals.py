"""A task's goals: the ``Goal`` record a task adds to its scene (``scene.add_goal``) and the env scores.

Its own module so that the scene (which holds goals) and the task API (which builds scenes) need
not import each other; ``progport.tasks.base`` re-exports it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from progport.errors import ConfigError
from progport.tasks.geometry import Pose, Region

Metric = Literal["pose", "zone"]
DEFAULT_ROT_EPS = math.radians(15.0)


@dataclass(frozen=True)
class Goal:
    """One unit of reward: move ``objects`` onto ``targets`` (metric "pose") or into ``zone`` ("zone").

    - ``targets``: target poses. For "pose" an object scores when its xy lies within ``pos_eps`` of an
      allowed target and its yaw within ``rot_eps`` modulo its symmetry. For "zone" they are only the
      oracle's place poses (may be empty: the oracle then aims at the zone centre).
    - ``matches[i][j]``: whether object i may go to target j (None: any object to any target).
    - ``replace``: whether one target may take several objects (False: each target holds one).
    - ``symmetries[i]``: yaw period of object i in radians (0 = yaw ignored, 2*pi = no symmetry);
      None = yaw ignored for all objects. The "pose" metric checks yaw modulo it, and the generic
      oracle turns the object to its target's yaw modulo it (for "zone" goals too, e.g. tight packing).
    - ``zone``: the region whose inside counts for "zone" (object points inside, z below its top).
    - ``share``: this goal's part of the episode's total reward 1.0 (the shares of a task sum to 1).
    - ``instruction``: the instruction while this goal is current (sequential tasks); None keeps
      ``scene.instruction``.
    - ``place_parts``: object ids (bodies or virtual parts) whose pixels form the ``place_target``
      mask; empty = the target footprints / zone are painted instead.
    Goals are pursued in order: the first unfinished goal is current and its progress is frozen at
    completion, so later moves cannot undo the reward of an earlier goal.
    """

    objects: tuple[int, ...]
    targets: tuple[Pose, ...] = ()
    metric: Metric = "pose"
    zone: Region | None = None
    matches: tuple[tuple[bool, ...], ...] | None = None
    replace: bool = False
    symmetries: tuple[float, ...] | None = None
    pos_eps: float = 0.01
    rot_eps: float = DEFAULT_ROT_EPS
    share: float = 1.0
    instruction: str | None = None
    place_parts: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        if not self.objects:
            raise ConfigError("Goal.objects is empty: a goal needs at least one object to move")
        if self.metric not in ("pose", "zone"):
            raise ConfigError(f"Goal.metric is {self.metric!r}; valid: 'pose', 'zone'")
        if self.metric == "pose" and not self.targets:
            raise ConfigError("Goal.targets is empty but metric is 'pose': give at least one target pose")
        if self.metric == "zone" and self.zone is None:
            raise ConfigError("Goal.zone is None but metric is 'zone': give the Region that counts")
        if not 0.0 < self.share <= 1.0 + 1e-9:
            raise ConfigError(f"Goal.share is {self.share}; it must lie in (0, 1]")
        if self.matches is not None:
            shape_ok = len(self.matches) == len(self.objects) and all(
                len(row) == len(self.targets) for row in self.matches
            )
            if not shape_ok:
                raise ConfigError(
                    f"Goal.matches must be {len(self.objects)} rows x {len(self.targets)} columns "
                    "(objects x targets)"
                )
        if self.symmetries is not None and len(self.symmetries) != len(self.objects):
            raise ConfigError(
                f"Goal.symmetries has {len(self.symmetries)} entries for {len(self.objects)} objects"
            )

    def allowed(self, i: int, j: int) -> bool:
        """Whether object index ``i`` may go to target index ``j``."""
        return True if self.matches is None else bool(self.matches[i][j])

    def symmetry(self, i: int) -> float:
        """Yaw period of object index ``i`` (0 = yaw ignored)."""
        return 0.0 if self.symmetries is None else float(self.symmetries[i])
