"""Expert steps (observation, grounding masks, Action, constants) -> training batches at model resolution.

This is the bridge from demonstration datasets to ``Trainer``: world poses become model pixels
(``workspace.xy_to_pix`` then resolution scaling) and the relative yaw pose1 - pose0 (the turn the
simulator applies to the held object) becomes the nearest place rotation bin.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from progport.backends.action.transporter.batch import TransporterBatch
from progport.backends.action.transporter.config import TransporterConfig
from progport.backends.action.transporter.inference import yaw_to_bin
from progport.backends.action.transporter.preprocess import (
    full_to_model_pixel,
    grounding_maps,
    heightmap_input,
)
from progport.core import workspace
from progport.core.records import Action, Observation, SE2Pose
from progport.errors import DataError


@dataclass(frozen=True)
class DemoStep:
    """One expert step: what the model sees (observation, masks, constants) and what the expert did."""

    obs: Observation
    pick_mask: np.ndarray  # (320, 160) in [0, 1]
    place_mask: np.ndarray  # (320, 160) in [0, 1]
    action: Action
    action_word: str
    relation_word: str
    text: np.ndarray | None = None  # (D,) sentence embedding of the instruction (sentence-conditioned models)


def pose_pixel(pose: SE2Pose, config: TransporterConfig, what: str) -> tuple[int, int]:
    """Model (row, col) of a world pose; poses off the workspace raise DataError naming ``what``.

    The workspace is closed: a pose on its far edge (a push start clamped to the table's border)
    belongs to the last pixel row or column.
    """
    if not workspace.in_workspace(pose.x, pose.y):
        raise DataError(f"{what} ({pose.x:.3f}, {pose.y:.3f}) lies outside the workspace heightmap")
    u, v = workspace.xy_to_pix(pose.x, pose.y)
    row, col = full_to_model_pixel(
        [min(int(u), workspace.HEIGHT - 1), min(int(v), workspace.WIDTH - 1)], config
    )
    return int(row), int(col)


def batch_from_steps(steps: Sequence[DemoStep], config: TransporterConfig) -> TransporterBatch:
    """Stack ``steps`` into one validated batch for ``config``."""
    if not steps:
        raise DataError("cannot build a training batch from zero expert steps")
    pick = [pose_pixel(s.action.pose0, config, "expert pose0") for s in steps]
    place = [pose_pixel(s.action.pose1, config, "expert pose1") for s in steps]
    bins = [yaw_to_bin(s.action.pose1.yaw - s.action.pose0.yaw, config.n_rotations) for s in steps]
    pick_map, place_map = grounding_maps(
        np.stack([s.pick_mask for s in steps]),
        np.stack([s.place_mask for s in steps]),
        [s.action_word for s in steps],
        config,
    )
    batch = TransporterBatch(
        image=heightmap_input(
            np.stack([s.obs.rgb for s in steps]), np.stack([s.obs.height for s in steps]), config
        ),
        pick_map=pick_map,
        place_map=place_map,
        action_id=torch.tensor([config.action_id(s.action_word) for s in steps], dtype=torch.long),
        relation_id=torch.tensor([config.relation_id(s.relation_word) for s in steps], dtype=torch.long),
        pick_pixel=torch.tensor(pick, dtype=torch.long),
        place_pixel=torch.tensor(place, dtype=torch.long),
        place_rotation_bin=torch.tensor(bins, dtype=torch.long),
        text=_texts(steps) if config.text_dim else None,
    )
    return batch.validate(config)


def _texts(steps: Sequence[DemoStep]) -> torch.Tensor:
    missing = sum(s.text is None for s in steps)
    if missing:
        raise DataError(
            f"{missing} expert step(s) lack the sentence embedding a sentence-conditioned model needs"
        )
    return torch.from_numpy(np.stack([np.asarray(s.text, dtype=np.float32) for s in steps]))


@dataclass(frozen=True)
class StepSource:
    """Sample source over a fixed list of expert steps: uniform draws with replacement from ``rng``."""

    steps: Sequence[DemoStep]
    config: TransporterConfig

    def __call__(self, rng: np.random.Generator, batch_size: int) -> TransporterBatch:
        if not self.steps:
            raise DataError("the training set holds no expert steps")
        picks = rng.integers(len(self.steps), size=batch_size)
        return batch_from_steps([self.steps[int(i)] for i in picks], self.config)
