"""Turn demonstration steps into Transporter samples, grounding each instruction with a chosen backend.

Each step's instruction is parsed and its program executed on the stored observation, so the pick
and place maps are exactly what the executor would hand the action module at test time (``gt``:
the simulator's target masks; ``oracle``/``maskclip``: the composed filter masks). Samples are
kept at model resolution in one ``SampleBank`` that draws batches from the trainer's Generator.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, replace

import numpy as np
import torch

from progport.backends.action.transporter.batch import TransporterBatch
from progport.backends.action.transporter.config import TransporterConfig
from progport.backends.action.transporter.samples import DemoStep, batch_from_steps
from progport.core.records import Action, Observation, Privileged
from progport.dsl.executor import ExecutionError, ProgramExecutor
from progport.errors import DataError
from progport.pipeline.rollout.parsing import InstructionCache

CHUNK = 64  # observations converted to tensors at a time


@dataclass(frozen=True)
class RecordedStep:
    """One recorded expert step before grounding: what the camera saw, what the simulator knew, the expert's
    action and the instruction's repeat index."""

    obs: Observation
    privileged: Privileged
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
        return self.gather(self.indices(rng, batch_size))

    def indices(self, rng: np.random.Generator, batch_size: int) -> np.ndarray:
        """Which samples ``__call__`` takes (an ``IndexedSource``: the trainer may gather elsewhere)."""
        return rng.integers(0, self.size, size=batch_size)

    def gather(self, index: np.ndarray) -> TransporterBatch:
        """The samples at ``index``, at full precision."""
        rows = torch.from_numpy(np.asarray(index, dtype=np.int64))
        d = self.data
        return TransporterBatch(
            image=d.image[rows].float(),
            pick_map=d.pick_map[rows].float(),
            place_map=d.place_map[rows].float(),
            action_id=d.action_id[rows],
            relation_id=d.relation_id[rows],
            pick_pixel=d.pick_pixel[rows],
            place_pixel=d.place_pixel[rows],
            place_rotation_bin=d.place_rotation_bin[rows],
        )


def build_bank(
    steps: Iterable[RecordedStep],
    config: TransporterConfig,
    executor: ProgramExecutor,
    parses: InstructionCache,
) -> tuple[SampleBank, int]:
    """Ground every step and stack the samples; returns the bank and how many steps were skipped.

    A step is skipped (and counted) when its instruction does not parse or a module grounds nothing,
    exactly the cases in which the executor could not act at test time either.
    """
    parts: list[TransporterBatch] = []
    pending: list[DemoStep] = []
    skipped = 0

    def flush() -> None:
        if pending:
            batch = batch_from_steps(pending, config)  # full precision; stored as float16 to halve memory
            parts.append(
                replace(
                    batch,
                    image=batch.image.half(),
                    pick_map=batch.pick_map.half(),
                    place_map=batch.place_map.half(),
                )
            )
            pending.clear()

    for step in steps:
        parsed = parses.parse(step.obs.instruction)
        if parsed.program is None:
            skipped += 1
            continue
        try:
            chosen = executor.plan(parsed.program, step.obs, step.privileged).step(step.repeat)
        except ExecutionError:  # a module grounds nothing: the executor could not act here either
            skipped += 1
            continue
        goal = chosen.goal
        pending.append(
            DemoStep(step.obs, goal.pick.mask, goal.place.mask, step.action, chosen.action, goal.relation)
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
