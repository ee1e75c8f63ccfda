"""Q_pick: a fused FCN over the 6-channel heightmap giving pick logits over every pixel (one rotation).

Where an action starts can depend on its goal: a push starts on the far side of its object from the
target zone. With ``pick_sees_goal`` the stream also gets the place map and, at every pixel, the
offset to the place map's centroid and its length (CoordConv-style channels in units of the image's
longer side), so that a local receptive field suffices to find a start relative to the goal.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from progport.backends.action.transporter.config import TransporterConfig
from progport.backends.action.transporter.networks import FusedFCN, fuse_output, make_conditioning

IN_CHANNELS = 6  # RGB + height repeated three times, normalised with CLIPort's constants
GOAL_CHANNELS = 4  # place map, row and column offset to its centroid, distance to it


def goal_channels(place_map: Tensor) -> Tensor:
    """(B, 1, H, W) place map -> (B, 4, H, W): the map, (row, col) offset to its centroid, distance.

    An empty map has no centroid; its offsets are measured from the image centre.
    """
    _, _, h, w = place_map.shape
    weights = place_map[:, 0].clamp(min=0.0)
    mass = weights.sum(dim=(1, 2))
    rows = torch.arange(h, device=place_map.device, dtype=place_map.dtype)
    cols = torch.arange(w, device=place_map.device, dtype=place_map.dtype)
    centre_r = torch.where(mass > 0, (weights.sum(2) * rows).sum(1) / mass.clamp(min=1e-6), (h - 1) / 2)
    centre_c = torch.where(mass > 0, (weights.sum(1) * cols).sum(1) / mass.clamp(min=1e-6), (w - 1) / 2)
    return torch.cat([place_map, offset_channels(centre_r, centre_c, h, w)], dim=1)


def offset_channels(centre_r: Tensor, centre_c: Tensor, height: int, width: int) -> Tensor:
    """(B,) centres (row, col) -> (B, 3, H, W): each pixel's (row, col) offset from its centre and the
    offset's length, in units of the image's longer side (in the centres' dtype)."""
    rows = torch.arange(height, device=centre_r.device, dtype=centre_r.dtype)
    cols = torch.arange(width, device=centre_r.device, dtype=centre_r.dtype)
    scale = float(max(height, width))
    dr = (rows[None, :, None] - centre_r[:, None, None]).expand(-1, height, width) / scale
    dc = (cols[None, None, :] - centre_c[:, None, None]).expand(-1, height, width) / scale
    return torch.stack([dr, dc, torch.sqrt(dr * dr + dc * dc)], dim=1)


class PickModule(nn.Module):
    """Image, pick map, place map (B, 1, H, W), action and relation ids (B,) -> (B, H, W) fused logits."""

    def __init__(self, config: TransporterConfig) -> None:
        super().__init__()
        self.config = config
        self.constants = make_conditioning(config)
        extra = GOAL_CHANNELS if config.pick_sees_goal else 0
        self.fcn = FusedFCN(config, IN_CHANNELS + extra, 1, self.constants.dim)

    def forward(
        self,
        image: Tensor,
        pick_map: Tensor,
        place_map: Tensor,
        action_id: Tensor,
        relation_id: Tensor,
        text: Tensor | None = None,
    ) -> Tensor:
        """Fused pick logits (B, H, W); ``place_map`` is only read when ``pick_sees_goal``."""
        cond = self.constants(action_id, relation_id, text)
        if self.config.pick_sees_goal:
            image = torch.cat([image, goal_channels(place_map)], dim=1)
        logits = self.fcn(image, pick_map, cond)[:, 0]
        return fuse_output(logits, pick_map[:, 0], self.config.mask_floor)
