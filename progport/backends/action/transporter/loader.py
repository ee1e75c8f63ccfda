"""Batches gathered by ``torch.utils.data.DataLoader`` workers while the trainer trains (GPU runs).

The indices are still drawn in the training process, in order, from the trainer's own numpy
Generator (the DataLoader's batch sampler runs there), so the batches are exactly those of the
loop without workers; only the gathering (float16 -> float32 copies) moves to the workers, and with
``pin`` the batches arrive in pinned memory for an asynchronous copy to the GPU. Because the
sampler runs ahead of training by the prefetch depth, the loader remembers the Generator's state
after each batch it hands out: ``consumed_state`` is what a checkpoint must store so that a resumed
run draws the next batch, not one after the prefetched ones.
"""

from __future__ import annotations

import signal
from collections import deque
from collections.abc import Iterator
from typing import Any

import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset

from progport.backends.action.transporter.batch import IndexedSource, TransporterBatch


class _Gather(Dataset[dict[str, torch.Tensor]]):
    """The DataLoader's dataset: a list of indices in, one batch (a dict of tensors) out."""

    def __init__(self, source: IndexedSource) -> None:
        self.source = source

    def __getitem__(self, index: int) -> dict[str, torch.Tensor]:
        return self.__getitems__([index])

    def __getitems__(self, indices: list[int]) -> dict[str, torch.Tensor]:
        batch = self.source.gather(np.asarray(indices, dtype=np.int64))
        return batch.tensors()


class _Indices:
    """The batch sampler: this part of each global batch's indices, drawn from ``rng`` in order."""

    def __init__(
        self,
        source: IndexedSource,
        rng: np.random.Generator,
        batch_size: int,
        part: slice,
        states: deque[Any],
    ) -> None:
        self.source, self.rng, self.batch_size, self.part, self.states = source, rng, batch_size, part, states

    def __iter__(self) -> Iterator[list[int]]:
        while True:
            index = self.source.indices(self.rng, self.batch_size)
            self.states.append(self.rng.bit_generator.state)  # the state after this batch
            yield [int(i) for i in index[self.part]]


def _identity(batch: Any) -> Any:
    return batch


def _ignore_sigint(_worker: int) -> None:
    """Workers leave Ctrl-C to the trainer (it finishes its step, checkpoints, then stops them)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class BatchLoader:
    """``next()`` gives this process's part of the next global batch (see the module docstring)."""

    def __init__(
        self,
        source: IndexedSource,
        rng: np.random.Generator,
        batch_size: int,
        part: slice,
        *,
        workers: int,
        pin: bool,
        prefetch: int = 2,
    ) -> None:
        self._states: deque[Any] = deque()
        self.consumed_state: Any = rng.bit_generator.state
        loader = DataLoader(
            _Gather(source),
            batch_sampler=_Indices(source, rng, batch_size, part, self._states),
            num_workers=workers,
            collate_fn=_identity,
            pin_memory=pin,
            prefetch_factor=prefetch if workers > 0 else None,
            worker_init_fn=_ignore_sigint if workers > 0 else None,
        )
        self._batches: Iterator[dict[str, torch.Tensor]] | None = iter(loader)

    def next(self) -> TransporterBatch:
        """The next batch (on the CPU; pinned when asked for)."""
        if self._batches is None:
            raise RuntimeError("the batch loader is closed")
        data = next(self._batches)
        self.consumed_state = self._states.popleft()
        return TransporterBatch(**data)

    def close(self) -> None:
        """Stop the workers."""
        self._batches = None
