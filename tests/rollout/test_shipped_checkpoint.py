"""The checkpoint shipped in the package loads and acts inside the program executor on a real episode."""

from __future__ import annotations

from pathlib import Path

import pytest

from progport.backends.action.transporter.backend import default_checkpoint
from progport.backends.action.transporter.model_io import load_model
from progport.backends.grounding import create_grounding
from progport.ccg import Parser
from progport.core import workspace
from progport.dsl.executor import ProgramExecutor
from progport.tasks.env import TabletopEnv
from progport.tasks.registry import BASIC_TASKS

pytestmark = pytest.mark.skipif(default_checkpoint() is None, reason="this install ships no checkpoint")


def test_shipped_checkpoint_records_how_it_was_trained() -> None:
    path = default_checkpoint()
    assert path is not None and path.stat().st_size < 8_000_000
    model, metadata = load_model(path)
    assert metadata["grounding"] == "oracle" and metadata["demos"] == 100
    assert sorted(metadata["tasks"]) == sorted(BASIC_TASKS)  # the compositional tasks are only evaluated
    # the cost that docs/transporter.md states: under issue 13's 3 CPU-hour budget on one thread
    assert metadata["torch_threads"] == 1 and float(metadata["train_seconds"]) < 3 * 3600
    assert model.config.place_gate == "object" and model.config.place_sees_pick


def test_shipped_checkpoint_acts_on_a_simulated_observation(tmp_path: Path) -> None:
    from progport.backends.action import ActionRequest, create_action

    env = TabletopEnv("packing-shapes", split="test", cache_dir=str(tmp_path))
    try:
        env.reset(seed=10001)
        obs, privileged = env.current()
        program = Parser().parse(obs.instruction).program
        assert program is not None
        plan = ProgramExecutor(create_grounding("oracle")).plan(program, obs, privileged)
        result = create_action("transporter").act(ActionRequest.for_step(obs, plan.step(0)))
        for pose in (result.action.pose0, result.action.pose1):
            assert workspace.in_workspace(pose.x, pose.y)
        u, v = workspace.xy_to_pix(result.action.pose0.x, result.action.pose0.y)
        near = plan.steps[0].goal.pick.mask[max(u - 2, 0) : u + 3, max(v - 2, 0) : v + 3]
        assert (
            near.max() > 0
        )  # the fused pick map keeps the pick on the grounded object (model pixels are 2x2)
    finally:
        env.close()
