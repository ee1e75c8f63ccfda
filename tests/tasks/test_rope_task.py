"""align-rope: instruction and named parts, targets along the named side, progress, primitive and oracle."""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np
import pytest

from progport.core.records import Action, ObjectInfo, SE2Pose
from progport.tasks.env import TabletopEnv
from progport.tasks.library._careful_pick_place import CarefulPickPlace
from progport.tasks.library.align_rope import (
    POS_EPS,
    ROPE,
    ROPE_DIRECTIONS,
    AlignRope,
    bead_errors,
    bead_positions,
    endpoints,
    pixel_pose,
)
from progport.tasks.seeds import split_seed
from progport.testing.sim import reset_state

MakeEnv = Callable[..., TabletopEnv]


@pytest.fixture(scope="module")
def env(make_env: MakeEnv) -> TabletopEnv:
    return make_env("align-rope", "test")


def _parts(objects: Mapping[int, ObjectInfo]) -> dict[str, np.ndarray]:
    return {o.name: np.array(o.pose[:2]) for o in objects.values() if o.virtual}


def test_instruction_parts_and_targets_agree(env: TabletopEnv) -> None:
    seen = set()
    for attempt in range(6):
        obs, _ = reset_state(env, split_seed("test", attempt))
        scene = env.scene
        assert scene is not None
        direction = obs.instruction.removeprefix("align the rope from ")
        assert obs.instruction == AlignRope.template.format(direction=direction)
        assert direction in ROPE_DIRECTIONS
        seen.add(direction)
        parts = _parts(obs.objects)
        assert sorted(parts) == sorted(
            ["front left tip", "front right tip", "back left corner", "back right corner"]
        )
        for obj in obs.objects.values():
            if obj.virtual:
                assert obj.concepts == {obj.name.split()[-1]}
                assert (obs.segm == obj.id).sum() >= 5, f"{obj.name} is not painted"
        # The spatial words hold in the world frame: front = +x, left = -y.
        assert min(parts["front left tip"][0], parts["front right tip"][0]) > max(
            parts["back left corner"][0], parts["back right corner"][0]
        )
        assert parts["front left tip"][1] < parts["front right tip"][1]
        assert parts["back left corner"][1] < parts["back right corner"][1]
        start, end = endpoints(direction)
        targets = np.asarray(scene.extras["targets"])
        ends = (targets[0] - parts[start], targets[-1] - parts[end])
        assert all(np.linalg.norm(e) == pytest.approx(ROPE.spacing / 2) for e in ends)
        rope = [o for o in obs.objects.values() if o.category == "rope"]
        assert len(rope) == 1 and rope[0].concepts == {"rope"}
        assert obs.pick_target is not None
        assert set(np.unique(obs.segm[obs.pick_target]).tolist()) == {rope[0].id}
    assert len(seen) >= 2


def test_progress_counts_beads_on_target_in_either_direction(env: TabletopEnv) -> None:
    env.reset(seed=split_seed("test", 7))
    scene = env.scene
    assert scene is not None
    targets = np.asarray(scene.extras["targets"])
    beads = scene.goals[0].objects
    before = env.task.progress(scene, 0)
    assert before is not None and before < 1.0
    for order in (targets, targets[::-1]):
        for bead, (x, y) in zip(beads, order, strict=True):
            scene.set_pose(bead, ((float(x), float(y), ROPE.bead_size / 2), (0.0, 0.0, 0.0, 1.0)))
        assert env.task.progress(scene, 0) == 1.0
    scene.set_pose(
        beads[5], ((float(targets[-6][0]) + POS_EPS + 0.005, float(targets[-6][1]), 0.005), (0, 0, 0, 1))
    )
    assert env.task.progress(scene, 0) == pytest.approx(1 - 1 / ROPE.n_beads)
    assert bead_errors(scene).shape == (2, ROPE.n_beads)


def test_one_careful_move_lays_a_bead_on_its_place_and_keeps_the_rope_on_the_table(env: TabletopEnv) -> None:
    env.reset(seed=split_seed("test", 8))
    scene = env.scene
    assert scene is not None and isinstance(env.primitive, CarefulPickPlace)
    start = bead_positions(scene)
    goal = start[0] + np.array([0.0, 0.06 if start[0][1] < 0 else -0.06])
    pick = pixel_pose(float(start[0][0]), float(start[0][1]))
    offset = start[0] - (pick.x, pick.y)
    action = Action(pick, SE2Pose(float(goal[0] - offset[0]), float(goal[1] - offset[1]), 0.0))
    _, _, _, _, info = env.step(action)
    assert info["primitive"]["ok"], info["primitive"]
    end = bead_positions(scene)
    assert np.linalg.norm(end[0] - goal) < 0.006
    assert np.linalg.norm(end - start, axis=1).max() < 0.08  # nothing flung across the table
    heights = np.array([scene.pose(b)[0][2] for b in scene.goals[0].objects])
    assert np.all(np.abs(heights - ROPE.bead_size / 2) < 0.002)


@pytest.mark.parametrize("attempt", [0, 1])
def test_oracle_aligns_the_rope_in_a_few_moves(env: TabletopEnv, attempt: int) -> None:
    env.reset(seed=split_seed("test", attempt))
    total, steps, terminated = 0.0, 0, False
    while not terminated and steps < 20:
        action = env.demonstrator_action()
        assert action is not None
        _, reward, terminated, _, info = env.step(action)
        assert "invalid_action" not in info
        total += reward
        steps += 1
    assert terminated and total == pytest.approx(1.0)
    assert steps <= 8
    assert env.scene is not None
    assert bead_errors(env.scene).min(axis=0).max() <= POS_EPS
