"""Q_pick: a fused FCN over the 6-channel heightmap giving pick logits over every pixel (one rotation)."""

from __future__ import annotations

from torch import Tensor, nn

from progport.backends.action.transporter.config import TransporterConfig
from progport.backends.action.transporter.networks import ConstantEmbedding, FusedFCN, fuse_output

IN_CHANNELS = 6  # RGB + height repeated three times, normalised with CLIPort's constants


class PickModule(nn.Module):
    """(B, 6, H, W) image, (B, 1, H, W) pick map, (B,) action and relation ids -> (B, H, W) fused logits."""

    def __init__(self, config: TransporterConfig) -> None:
        super().__init__()
        self.config = config
        self.constants = ConstantEmbedding(config)
        self.fcn = FusedFCN(config, IN_CHANNELS, 1, self.constants.dim)

    def forward(self, image: Tensor, pick_map: Tensor, action_id: Tensor, relation_id: Tensor) -> Tensor:
        """Fused pick logits (B, H, W)."""
        cond = self.constants(action_id, relation_id)
        logits = self.fcn(image, pick_map, cond)[:, 0]
        return fuse_output(logits, pick_map[:, 0], self.config.mask_floor)
