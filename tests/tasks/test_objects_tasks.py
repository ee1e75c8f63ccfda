"""packing-objects-seq/-group: box slots, episode content per split, goals and masks, oracle success."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from progport.core.vocabulary import TEST_OBJECTS, TRAIN_OBJECTS
from progport.tasks.assets.objects.slots import MARGIN, MIN_SIDE, split_container
from progport.tasks.assets.objects.user_meshes import ENV_VAR
from progport.tasks.env import TabletopEnv
from progport.testing.sim import reset_state

TASKS = ("packing-objects-seq", "packing-objects-group")


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), sx=st.floats(0.19, 0.34), sy=st.floats(0.19, 0.34))
def test_slots_tile_the_box_without_overlap(seed: int, sx: float, sy: float) -> None:
    slots = split_container(np.random.default_rng(seed), (sx, sy))
    assert len(slots) >= 4  # both sides exceed 2 x MIN_SIDE, so each is cut at least once
    for k, a in enumerate(slots):
        assert min(a.size) >= MIN_SIDE - MARGIN - 1e-9
        for axis, side in enumerate((sx, sy)):
            assert abs(a.center[axis]) + a.size[axis] / 2 <= side / 2 - MARGIN / 2 + 1e-9
        for b in slots[k + 1 :]:
            gap = [abs(a.center[i] - b.center[i]) - (a.size[i] + b.size[i]) / 2 for i in (0, 1)]
            assert max(gap) >= MARGIN - 1e-9


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory: pytest.TempPathFactory) -> str:
    return str(tmp_path_factory.mktemp("cache"))


@pytest.mark.parametrize("task", TASKS)
@pytest.mark.parametrize("split", ["train", "test"])
def test_episode_content_follows_the_split(
    task: str, split: str, cache_dir: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv(ENV_VAR, raising=False)
    env = TabletopEnv(task, split, cache_dir=cache_dir)
    try:
        first = None
        for seed in (1, 2):
            obs, info = reset_state(env, seed)
            first = first or obs
            assert env.scene is not None
            names = [o.name for o in obs.objects.values() if o.category != "box"]
            allowed = TEST_OBJECTS if split == "test" else TRAIN_OBJECTS
            assert len(names) >= 4 and set(names) <= set(allowed)
            goals = env.scene.goals
            assert sum(g.share for g in goals) == pytest.approx(1.0)
            box = next(o for o in obs.objects.values() if o.category == "box")
            assert box.concepts == {"box", "brown"}
            packed = [obs.objects[b] for g in goals for b in g.objects]
            if task == "packing-objects-seq":
                assert 1 <= len(goals) <= 5 and info["max_steps"] == len(goals) + 1
                assert [g.instruction for g in goals] == [
                    f"pack the {o.name} in the brown box" for o in packed
                ]
                assert len({o.name for o in packed}) == len(packed)
            else:
                assert len(goals) == 1
                assert info["max_steps"] == 3 and len(packed) == 2 and packed[0].name == packed[1].name
                assert obs.instruction == f"pack all the {packed[0].name} objects in the brown box"
                assert names.count(packed[0].name) == 2  # exactly the two named ones
            for o in packed:
                assert set(o.name.split()) <= o.concepts
            assert obs.pick_target is not None and obs.pick_target.any()
            assert obs.place_target is not None and (obs.place_target == (obs.segm == box.id)).all()
        again, _ = reset_state(env, 1)  # the episode depends on the seed alone
        assert first is not None and again.instruction == first.instruction
        assert again.rgb.tobytes() == first.rgb.tobytes() and again.segm.tobytes() == first.segm.tobytes()
    finally:
        env.close()


def run_oracle(env: TabletopEnv, seed: int) -> float:
    env.reset(seed=seed)
    info: dict[str, object] = {}
    for _ in range(env.scene.max_steps if env.scene else 0):
        action = env.demonstrator_action()
        if action is None:
            break
        _, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    return float(info.get("total_reward", 0.0))  # type: ignore[arg-type]


@pytest.mark.parametrize("task", TASKS)
def test_oracle_packs_the_test_split(task: str, cache_dir: str, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(ENV_VAR, raising=False)
    env = TabletopEnv(task, "test", cache_dir=cache_dir)
    try:
        assert run_oracle(env, 10001) >= 0.99
    finally:
        env.close()
