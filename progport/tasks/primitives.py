"""Motion primitives that execute an SE(2) ``Action`` with the arm: suction pick-and-place and spatula push.

pick_place: above pose0 -> descend until the tool touches (the start height comes from the heightmap)
-> attach -> lift -> above pose1 with the tool turned by yaw1 - yaw0 -> descend until the held object
touches -> release -> lift -> home. push: the blade (perpendicular to the motion, 5 mm above the
table) travels in a straight line from pose0 to pose1, then the arm lifts and returns home.
All limits are simulation-step counts.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from progport.core import workspace as ws
from progport.core.records import Action
from progport.registry import Registry
from progport.tasks.geometry import Vec3, wrap_angle
from progport.tasks.robot import Robot
from progport.tasks.world import World


@dataclass(frozen=True)
class PrimitiveResult:
    """Outcome of one primitive: whether it ran to the end, why not, and the physics steps used."""

    ok: bool
    steps: int
    reason: str | None = None


@dataclass(frozen=True)
class MotionConfig:
    """Speeds (metres per simulation step at 240 Hz) and clearances of the primitives."""

    fast: float = 0.008  # free-space straight motions
    slow: float = 0.0015  # final approach until contact
    push_speed: float = 0.003
    brake_distance: float = 0.06  # decelerate over the last 6 cm of a push (about 4 m/s^2)
    brake_segments: int = 4
    min_push_speed: float = 0.0005
    approach: float = 0.03  # start the slow approach this far above the expected contact
    overshoot: float = 0.02  # search this far below the expected pick contact
    clearance: float = 0.08  # transit this far above the tallest thing on the table
    min_transit: float = 0.15
    max_transit: float = 0.33
    push_height: float = 0.005  # blade bottom above the table


class MotionPrimitive(ABC):
    """Executes one action kind with a robot in a world, given the current height and body-id maps."""

    name: ClassVar[str] = ""
    tool: ClassVar[str] = "suction"

    def __init__(self, config: MotionConfig | None = None) -> None:
        self.config = config or MotionConfig()

    @abstractmethod
    def execute(
        self, robot: Robot, world: World, action: Action, height: np.ndarray, bodies: np.ndarray
    ) -> PrimitiveResult:
        """Run the primitive; never raises for unreachable or failed motions (returns ok=False)."""


PRIMITIVES: Registry[type[MotionPrimitive]] = Registry("primitive")


def height_at(
    height: np.ndarray, x: float, y: float, radius: float = 0.0, exclude: np.ndarray | None = None
) -> float:
    """Largest heightmap value within ``radius`` of (x, y) (ignoring pixels where ``exclude`` is True)."""
    u, v = ws.xy_to_pix(x, y)
    r = max(math.ceil(radius / ws.PIXEL_SIZE), 0)
    u0, u1 = max(int(u) - r, 0), min(int(u) + r + 1, ws.HEIGHT)
    v0, v1 = max(int(v) - r, 0), min(int(v) + r + 1, ws.WIDTH)
    if u0 >= u1 or v0 >= v1:
        return 0.0
    patch = height[u0:u1, v0:v1]
    if exclude is not None:
        patch = np.where(exclude[u0:u1, v0:v1], 0.0, patch)
    return float(patch.max())


def landing_height(
    height: np.ndarray, held: np.ndarray, pick: tuple[float, float], place: tuple[float, float], turn: float
) -> float:
    """Highest surface under the held object's footprint once moved from ``pick`` to ``place`` turned by ``turn``.

    ``held`` marks the object's pixels in the heightmap taken before the pick; they are excluded.
    """
    u, v = np.nonzero(held)
    if u.size == 0:
        return height_at(height, place[0], place[1], radius=0.02)
    xs, ys = ws.pix_to_xy(u, v)
    c, s = math.cos(turn), math.sin(turn)
    rx, ry = xs - pick[0], ys - pick[1]
    px, py = place[0] + c * rx - s * ry, place[1] + s * rx + c * ry
    pu, pv = ws.xy_to_pix(px, py)
    inside = (pu >= 0) & (pu < ws.HEIGHT) & (pv >= 0) & (pv < ws.WIDTH)
    if not inside.any():
        return 0.0
    under = np.where(held, 0.0, height)
    # Dilate by one pixel: walls a pixel away from the footprint still stop the object.
    pu, pv = pu[inside], pv[inside]
    best = 0.0
    for du in (-1, 0, 1):
        for dv in (-1, 0, 1):
            best = max(
                best,
                float(under[np.clip(pu + du, 0, ws.HEIGHT - 1), np.clip(pv + dv, 0, ws.WIDTH - 1)].max()),
            )
    return best


class _Motion:
    """Step counting glue between a robot and a world for one primitive execution."""

    def __init__(self, robot: Robot, world: World) -> None:
        self.robot = robot
        self.world = world
        self.steps = 0

    def tick(self) -> None:
        self.world.step()

    def joints_to(self, pos: Vec3, yaw: float) -> bool:
        """Free-space joint move above a target."""
        q = self.robot.ik(pos, yaw)
        if q is None:
            return False
        used, _ = self.robot.move_joints(q, self.tick)
        self.steps += used
        return True

    def line(
        self,
        start: Vec3,
        end: Vec3,
        yaw: float,
        speed: float,
        stop: Callable[[], bool] | None = None,
        settle: bool = True,
    ) -> tuple[bool, bool]:
        used, stopped, solved = self.robot.move_line(start, end, yaw, speed, self.tick, stop, settle=settle)
        self.steps += used
        return stopped, solved

    def home(self) -> None:
        """Back to the parking pose above the camera's near plane."""
        used, _ = self.robot.move_joints(self.robot.home_q, self.tick, settle=False)
        self.steps += used

    def tip(self) -> Vec3:
        pos, _ = self.robot.tip_pose()
        return (float(pos[0]), float(pos[1]), float(pos[2]))


