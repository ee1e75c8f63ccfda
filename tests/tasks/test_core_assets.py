"""Every generic asset (container, boxes, blocks, bowl, zones, robot with both tools) loads in PyBullet."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest

from progport.tasks.assets.blocks import BLOCK, LARGE_BLOCK, SMALL_BLOCK, block_urdf, box_urdf
from progport.tasks.assets.bowls import BOWL_SIZE, bowl_urdf
from progport.tasks.assets.cache import AssetCache
from progport.tasks.assets.containers import container_size, container_urdf
from progport.tasks.assets.zones import zone_urdf
from progport.tasks.robot import robot_urdf
from progport.tasks.world import World

ASSETS: dict[str, tuple[Callable[[AssetCache], Path], tuple[float, float, float] | None, bool]] = {
    "container-small": (
        lambda c: container_urdf(c, (0.05, 0.07, 0.05)),
        container_size((0.05, 0.07, 0.05)),
        True,
    ),
    "container-large": (
        lambda c: container_urdf(c, (0.3, 0.25, 0.05)),
        container_size((0.3, 0.25, 0.05)),
        True,
    ),
    "box": (lambda c: box_urdf(c, (0.11, 0.06, 0.05)), (0.11, 0.06, 0.05), False),
    "block": (lambda c: block_urdf(c, BLOCK), BLOCK.size, False),
    "small-block": (lambda c: block_urdf(c, SMALL_BLOCK), SMALL_BLOCK.size, False),
    "large-block": (lambda c: block_urdf(c, LARGE_BLOCK), LARGE_BLOCK.size, False),
    "bowl": (bowl_urdf, BOWL_SIZE, True),
    "zone-flat": (lambda c: zone_urdf(c, 0.15, "flat"), None, True),
    "zone-outline": (lambda c: zone_urdf(c, 0.15, "outline"), None, True),
}


@pytest.fixture(scope="module")
def world() -> Iterator[World]:
    w = World()
    yield w
    w.close()


@pytest.mark.parametrize("name", sorted(ASSETS))
def test_asset_loads_and_rests(name: str, world: World, sim_cache: str) -> None:
    build, size, fixed = ASSETS[name]
    path = build(AssetCache(sim_cache))
    assert path.is_file() and path.suffix == ".urdf"
    world.reset()
    c = world.client
    body = c.loadURDF(os.fspath(path), [0.5, 0.0, 0.0 if fixed else 0.05], useFixedBase=fixed)
    assert body >= 0
    assert c.getVisualShapeData(body), f"{name} has no visual shape"
    if size is not None:
        lo, hi = c.getAABB(body)
        extent = np.subtract(hi, lo)
        assert np.allclose(extent, size, atol=0.006), f"{name}: AABB {extent} vs size {size}"
    if not fixed:
        world.step(240)
        pos, _ = c.getBasePositionAndOrientation(body)
        assert pos[2] == pytest.approx(size[2] / 2 if size else 0.0, abs=2e-3), (
            f"{name} does not rest on the table"
        )


def test_asset_cache_reuses_files(sim_cache: str) -> None:
    cache = AssetCache(sim_cache)
    first = box_urdf(cache, (0.05, 0.05, 0.05))
    stamp = first.stat().st_mtime_ns
    assert box_urdf(cache, (0.05, 0.05, 0.05)) == first and first.stat().st_mtime_ns == stamp
    assert box_urdf(cache, (0.05, 0.05, 0.06)) != first


@pytest.mark.parametrize("tool", ["suction", "spatula"])
@pytest.mark.parametrize("rail", [None, (-0.1, 0.15)])
def test_robot_urdfs_load(tool: str, rail: tuple[float, float] | None, world: World, sim_cache: str) -> None:
    path = robot_urdf(AssetCache(sim_cache), tool, rail)
    world.reset()
    c = world.client
    body = c.loadURDF(os.fspath(path), [0, 0, 0], useFixedBase=True)
    names = {c.getJointInfo(body, j)[12].decode() for j in range(c.getNumJoints(body))}
    assert {"tool", "tip"} <= names
    movable = [j for j in range(c.getNumJoints(body)) if c.getJointInfo(body, j)[2] != c.JOINT_FIXED]
    assert len(movable) == (8 if rail else 7)
