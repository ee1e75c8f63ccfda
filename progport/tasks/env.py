"""The tabletop benchmark as a standard Gymnasium environment: one task, one split, one PyBullet client.

``reset(seed=...)`` rebuilds the world and the task's episode from ``numpy.random.default_rng(seed)``
alone, so (task, split, seed) fixes every observation byte. ``step(action)`` runs the task's primitive
with the arm, lets objects settle, measures goal progress and returns
``(obs, reward, terminated, truncated, info)``. Observations are dicts of arrays inside
``observation_space``: ``rgb`` and ``height`` (what a real robot's heightmap gives), plus ``segm``
only with ``privileged=True``, which also puts object metadata and the current goal's target masks
into ``info``; the instruction is ``info["instruction"]``. Invalid actions (NaN, outside the
workspace, wrong primitive) end the step without moving and say why in ``info["invalid_action"]``.

progport's own code never reads those dicts: ``begin(seed)`` and ``act(action)`` give the state as
the ``Observation`` and ``Privileged`` records (``EnvStep``), and ``reset``/``step`` only pack them
(``_obs_dict``, ``_info``), so an observation crosses the Gymnasium boundary once, for external users.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from progport.core import workspace as ws
from progport.core.records import Action, Observation, Privileged, SE2Pose
from progport.errors import ConfigError
from progport.tasks.assets.cache import AssetCache
from progport.tasks.base import Task
from progport.tasks.demonstrator import pick_place_action, push_action
from progport.tasks.frames import Frame
from progport.tasks.registry import get_task
from progport.tasks.render import create_renderer
from progport.tasks.reward import GoalTracker
from progport.tasks.robot import Robot, RobotConfig
from progport.tasks.scene import PlacementError, Scene
from progport.tasks.world import PhysicsConfig, World

BUILD_ATTEMPTS = 8
SETTLE_STEPS = 120  # at most this many steps for objects to come to rest after each action


RENDER_MODES = ("rgb_array",)


@dataclass(frozen=True)
class EnvConfig:
    """Options of a ``TabletopEnv`` (validated on creation); ``split`` None = the task's first split."""

    task: str
    split: str | None = None
    renderer: str = "fast"
    cache_dir: str | None = None
    render_mode: str | None = None
    privileged: bool = False
    step_limit: bool = True

    def __post_init__(self) -> None:
        cls = get_task(self.task)
        if self.split is None:
            object.__setattr__(self, "split", cls.splits[0])
        if self.split not in cls.splits:
            raise ConfigError(
                f"task {self.task!r} has no split {self.split!r} (valid: {', '.join(cls.splits)})"
            )
        if self.render_mode is not None and self.render_mode not in RENDER_MODES:
            raise ConfigError(
                f"render_mode {self.render_mode!r} is not supported (valid: None, {', '.join(RENDER_MODES)})"
            )

    @property
    def split_name(self) -> str:
        """The split (resolved in ``__post_init__``)."""
        assert self.split is not None
        return self.split


@dataclass(frozen=True)
class PrimitiveReport:
    """How an executed action went: whether the primitive ran to the end, why not, the physics steps."""

    ok: bool
    reason: str | None
    sim_steps: int
    settle_steps: int

    def as_info(self) -> dict[str, Any]:
        """The Gymnasium ``info["primitive"]`` dict (keys in this order)."""
        return {"ok": self.ok, "reason": self.reason, "sim_steps": self.sim_steps, "settle_steps": self.settle_steps}


@dataclass(frozen=True)
class EnvStep:
    """The env's state after ``begin`` or ``act`` as progport's records, and how the action went.

    ``privileged`` is always there (progport's callers decide who sees it); ``invalid_action`` says
    why an action did not run, ``primitive`` how one that ran went (both None after ``begin``).
    """

    observation: Observation
    privileged: Privileged
    reward: float = 0.0
    terminated: bool = False
    truncated: bool = False
    invalid_action: str | None = None
    primitive: PrimitiveReport | None = None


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


ObsDict = dict[str, np.ndarray]


