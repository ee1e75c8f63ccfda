"""The env contract: determinism, invalid actions, observation fields, primitives moving real bodies."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from progport.core import workspace as ws
from progport.core.records import Action, SE2Pose
from progport.errors import ConfigError
from progport.tasks.env import TabletopEnv
from progport.tasks.geometry import quat_yaw, yaw_difference
from progport.testing.sim import reset_state, step_state

MakeEnv = Callable[..., TabletopEnv]
TASK = "put-blocks-in-bowls"


def _same_obs(a: object, b: object) -> bool:
    return all(
        np.array_equal(getattr(a, f), getattr(b, f))
        for f in ("rgb", "height", "segm", "pick_target", "place_target")
    )


def test_reset_is_deterministic_across_envs(make_env: MakeEnv, sim_cache: str) -> None:
    env = make_env(TASK, "test")
    first, _ = reset_state(env, 10003)
    other = TabletopEnv(TASK, split="test", cache_dir=sim_cache)
    try:
        again, _ = reset_state(other, 10003)
    finally:
        other.close()
    assert _same_obs(first, again)
    assert first.instruction == again.instruction and first.objects == again.objects
    different, _ = reset_state(env, 10005)
    assert not np.array_equal(first.rgb, different.rgb)


def test_observation_contract(make_env: MakeEnv) -> None:
    obs, info = reset_state(make_env(TASK, "test"), 10001)
    assert obs.rgb.shape == (ws.HEIGHT, ws.WIDTH, 3) and obs.rgb.dtype == np.uint8
    assert obs.height.shape == (ws.HEIGHT, ws.WIDTH) and obs.height.dtype == np.float32
    assert obs.segm.dtype == np.int32
    assert set(np.unique(obs.segm)) - {0} <= set(obs.objects)
    assert obs.pick_target is not None and obs.pick_target.any()
    assert obs.place_target is not None and obs.place_target.any()
    goal_objects = {i for i, o in obs.objects.items() if o.goal == 0}
    assert set(np.unique(obs.segm[obs.pick_target])) <= goal_objects
    assert info["step"] == 0 and info["total_reward"] == 0.0 and info["max_steps"] >= 2


@pytest.mark.parametrize(
    ("action", "reason"),
    [
        ([math.nan] * 6, "is not finite"),
        ({"pose0": (0.9, 0.0, 0.0), "pose1": (0.5, 0.0, 0.0)}, "outside the workspace"),
        ({"pose0": (0.5, 0.0, 0.0), "pose1": (0.5, -0.7, 0.0)}, "pose1 (0.500, -0.700)"),
        (
            {"pose0": (0.5, 0.0, 0.0), "pose1": (0.5, 0.1, 0.0), "primitive": "push"},
            "not this task's primitive",
        ),
        (
            {"pose0": (0.5, 0.0, 0.0), "pose1": (0.5, 0.1, 0.0), "primitive": "throw"},
            "unknown primitive 'throw'",
        ),
        ("pick the red one", "cannot read action"),
        ([0.5, 0.0], "cannot read action"),
    ],
)
def test_invalid_actions_end_the_step_without_moving(make_env: MakeEnv, action: object, reason: str) -> None:
    env = make_env(TASK, "test")
    before, _ = reset_state(env, 10001)
    sim_before = env.world.steps
    obs, reward, terminated, _, info = step_state(env, action)
    assert reason in info["invalid_action"]
    assert reward == 0.0 and not terminated
    assert env.world.steps == sim_before  # nothing was simulated
    assert _same_obs(before, obs)
    assert info["step"] == 1


def test_step_before_reset_is_an_error(sim_cache: str) -> None:
    env = TabletopEnv(TASK, cache_dir=sim_cache)
    try:
        with pytest.raises(ConfigError, match="reset"):
            env.step([0.5, 0, 0, 0.5, 0.1, 0])
    finally:
        env.close()


def test_unknown_split_is_a_config_error(sim_cache: str) -> None:
    with pytest.raises(ConfigError, match="has no split 'train'"):
        TabletopEnv("separating-location-piles", split="train", cache_dir=sim_cache)


def _free_spot(segm: np.ndarray) -> tuple[float, float]:
    """World xy of the table pixel farthest from every object."""
    from scipy.ndimage import distance_transform_edt

    dist = distance_transform_edt(np.pad(segm == 0, 1, constant_values=False))[1:-1, 1:-1]
    u, v = np.unravel_index(int(np.argmax(dist)), segm.shape)
    x, y = ws.pix_to_xy(u, v)
    return float(x), float(y)


def test_pick_place_moves_the_object_to_the_place_pose(make_env: MakeEnv) -> None:
    env = make_env(TASK, "test")
    obs, _ = reset_state(env, 10001)
    scene = env.scene
    assert scene is not None
    block = scene.goals[0].objects[0]
    (x, y, _), start = scene.pose(block)
    tx, ty = _free_spot(obs.segm)
    action = Action(SE2Pose(x, y, 0.0), SE2Pose(tx, ty, math.pi / 2))
    _, _, _, _, info = env.step(action)
    assert info["primitive"]["ok"], info
    (nx, ny, nz), orn = scene.pose(block)
    assert math.hypot(nx - tx, ny - ty) < 0.005
    assert nz == pytest.approx(0.02, abs=2e-3)
    assert yaw_difference(quat_yaw(orn), quat_yaw(start) + math.pi / 2) < 0.05  # turned with the tool
    assert env.robot is not None and env.robot.held is None


def test_pick_on_empty_table_fails_cleanly(make_env: MakeEnv) -> None:
    env = make_env(TASK, "test")
    obs, _ = reset_state(env, 10001)
    u, v = np.argwhere(obs.segm == 0)[len(np.argwhere(obs.segm == 0)) // 2]
    x, y = ws.pix_to_xy(u, v)
    _, reward, _, _, info = env.step(Action(SE2Pose(float(x), float(y)), SE2Pose(0.5, 0.0)))
    assert not info["primitive"]["ok"] and "nothing movable" in info["primitive"]["reason"]
    assert reward == 0.0


def test_push_moves_a_block(make_env: MakeEnv) -> None:
    env = make_env("separating-large-piles", "test")
    env.reset(seed=10001)
    scene = env.scene
    assert scene is not None
    block = scene.goals[0].objects[0]
    (x, y, _), _ = scene.pose(block)
    direction = -1.0 if y > 0 else 1.0
    action = Action(SE2Pose(x, y - direction * 0.04), SE2Pose(x, y + direction * 0.08), "push")
    _, _, _, _, info = env.step(action)
    assert info["primitive"]["ok"], info
    (_, ny, _), _ = scene.pose(block)
    assert (ny - y) * direction > 0.04
