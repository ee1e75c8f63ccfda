"""Real push demonstrations become training samples whose expert start survives the output fusion."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from progport.backends.action.transporter.config import profile
from progport.backends.grounding import create_grounding
from progport.ccg import Parser
from progport.dsl.executor import ProgramExecutor
from progport.pipeline.rollout.parsing import InstructionCache
from progport.pipeline.training.demos_source import demo_steps
from progport.pipeline.training.sample_bank import build_bank
from progport.tasks.demos import DemoConfig, generate


def test_push_starts_lie_on_the_dilated_pick_map(tmp_path: Path) -> None:
    generate(
        DemoConfig("separating-small-piles", "train", 1, tmp_path / "data", cache_dir=str(tmp_path / "c"))
    )
    config = profile("cpu-small").model
    executor = ProgramExecutor(create_grounding("gt"))
    steps = list(demo_steps(tmp_path / "data" / "separating-small-piles-train", 1))
    bank, skipped = build_bank(steps, config, executor, InstructionCache(Parser()))
    assert skipped == 0 and bank.size == len(steps) >= 1
    rows, cols = bank.data.pick_pixel[:, 0], bank.data.pick_pixel[:, 1]
    index = torch.arange(bank.size)
    dilated = bank.data.pick_map[index, 0, rows, cols].float().numpy()
    assert (dilated >= 0.5).all()  # the fused logit at the expert's start is not suppressed
    # Without the dilation the oracle's start, just behind a block, lies off the blocks' mask.
    plain = profile("cpu-small").model.replace(push_reach=0.0)
    raw, _ = build_bank(steps, plain, executor, InstructionCache(Parser()))
    assert np.mean(raw.data.pick_map[index, 0, rows, cols].float().numpy() < 0.5) > 0.5
