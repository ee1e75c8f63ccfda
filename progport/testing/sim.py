"""A simulated state as one record (public observation + privileged knowledge), for tests only."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from progport.core.records import ObjectInfo, Observation, Privileged
from progport.tasks.env import TabletopEnv


@dataclass(frozen=True)
class SimState:
    """Both records of one simulator state, with their fields side by side."""

    obs: Observation
    privileged: Privileged

    @property
    def rgb(self) -> np.ndarray:
        return self.obs.rgb

    @property
    def height(self) -> np.ndarray:
        return self.obs.height

    @property
    def instruction(self) -> str:
        return self.obs.instruction

    @property
    def segm(self) -> np.ndarray:
        return self.privileged.segm

    @property
    def objects(self) -> Mapping[int, ObjectInfo]:
        return self.privileged.objects

    @property
    def pick_target(self) -> np.ndarray | None:
        return self.privileged.pick_target

    @property
    def place_target(self) -> np.ndarray | None:
        return self.privileged.place_target


def reset_state(env: TabletopEnv, seed: int) -> tuple[SimState, dict[str, Any]]:
    """``env.reset(seed=seed)`` with the state as a ``SimState``."""
    _, info = env.reset(seed=seed)
    return SimState(*env.current()), info


def step_state(env: TabletopEnv, action: Any) -> tuple[SimState, float, bool, bool, dict[str, Any]]:
    """``env.step(action)`` with the state as a ``SimState``."""
    _, reward, terminated, truncated, info = env.step(action)
    return SimState(*env.current()), reward, terminated, truncated, info
