"""The Gymnasium-style tabletop environment: one task, one split, one PyBullet client.

``reset(seed=...)`` rebuilds the world and the task's episode from ``numpy.random.default_rng(seed)``
alone, so (task, split, seed) fixes every observation byte. ``step(action)`` runs the task's primitive
with the arm, lets objects settle, measures goal progress and returns
``(obs, reward, terminated, truncated, info)``. Invalid actions (NaN, outside the workspace, wrong
primitive) end the step without moving and say why in ``info["invalid_action"]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from progport.errors import ConfigError
from progport.tasks import workspace as ws
from progport.tasks.assets.cache import AssetCache
from progport.tasks.base import Task
from progport.tasks.oracle import pick_place_action, push_action
from progport.tasks.records import Action, Observation, SE2Pose
from progport.tasks.registry import get_task
from progport.tasks.render import Frame, create_renderer
from progport.tasks.reward import GoalTracker
from progport.tasks.robot import Robot, RobotConfig
from progport.tasks.scene import PlacementError, Scene
from progport.tasks.world import PhysicsConfig, World

BUILD_ATTEMPTS = 8
SETTLE_STEPS = 120  # at most this many steps for objects to come to rest after each action


@dataclass(frozen=True)
class EnvConfig:
    """Options of a ``TabletopEnv`` (validated on creation)."""

    task: str
    split: str = "train"
    renderer: str = "fast"
    cache_dir: str | None = None

    def __post_init__(self) -> None:
        cls = get_task(self.task)
        if self.split not in cls.splits:
            raise ConfigError(
                f"task {self.task!r} has no split {self.split!r} (valid: {', '.join(cls.splits)})"
            )


def parse_action(action: Any) -> tuple[Action | None, str | None]:
    """Accept an ``Action``, a dict with pose0/pose1 (x, y, yaw) and primitive, or 6 numbers; or say why not."""
    if isinstance(action, Action):
        return action, None
    try:
        if isinstance(action, dict):
            p0 = np.asarray(action["pose0"], dtype=np.float64).reshape(3)
            p1 = np.asarray(action["pose1"], dtype=np.float64).reshape(3)
            primitive = str(action.get("primitive", "pick_place"))
        else:
            flat = np.asarray(action, dtype=np.float64).reshape(6)
            p0, p1, primitive = flat[:3], flat[3:], "pick_place"
    except (KeyError, TypeError, ValueError) as err:
        return None, f"cannot read action {action!r}: {err}"
    if primitive not in ("pick_place", "push"):
        return None, f"unknown primitive {primitive!r} (valid: pick_place, push)"
    return Action(SE2Pose(*map(float, p0)), SE2Pose(*map(float, p1)), primitive), None  # type: ignore[arg-type]


def check_action(action: Action, primitive: str) -> str | None:
    """Why ``action`` cannot run (non-finite, outside the workspace, wrong primitive), or None."""
    for label, pose in (("pose0", action.pose0), ("pose1", action.pose1)):
        values = pose.as_tuple()
        if not all(math.isfinite(v) for v in values):
            return f"{label} {values} is not finite"
        if not ws.in_workspace(pose.x, pose.y):
            return (
                f"{label} ({pose.x:.3f}, {pose.y:.3f}) lies outside the workspace "
                f"x in [{ws.X_MIN}, {ws.X_MAX}], y in [{ws.Y_MIN}, {ws.Y_MAX}]"
            )
    if action.primitive != primitive:
        return f"primitive {action.primitive!r} is not this task's primitive {primitive!r}"
    return None


class TabletopEnv(gymnasium.Env):
    """A benchmark task as a Gymnasium env; observations are ``Observation`` records (see records.py).

    ``observation_space`` describes the array fields of ``Observation``; ``action_space`` the 6 numbers
    (x0, y0, yaw0, x1, y1, yaw1) that ``step`` also accepts instead of an ``Action``.
    """

    metadata = {"render_modes": ["rgb_array"]}  # noqa: RUF012  (Gymnasium declares it an instance attribute)

    def __init__(
        self,
        task: str,
        split: str = "train",
        renderer: str = "fast",
        cache_dir: str | None = None,
        render_mode: str | None = None,
    ) -> None:
        self.config = EnvConfig(task=task, split=split, renderer=renderer, cache_dir=cache_dir)
        self.task: Task = get_task(task)()
        self.render_mode = render_mode
        self.assets = AssetCache(cache_dir)
        self.renderer = create_renderer(renderer)
        self.primitive = self.task.make_primitive()
        self.world = World(PhysicsConfig(), table_visual=self.renderer.needs_table_visual)
        self.observation_space = spaces.Dict(
            {
                "rgb": spaces.Box(0, 255, (ws.HEIGHT, ws.WIDTH, 3), np.uint8),
                "height": spaces.Box(0.0, ws.Z_MAX, (ws.HEIGHT, ws.WIDTH), np.float32),
                "segm": spaces.Box(0, np.iinfo(np.int32).max, (ws.HEIGHT, ws.WIDTH), np.int32),
            }
        )
        low = np.array([ws.X_MIN, ws.Y_MIN, -math.pi] * 2, dtype=np.float32)
        high = np.array([ws.X_MAX, ws.Y_MAX, math.pi] * 2, dtype=np.float32)
        self.action_space = spaces.Box(low, high, dtype=np.float32)
        self.scene: Scene | None = None
        self.robot: Robot | None = None
        self.tracker: GoalTracker | None = None
        self.frame: Frame | None = None
        self.obs: Observation | None = None
        self.seed: int | None = None
        self.steps = 0

    # ----- episode ----------------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Observation, dict[str, Any]]:
        """Start the episode of ``seed`` (a fresh random seed if None)."""
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(0, 2**31 - 1))
        self.seed = int(seed)
        rng = np.random.default_rng(self.seed)
        last: PlacementError | None = None
        for _ in range(BUILD_ATTEMPTS):
            self.world.reset()
            self.robot = Robot(
                self.world.client, self.world.twin, self.assets, self.primitive.tool, RobotConfig()
            )
            self.scene = Scene(self.world, self.assets, self.config.split, rng, self.task.max_steps)
            try:
                self.task.build(self.scene)
            except PlacementError as err:  # crowded layout: rebuild, the generator moves on
                last = err
                continue
            break
        else:
            raise ConfigError(
                f"task {self.task.id!r} seed {seed}: no layout fits after {BUILD_ATTEMPTS} tries ({last})"
            )
        self.scene.settle(SETTLE_STEPS)
        self.tracker = GoalTracker(self.task, self.scene)
        self.steps = 0
        self.obs = self._observe()
        return self.obs, self._info()

    def step(self, action: Any) -> tuple[Observation, float, bool, bool, dict[str, Any]]:
        """Execute one action; see the module docstring."""
        if self.scene is None or self.tracker is None or self.robot is None or self.frame is None:
            raise ConfigError("call reset() before step()")
        parsed, why = parse_action(action)
        if parsed is not None:
            why = check_action(parsed, self.task.primitive)
        self.steps += 1
        extra: dict[str, Any] = {}
        reward = 0.0
        if why is not None:
            extra["invalid_action"] = why
        else:
            assert parsed is not None
            result = self.primitive.execute(
                self.robot, self.world, parsed, self.frame.height, self.frame.bodies
            )
            extra["primitive"] = {"ok": result.ok, "reason": result.reason, "sim_steps": result.steps}
            self.robot.release()
            extra["primitive"]["settle_steps"] = self.world.settle(self.scene.movable(), SETTLE_STEPS)
            reward = self.tracker.update()
            self.obs = self._observe()
        terminated = self.tracker.done()
        truncated = not terminated and self.steps >= self.scene.max_steps
        assert self.obs is not None
        return self.obs, reward, terminated, truncated, {**self._info(), **extra}

    def oracle_action(self) -> Action | None:
        """The scripted expert's action for the current state (task-specific oracle or the generic one)."""
        if self.scene is None or self.tracker is None or self.obs is None or self.frame is None:
            raise ConfigError("call reset() before oracle_action()")
        action = self.task.oracle(self.scene, self.obs)
        if action is not None:
            return action
        goal = self.tracker.goal
        if goal is None:
            return None
        if self.task.primitive == "push":
            return push_action(self.scene, goal)
        return pick_place_action(self.scene, goal, self.frame.bodies)

    # ----- observation ------------------------------------------------------------------------
    def _observe(self) -> Observation:
        assert self.scene is not None and self.tracker is not None
        self.frame = self.renderer.render(self.world.client)
        segm = self.scene.segmentation(self.frame.bodies)
        pick, place = self.tracker.masks(self.frame.bodies, segm)
        return Observation(
            rgb=self.frame.rgb,
            height=self.frame.height,
            segm=segm,
            instruction=self.tracker.instruction(),
            objects=self.scene.objects(),
            pick_target=pick,
            place_target=place,
        )

    def _info(self) -> dict[str, Any]:
        assert self.tracker is not None and self.scene is not None
        return {
            "task": self.task.id,
            "split": self.config.split,
            "seed": self.seed,
            "step": self.steps,
            "max_steps": self.scene.max_steps,
            "goal_index": self.tracker.current,
            "total_reward": self.tracker.total,
            "sim_steps": self.world.steps,
        }

    def render(self) -> np.ndarray | None:
        """The current top-down RGB heightmap (rows = y, columns = x)."""
        return None if self.obs is None else self.obs.rgb

    def close(self) -> None:
        """Disconnect the env's PyBullet clients."""
        self.world.close()
