"""Goal metrics and the sequential goal tracker on real PyBullet bodies moved by hand."""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
import pytest

from progport.errors import ConfigError
from progport.tasks.assets.blocks import BLOCK, block_urdf
from progport.tasks.assets.cache import AssetCache
from progport.tasks.base import Goal, Task
from progport.tasks.geometry import Region, make_pose
from progport.tasks.reward import GoalTracker, metric_progress, unsatisfied
from progport.tasks.scene import Scene
from progport.tasks.world import World


class _Dummy(Task):
    id = "dummy"

    def build(self, scene: Scene) -> None:
        raise AssertionError("not used")


@pytest.fixture
def scene(sim_cache: str) -> Iterator[Scene]:
    world = World()
    world.reset()
    yield Scene(world, AssetCache(sim_cache), "train", np.random.default_rng(0), 5)
    world.close()


def _blocks(scene: Scene, n: int) -> list[int]:
    urdf = block_urdf(scene.assets, BLOCK)
    return [
        scene.add(
            urdf,
            make_pose(0.3 + 0.06 * i, -0.3, 0.02),
            name="b",
            category="block",
            concepts={"block"},
            size=BLOCK.size,
        )
        for i in range(n)
    ]


def test_pose_metric_one_object_per_target(scene: Scene) -> None:
    a, b = _blocks(scene, 2)
    target = make_pose(0.5, 0.2, 0.02)
    goal = Goal(objects=(a, b), targets=(target,), pos_eps=0.02)
    assert metric_progress(scene, goal) == 0.0
    scene.set_pose(a, make_pose(0.505, 0.2, 0.02))
    scene.set_pose(b, make_pose(0.495, 0.2, 0.02))
    assert metric_progress(scene, goal) == 0.5  # one target holds one object
    shared = Goal(objects=(a, b), targets=(target,), pos_eps=0.02, replace=True)
    assert metric_progress(scene, shared) == 1.0


def test_pose_metric_checks_yaw_modulo_symmetry(scene: Scene) -> None:
    (a,) = _blocks(scene, 1)
    target = make_pose(0.5, 0.0, 0.02, 0.0)
    goal = Goal(objects=(a,), targets=(target,), symmetries=(math.pi / 2,))
    scene.set_pose(a, make_pose(0.5, 0.0, 0.02, math.pi / 2 + 0.1))
    assert metric_progress(scene, goal) == 1.0
    scene.set_pose(a, make_pose(0.5, 0.0, 0.02, math.pi / 4))
    assert metric_progress(scene, goal) == 0.0
    assert unsatisfied(scene, goal) == [0]


def test_zone_metric_is_volume_fraction(scene: Scene) -> None:
    a, b = _blocks(scene, 2)
    zone = Region(make_pose(0.5, 0.0), (0.1, 0.1, 0.0))
    goal = Goal(objects=(a, b), metric="zone", zone=zone)
    scene.set_pose(a, make_pose(0.5, 0.0, 0.02))
    assert metric_progress(scene, goal) == pytest.approx(0.5)
    scene.set_pose(b, make_pose(0.55, 0.0, 0.02))  # straddles the zone border: about half inside
    assert 0.6 < metric_progress(scene, goal) < 0.9


def test_tracker_freezes_finished_goals(scene: Scene) -> None:
    a, b = _blocks(scene, 2)
    first, second = make_pose(0.5, 0.0, 0.02), make_pose(0.6, 0.2, 0.02)
    scene.add_goal(Goal(objects=(a,), targets=(first,), share=0.5, instruction="first"))
    scene.add_goal(Goal(objects=(b,), targets=(second,), share=0.5, instruction="second"))
    tracker = GoalTracker(_Dummy(), scene)
    assert tracker.instruction() == "first"
    scene.set_pose(a, first)
    assert tracker.update() == pytest.approx(0.5)
    assert tracker.instruction() == "second"
    scene.set_pose(a, make_pose(0.3, 0.3, 0.02))  # undoing the first goal costs nothing now
    assert tracker.update() == 0.0
    scene.set_pose(b, second)
    assert tracker.update() == pytest.approx(0.5)
    assert tracker.done() and tracker.total == pytest.approx(1.0)


def test_tracker_rejects_bad_shares(scene: Scene) -> None:
    (a,) = _blocks(scene, 1)
    scene.add_goal(Goal(objects=(a,), targets=(make_pose(0.5, 0, 0),), share=0.4))
    with pytest.raises(ConfigError, match=r"shares sum to 0\.4"):
        GoalTracker(_Dummy(), scene)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"objects": ()}, "objects is empty"),
        ({"objects": (1,), "metric": "pose"}, "targets is empty"),
        ({"objects": (1,), "metric": "zone"}, "zone is None"),
        ({"objects": (1,), "targets": (make_pose(0, 0),), "share": 0.0}, "share is 0.0"),
        ({"objects": (1, 2), "targets": (make_pose(0, 0),), "matches": ((True,),)}, "2 rows x 1 columns"),
        ({"objects": (1,), "targets": (make_pose(0, 0),), "metric": "area"}, "valid: 'pose', 'zone'"),
    ],
)
def test_goal_validation_names_the_field(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        Goal(**kwargs)  # type: ignore[arg-type]


def test_goal_objects_must_exist(scene: Scene) -> None:
    with pytest.raises(ConfigError, match="not in the scene"):
        scene.add_goal(Goal(objects=(999,), targets=(make_pose(0.5, 0, 0),)))
