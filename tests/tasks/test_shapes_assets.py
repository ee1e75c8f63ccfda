"""The 20 kitting shapes and the kit: outlines, symmetries, convex parts, and loading in PyBullet."""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
import pybullet as p
import pytest
from shapely import affinity
from shapely.geometry import Polygon, box

from progport.core import vocabulary, workspace
from progport.errors import ConfigError, UnknownNameError
from progport.tasks.assets import kit, polygon_mesh, shapes
from progport.tasks.assets.cache import AssetCache
from progport.tasks.library._kitting import keyhole
from progport.tasks.scene import polygon_mask

SYMMETRIES = {  # benchmark-facts.md: yaw period of each shape (0 = any yaw)
    "triangle": 2 * math.pi / 3,
    "square": math.pi / 2,
    "plus": math.pi / 2,
    "flower": math.pi / 2,
    "diamond": math.pi,
    "rectangle": math.pi,
    "pentagon": 2 * math.pi / 5,
    "star": 2 * math.pi / 5,
    "hexagon": math.pi / 3,
    "circle": 0.0,
    "ring": 0.0,
}


@pytest.fixture()
def client() -> Iterator[int]:
    cid = p.connect(p.DIRECT)
    p.setGravity(0, 0, -9.8, physicsClientId=cid)
    plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=cid)
    p.createMultiBody(0, plane, physicsClientId=cid)
    yield cid
    p.disconnect(cid)


def _mismatch(a: Polygon, b: Polygon) -> float:
    return float(a.symmetric_difference(b).area / a.area)


def test_every_vocabulary_shape_has_an_outline() -> None:
    assert set(shapes.SHAPE_SPECS) == set(vocabulary.SHAPES)
    with pytest.raises(UnknownNameError, match="letter R shape"):
        shapes.spec("letter Q shape")


@pytest.mark.parametrize("name", vocabulary.SHAPES)
def test_outline_is_centred_and_sized(name: str) -> None:
    poly = shapes.outline(name)
    assert poly.is_valid
    assert abs(poly.centroid.x) < 1e-9 and abs(poly.centroid.y) < 1e-9
    radius = np.max(np.hypot(*np.asarray(poly.exterior.coords).T))
    assert radius == pytest.approx(shapes.SHAPE_RADIUS)
    assert poly.area > 1e-3  # >= 10 cm^2: big enough for a suction cup and a spatula


@pytest.mark.parametrize("name", vocabulary.SHAPES)
def test_symmetry_matches_the_benchmark(name: str) -> None:
    poly = shapes.outline(name)
    period = shapes.symmetry(name)
    assert period == pytest.approx(SYMMETRIES.get(name, 2 * math.pi))
    if period == shapes.ANY_YAW:
        for angle in (0.3, 1.1, 2.0):
            # Polygonal circles (ring: 12 sides) differ from their rotations only by slivers.
            assert _mismatch(poly, affinity.rotate(poly, angle, origin=(0, 0), use_radians=True)) < 0.08
        return
    if period < 2 * math.pi:
        assert _mismatch(poly, affinity.rotate(poly, period, origin=(0, 0), use_radians=True)) < 1e-6
    # No smaller period holds: every candidate rotation below the declared one changes the outline.
    for candidate in (math.pi / 3, math.pi / 2, 2 * math.pi / 5, 2 * math.pi / 3, math.pi):
        if candidate < period - 1e-9:
            rotated = affinity.rotate(poly, candidate, origin=(0, 0), use_radians=True)
            assert _mismatch(poly, rotated) > 0.02, candidate


@pytest.mark.parametrize("name", vocabulary.SHAPES)
def test_convex_parts_tile_the_outline(name: str) -> None:
    poly = shapes.outline(name)
    parts = polygon_mesh.convex_parts(poly)
    assert sum(part.area for part in parts) == pytest.approx(poly.area, rel=1e-9)
    for part in parts:
        assert part.convex_hull.area == pytest.approx(part.area, rel=1e-6)
        assert poly.buffer(1e-9).contains(part)


def test_concepts_are_name_words_plus_colour() -> None:
    assert shapes.concepts("letter A shape", "red") == {"letter", "a", "shape", "red"}
    assert shapes.concepts("flower", "blue") == {"flower", "blue"}


