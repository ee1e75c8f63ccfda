"""One observation representation: ``begin``/``act`` give records, ``reset``/``step`` only pack them.

Issue 29 item 4: an observation used to be packed into Gymnasium dicts by the env and unpacked again
by the episode loop. The records are now what progport's code reads; these tests pin that the
Gymnasium dicts and ``info`` are exactly those records packed (same keys, order, dtypes and bytes),
and that the renderers' shared pieces moved to ``progport.tasks.frames`` without breaking old names.
"""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator

import numpy as np
import pytest

from progport.tasks.env import EnvStep, TabletopEnv

TASK = "put-blocks-in-bowls"
SEED = 10001
INFO_KEYS = [
    "task",
    "split",
    "seed",
    "instruction",
    "step",
    "max_steps",
    "goal_index",
    "total_reward",
    "sim_steps",
    "objects",
    "pick_target",
    "place_target",
]


@pytest.fixture(scope="module")
def env(sim_cache: str) -> Iterator[TabletopEnv]:
    made = TabletopEnv(TASK, split="test", cache_dir=sim_cache, privileged=True)
    yield made
    made.close()


def _same(obs: dict[str, np.ndarray], info: dict[str, object], state: EnvStep) -> None:
    """The Gymnasium dicts hold the records' values, as copies of their arrays."""
    assert list(obs) == ["rgb", "height", "segm"]
    for key, array in (("rgb", state.observation.rgb), ("height", state.observation.height)):
        assert obs[key].dtype == array.dtype and obs[key].tobytes() == array.tobytes()
        assert obs[key] is not array  # what a Gymnasium caller keeps never changes under it
    assert (
        obs["segm"].tobytes() == state.privileged.segm.tobytes() and obs["segm"] is not state.privileged.segm
    )
    assert info["instruction"] == state.observation.instruction
    assert info["objects"] == state.privileged.objects
    for key, mask in (
        ("pick_target", state.privileged.pick_target),
        ("place_target", state.privileged.place_target),
    ):
        assert np.array_equal(info[key], mask)  # type: ignore[arg-type]


def test_reset_and_step_pack_the_records_that_begin_and_act_give(env: TabletopEnv) -> None:
    obs, info = env.reset(seed=SEED)
    assert list(info) == INFO_KEYS
    action = env.demonstrator_action()
    assert action is not None
    after, reward, terminated, truncated, step_info = env.step(action)
    assert list(step_info) == [*INFO_KEYS, "primitive"]
    assert list(step_info["primitive"]) == ["ok", "reason", "sim_steps", "settle_steps"]

    first = env.begin(SEED)  # the same episode again, as records
    assert first.reward == 0.0 and first.primitive is None and first.invalid_action is None
    assert env.max_steps == info["max_steps"]
    _same(obs, info, first)
    done = env.act(action)
    _same(after, step_info, done)
    assert (done.reward, done.terminated, done.truncated) == (reward, terminated, truncated)
    assert done.primitive is not None and done.primitive.as_info() == step_info["primitive"]
    assert env.current() == (done.observation, done.privileged)


def test_an_invalid_action_is_the_same_reason_in_info_and_in_the_record(env: TabletopEnv) -> None:
    env.reset(seed=SEED)
    _, reward, _, _, info = env.step([np.nan] * 6)
    env.begin(SEED)
    done = env.act([np.nan] * 6)
    assert done.invalid_action is not None and done.invalid_action == info["invalid_action"]
    assert done.primitive is None and "primitive" not in info and done.reward == reward == 0.0


def test_renderers_register_without_an_import_circle_and_old_names_still_import() -> None:
    code = (
        "from progport.tasks.render import renderer_class\n"
        "print(renderer_class('cliport').__name__, renderer_class('fast').__name__)\n"
        "from progport.tasks import frames, render\n"
        "names = ('Frame', 'Lighting', 'Renderer', 'RENDERERS', 'top_down', 'CAMERA_DISTANCE', 'NEAR_PLANE_Z')\n"
        "print(all(getattr(render, n) is getattr(frames, n) for n in names))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.split()
    assert out == ["CliportRenderer", "FastRenderer", "True"]
