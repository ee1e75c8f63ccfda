"""Goal progress and dense rewards: the "pose" and "zone" metrics and the sequential goal tracker.

Goals are pursued in order. The current goal's progress is measured live; when it reaches 1 it is
frozen and the next goal becomes current. The episode total is the sum of completed shares plus the
current share times its progress, so it lies in [0, 1], and each step's reward is the change of the
total (the rewards of an episode sum to its final score, as in Ravens).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from progport.core import workspace as ws
from progport.errors import ConfigError
from progport.tasks.geometry import disc_polygon, quat_yaw, yaw_difference
from progport.tasks.scene import polygon_mask

if TYPE_CHECKING:
    from progport.tasks.base import Goal, Task
    from progport.tasks.scene import Scene

DONE_EPS = 1e-6


@dataclass(frozen=True)
class PoseState:
    """Which objects of a "pose" goal sit on a target: ``placed[i]`` and ``assigned[i]`` (target index or -1)."""

    placed: np.ndarray
    assigned: np.ndarray


def close_pairs(scene: Scene, goal: Goal) -> np.ndarray:
    """(objects, targets) bool matrix: object i lies on target j within the goal's tolerances."""
    out = np.zeros((len(goal.objects), len(goal.targets)), dtype=bool)
    for i, obj in enumerate(goal.objects):
        pos, orn = scene.pose(obj)
        yaw = quat_yaw(orn)
        for j, (tpos, torn) in enumerate(goal.targets):
            if not goal.allowed(i, j):
                continue
            if np.hypot(pos[0] - tpos[0], pos[1] - tpos[1]) > goal.pos_eps:
                continue
            if yaw_difference(yaw, quat_yaw(torn), goal.symmetry(i)) > goal.rot_eps:
                continue
            out[i, j] = True
    return out


def pose_state(scene: Scene, goal: Goal) -> PoseState:
    """Objects on targets; without ``replace`` each target counts for at most one object (max matching)."""
    pairs = close_pairs(scene, goal)
    n = len(goal.objects)
    assigned = np.full(n, -1, dtype=np.int64)
    if goal.replace:
        for i in range(n):
            hits = np.flatnonzero(pairs[i])
            if hits.size:
                assigned[i] = int(hits[0])
    elif pairs.any():
        from scipy.optimize import linear_sum_assignment

        rows, cols = linear_sum_assignment(-pairs.astype(np.float64))
        for r, c in zip(rows, cols, strict=True):
            if pairs[r, c]:
                assigned[r] = int(c)
    return PoseState(placed=assigned >= 0, assigned=assigned)


def zone_fractions(scene: Scene, goal: Goal) -> np.ndarray:
    """Fraction of each object's points inside the goal's zone (xy footprint, below the workspace top)."""
    assert goal.zone is not None
    return np.array(
        [float(goal.zone.contains(scene.world_points(obj), z_max=ws.Z_MAX).mean()) for obj in goal.objects]
    )


def metric_progress(scene: Scene, goal: Goal) -> float:
    """Progress in [0, 1] of a goal by its metric (pose: share of objects placed; zone: volume share inside)."""
    if goal.metric == "pose":
        return float(pose_state(scene, goal).placed.mean())
    fractions = zone_fractions(scene, goal)
    volumes = np.array([scene.volume(o) for o in goal.objects])
    return float(np.sum(fractions * volumes) / np.sum(volumes))


def unsatisfied(scene: Scene, goal: Goal) -> list[int]:
    """Indices of the goal's objects that still have to move."""
    if goal.metric == "pose":
        placed = pose_state(scene, goal).placed
        return [i for i in range(len(goal.objects)) if not placed[i]]
    fractions = zone_fractions(scene, goal)
    return [i for i in range(len(goal.objects)) if fractions[i] < 1.0 - DONE_EPS]


class GoalTracker:
    """Tracks the current goal, frozen shares and the running total of one episode."""

    def __init__(self, task: Task, scene: Scene) -> None:
        if not scene.goals:
            raise ConfigError(f"task {task.id!r} built an episode without goals")
        total = sum(g.share for g in scene.goals)
        if abs(total - 1.0) > 1e-6:
            raise ConfigError(f"task {task.id!r}: goal shares sum to {total:.6f}, not 1")
        self.task = task
        self.scene = scene
        self.current = 0
        self.frozen = 0.0
        self.total = 0.0

    @property
    def goal(self) -> Goal | None:
        """The goal being pursued now (None once all are done)."""
        return self.scene.goals[self.current] if self.current < len(self.scene.goals) else None

    def progress(self, index: int) -> float:
        """Progress in [0, 1] of goal ``index`` (the task's custom measure or the goal's metric)."""
        custom = self.task.progress(self.scene, index)
        value = metric_progress(self.scene, self.scene.goals[index]) if custom is None else custom
        return float(np.clip(value, 0.0, 1.0))

    def update(self) -> float:
        """Re-measure after a step; returns the step's reward (change of the total)."""
        live = 0.0
        while self.goal is not None:
            p = self.progress(self.current)
            if p >= 1.0 - DONE_EPS:
                self.frozen += self.goal.share
                self.current += 1
                continue
            live = self.goal.share * p
            break
        new_total = float(np.clip(self.frozen + live, 0.0, 1.0))
        reward = new_total - self.total
        self.total = new_total
        return reward

    def done(self) -> bool:
        """Whether every goal is finished."""
        return self.goal is None

    def instruction(self) -> str:
        """The instruction of the current goal (or the scene's)."""
        goal = self.goal
        if goal is not None and goal.instruction is not None:
            return goal.instruction
        if goal is None and self.scene.goals and self.scene.goals[-1].instruction is not None:
            return self.scene.goals[-1].instruction or ""
        return self.scene.instruction

    def masks(self, bodies: np.ndarray, segm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """pick_target / place_target masks of the current goal (empty once every goal is done)."""
        pick = np.zeros(segm.shape, dtype=bool)
        place = np.zeros(segm.shape, dtype=bool)
        goal = self.goal
        if goal is None:
            return pick, place
        for i in unsatisfied(self.scene, goal):
            obj = goal.objects[i]
            pick |= (bodies == obj) | (segm == obj)
        if goal.place_parts:
            place |= np.isin(segm, np.asarray(goal.place_parts))
        elif goal.metric == "zone" and goal.zone is not None:
            place |= polygon_mask(goal.zone.corners())
        else:
            radius = max(goal.pos_eps, 0.01)
            for tpos, _ in goal.targets:
                place |= polygon_mask(disc_polygon(tpos[0], tpos[1], radius))
        return pick, place
