"""The Towers-of-Hanoi assets: the two-tone stand and its pegs, rings with open holes, a stable tower."""

from __future__ import annotations

import math

import numpy as np
import pytest
from shapely.ops import unary_union

from progport.tasks.assets.cache import AssetCache
from progport.tasks.assets.hanoi import (
    DARKER_BROWN,
    LIGHTER_BROWN,
    RINGS,
    StandSpec,
    peg_points,
    ring_sectors,
    ring_urdf,
    stand_urdf,
    tower_bottoms,
)
from progport.tasks.geometry import make_pose
from progport.tasks.world import World

STAND = StandSpec()


def _load_stand(world: World, cache: AssetCache, yaw: float = 0.4) -> tuple[int, np.ndarray]:
    pose = make_pose(0.5, 0.0, 0.0, yaw)
    body = world.client.loadURDF(str(stand_urdf(cache, STAND)), pose[0], pose[1], useFixedBase=True)
    return body, peg_points(STAND, pose)


def test_stand_has_a_lighter_and_a_darker_half_and_three_pegs(cache: AssetCache, world: World) -> None:
    c = world.client
    body, pegs = _load_stand(world, cache)
    visuals = c.getVisualShapeData(body)
    boxes = [v for v in visuals if v[2] == c.GEOM_BOX]
    cylinders = [v for v in visuals if v[2] == c.GEOM_CYLINDER]
    assert len(boxes) == 2 and len(cylinders) == 3
    by_side = {round(v[5][1], 3): tuple(v[7]) for v in boxes}  # local y of each half -> rgba
    assert by_side[round(-STAND.length / 4, 3)] == pytest.approx(LIGHTER_BROWN)
    assert by_side[round(STAND.length / 4, 3)] == pytest.approx(DARKER_BROWN)
    assert np.allclose(np.linalg.norm(np.diff(pegs[:, :2], axis=0), axis=1), STAND.peg_spacing)
    assert np.allclose(pegs[:, 2], STAND.thickness)


def test_ring_sectors_tile_the_ring_and_are_convex() -> None:
    for spec in RINGS:
        sectors = ring_sectors(spec)
        assert len(sectors) == spec.segments
        assert all(s.convex_hull.area == pytest.approx(s.area) for s in sectors)
        union = unary_union(sectors)
        assert union.area == pytest.approx(sum(s.area for s in sectors))  # no overlaps
        chord = spec.segments / 2 * math.sin(2 * math.pi / spec.segments)  # area of a unit n-gon
        assert union.area == pytest.approx(chord * (spec.outer**2 - spec.inner**2))


def test_rings_shrink_and_each_hole_clears_the_peg() -> None:
    assert [r.outer for r in RINGS] == sorted(r.outer for r in RINGS)
    assert len({r.outer for r in RINGS}) == len(RINGS)
    apothem = RINGS[0].inner * math.cos(math.pi / RINGS[0].segments)
    assert all(r.inner * math.cos(math.pi / r.segments) - STAND.peg_radius > 0.008 for r in RINGS)
    assert apothem > STAND.peg_radius
    # The two largest rings side by side on neighbouring pegs leave room even when both lean over.
    slack = [r.inner - STAND.peg_radius for r in RINGS]
    assert RINGS[-1].outer + RINGS[-2].outer + slack[-1] + slack[-2] < STAND.peg_spacing


def test_a_ring_dropped_over_a_peg_slides_down_to_the_base(cache: AssetCache, world: World) -> None:
    c = world.client
    _, pegs = _load_stand(world, cache)
    x, y, z = pegs[1]
    ring = c.loadURDF(str(ring_urdf(cache, RINGS[0])), [x, y, z + STAND.peg_height + 0.01])
    world.step(360)
    (rx, ry, rz), orn = c.getBasePositionAndOrientation(ring)
    assert rz == pytest.approx(STAND.thickness, abs=2e-3)  # the hole is open: it fell past the peg top
    assert math.hypot(rx - x, ry - y) < RINGS[0].inner
    assert abs(orn[0]) < 0.02 and abs(orn[1]) < 0.02


def test_a_tower_of_three_rings_stands_still(cache: AssetCache, world: World) -> None:
    c = world.client
    _, pegs = _load_stand(world, cache, yaw=-1.2)
    x, y, z = pegs[0]
    bottoms = tower_bottoms(float(z))
    rings = [
        c.loadURDF(str(ring_urdf(cache, spec)), [x, y, b]) for spec, b in zip(RINGS, bottoms, strict=True)
    ]
    world.step(60)  # the rings drop onto each other (1 mm per level)
    start = np.array([c.getBasePositionAndOrientation(r)[0] for r in rings])
    assert np.abs(start[:, :2] - (x, y)).max() < 1e-3
    world.step(240)
    end = np.array([c.getBasePositionAndOrientation(r)[0] for r in rings])
    assert np.abs(end - start).max() < 5e-4