@PRIMITIVES.register("pick_place")
class PickPlace(MotionPrimitive):
    """Suction pick at pose0 and place at pose1 (object turned by pose1.yaw - pose0.yaw)."""

    name = "pick_place"
    tool = "suction"

    def execute(
        self, robot: Robot, world: World, action: Action, height: np.ndarray, bodies: np.ndarray
    ) -> PrimitiveResult:
        cfg, m = self.config, _Motion(robot, world)
        x0, y0, yaw0 = action.pose0.as_tuple()
        x1, y1, _ = action.pose1.as_tuple()
        yaw1 = yaw0 + wrap_angle(action.pose1.yaw - yaw0)
        top = float(height.max())
        transit = float(np.clip(top + cfg.clearance, cfg.min_transit, cfg.max_transit))
        z0 = height_at(height, x0, y0)
        if not m.joints_to((x0, y0, transit), yaw0):
            m.home()
            return PrimitiveResult(False, m.steps, "pick pose unreachable")
        m.line(m.tip(), (x0, y0, z0 + cfg.approach), yaw0, cfg.fast)
        touched, _ = m.line(
            m.tip(), (x0, y0, z0 - cfg.overshoot), yaw0, cfg.slow, stop=lambda: robot.touching() is not None
        )
        contact = robot.touching() if touched else None
        if contact is None or not robot.attach(*contact):
            m.line(m.tip(), (x0, y0, transit), yaw0, cfg.fast, settle=False)
            m.home()
            return PrimitiveResult(False, m.steps, "nothing movable under the suction cup at pose0")
        held = robot.held
        assert held is not None
        m.line(m.tip(), (x0, y0, transit), yaw0, cfg.fast, settle=False)
        lo, _ = world.client.getAABB(held)
        hang = max(m.tip()[2] - float(lo[2]), 0.0)
        z1 = landing_height(height, bodies == held, (x0, y0), (x1, y1), yaw1 - yaw0)
        lift = float(np.clip(max(transit, top + hang + 0.03), cfg.min_transit, cfg.max_transit + 0.1))
        if lift > transit:
            m.line(m.tip(), (x0, y0, lift), yaw0, cfg.fast, settle=False)
        if not m.joints_to((x1, y1, lift), yaw1):
            robot.release()
            m.home()
            return PrimitiveResult(False, m.steps, "place pose unreachable")
        m.line(m.tip(), (x1, y1, z1 + hang + cfg.approach), yaw1, cfg.fast)
        # Search down to the table if the surface under the object is lower than the heightmap said.
        m.line(m.tip(), (x1, y1, hang), yaw1, cfg.slow, stop=lambda: robot.touching() is not None)
        robot.release()
        m.line(m.tip(), (x1, y1, min(m.tip()[2] + 0.06, cfg.max_transit)), yaw1, cfg.fast, settle=False)
        m.home()
        return PrimitiveResult(True, m.steps)


@PRIMITIVES.register("push")
class Push(MotionPrimitive):
    """Spatula push: the blade centre moves in a straight line from pose0 to pose1."""

    name = "push"
    tool = "spatula"

    def execute(
        self, robot: Robot, world: World, action: Action, height: np.ndarray, bodies: np.ndarray
    ) -> PrimitiveResult:
        cfg, m = self.config, _Motion(robot, world)
        x0, y0, _ = action.pose0.as_tuple()
        x1, y1, _ = action.pose1.as_tuple()
        dx, dy = x1 - x0, y1 - y0
        if math.hypot(dx, dy) < 1e-4:
            return PrimitiveResult(False, 0, "push start and end coincide")
        yaw = math.atan2(dy, dx)
        transit = float(np.clip(float(height.max()) + cfg.clearance, cfg.min_transit, cfg.max_transit))
        if not m.joints_to((x0, y0, transit), yaw):
            m.home()
            return PrimitiveResult(False, m.steps, "push start unreachable")
        m.line(m.tip(), (x0, y0, cfg.push_height), yaw, cfg.fast)
        # Decelerate over the last ``brake_distance`` (constant deceleration below friction's), so
        # pushed objects stay against the blade and stop with it instead of sliding on.
        length = math.hypot(dx, dy)
        ramp = min(cfg.brake_distance, 0.5 * length)
        n = cfg.brake_segments
        marks = [1.0 - ramp / length * (1.0 - k / n) for k in range(n + 1)]  # fractions of the path
        xb, yb = x0 + dx * marks[0], y0 + dy * marks[0]
        _, solved = m.line(m.tip(), (xb, yb, cfg.push_height), yaw, cfg.push_speed, settle=False)
        for k in range(n):
            if not solved:
                break
            speed = max(cfg.push_speed * math.sqrt(1.0 - (k + 0.5) / n), cfg.min_push_speed)
            end = (x0 + dx * marks[k + 1], y0 + dy * marks[k + 1], cfg.push_height)
            _, solved = m.line(m.tip(), end, yaw, speed, settle=k == n - 1)
        m.line(m.tip(), (m.tip()[0], m.tip()[1], transit), yaw, cfg.fast, settle=False)
        m.home()
        return PrimitiveResult(solved, m.steps, None if solved else "push path unreachable")


def create_primitive(name: str) -> MotionPrimitive:
    """The primitive registered as ``name``."""
    return PRIMITIVES.get(name)()
