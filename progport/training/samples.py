"""Turn demonstration steps into Transporter samples, grounding each instruction with a chosen backend.

Each step's instruction is parsed and its program executed on the stored observation, so the pick
and place maps are exactly what the executor would hand the action module at test time (``gt``:
the simulator's target masks; ``oracle``/``maskclip``: the composed filter masks). Samples are
kept at model resolution in one ``SampleBank`` that draws batches from the trainer's Generator.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import torch

from progport.backends.action.transporter.batch import TransporterBatch
from progport.backends.action.transporter.config import TransporterConfig
from progport.backends.action.transporter.inference import yaw_to_bin
from progport.backends.action.transporter.preprocess import full_to_model_pixel, heightmap_input, map_input
from progport.dsl.executor import ExecutionError, Plan, ProgramExecutor
from progport.errors import DataError
from progport.rollout.episode import InstructionCache
from progport.tasks import workspace
from progport.tasks.records import Action, Observation

CHUNK = 64  # observations converted to tensors at a time


@dataclass(frozen=True)
class DemoStep:
    """One expert step: the observation it was taken in, its action, and the instruction's repeat index."""

    obs: Observation
    action: Action
    repeat: int = 0


class SampleBank:
    """All samples of a training set at model resolution; a ``SampleSource`` for the trainer."""

    def __init__(self, config: TransporterConfig, batch: TransporterBatch) -> None:
        self.config = config
        self.data = batch.validate(config)

    @property
    def size(self) -> int:
        return self.data.size

    def __call__(self, rng: np.random.Generator, batch_size: int) -> TransporterBatch:
        """``batch_size`` samples drawn uniformly with replacement using only ``rng``."""
        index = torch.from_numpy(rng.integers(0, self.size, size=batch_size))
        d = self.data
        return TransporterBatch(
            image=d.image[index].float(),
            pick_map=d.pick_map[index].float(),
            place_map=d.place_map[index].float(),
            action_id=d.action_id[index],
            relation_id=d.relation_id[index],
            pick_pixel=d.pick_pixel[index],
            place_pixel=d.place_pixel[index],
            place_rotation_bin=d.place_rotation_bin[index],
        )


def _pixel(x: float, y: float) -> tuple[int, int]:
    u, v = workspace.xy_to_pix(x, y)
    return int(np.clip(u, 0, workspace.HEIGHT - 1)), int(np.clip(v, 0, workspace.WIDTH - 1))


def build_bank(
    steps: Iterable[DemoStep],
    config: TransporterConfig,
    executor: ProgramExecutor,
    parses: InstructionCache,
) -> tuple[SampleBank, int]:
    """Ground every step and stack the samples; returns the bank and how many steps were skipped.

    A step is skipped (and counted) when its instruction does not parse or a module grounds nothing,
    exactly the cases in which the executor could not act at test time either.
    """
    parts: list[TransporterBatch] = []
    pending: list[tuple[DemoStep, np.ndarray, np.ndarray, str, str]] = []
    skipped = 0

    def flush() -> None:
        if not pending:
            return
        rgb = np.stack([p[0].obs.rgb for p in pending])
        height = np.stack([p[0].obs.height for p in pending])
        picks = np.stack([p[1] for p in pending])
        places = np.stack([p[2] for p in pending])
        full_pick = [_pixel(p[0].action.pose0.x, p[0].action.pose0.y) for p in pending]
        full_place = [_pixel(p[0].action.pose1.x, p[0].action.pose1.y) for p in pending]
        parts.append(
            TransporterBatch(
                image=heightmap_input(rgb, height, config).half(),
                pick_map=map_input(picks, config).half(),
                place_map=map_input(places, config).half(),
                action_id=torch.tensor([config.action_id(p[3]) for p in pending], dtype=torch.int64),
                relation_id=torch.tensor([config.relation_id(p[4]) for p in pending], dtype=torch.int64),
                pick_pixel=torch.from_numpy(full_to_model_pixel(full_pick, config)),
                place_pixel=torch.from_numpy(full_to_model_pixel(full_place, config)),
                place_rotation_bin=torch.tensor(
                    [
                        yaw_to_bin(p[0].action.pose1.yaw - p[0].action.pose0.yaw, config.n_rotations)
                        for p in pending
                    ],
                    dtype=torch.int64,
                ),
            )
        )
        pending.clear()

    for step in steps:
        parsed = parses.parse(step.obs.instruction)
        if parsed.program is None:
            skipped += 1
            continue
        try:
            plan = executor.execute(parsed.program, step.obs).value
        except ExecutionError:  # a module grounds nothing: the executor could not act here either
            skipped += 1
            continue
        assert isinstance(plan, Plan)
        chosen = plan.steps[min(step.repeat, len(plan.steps) - 1)]
        pending.append(
            (step, chosen.goal.pick.mask, chosen.goal.place.mask, chosen.action, chosen.goal.relation)
        )
        if len(pending) >= CHUNK:
            flush()
    flush()
    if not parts:
        raise DataError("no usable demonstration step: every instruction failed to parse or to ground")
    merged = TransporterBatch(
        **{
            name: torch.cat([getattr(p, name) for p in parts])
            for name in (
                "image",
                "pick_map",
                "place_map",
                "action_id",
                "relation_id",
                "pick_pixel",
                "place_pixel",
                "place_rotation_bin",
            )
        }
    )
    return SampleBank(config, merged), skipped
