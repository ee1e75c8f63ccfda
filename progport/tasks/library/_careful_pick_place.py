"""A gentle suction pick-and-place for linked or stacked objects (rope beads, Hanoi rings).

The generic ``PickPlace`` swings what it holds at speed and stops on near-contacts, which suits
rigid props but not these: a dragged rope whips and flings its beads once released, and a ring
sucked off a stack can press into the ring below and wedge it loose. ``CarefulPickPlace``
approaches slowly until the cup really touches, eases the object off before lifting, carries it at
a chosen height and speed with a slow final stretch, and lowers it either back to its grip height
(a bead rests on the table as it did) or until it really touches something (a ring on a stack).
All limits are simulation steps or distances; the action is an ordinary "pick_place" ``Action``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np

from progport.core.records import Action
from progport.tasks.geometry import Vec3
from progport.tasks.primitives import MotionPrimitive, PrimitiveResult, height_at
from progport.tasks.robot import Robot
from progport.tasks.world import World

TOUCH = 5e-4  # a contact counts when the gap is below this (PyBullet also reports near misses)


@dataclass(frozen=True)
class CarefulMotion:
    """Heights (m above the table or the grip), speeds (m per simulation step) and waits (steps).

    ``lift``: carry this far above the grip height; None clears the tallest thing on the table by
    ``clearance``. ``lower``: "grip" lowers back to the grip height, "contact" until the held object
    touches something.
    """

    transit: float = 0.15
    fast: float = 0.008
    approach: float = 0.02
    approach_speed: float = 0.0005
    overshoot: float = 0.02
    unstick: float = 0.01
    lift: float | None = None
    clearance: float = 0.03
    carry_speed: float = 0.005
    brake: float = 0.02
    brake_speed: float = 0.001
    hold_tol: float = 0.0015  # wait above the place until the tip is this close and still
    hold_steps: int = 120
    lower: Literal["grip", "contact"] = "contact"
    lower_speed: float = 0.001
    release_gap: float = 0.002
    release_steps: int = 20


class _Steps:
    """Drives the robot and counts the simulation steps one execution uses."""

    def __init__(self, robot: Robot, world: World) -> None:
        self.robot, self.world, self.steps = robot, world, 0

    def tick(self) -> None:
        """One simulation step."""
        self.world.step()
        self.steps += 1

    def tip(self) -> Vec3:
        """The tool tip's position now."""
        pos, _ = self.robot.tip_pose()
        return (float(pos[0]), float(pos[1]), float(pos[2]))

    def to(
        self, x: float, y: float, z: float, yaw: float, speed: float, stop: Callable[[], bool] | None = None
    ) -> tuple[bool, bool]:
        """Straight tip motion to (x, y, z); returns (stopped by ``stop``, every IK solved)."""
        _, stopped, solved = self.robot.move_line(self.tip(), (x, y, z), yaw, speed, self.tick, stop)
        return stopped, solved

    def hold(self, x: float, y: float, tol: float, max_steps: int) -> None:
        """Keep the last command until the tip is within ``tol`` of (x, y) in the plane and at rest."""
        prev = np.asarray(self.tip())
        for _ in range(max_steps):
            self.tick()
            now = np.asarray(self.tip())
            if math.hypot(now[0] - x, now[1] - y) < tol and float(np.linalg.norm(now - prev)) < 0.1 * tol:
                return
            prev = now

    def home(self) -> None:
        """Back to the parked pose above the camera's near plane."""
        self.robot.move_joints(self.robot.home_q, self.tick)


def cup_contact(robot: Robot, x: float, y: float) -> tuple[int, int] | None:
    """The (body, link) really touching the suction cup nearest to (x, y) (a cup may cover two beads)."""
    best: tuple[float, int, int] | None = None
    for pt in robot.client.getContactPoints(bodyA=robot.body, linkIndexA=robot.tool_link):
        if pt[2] == robot.body or pt[8] > TOUCH:
            continue
        d = math.hypot(pt[5][0] - x, pt[5][1] - y)
        if best is None or d < best[0]:
            best = (d, int(pt[2]), int(pt[4]))
    return None if best is None else (best[1], best[2])


def held_contact(robot: Robot) -> bool:
    """Whether the held object really touches anything but the robot."""
    if robot.held is None:
        return False
    return any(
        pt[2] not in (robot.body, robot.held) and pt[8] <= TOUCH
        for pt in robot.client.getContactPoints(bodyA=robot.held)
    )


class CarefulPickPlace(MotionPrimitive):
    """Suction pick at pose0, place at pose1, moving as ``CarefulMotion`` says (yaw turns the object)."""

    name = "pick_place"
    tool = "suction"

    def __init__(self, motion: CarefulMotion | None = None) -> None:
        super().__init__()
        self.motion = motion or CarefulMotion()

    def execute(
        self, robot: Robot, world: World, action: Action, height: np.ndarray, bodies: np.ndarray
    ) -> PrimitiveResult:
        cfg, m = self.motion, _Steps(robot, world)
        x0, y0, yaw0 = action.pose0.as_tuple()
        x1, y1, _ = action.pose1.as_tuple()
        yaw1 = yaw0 + math.remainder(action.pose1.yaw - yaw0, 2 * math.pi)
        z0 = height_at(height, x0, y0)
        q = robot.ik((x0, y0, cfg.transit), yaw0)
        if q is None:
            m.home()
            return PrimitiveResult(False, m.steps, "pick pose unreachable")
        robot.move_joints(q, m.tick)
        m.to(x0, y0, z0 + cfg.approach, yaw0, cfg.fast)
        m.to(
            x0,
            y0,
            z0 - cfg.overshoot,
            yaw0,
            cfg.approach_speed,
            stop=lambda: cup_contact(robot, x0, y0) is not None,
        )
        contact = cup_contact(robot, x0, y0)
        if contact is None or not robot.attach(*contact):
            m.to(x0, y0, cfg.transit, yaw0, cfg.fast)
            m.home()
            return PrimitiveResult(False, m.steps, "nothing movable under the suction cup at pose0")
        grip = m.tip()[2]
        m.to(x0, y0, grip + cfg.unstick, yaw0, cfg.approach_speed)
        assert robot.held is not None
        hang = m.tip()[2] - float(world.client.getAABB(robot.held)[0][2])  # tip above the object's bottom
        carry = grip + cfg.lift if cfg.lift is not None else float(height.max()) + hang + cfg.clearance
        carry = max(carry, grip + cfg.unstick)
        m.to(x0, y0, carry, yaw0, cfg.fast)
        path = math.hypot(x1 - x0, y1 - y0)
        keep = max(0.0, 1.0 - cfg.brake / max(path, 1e-9))
        _, solved = m.to(x0 + keep * (x1 - x0), y0 + keep * (y1 - y0), carry, yaw1, cfg.carry_speed)
        if solved:
            _, solved = m.to(x1, y1, carry, yaw1, cfg.brake_speed)
        m.hold(x1, y1, cfg.hold_tol, cfg.hold_steps)
        if cfg.lower == "grip":
            m.to(x1, y1, grip + cfg.release_gap, yaw1, cfg.lower_speed)
        else:
            m.to(x1, y1, hang, yaw1, cfg.lower_speed, stop=lambda: held_contact(robot))
        robot.release()
        for _ in range(cfg.release_steps):
            m.tick()
        m.to(x1, y1, max(cfg.transit, m.tip()[2]), yaw1, cfg.fast)
        m.home()
        return PrimitiveResult(solved, m.steps, None if solved else "carry path unreachable")
