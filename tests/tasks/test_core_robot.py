"""The arm reaches the whole workspace with the tool pointing down and parks out of the camera's view."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from progport.core.workspace import X_MAX, X_MIN, Y_MAX, Y_MIN
from progport.tasks.assets.cache import AssetCache
from progport.tasks.render import FastRenderer
from progport.tasks.robot import Robot, RobotConfig
from progport.tasks.world import World


@pytest.fixture(scope="module")
def robot(sim_cache: str) -> Iterator[tuple[World, Robot]]:
    world = World(table_visual=False)
    world.reset()
    yield world, Robot(world.client, world.twin, AssetCache(sim_cache), "suction", RobotConfig())
    world.close()


@pytest.mark.parametrize("z", [0.01, 0.2])
def test_ik_reaches_workspace_grid(robot: tuple[World, Robot], z: float) -> None:
    _, arm = robot
    worst = 0.0
    for x in np.linspace(X_MIN, X_MAX, 5):
        for y in np.linspace(Y_MIN, Y_MAX, 5):
            for yaw in (0.0, 2.5):
                q = arm.ik((float(x), float(y), z), yaw, seed=arm.home_q)
                assert q is not None, f"unreachable: ({x:.2f}, {y:.2f}, {z}) yaw {yaw}"
                arm.reset_joints(q)
                pos, _ = arm.tip_pose()
                worst = max(worst, float(np.linalg.norm(pos - (x, y, z))))
    arm.reset_joints(arm.home_q)
    assert worst < 3e-3


def test_home_pose_is_invisible(robot: tuple[World, Robot]) -> None:
    world, arm = robot
    arm.reset_joints(arm.home_q)
    frame = FastRenderer().render(world.client)
    assert (frame.bodies == arm.body).sum() == 0
    assert float(frame.height.max()) == 0.0


def test_suction_attaches_only_movable_bodies(robot: tuple[World, Robot], sim_cache: str) -> None:
    world, arm = robot
    c = world.client
    fixed = c.createMultiBody(
        0, c.createCollisionShape(c.GEOM_BOX, halfExtents=[0.02] * 3), basePosition=[0.5, 0, 0.02]
    )
    movable = c.createMultiBody(
        0.1, c.createCollisionShape(c.GEOM_BOX, halfExtents=[0.02] * 3), basePosition=[0.6, 0, 0.02]
    )
    assert not arm.attach(fixed)
    assert arm.attach(movable) and arm.held == movable
    arm.release()
    assert arm.held is None
