"""pushing-shapes: push the named coloured shape into the left/right square zone of the named colour."""

from __future__ import annotations

import math

import numpy as np

from progport.core import workspace as ws
from progport.core.records import Action, Privileged, SE2Pose
from progport.core.vocabulary import colors_for
from progport.tasks.assets.zones import ZONE_SIZE, zone_urdf
from progport.tasks.base import Goal, Task, register_task
from progport.tasks.geometry import Pose, Region, make_pose, quat_yaw
from progport.tasks.library import _kitting as kt
from progport.tasks.scene import PlacementError, Scene

N_SHAPES = 5
SIDES = ("left", "right")
ZONE_FOOTPRINT = (ZONE_SIZE, ZONE_SIZE, 0.0)
ZONE_APART = ZONE_SIZE * math.sqrt(2) + 2 * kt.BAND + 0.01  # zones' y distance: never side by side in x
MAX_PUSH = 0.35  # the target shape starts at most this far from its zone's centre (m)
INNER = 0.09  # the target shape's centre keeps this far from the workspace border: room behind it
CORRIDOR = 2 * (kt.SHAPE_RADIUS_FREE + 0.01)  # width of the lane kept free between shape and zone
BLADE_HALF = 0.003
APPROACH = 0.02  # the blade comes down this far behind the shape
SLIDE = 0.02  # a pushed shape slides on about this far after the blade stops (measured mean)
MIN_CONTACT = 0.01  # every push moves the blade at least this far past first contact


