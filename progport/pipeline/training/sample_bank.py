"""Turn demonstration steps into Transporter samples, grounding each instruction with a chosen backend.

Each step's instruction is parsed and its program executed on the stored observation, so the pick
and place maps are exactly what the executor would hand the action module at test time (``gt``:
the simulator's target masks; ``oracle``/``maskclip``: the composed filter masks). Samples are
kept at model resolution in one ``SampleBank`` that draws batches from the trainer's Generator.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, replace
from itertools import islice
from types import MappingProxyType
from typing import Final

import numpy as np
import torch

from progport.backends.action.cliport import primitive_constant
from progport.backends.action.transporter.batch import TransporterBatch
from progport.backends.action.transporter.config import TransporterConfig
from progport.backends.action.transporter.samples import DemoStep, batch_from_steps
from progport.core import workspace
from progport.core.records import Action, Observation, Privileged
from progport.dsl.executor import ExecutionError, ProgramExecutor
from progport.errors import DataError
from progport.pipeline.rollout.parsing import InstructionCache

# A task's share of the draws is proportional to its number of steps to this power: per-task draws
# every task equally often, pooled every step alike (long-episode tasks dominate), sqrt in between.
SAMPLING_EXPONENTS: Final = MappingProxyType({"per-task": 0.0, "sqrt": 0.5, "pooled": 1.0})
SAMPLING_DESCRIPTIONS: Final = MappingProxyType(
    {
        "per-task": "uniformly per task",
        "sqrt": "per task in proportion to the square root of its steps",
        "pooled": "pooled",
    }
)
CHUNK = 64  # observations converted to tensors (and relevance maps computed) at a time
# (rgbs, (B, D) sentence embeddings) -> (B, H, W) relevance maps in [0, 1]
Relevance = Callable[[Sequence[np.ndarray], np.ndarray], np.ndarray]


@dataclass(frozen=True)
class RecordedStep:
    """One recorded expert step before grounding: what the camera saw, what the simulator knew, the expert's
    action, the instruction's repeat index and the task it was recorded in."""

    obs: Observation
    privileged: Privileged
    action: Action
    repeat: int = 0
    task: str = ""


class SampleBank:
    """All samples of a training set at model resolution; a ``SampleSource`` for the trainer.

    With ``groups`` (one label per sample, e.g. its task) a draw picks a group with probability
    proportional to its size to the power ``exponent`` (0: uniformly, so a task with long episodes does
    not crowd out the others; 1: every sample alike), then a sample of that group uniformly.
    """

    def __init__(
        self,
        config: TransporterConfig,
        batch: TransporterBatch,
        groups: Sequence[str] | None = None,
        exponent: float = 0.0,
    ) -> None:
        self.config = config
        self.data = batch.validate(config)
        labels = list(groups) if groups is not None else [""] * self.data.size
        if len(labels) != self.data.size:
            raise DataError(f"{len(labels)} group labels for {self.data.size} samples")
        self.groups = tuple(sorted(set(labels)))
        code = np.array([self.groups.index(label) for label in labels], dtype=np.int64)
        self._members = np.argsort(code, kind="stable")  # sample indices, grouped in label order
        self._counts = np.bincount(code, minlength=len(self.groups))
        self._starts = np.concatenate([[0], np.cumsum(self._counts)[:-1]])
        self.exponent = exponent
        weights = self._counts.astype(np.float64) ** exponent
        self._shares = weights / weights.sum()

    @property
    def size(self) -> int:
        return self.data.size

    def group_sizes(self) -> dict[str, int]:
        """Samples per group label."""
        return {label: int(n) for label, n in zip(self.groups, self._counts, strict=True)}

    def __call__(self, rng: np.random.Generator, batch_size: int) -> TransporterBatch:
        """``batch_size`` samples drawn with replacement using only ``rng`` (as ``indices`` says)."""
        return self.gather(self.indices(rng, batch_size))

    def group_shares(self) -> dict[str, float]:
        """The probability that a draw picks each group."""
        return {label: float(p) for label, p in zip(self.groups, self._shares, strict=True)}

    def indices(self, rng: np.random.Generator, batch_size: int) -> np.ndarray:
        """Which samples ``__call__`` takes (an ``IndexedSource``: the trainer may gather elsewhere)."""
        if len(self.groups) <= 1 or self.exponent == 1.0:  # every sample alike: a single-task bank's draw
            return rng.integers(0, self.size, size=batch_size)
        if self.exponent == 0.0:
            group = rng.integers(0, len(self.groups), size=batch_size)
        else:
            group = rng.choice(len(self.groups), size=batch_size, p=self._shares)
        within = rng.integers(0, self._counts[group])
        return self._members[self._starts[group] + within]

    def gather(self, index: np.ndarray) -> TransporterBatch:
        """The samples at ``index``, at full precision."""
        rows = torch.from_numpy(np.asarray(index, dtype=np.int64))
        return TransporterBatch(
            **{
                name: value[rows].float() if value.is_floating_point() else value[rows]
                for name, value in self.data.tensors().items()
            }
        )


