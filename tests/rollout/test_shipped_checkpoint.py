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


def test_the_standin_grounding_acts_with_the_model_val_chose_for_it(monkeypatch: pytest.MonkeyPatch) -> None:
    """maskclip on the builtin stand-in: the Transporter trained on the stand-in's own maps (model M),
    which val chose over the default; real CLIP weights or another grounding keep the default."""
    from progport.backends.action.transporter.backend import TransporterAction
    from progport.backends.grounding.maskclip.config import CHECKPOINT_ENV
    from progport.commands._options import run_config, standin_action_checkpoint

    monkeypatch.delenv(CHECKPOINT_ENV, raising=False)
    shipped = TransporterAction.standin_checkpoint("maskclip")
    assert shipped is not None and shipped != default_checkpoint()
    model, metadata = load_model(shipped)
    assert metadata["grounding"] == "maskclip" and sorted(metadata["tasks"]) == sorted(BASIC_TASKS)
    assert metadata["selected_by"]["split"] == "val"  # stamped by `progport select --stamp`
    assert model.config.conditioning == "constants"
    for clip in (None, Path("builtin")):
        assert standin_action_checkpoint("transporter", "maskclip", clip) == shipped
    config = run_config(
        grounding="maskclip", action="transporter", device="cpu", checkpoint=None, clip_checkpoint=None, lexicon=None
    )
    assert Path(config.action.options["checkpoint"]) == shipped
    user = Path("/weights/ViT-B-16.pt")
    assert standin_action_checkpoint("transporter", "maskclip", user) is None  # real CLIP: the default
    assert standin_action_checkpoint("transporter", "gt", None) is None
    assert standin_action_checkpoint("heuristic", "maskclip", None) is None
    assert standin_action_checkpoint("cliport", "maskclip", None) is None  # a baseline: its own run
    monkeypatch.setenv(CHECKPOINT_ENV, str(user))
    assert standin_action_checkpoint("transporter", "maskclip", None) is None
    monkeypatch.setenv(CHECKPOINT_ENV, "builtin")
    assert standin_action_checkpoint("transporter", "maskclip", None) == shipped