def observation_space(privileged: bool) -> spaces.Dict:
    """The space of the env's observation dicts (``segm`` only for privileged envs)."""
    fields: dict[str, spaces.Space[Any]] = {
        "rgb": spaces.Box(0, 255, (ws.HEIGHT, ws.WIDTH, 3), np.uint8),
        "height": spaces.Box(0.0, ws.Z_MAX, (ws.HEIGHT, ws.WIDTH), np.float32),
    }
    if privileged:
        fields["segm"] = spaces.Box(0, np.iinfo(np.int32).max, (ws.HEIGHT, ws.WIDTH), np.int32)
    return spaces.Dict(fields)


class TabletopEnv(gymnasium.Env[ObsDict, np.ndarray]):
    """A benchmark task as a Gymnasium env (see the module docstring for observations and info).

    ``action_space`` holds the 6 numbers (x0, y0, yaw0, x1, y1, yaw1); ``step`` also accepts an
    ``Action`` record or a dict with pose0/pose1/primitive. ``current()`` gives the current state as
    progport's records. ``step_limit=False`` leaves truncation to ``EpisodeStepLimit`` (``gym.make``).
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 2}  # noqa: RUF012  (Gymnasium's API)

    def __init__(
        self,
        task: str,
        split: str | None = None,
        renderer: str = "fast",
        cache_dir: str | None = None,
        render_mode: str | None = None,
        privileged: bool = False,
        step_limit: bool = True,
    ) -> None:
        self.config = EnvConfig(
            task=task,
            split=split,
            renderer=renderer,
            cache_dir=cache_dir,
            render_mode=render_mode,
            privileged=privileged,
            step_limit=step_limit,
        )
        self.task: Task = get_task(task)()
        self.render_mode = render_mode
        self.assets = AssetCache(cache_dir)
        self.renderer = create_renderer(renderer)
        self.primitive = self.task.make_primitive()
        self.world = World(PhysicsConfig(), table_visual=self.renderer.needs_table_visual)
        self.observation_space = observation_space(privileged)  # type: ignore[assignment]
        low = np.array([ws.X_MIN, ws.Y_MIN, -math.pi] * 2, dtype=np.float32)
        high = np.array([ws.X_MAX, ws.Y_MAX, math.pi] * 2, dtype=np.float32)
        self.action_space = spaces.Box(low, high, dtype=np.float32)
        self.scene: Scene | None = None
        self.robot: Robot | None = None
        self.tracker: GoalTracker | None = None
        self.frame: Frame | None = None
        self.observation: Observation | None = None
        self.privileged: Privileged | None = None
        self.seed: int | None = None
        self.steps = 0

    # ----- the Gymnasium boundary: records packed into dicts, for external users ----------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[ObsDict, dict[str, Any]]:
        """Start the episode of ``seed`` (a fresh random seed if None)."""
        self.begin(seed)
        return self._obs_dict(), self._info()

    def step(self, action: Any) -> tuple[ObsDict, float, bool, bool, dict[str, Any]]:
        """Execute one action; see the module docstring."""
        done = self.act(action)
        extra: dict[str, Any] = {}
        if done.invalid_action is not None:
            extra["invalid_action"] = done.invalid_action
        if done.primitive is not None:
            extra["primitive"] = done.primitive.as_info()
        return self._obs_dict(), done.reward, done.terminated, done.truncated, {**self._info(), **extra}

    # ----- episode ----------------------------------------------------------------------------
    def begin(self, seed: int | None = None) -> EnvStep:
        """Start the episode of ``seed`` (a fresh random seed if None); its first state as records."""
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
            self.scene = Scene(self.world, self.assets, self.config.split_name, rng, self.task.max_steps)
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
        self._observe()
        observation, privileged = self.current()
        return EnvStep(observation, privileged)

    def act(self, action: Any) -> EnvStep:
        """Execute one action (an ``Action``, a pose0/pose1 dict or 6 numbers); the new state as records."""
        if self.scene is None or self.tracker is None or self.robot is None or self.frame is None:
            raise ConfigError("call reset() before step()")
        parsed, why = parse_action(action)
        if parsed is not None:
            why = check_action(parsed, self.task.primitive)
        self.steps += 1
        report: PrimitiveReport | None = None
        reward = 0.0
        if why is None:
            assert parsed is not None
            result = self.primitive.execute(
                self.robot, self.world, parsed, self.frame.height, self.frame.bodies
            )
            self.robot.release()
            settle_steps = self.world.settle(self.scene.movable(), SETTLE_STEPS)
            report = PrimitiveReport(result.ok, result.reason, result.steps, settle_steps)
            reward = self.tracker.update()
            self._observe()
        terminated = self.tracker.done()
        truncated = self.config.step_limit and not terminated and self.steps >= self.scene.max_steps
        observation, privileged = self.current()
        return EnvStep(observation, privileged, reward, terminated, truncated, why, report)

    @property
    def max_steps(self) -> int:
        """The current episode's step limit (``info["max_steps"]``; some tasks lower it per episode)."""
        if self.scene is None:
            raise ConfigError("call reset() before max_steps")
        return self.scene.max_steps

    def demonstrator_action(self) -> Action | None:
        """The scripted demonstrator's action for the current state (the task's ``oracle`` hook, else the
        generic demonstrator, ``progport.tasks.demonstrator``)."""
        return self._demonstrator_action("demonstrator_action")

    def oracle_action(self) -> Action | None:
        """Deprecated name of ``demonstrator_action`` (warns; "oracle" is the grounding backend's name)."""
        warnings.warn(
            "TabletopEnv.oracle_action() is deprecated: call demonstrator_action()", DeprecationWarning, stacklevel=2
        )
        return self._demonstrator_action("oracle_action")

    def _demonstrator_action(self, called: str) -> Action | None:
        if self.scene is None or self.tracker is None or self.privileged is None or self.frame is None:
            raise ConfigError(f"call reset() before {called}()")
        action = self.task.oracle(self.scene, self.privileged)
        if action is not None:
            return action
        goal = self.tracker.goal
        if goal is None:
            return None
        if self.task.primitive == "push":
            return push_action(self.scene, goal)
        return pick_place_action(self.scene, goal, self.frame.bodies)

    # ----- observation ------------------------------------------------------------------------
    def _observe(self) -> None:
        assert self.scene is not None and self.tracker is not None
        self.frame = self.renderer.render(self.world.client)
        segm = self.scene.segmentation(self.frame.bodies)
        pick, place = self.tracker.masks(self.frame.bodies, segm)
        self.observation = Observation(self.frame.rgb, self.frame.height, self.tracker.instruction())
        self.privileged = Privileged(segm, self.scene.objects(), pick, place)

    def current(self) -> tuple[Observation, Privileged]:
        """The current state as progport's records (after ``reset``)."""
        if self.observation is None or self.privileged is None:
            raise ConfigError("call reset() before current()")
        return self.observation, self.privileged

    def _obs_dict(self) -> ObsDict:
        assert self.observation is not None and self.privileged is not None
        obs = {"rgb": self.observation.rgb.copy(), "height": self.observation.height.copy()}
        if self.config.privileged:
            obs["segm"] = self.privileged.segm.copy()
        return obs  # copies: what a caller keeps never changes under it (Gymnasium's rule)

    def _info(self) -> dict[str, Any]:
        assert self.tracker is not None and self.scene is not None and self.observation is not None
        info: dict[str, Any] = {
            "task": self.task.id,
            "split": self.config.split,
            "seed": self.seed,
            "instruction": self.observation.instruction,
            "step": self.steps,
            "max_steps": self.scene.max_steps,
            "goal_index": self.tracker.current,
            "total_reward": self.tracker.total,
            "sim_steps": self.world.steps,
        }
        if self.config.privileged:
            assert self.privileged is not None
            info.update(
                objects=self.privileged.objects,
                pick_target=self.privileged.pick_target,
                place_target=self.privileged.place_target,
            )
        return info

    def render(self) -> np.ndarray | None:
        """With ``render_mode="rgb_array"``: the current top-down RGB heightmap (rows = y, columns = x)."""
        if self.render_mode != "rgb_array" or self.observation is None:
            return None
        return self.observation.rgb

    def close(self) -> None:
        """Disconnect the env's PyBullet clients."""
        self.world.close()
