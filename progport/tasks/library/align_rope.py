"""align-rope: lay a 20-bead rope along one side of a 3-sided square outline, end to end."""

from __future__ import annotations

import math

import numpy as np

from progport.core import workspace as ws
from progport.core.records import Action, Privileged, SE2Pose
from progport.tasks import instructions
from progport.tasks.assets.rope import (
    ROPE_RGBA,
    SQUARE_POINTS,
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
from progport.tasks.library._careful_pick_place import CarefulMotion, CarefulPickPlace
from progport.tasks.primitives import MotionPrimitive
from progport.tasks.scene import Scene

ROPE_DIRECTIONS = (
    "front left tip to front right tip",
    "front right tip to back right corner",
    "front left tip to back left corner",
    "back right corner to back left corner",
)  # the {direction} of the instruction: the open front side, the right, the left or the back side
ROPE = RopeSpec()
SQUARE = SquareSpec()
MAX_YAW = math.radians(30)  # the open side keeps facing front, so spatial words stay true
POS_EPS = 0.02
PART_RADIUS = 0.015
END_EPS = 0.008  # the oracle re-lays an end bead farther than this from its target
# Beads are carried 6 mm up, slowly, braking at the end: a fast or high swing whips the rope.
BEAD_MOTION = CarefulMotion(
    approach_speed=0.0015,
    unstick=0.006,
    lift=0.006,
    carry_speed=0.002,
    brake=0.03,
    brake_speed=0.0005,
    lower="grip",
    lower_speed=0.0015,
)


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
    template = "align the rope from {direction}"
    words = ("align", "the", "rope", "from", "front", "left", "tip", "to", "right", "back", "corner")
    max_steps = 20

    @classmethod
    def slot_values(cls, split: str) -> dict[str, tuple[str, ...]]:
        return instructions.slot_values(cls.template, split, own={"direction": ROPE_DIRECTIONS})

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
        for name in SQUARE_POINTS:
            x, y = square_point(SQUARE, square_pose, name)
            scene.add_virtual(
                disc_polygon(float(x), float(y), PART_RADIUS, sides=12),
                name=name,
                category=name.split()[-1],
                concepts={name.split()[-1]},
                size=(2 * PART_RADIUS, 2 * PART_RADIUS, 0.0),
                host=square,
            )
        beads = self._rope(scene)
        start, end = endpoints(direction)
        targets = bead_targets(
            square_point(SQUARE, square_pose, start), square_point(SQUARE, square_pose, end), ROPE.n_beads
        )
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
        scene.instruction = self.instruction(direction=direction)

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
            scene.load(urdf, make_pose(float(x), float(y), z), rgba=ROPE_RGBA, part_of=first)
            for x, y in points[1:]
        ]
        tie_beads(scene.client, beads, ROPE)
        return beads

    def progress(self, scene: Scene, goal_index: int) -> float | None:
        """Fraction of beads on their targets, in the better of the two rope directions."""
        errors = bead_errors(scene)
        return float(max((errors[0] <= POS_EPS).mean(), (errors[1] <= POS_EPS).mean()))

    def make_primitive(self) -> MotionPrimitive:
        """Beads are moved with the slow, low ``BEAD_MOTION``."""
        return CarefulPickPlace(BEAD_MOTION)

    def oracle(self, scene: Scene, privileged: Privileged) -> Action | None:
        """Lay the ends on their targets first, then the bead farthest from its target.

        The rope direction (which end goes where) is chosen once per episode, by the smaller total
        distance; with both ends in place the taut rope is straight, so 2-5 moves usually suffice.
        """
        if "forward" not in scene.extras:
            errors = bead_errors(scene)
            scene.extras["forward"] = bool(errors[0].sum() <= errors[1].sum())
        targets = np.asarray(scene.extras["targets"])
        if not scene.extras["forward"]:
            targets = targets[::-1]
        pos = bead_positions(scene)
        err = np.linalg.norm(pos - targets, axis=1)
        end = 0 if err[0] >= err[-1] else len(err) - 1
        i = end if err[end] > END_EPS else int(np.argmax(err))
        pick = pixel_pose(float(pos[i, 0]), float(pos[i, 1]))
        dx, dy = pos[i, 0] - pick.x, pos[i, 1] - pick.y
        return Action(pick, SE2Pose(float(targets[i, 0] - dx), float(targets[i, 1] - dy), 0.0))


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
