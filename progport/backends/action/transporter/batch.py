"""A batch of imitation samples at model resolution, and the sample-source protocol the trainer pulls from.

A sample source is a callable ``(rng, batch_size) -> TransporterBatch`` that draws only from the
numpy Generator it is given, so the trainer (which owns and checkpoints that Generator) can resume
a run exactly.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Protocol, runtime_checkable

import numpy as np
import torch
from torch import Tensor

from progport.backends.action.transporter.config import TransporterConfig
from progport.backends.action.transporter.pick import IN_CHANNELS
from progport.errors import DataError


@dataclass(frozen=True)
class TransporterBatch:
    """Inputs and expert targets; pixels are (row, col) at model resolution, rotation bins in [0, R)."""

    image: Tensor  # (B, 6, H, W) float32, normalised
    pick_map: Tensor  # (B, 1, H, W) float32 in [0, 1]
    place_map: Tensor  # (B, 1, H, W) float32 in [0, 1]
    action_id: Tensor  # (B,) int64, config.action_id
    relation_id: Tensor  # (B,) int64, config.relation_id
    pick_pixel: Tensor  # (B, 2) int64
    place_pixel: Tensor  # (B, 2) int64
    place_rotation_bin: Tensor  # (B,) int64
    text: Tensor | None = None  # (B, D) float32 sentence embeddings (sentence-conditioned models only)

    @property
    def size(self) -> int:
        """Number of samples."""
        return int(self.image.shape[0])

    def to(self, device: torch.device | str, non_blocking: bool = False) -> TransporterBatch:
        """The same batch on ``device`` (``non_blocking``: an asynchronous copy from pinned memory)."""
        return replace(
            self,
            **{name: value.to(device, non_blocking=non_blocking) for name, value in self.tensors().items()},
        )

    def tensors(self) -> dict[str, Tensor]:
        """Every field that holds a tensor, by name (``text`` only when present)."""
        return {f.name: getattr(self, f.name) for f in fields(self) if getattr(self, f.name) is not None}

    def take(self, start: int, stop: int) -> TransporterBatch:
        """Samples ``start:stop`` as a batch of their own."""
        return replace(self, **{name: value[start:stop] for name, value in self.tensors().items()})

    def validate(self, config: TransporterConfig) -> TransporterBatch:
        """Check shapes, dtypes and ranges against ``config``; a mismatch raises DataError naming the field."""
        b, h, w = self.size, config.height, config.width
        expected: dict[str, tuple[tuple[int, ...], bool]] = {
            "image": ((b, IN_CHANNELS, h, w), True),
            "pick_map": ((b, 1, h, w), True),
            "place_map": ((b, 1, h, w), True),
            "action_id": ((b,), False),
            "relation_id": ((b,), False),
            "pick_pixel": ((b, 2), False),
            "place_pixel": ((b, 2), False),
            "place_rotation_bin": ((b,), False),
        }
        if config.text_dim:
            expected["text"] = ((b, config.text_dim), True)
        elif self.text is not None:
            raise DataError("batch field 'text' is given, but this model is not conditioned on sentences")
        for name, (shape, floating) in expected.items():
            value = getattr(self, name)
            if value is None:
                raise DataError(f"batch field {name!r} is missing (a sentence-conditioned model needs it)")
            if tuple(value.shape) != shape:
                raise DataError(f"batch field {name!r} has shape {tuple(value.shape)}, expected {shape}")
            if value.is_floating_point() != floating:
                kind = "floating point" if floating else "integer"
                raise DataError(f"batch field {name!r} has dtype {value.dtype}, expected {kind}")
        for name in ("pick_pixel", "place_pixel"):
            pix = getattr(self, name)
            if b and (pix.min() < 0 or (pix[:, 0] >= h).any() or (pix[:, 1] >= w).any()):
                raise DataError(f"batch field {name!r} has a pixel outside the {h}x{w} model grid")
        limits = {
            "action_id": len(config.actions),
            "relation_id": len(config.relations),
            "place_rotation_bin": config.n_rotations - 1,
        }
        for name, top in limits.items():
            value = getattr(self, name)
            if b and (value.min() < 0 or value.max() > top):
                raise DataError(f"batch field {name!r} has values outside [0, {top}]")
        return self


class SampleSource(Protocol):
    """Draws a batch of ``batch_size`` samples using only ``rng``."""

    def __call__(self, rng: np.random.Generator, batch_size: int) -> TransporterBatch: ...


@runtime_checkable
class IndexedSource(Protocol):
    """A sample source in two halves: ``indices`` draws (from ``rng`` only), ``gather`` builds the batch.

    ``source(rng, n)`` must equal ``source.gather(source.indices(rng, n))``. The trainer draws the
    indices of the global batch itself and gathers only its own part (DDP), or has DataLoader
    workers gather while it trains (``loader.BatchLoader``).
    """

    def __call__(self, rng: np.random.Generator, batch_size: int) -> TransporterBatch: ...

    def indices(self, rng: np.random.Generator, batch_size: int) -> np.ndarray: ...

    def gather(self, index: np.ndarray) -> TransporterBatch: ...
