"""GroundingNet: (B, 4, H, W) RGB-D inputs x (B, K, E) concept embeddings -> (B, K, h, w) logits.

A strided stem keeps fine detail at low cost, a U-Net computes per-pixel features once per image; each concept's embedding FiLM-modulates them
(scale and shift per channel) and a 1x1 head scores every pixel, so K concepts cost one image pass.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from progport.backends.grounding.learned.config import NetConfig


def _conv(inputs: int, outputs: int, stride: int = 1) -> tuple[nn.Module, ...]:
    """A 3x3 convolution, GroupNorm and ReLU."""
    groups = 4 if outputs % 4 == 0 else 1
    return (
        nn.Conv2d(inputs, outputs, 3, stride=stride, padding=1, bias=False),
        nn.GroupNorm(groups, outputs),
        nn.ReLU(inplace=True),
    )


def _block(inputs: int, outputs: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(*_conv(inputs, outputs, stride), *_conv(outputs, outputs))


class GroundingNet(nn.Module):
    """Image features at half resolution, conditioned per concept by its frozen text embedding."""

    def __init__(self, config: NetConfig) -> None:
        super().__init__()
        self.config = config
        widths = config.widths
        stem = config.stem_width if config.stem_stride > 1 else 4
        self.stem = (
            nn.Sequential(
                nn.Conv2d(4, stem, 3, stride=config.stem_stride, padding=1),
                nn.ReLU(inplace=True),
                *(layer for _ in range(config.stem_depth) for layer in _conv(stem, stem)),
            )
            if config.stem_stride > 1
            else nn.Identity()
        )
        self.down = nn.ModuleList(
            _block(stem if i == 0 else widths[i - 1], width, stride=2) for i, width in enumerate(widths)
        )
        self.up = nn.ModuleList(
            _block(widths[i + 1] + widths[i], widths[i]) for i in reversed(range(len(widths) - 1))
        )
        self.stem_up = _block(widths[0] + stem, stem) if config.decode_stem else None
        self.features = nn.Conv2d(stem if config.decode_stem else widths[0], config.feature_dim, 1)
        self.text = nn.Sequential(
            nn.Linear(config.text_dim, config.text_hidden),
            nn.ReLU(inplace=True),
            nn.Linear(config.text_hidden, 2 * config.feature_dim),
        )
        self.head = nn.Sequential(
            nn.Conv2d(config.feature_dim, config.feature_dim, 1),
            nn.ReLU(inplace=True),
            nn.Conv2d(config.feature_dim, 1, 1),
        )

    def inputs(self, rgb: Tensor, height: Tensor) -> Tensor:
        """(B, 4, H, W) network input from uint8 (B, H, W, 3) colours and (B, H, W) metres."""
        colour = rgb.permute(0, 3, 1, 2).float() / 255.0 - 0.5
        depth = torch.nan_to_num(height.float(), nan=0.0)[:, None] * self.config.height_scale
        return torch.cat([colour, depth], dim=1)

    def image_features(self, image: Tensor) -> Tensor:
        """(B, D, h, w) per-pixel features (``NetConfig.output_scale`` coarser than the heightmap)."""
        skips = []
        x = stem = self.stem(image)
        for block in self.down:
            x = block(x)
            skips.append(x)
        ups = [*zip(self.up, reversed(skips[:-1]), strict=True)]
        if self.stem_up is not None:
            ups.append((self.stem_up, stem))
        for block, skip in ups:
            x = F.interpolate(x, size=skip.shape[-2:], mode="bilinear", align_corners=False)
            x = block(torch.cat([x, skip], dim=1))
        return self.features(x)

    def score(self, features: Tensor, text: Tensor) -> Tensor:
        """(B, K, h, w) logits of (B, K, E) concept embeddings on (B, D, h, w) features."""
        scale, shift = self.text(text).chunk(2, dim=-1)
        modulated = torch.relu(features[:, None] * (1 + scale[..., None, None]) + shift[..., None, None])
        b, k, d, h, w = modulated.shape
        return self.head(modulated.reshape(b * k, d, h, w)).reshape(b, k, h, w)

    def forward(self, image: Tensor, text: Tensor) -> Tensor:
        """(B, K, h, w) logits of K concepts per image."""
        return self.score(self.image_features(image), text)
