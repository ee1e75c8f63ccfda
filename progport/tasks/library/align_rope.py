"""align-rope: lay a 20-bead rope along one side of a 3-sided square outline, end to end."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from progport.tasks import workspace as ws
from progport.tasks.assets.rope import (
    ROPE_RGBA,
    SQUARE_RGBA,
    RopeSpec,
    SquareSpec,
    bead_targets,
    bead_urdf,
    rope_curve,
    square_point,
    square_urdf,
    tie_beads,
)
from progport.tasks.base import Goal, Task, register_task
from progport.tasks.geometry import disc_polygon, make_pose
from progport.tasks.instructions import ROPE_DIRECTIONS, TEMPLATES
from progport.tasks.primitives import Primitive, PrimitiveResult, _Motion, height_at
from progport.tasks.records import Action, Observation, SE2Pose
from progport.tasks.robot import Robot
from progport.tasks.scene import Scene
from progport.tasks.world import World

ROPE = RopeSpec()
SQUARE = SquareSpec()
MAX_YAW = math.radians(30)  # the open side keeps facing front, so spatial words stay true
POS_EPS = 0.02
PART_RADIUS = 0.015


def endpoints(direction: str) -> tuple[str, str]:
    """The two named outline points of a direction ("front left tip to front right tip")."""
    start, end = direction.split(" to ")
    return start, end


@register_task
class AlignRope(Task):
    """Align the rope with one side of the 3-sided square, from one named tip or corner to another.

    Task Description: a rope of 20 beads and the outline of a square missing its front side;
    "align the rope from {direction}" with one of four directions (the open front side, the left,
    the right or the back side).
    Randomizations: the square's position and its yaw within +-30 degrees (front/left/right/back
    stay true in the world frame), the rope's position and its smooth random shape, the direction.
    Success: fraction of beads within 2 cm of their targets, evenly spaced along the named side,
    in whichever direction the rope lies best.
    """

    id = "align-rope"
    max_steps = 20

    def build(self, scene: Scene) -> None:
        rng = scene.rng
        direction = str(ROPE_DIRECTIONS[int(rng.integers(len(ROPE_DIRECTIONS)))])
        yaw = float(rng.uniform(-MAX_YAW, MAX_YAW))
        footprint = (SQUARE.side + 0.04, SQUARE.side + 0.04, 0.0)
        square_pose = scene.random_pose(footprint, z=0.0, yaw=yaw)
        square = scene.add(
            square_urdf(scene.assets, SQUARE),
            square_pose,
            name="square",
            category="square",
            concepts={"square"},
            size=(SQUARE.side, SQUARE.side, SQUARE.bar_height),
            fixed=True,
            rgba=SQUARE_RGBA,
        )
        parts = {}
        for name in ("front left tip", "front right tip", "back left corner", "back right corner"):
            x, y = square_point(SQUARE, square_pose, name)
            parts[name] = scene.add_virtual(
                disc_polygon(float(x), float(y), PART_RADIUS, sides=12),
                name=name,
                category=name.split()[-1],
                concepts={name.split()[-1]},
                size=(2 * PART_RADIUS, 2 * PART_RADIUS, 0.0),
                host=square,
            )
        beads = self._rope(scene)
        start, end = endpoints(direction)
        targets = bead_targets(square_point(SQUARE, square_pose, start), square_point(SQUARE, square_pose, end), ROPE.n_beads)
        n = ROPE.n_beads
        scene.add_goal(
            Goal(
                objects=tuple(beads),
                targets=tuple(make_pose(float(x), float(y), 0.5 * ROPE.bead_size) for x, y in targets),
                matches=tuple(tuple(j in (i, n - 1 - i) for j in range(n)) for i in range(n)),
                symmetries=(0.0,) * n,
                pos_eps=POS_EPS,
            )
        )
        scene.extras["targets"] = targets
        scene.extras["parts"] = (parts[start], parts[end])
        scene.instruction = TEMPLATES[self.id].format(direction=direction)

    @staticmethod
    def _rope(scene: Scene) -> list[int]:
        shape = rope_curve(scene.rng, ROPE)
        extent = shape.max(axis=0) - shape.min(axis=0) + 2 * ROPE.visual_radius
        centre = scene.random_pose((float(extent[0]), float(extent[1]), 0.0), z=0.0, yaw=0.0, margin=0.01)
        mid = 0.5 * (shape.max(axis=0) + shape.min(axis=0))
        points = shape - mid + np.asarray(centre[0][:2])
        urdf = bead_urdf(scene.assets, ROPE)
        z = 0.5 * ROPE.bead_size
        first = scene.add(
            urdf,
            make_pose(float(points[0, 0]), float(points[0, 1]), z),
            name="rope",
            category="rope",
            concepts={"rope"},
            size=(ROPE.length, ROPE.bead_size, ROPE.bead_size),
            rgba=ROPE_RGBA,
        )
        beads = [first] + [
            scene.load(urdf, make_pose(float(x), float(y), z), rgba=ROPE_RGBA, part_of=first) for x, y in points[1:]
        ]
        tie_beads(scene.client, beads, ROPE)
        return beads

    def progress(self, scene: Scene, goal_index: int) -> float | None:
        """Fraction of beads on their targets, in the better of the two rope directions."""
        errors = bead_errors(scene)
        return float(max((errors[0] <= POS_EPS).mean(), (errors[1] <= POS_EPS).mean()))

    def oracle(self, scene: Scene, obs: Observation) -> Action | None:
        raise NotImplementedError


def bead_positions(scene: Scene) -> np.ndarray:
    """(n, 2) current bead xy in rope order."""
    return np.array([scene.pose(b)[0][:2] for b in scene.goals[0].objects])


def bead_errors(scene: Scene) -> np.ndarray:
    """(2, n) distance of each bead to its target, rope laid forwards (row 0) and reversed (row 1)."""
    pos = bead_positions(scene)
    targets = np.asarray(scene.extras["targets"])
    return np.stack([np.linalg.norm(pos - targets, axis=1), np.linalg.norm(pos - targets[::-1], axis=1)])


def pixel_pose(x: float, y: float) -> SE2Pose:
    """The centre of the heightmap pixel holding (x, y), as an SE(2) pose with zero yaw."""
    u, v = ws.xy_to_pix(x, y)
    px, py = ws.pix_to_xy(u, v)
    return SE2Pose(float(px), float(py), 0.0)


def nearest_touching(robot: Robot, x: float, y: float) -> int | None:
    """The body touching the suction cup whose contact lies nearest to (x, y): the cup covers two beads."""
    best: tuple[float, int] | None = None
    for pt in robot.client.getContactPoints(bodyA=robot.body, linkIndexA=robot.tool_link):
        if pt[2] == robot.body:
            continue
        d = math.hypot(pt[5][0] - x, pt[5][1] - y)
        if best is None or d < best[0]:
            best = (d, int(pt[2]))
    return None if best is None else best[1]


@dataclass(frozen=True)
class RopeMotion:
    """Low, slow carrying for beads (metres, metres per step): a fast swing would whip the rope."""

    lift: float = 0.015
    carry_speed: float = 0.002
    brake: float = 0.03  # the last part of the carry is slow, so dragged beads do not slide on
    brake_speed: float = 0.0005
    slow: float = 0.0015
    approach: float = 0.03
    overshoot: float = 0.02
    transit: float = 0.15
    release_gap: float = 0.002  # let go this far above the grip height: pressing beads in would fling them
    release_steps: int = 20


class RopePickPlace(Primitive):
    """Suction pick-and-place that carries the bead just above the table in a straight line.

    Above pose0 -> descend until the cup touches -> attach -> lift ``lift`` -> straight line to
    above pose1 at ``carry_speed`` -> lower to the pick height -> release -> home.
    """

    name = "pick_place"
    tool = "suction"

    def __init__(self, motion: RopeMotion | None = None) -> None:
        super().__init__()
        self.motion = motion or RopeMotion()

    def execute(self, robot: Robot, world: World, action: Action, height: np.ndarray, bodies: np.ndarray) -> PrimitiveResult:
        cfg, m = self.motion, _Motion(robot, world)
        x0, y0, yaw = action.pose0.as_tuple()
        x1, y1, _ = action.pose1.as_tuple()
        z0 = float(height_at(height, x0, y0))
        if not m.joints_to((x0, y0, cfg.transit), yaw):
            m.home()
            return PrimitiveResult(False, m.steps, "pick pose unreachable")
        m.line(m.tip(), (x0, y0, z0 + cfg.approach), yaw, self.config.fast)
        touched, _ = m.line(m.tip(), (x0, y0, z0 - cfg.overshoot), yaw, cfg.slow, stop=lambda: robot.touching() is not None)
        body = nearest_touching(robot, x0, y0) if touched else None
        if body is None or not robot.attach(body):
            m.line(m.tip(), (x0, y0, cfg.transit), yaw, self.config.fast)
            m.home()
            return PrimitiveResult(False, m.steps, "nothing movable under the suction cup at pose0")
        grip_z = m.tip()[2]
        m.line(m.tip(), (x0, y0, grip_z + cfg.lift), yaw, cfg.slow)
        start = np.asarray(m.tip()[:2])
        path = np.array([x1, y1]) - start
        brake = max(0.0, 1.0 - cfg.brake / max(float(np.linalg.norm(path)), 1e-9))
        bx, by = (float(c) for c in start + brake * path)
        _, solved = m.line(m.tip(), (bx, by, grip_z + cfg.lift), yaw, cfg.carry_speed)
        if solved:
            _, solved = m.line(m.tip(), (x1, y1, grip_z + cfg.lift), yaw, cfg.brake_speed)
        m.line(m.tip(), (x1, y1, grip_z + cfg.release_gap), yaw, cfg.slow)
        robot.release()
        for _ in range(cfg.release_steps):
            m.tick()
            m.steps += 1
        m.line(m.tip(), (x1, y1, cfg.transit), yaw, self.config.fast)
        m.home()
        return PrimitiveResult(solved, m.steps, None if solved else "carry path unreachable")
