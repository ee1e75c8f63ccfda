"""The two-stream Transporter model: Q_pick and Q_place, each with its own constant embeddings."""

from __future__ import annotations

import torch
from torch import Tensor, nn

from progport.backends.action.transporter.batch import TransporterBatch
from progport.backends.action.transporter.config import TransporterConfig
from progport.backends.action.transporter.pick import PickModule
from progport.backends.action.transporter.place import PlaceModule


class TransporterNet(nn.Module):
    """Q_pick and Q_place; ``forward`` uses the expert pick pixel for Q_place (teacher forcing)."""

    def __init__(self, config: TransporterConfig) -> None:
        super().__init__()
        self.config = config
        self.pick = PickModule(config)
        self.place = PlaceModule(config)

    def forward(self, batch: TransporterBatch) -> tuple[Tensor, Tensor]:
        """Fused pick logits (B, H, W) and place logits (B, R, H, W) for ``batch``."""
        pick = self.pick(
            batch.image, batch.pick_map, batch.place_map, batch.action_id, batch.relation_id, batch.text
        )
        place = self.place(
            batch.image,
            batch.pick_map,
            batch.place_map,
            batch.action_id,
            batch.relation_id,
            batch.pick_pixel,
            batch.text,
        )
        return pick, place


def build_model(config: TransporterConfig, seed: int = 0) -> TransporterNet:
    """A freshly initialised model; ``seed`` fixes the initial weights without touching global RNG state."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return TransporterNet(config)
