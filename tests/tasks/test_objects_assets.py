"""The household object set: registry vs vocabulary splits, sizes, URDFs that load, render and rest stably."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pybullet as pb
import pytest

from progport.core.vocabulary import COLORS, TEST_OBJECTS, TRAIN_OBJECTS
from progport.core.vocabulary import test_only_words as unseen_words
from progport.errors import UnknownNameError
from progport.tasks.assets.cache import AssetCache
from progport.tasks.assets.objects import HOUSEHOLD_OBJECTS, object_spec
from progport.tasks.assets.objects.writer import merged, object_urdf

ALL = (*TRAIN_OBJECTS, *TEST_OBJECTS)


@pytest.fixture(scope="module")
def urdfs(cache: AssetCache) -> dict[str, Path]:
    return {name: object_urdf(name, cache) for name in ALL}


def test_registry_matches_vocabulary_and_splits_are_disjoint() -> None:
    assert set(HOUSEHOLD_OBJECTS.names()) == set(ALL)
    assert len(ALL) == len(set(ALL)) == 40
    assert not set(TRAIN_OBJECTS) & set(TEST_OBJECTS)
    # every test-only name word is absent from train names, so the lexicon cannot know it
    assert {"hammer", "screwdriver", "lion", "unicorn", "pepsi"} <= unseen_words()


def test_unknown_object_name_suggests_a_close_one() -> None:
    with pytest.raises(UnknownNameError, match="did you mean 'hammer'"):
        object_spec("hamer")


def test_spec_concepts_and_colors_come_from_the_name() -> None:
    spec = object_spec("red and black flashlight")
    assert {"red", "and", "black", "flashlight", "red_and_black_flashlight"} == spec.concepts
    assert spec.colors == ("red", "black")
    assert spec.color == "red"
    assert object_spec("hammer").color is None
    assert object_spec("black fedora").colors == ("black",) and object_spec("black fedora").color is None
    assert object_spec("yellow tape").color == "yellow" and "yellow" in COLORS


@pytest.mark.parametrize("name", ALL)
def test_declared_size_matches_built_mesh_and_fits_a_clipport_footprint(name: str) -> None:
    spec = object_spec(name)
    mesh, cells = merged(spec.build())
    assert np.allclose(mesh.extents, spec.size, atol=0.0015), (mesh.extents, spec.size)
    assert 0.05 <= max(spec.size[:2]) <= 0.16 and min(spec.size) >= 0.008
    assert np.allclose(mesh.bounds.mean(axis=0), 0.0, atol=1e-9)  # origin at the box centre
    assert 0.03 <= spec.mass <= 0.4
    assert len(cells) == len(mesh.faces) and len(mesh.faces) < 4000


def test_files_are_written_once_into_the_cache(cache: AssetCache, urdfs: dict[str, Path]) -> None:
    folder = urdfs["hammer"].parent
    assert {"object.urdf", "visual.obj", "visual.mtl", "visual.png", "collision.obj"} <= {
        p.name for p in folder.iterdir()
    }
    stamp = (folder / "visual.obj").stat().st_mtime_ns
    assert object_urdf("hammer", cache) == urdfs["hammer"]
    assert (folder / "visual.obj").stat().st_mtime_ns == stamp  # cached, not rebuilt


@pytest.fixture()
def client() -> object:
    cid = pb.connect(pb.DIRECT)
    pb.setGravity(0, 0, -9.8, physicsClientId=cid)
    pb.setPhysicsEngineParameter(fixedTimeStep=1 / 240, numSolverIterations=50, physicsClientId=cid)
    plane = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=cid)
    pb.createMultiBody(0, plane, physicsClientId=cid)
    yield cid
    pb.disconnect(cid)


def _tilt(quat: tuple[float, ...]) -> float:
    """Angle (deg) between the body's z axis and the world's z axis."""
    z_axis = np.asarray(pb.getMatrixFromQuaternion(quat)).reshape(3, 3)[:, 2]
    return float(np.degrees(np.arccos(np.clip(z_axis[2], -1.0, 1.0))))


def test_every_object_loads_and_rests_stably_on_the_table(client: int, urdfs: dict[str, Path]) -> None:
    start: dict[str, tuple[int, np.ndarray]] = {}
    for k, name in enumerate(ALL):  # all 40 on one table, 25 cm apart
        xy = np.array([(k % 8) * 0.25, (k // 8) * 0.25])
        pos = (*xy, object_spec(name).size[2] / 2 + 0.001)
        body = pb.loadURDF(str(urdfs[name]), pos, physicsClientId=client)
        start[name] = (body, np.asarray(pos))
    for _ in range(480):  # 2 s of simulated time
        pb.stepSimulation(physicsClientId=client)
    failures = []
    for name, (body, origin) in start.items():
        now, quat = pb.getBasePositionAndOrientation(body, physicsClientId=client)
        moved = float(np.linalg.norm(np.asarray(now) - origin))
        lin, ang = pb.getBaseVelocity(body, physicsClientId=client)
        if moved > 0.005 or _tilt(quat) > 5.0 or max(map(abs, (*lin, *ang))) > 0.01:
            failures.append(f"{name}: moved {moved * 1000:.1f} mm, tilt {_tilt(quat):.1f} deg")
    assert not failures, failures


def test_objects_render_in_their_colours(client: int, urdfs: dict[str, Path]) -> None:
    # RGB channels that must dominate blue in the object's pixels (a missing texture renders white)
    expected = {"red cup": [0], "yellow tape": [0, 1], "green and yellow striped towel": [1]}
    view = pb.computeViewMatrix((0, 0, 1), (0, 0, 0), (1, 0, 0), physicsClientId=client)
    proj = pb.computeProjectionMatrix(-0.1, 0.1, -0.1, 0.1, 0.5, 1.5, physicsClientId=client)
    for name, channels in expected.items():
        body = pb.loadURDF(str(urdfs[name]), (0, 0, object_spec(name).size[2] / 2), physicsClientId=client)
        _, _, rgba, _, seg = pb.getCameraImage(
            64, 64, view, proj, renderer=pb.ER_TINY_RENDERER, shadow=0, physicsClientId=client
        )
        pixels = np.asarray(rgba, np.uint8).reshape(64, 64, 4)[..., :3][
            np.asarray(seg).reshape(64, 64) == body
        ]
        assert len(pixels) > 40, name
        mean = pixels.astype(float).mean(axis=0)
        assert mean[channels].min() > mean[2] + 40, (name, mean)
        pb.removeBody(body, physicsClientId=client)