def build_bank(
    steps: Iterable[RecordedStep],
    config: TransporterConfig,
    executor: ProgramExecutor,
    parses: InstructionCache,
    sampling: str = "per-task",
) -> tuple[SampleBank, int]:
    """Ground every step and stack the samples; returns the bank and how many steps were skipped.

    A step is skipped (and counted) when its instruction does not parse or a module grounds nothing,
    exactly the cases in which the executor could not act at test time either. ``sampling`` (a key of
    ``SAMPLING_EXPONENTS``) says how often the bank draws each step's task (``RecordedStep.task``).
    """
    skipped = 0
    tasks: list[str] = []

    def grounded() -> Iterator[DemoStep]:
        nonlocal skipped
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
            tasks.append(step.task)
            yield DemoStep(
                step.obs, goal.pick.mask, goal.place.mask, step.action, chosen.action, goal.relation
            )

    batch = stack_steps(grounded(), config)
    return SampleBank(config, batch, tasks, SAMPLING_EXPONENTS[sampling]), skipped


def build_sentence_bank(
    steps: Iterable[RecordedStep],
    config: TransporterConfig,
    embeddings: Mapping[str, np.ndarray],
    relevance: Relevance | None = None,
    sampling: str = "per-task",
) -> SampleBank:
    """Samples for a sentence-conditioned model: each instruction's embedding, and maps without grounding.

    Nothing is parsed or grounded, so no step is skipped: the monolithic baseline learns from every one.
    The maps are uniform, or with ``relevance`` (``cliport-clip``) each step's relevance map as both
    maps, computed CHUNK steps at a time, with the push constant on push steps (its pick map dilated).
    ``sampling`` as in ``build_bank``.
    """
    tasks: list[str] = []
    ones = np.ones((workspace.HEIGHT, workspace.WIDTH), dtype=np.float32)

    def samples() -> Iterator[DemoStep]:
        remaining = iter(steps)
        while chunk := list(islice(remaining, CHUNK)):
            texts = [embeddings[s.obs.instruction] for s in chunk]
            if relevance is None:
                maps = [ones] * len(chunk)
                words = [""] * len(chunk)
            else:
                maps = list(relevance([s.obs.rgb for s in chunk], np.stack(texts)))
                words = [primitive_constant(s.action.primitive, config) for s in chunk]
            for s, text, m, word in zip(chunk, texts, maps, words, strict=True):
                tasks.append(s.task)
                yield DemoStep(s.obs, m, m, s.action, word, "", text=text)

    batch = stack_steps(samples(), config)
    return SampleBank(config, batch, tasks, SAMPLING_EXPONENTS[sampling])


def stack_steps(samples: Iterable[DemoStep], config: TransporterConfig) -> TransporterBatch:
    """All ``samples`` as one batch, converted CHUNK at a time, images and maps kept as float16."""
    parts: list[TransporterBatch] = []
    pending: list[DemoStep] = []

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

    for sample in samples:
        pending.append(sample)
        if len(pending) >= CHUNK:
            flush()
    flush()
    if not parts:
        raise DataError("no usable demonstration step: every instruction failed to parse or to ground")
    names = parts[0].tensors()
    return TransporterBatch(**{name: torch.cat([getattr(p, name) for p in parts]) for name in names})