@register_task
class PushingShapes(Task):
    """Push the named shape into the named zone with the spatula.

    Task Description: five kitting shapes whose colour + shape combinations are unique (shapes may
    repeat) and two 15 cm square zones of different colours, one clearly left (smaller world y) of
    the other; "push the {color} {shape} into the {loc} {square_color} square".
    Compositional: pushing comes from the pile tasks, shapes from packing-shapes, spatial words from
    assembling-kits.
    Randomizations: shapes, colours, zone colours and poses, the side; the target shape starts at
    most 35 cm from its zone's centre along x and along y, with a free lane to the zone.
    Success: the fraction of the shape's outline area inside the zone (1 when wholly inside).
    """

    id = "pushing-shapes"
    template = "push the {color} {shape} into the {loc} {square_color} square"
    words = ("push", "the", "into")
    splits = ("test", "val")  # unseen words only: test to report, val to select on
    max_steps = 6
    primitive = "push"

    def build(self, scene: Scene) -> None:
        rng = scene.rng
        palette = list(colors_for(scene.split))
        loc = str(rng.choice(SIDES))
        zone_color, other_color = (str(c) for c in rng.choice(palette, 2, replace=False))
        r = 0.5 * ZONE_SIZE * math.sqrt(2)
        ys = kt.sample_ys(rng, {"T": r, "O": r}, [kt.relation_pair("T", loc, "O")], ZONE_APART)
        zones = {}
        for key, color in (("T", zone_color), ("O", other_color)):
            pose = scene.random_pose(ZONE_FOOTPRINT, z=0.0, within=kt.within_y(ys[key]))
            zones[key] = scene.add(
                zone_urdf(scene.assets),
                pose,
                name=f"{color} square",
                category="zone",
                concepts={"square", color},
                color=color,
                size=(ZONE_SIZE, ZONE_SIZE, 0.001),
                fixed=True,
            )
        zone_pose = scene.pose(zones["T"])
        names, colors = self._combinations(scene, palette)
        zx, zy = zone_pose[0][0], zone_pose[0][1]
        near = Region(make_pose(zx, zy), (2 * MAX_PUSH, 2 * MAX_PUSH, 0.0))
        inner = Region(
            make_pose(0.5 * (ws.X_MIN + ws.X_MAX), 0.0),
            (ws.X_MAX - ws.X_MIN - 2 * INNER, ws.Y_MAX - ws.Y_MIN - 2 * INNER, 0.0),
        )
        pose = self._start_pose(scene, near, inner)
        target = kt.add_shape(scene, names[0], colors[0], pose)
        self._reserve_lane(scene, pose[0][:2], (zx, zy))
        for name, color in zip(names[1:], colors[1:], strict=True):
            kt.place_shape(scene, name, color)
        region = Region(zone_pose, (ZONE_SIZE, ZONE_SIZE, 0.05))
        scene.extras["region"] = region
        scene.add_goal(
            Goal(
                objects=(target,), targets=(zone_pose,), metric="zone", zone=region, place_parts=(zones["T"],)
            )
        )
        scene.instruction = self.instruction(
            color=colors[0], shape=names[0], loc=loc, square_color=zone_color
        )

    @staticmethod
    def _combinations(scene: Scene, palette: list[str]) -> tuple[list[str], list[str]]:
        """Five distinct (shape, colour) pairs of the split; the first is the one to push."""
        pool = [(s, c) for s in kt.shapes_of(scene) for c in palette]
        picks = scene.rng.choice(len(pool), N_SHAPES, replace=False)
        return [pool[int(i)][0] for i in picks], [pool[int(i)][1] for i in picks]

    @staticmethod
    def _start_pose(scene: Scene, near: Region, inner: Region) -> Pose:
        """A free pose near the target zone whose centre also keeps clear of the workspace border."""
        for _ in range(20):
            pose = scene.random_pose(kt.SHAPE_FOOTPRINT, margin=kt.PLACE_MARGIN, within=near, reserve=False)
            if inner.contains(np.asarray([pose[0]]))[0]:
                scene.reserve(pose, kt.SHAPE_FOOTPRINT)
                return pose
        raise PlacementError("no start pose for the shape to push near its zone")

    @staticmethod
    def _reserve_lane(scene: Scene, start: tuple[float, float], end: tuple[float, float]) -> None:
        """Keep the lane from the shape (and a blade's approach behind it) to the zone free of distractors."""
        dx, dy = end[0] - start[0], end[1] - start[1]
        length = math.hypot(dx, dy)
        ux, uy = dx / length, dy / length
        back = kt.SHAPE_RADIUS_FREE + APPROACH + 0.02
        cx = 0.5 * (start[0] - ux * back + end[0])
        cy = 0.5 * (start[1] - uy * back + end[1])
        scene.reserve(make_pose(cx, cy, 0.0, math.atan2(uy, ux)), (length + back, CORRIDOR))

    def progress(self, scene: Scene, goal_index: int) -> float | None:
        return kt.fraction_inside(scene, scene.goals[goal_index].objects[0], scene.extras["region"])

    def oracle(self, scene: Scene, privileged: Privileged) -> Action | None:
        """Push the shape's centroid towards the zone centre, blade square to the push direction.

        The blade stops ``SLIDE`` short of putting the centroid on the centre, since the shape slides
        on. Closed loop: each step re-reads the pose, so a push that turned, deflected or overshot
        the shape is corrected by the next one.
        """
        goal = scene.goals[0]
        obj = goal.objects[0]
        region: Region = scene.extras["region"]
        if kt.fraction_inside(scene, obj, region) >= 1.0 - 1e-6:
            return None
        (ox, oy, _), _ = scene.pose(obj)
        zx, zy = region.pose[0][0], region.pose[0][1]
        dist = math.hypot(zx - ox, zy - oy)
        if dist < 1e-3:
            return None
        ux, uy = (zx - ox) / dist, (zy - oy) / dist
        pts = np.asarray(kt.outline_now(scene, obj).exterior.coords)
        back = float(np.max((pts[:, 0] - ox) * -ux + (pts[:, 1] - oy) * -uy)) + BLADE_HALF
        start = (ox - ux * (back + APPROACH), oy - uy * (back + APPROACH))
        travel = APPROACH + max(dist - SLIDE, MIN_CONTACT)  # stop short: the shape slides on
        end = (start[0] + ux * travel, start[1] + uy * travel)
        start = (float(np.clip(start[0], ws.X_MIN, ws.X_MAX)), float(np.clip(start[1], ws.Y_MIN, ws.Y_MAX)))
        yaw = quat_yaw(scene.pose(obj)[1])
        return Action(SE2Pose(start[0], start[1], yaw), SE2Pose(end[0], end[1], yaw), "push")
