"""The generic scripted demonstrator: solves the current goal from privileged state, one action per step.

Pick-and-place (as in Ravens): match the goal's unplaced objects to free allowed targets (Hungarian
assignment on distance), take the object farthest from its target, suck it at the most interior
pixel of its mask, and place it so the object lands on the target pose (yaw modulo its symmetry).
Push: push the unplaced object farthest from the zone centre along the line to the centre, blade
starting behind it and stopping when the object's centre reaches the zone centre.

It makes the demonstrations (``progport demos``) and is what a task's ``oracle`` hook falls back on.
It was ``progport.tasks.oracle`` (a deprecated alias now): "oracle" alone names the privileged
grounding backend (``--grounding oracle``).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from progport.core import workspace as ws
from progport.core.records import Action, SE2Pose
from progport.tasks.geometry import Pose, quat_yaw, wrap_angle
from progport.tasks.reward import pose_state, unsatisfied

if TYPE_CHECKING:
    from progport.tasks.base import Goal
    from progport.tasks.scene import Scene

BLADE_HALF = 0.003


def interior_pixel(mask: np.ndarray) -> tuple[int, int] | None:
    """The mask pixel farthest from the mask's border (ties: first in row-major order), or None if empty."""
    if not mask.any():
        return None
    from scipy.ndimage import distance_transform_edt

    dist = distance_transform_edt(np.pad(mask, 1))[1:-1, 1:-1]
    u, v = np.unravel_index(int(np.argmax(dist)), mask.shape)
    return int(u), int(v)


def free_targets(scene: Scene, goal: Goal) -> list[int]:
    """Target indices still free (all of them if targets may take several objects)."""
    if goal.replace or goal.metric == "zone":
        return list(range(len(goal.targets)))
    taken = set(pose_state(scene, goal).assigned.tolist())
    return [j for j in range(len(goal.targets)) if j not in taken]


def assign(scene: Scene, goal: Goal, todo: list[int]) -> dict[int, int]:
    """Object index -> target index for the objects in ``todo`` (Hungarian assignment on xy distance)."""
    targets = free_targets(scene, goal)
    if not targets:
        return {}
    cost = np.full((len(todo), len(targets)), 1e6)
    for a, i in enumerate(todo):
        pos = scene.pose(goal.objects[i])[0]
        for b, j in enumerate(targets):
            if goal.allowed(i, j):
                t = goal.targets[j][0]
                cost[a, b] = math.hypot(pos[0] - t[0], pos[1] - t[1])
    if goal.replace or goal.metric == "zone":
        return {i: targets[int(np.argmin(cost[a]))] for a, i in enumerate(todo) if cost[a].min() < 1e6}
    from scipy.optimize import linear_sum_assignment

    rows, cols = linear_sum_assignment(cost)
    return {todo[r]: targets[c] for r, c in zip(rows, cols, strict=True) if cost[r, c] < 1e6}


def place_action(scene: Scene, obj: int, target: Pose, symmetry: float, pick_pix: tuple[int, int]) -> Action:
    """The pick/place action that moves ``obj`` (sucked at ``pick_pix``) onto ``target``."""
    px, py = (float(c) for c in ws.pix_to_xy(*pick_pix))
    (ox, oy, _), orn = scene.pose(obj)
    yaw_obj = quat_yaw(orn)
    delta = 0.0
    if symmetry > 0:
        delta = wrap_angle(quat_yaw(target[1]) - yaw_obj)
        if symmetry < 2 * math.pi - 1e-6:
            delta = (delta + symmetry / 2) % symmetry - symmetry / 2
    c, s = math.cos(delta), math.sin(delta)
    rx, ry = ox - px, oy - py
    tx, ty = target[0][0], target[0][1]
    place_x = tx - (c * rx - s * ry)
    place_y = ty - (s * rx + c * ry)
    return Action(SE2Pose(px, py, 0.0), SE2Pose(place_x, place_y, delta), "pick_place")


def pick_place_action(scene: Scene, goal: Goal, bodies: np.ndarray) -> Action | None:
    """Generic pick-and-place step for the current goal (None when nothing is left or visible)."""
    todo = unsatisfied(scene, goal)
    if not todo:
        return None
    matched = assign(scene, goal, todo)
    order: list[tuple[float, int, Pose]] = []
    for i in todo:
        pos = scene.pose(goal.objects[i])[0]
        if i in matched:
            target = goal.targets[matched[i]]
        elif goal.zone is not None:
            target = goal.zone.pose
        else:
            continue
        order.append((math.hypot(pos[0] - target[0][0], pos[1] - target[0][1]), i, target))
    order.sort(key=lambda t: -t[0])
    for _, i, target in order:
        pix = interior_pixel(bodies == goal.objects[i])
        if pix is not None:
            return place_action(scene, goal.objects[i], target, goal.symmetry(i), pix)
    return None


def push_action(scene: Scene, goal: Goal) -> Action | None:
    """Generic push step: the unplaced object farthest from the zone centre, pushed to the centre."""
    if goal.zone is None:
        return None
    todo = unsatisfied(scene, goal)
    if not todo:
        return None
    zx, zy = goal.zone.pose[0][0], goal.zone.pose[0][1]
    far = max(
        todo,
        key=lambda i: math.hypot(
            scene.pose(goal.objects[i])[0][0] - zx, scene.pose(goal.objects[i])[0][1] - zy
        ),
    )
    obj = goal.objects[far]
    (ox, oy, _), _ = scene.pose(obj)
    dist = math.hypot(zx - ox, zy - oy)
    if dist < 1e-3:
        return None
    dx, dy = (zx - ox) / dist, (zy - oy) / dist
    corners = scene.footprint(obj)
    back = float(np.max((corners[:, 0] - ox) * -dx + (corners[:, 1] - oy) * -dy))
    start = back + BLADE_HALF + 0.02
    end = back + BLADE_HALF
    return Action(
        SE2Pose(ox - dx * start, oy - dy * start, 0.0),
        SE2Pose(zx - dx * end, zy - dy * end, 0.0),
        "push",
    )