def test_every_shape_loads_and_rests_flat(cache: AssetCache, client: int) -> None:
    bodies = {}
    for i, name in enumerate(vocabulary.SHAPES):
        pos = [0.3 + 0.1 * (i % 5), -0.4 + 0.15 * (i // 5), 0.03]
        bodies[name] = p.loadURDF(str(shapes.shape_urdf(name, cache)), pos, physicsClientId=client)
    for _ in range(240):
        p.stepSimulation(physicsClientId=client)
    for name, body in bodies.items():
        pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=client)
        assert pos[2] == pytest.approx(shapes.SHAPE_HEIGHT / 2, abs=2e-3), name
        roll, pitch, _ = p.getEulerFromQuaternion(orn)
        assert abs(roll) < 1e-2 and abs(pitch) < 1e-2, name


def test_concave_shapes_collide_as_compounds(cache: AssetCache, client: int) -> None:
    """A ball dropped into the ring's centre falls through; one dropped on the band rests on it."""
    p.loadURDF(
        str(shapes.shape_urdf("ring", cache)), [0.5, 0, 0.01], useFixedBase=True, physicsClientId=client
    )
    ball = p.createCollisionShape(p.GEOM_SPHERE, radius=0.008, physicsClientId=client)
    centre = p.createMultiBody(0.01, ball, basePosition=[0.5, 0, 0.1], physicsClientId=client)
    band = p.createMultiBody(0.01, ball, basePosition=[0.5, 0.031, 0.1], physicsClientId=client)
    for _ in range(240):
        p.stepSimulation(physicsClientId=client)
    assert p.getBasePositionAndOrientation(centre, physicsClientId=client)[0][2] < 0.012
    assert p.getBasePositionAndOrientation(band, physicsClientId=client)[0][2] > 0.025


def _holes(names: list[str], rng: np.random.Generator) -> list[kit.KitHole]:
    return [kit.KitHole(n, i, float(rng.uniform(0, 2 * math.pi))) for i, n in enumerate(names)]


def test_holes_fit_inside_the_plate_without_touching() -> None:
    rng = np.random.default_rng(0)
    pose = (0.0, 0.0, 0.0)
    hx, hy = kit.KIT_SIZE[0] / 2, kit.KIT_SIZE[1] / 2
    plate = box(-hx, -hy, hx, hy)
    for _ in range(10):
        holes = _holes(list(rng.choice(vocabulary.SHAPES, 5)), rng)
        prints = [kit.hole_footprint(pose, h) for h in holes]
        for i, a in enumerate(prints):
            assert plate.contains(a)
            for b in prints[i + 1 :]:
                assert a.distance(b) > 5e-4


@pytest.mark.parametrize("name", vocabulary.SHAPES)
def test_kit_collision_surrounds_each_hole(name: str) -> None:
    """The collision recess holds the whole hole, barely wider than its hull, in few convex pieces."""
    hole = kit.KitHole(name, 1, 0.7)
    outline = polygon_mesh.posed(kit.hole_outline(name), *hole.local_pose())
    recess = kit.recess(hole)
    assert recess.buffer(1e-9).contains(outline)
    assert recess.hausdorff_distance(outline.convex_hull) <= kit.HULL_BULGE + 1e-6
    parts = kit.top_collision([hole])
    rest = box(*kit.CELLS[1]).difference(recess)
    assert len(parts) <= 20
    assert sum(part.area for part in parts) == pytest.approx(rest.area, rel=1e-9)
    for part in parts:
        assert part.convex_hull.area == pytest.approx(part.area, rel=1e-6)


def test_kit_rejects_bad_slots(cache: AssetCache) -> None:
    with pytest.raises(ConfigError, match="slot 7"):
        kit.KitHole("star", 7, 0.0)
    with pytest.raises(ConfigError, match="one hole per slot"):
        kit.kit_urdf(cache, [kit.KitHole("star", 0, 0.0)])


def test_shapes_drop_into_their_holes(cache: AssetCache, client: int) -> None:
    """Every shape released above its hole (four kits hold all 20) settles on the recess floor."""
    rng = np.random.default_rng(1)
    for k in range(4):
        kit_pose = (0.5 * k, 0.3 * k, float(rng.uniform(-math.pi, math.pi)))
        holes = _holes(list(vocabulary.SHAPES[5 * k : 5 * k + 5]), rng)
        quat = p.getQuaternionFromEuler([0, 0, kit_pose[2]])
        p.loadURDF(
            str(kit.kit_urdf(cache, holes)), [kit_pose[0], kit_pose[1], 0], quat, physicsClientId=client
        )
        bodies = []
        for hole in holes:
            x, y, yaw = kit.world_pose(kit_pose, hole)
            q = p.getQuaternionFromEuler([0, 0, yaw])
            urdf = str(shapes.shape_urdf(hole.shape, cache))
            bodies.append(p.loadURDF(urdf, [x, y, kit.KIT_HEIGHT + 0.012], q, physicsClientId=client))
        for _ in range(60):
            p.stepSimulation(physicsClientId=client)
        for hole, body in zip(holes, bodies, strict=True):
            x, y, _ = kit.world_pose(kit_pose, hole)
            pos, _ = p.getBasePositionAndOrientation(body, physicsClientId=client)
            assert pos[2] == pytest.approx(kit.BASE_HEIGHT + shapes.SHAPE_HEIGHT / 2, abs=2e-3), hole.shape
            assert math.hypot(pos[0] - x, pos[1] - y) < 2e-3, hole.shape


def test_hole_keyhole_paints_the_annulus_only() -> None:
    """The ring hole's virtual part covers the recess, not the island in its middle."""
    hole = kit.KitHole("ring", 1, 0.3)
    poly = kit.hole_footprint((0.5, 0.1, 0.7), hole)
    mask = polygon_mask(keyhole(poly))
    assert mask.sum() * workspace.PIXEL_SIZE**2 == pytest.approx(poly.area, rel=0.15)
    u, v = workspace.xy_to_pix(*kit.world_pose((0.5, 0.1, 0.7), hole)[:2])
    assert not mask[int(u), int(v)]
